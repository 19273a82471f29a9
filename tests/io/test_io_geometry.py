"""The point helpers give exactly the values of the plain numpy expressions they replace."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.io.geometry import add_to_rows, finite_rows, transform_points, unproject_depth
from interseg_cli.io.writer import depth_to_mm


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("n", [0, 1, 1023, 1024, 3000])
def test_add_to_rows_gives_the_broadcast_sums(dtype, n: int) -> None:
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, 3)).astype(dtype)
    a[::7, 1] = np.nan
    v = rng.normal(size=3).astype(np.float32)
    expected = a + v
    got = add_to_rows(a.copy(), v)
    assert got.dtype == expected.dtype
    np.testing.assert_array_equal(got, expected)


def test_finite_rows_is_all_finite_per_point() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(40, 30, 3))
    p[rng.random(p.shape) < 0.1] = np.nan
    p[0, 0, 2] = np.inf
    np.testing.assert_array_equal(finite_rows(p), np.isfinite(p).all(axis=-1))


def test_unproject_and_transform_match_the_plain_expressions() -> None:
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 2.0, (48, 64)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    K = np.array([[570.3, 0, 31.5], [0, 570.3, 23.5], [0, 0, 1.0]])
    u = np.arange(64, dtype=np.float32)[None, :]
    v = np.arange(48, dtype=np.float32)[:, None]
    plain = np.stack(((u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth), axis=-1)
    got = unproject_depth(depth, K)
    assert got.dtype == plain.dtype
    np.testing.assert_array_equal(got, plain)
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    T[:3, 3] = [0.3, -0.2, 1.1]
    flat = plain.reshape(-1, 3).astype(np.float64)
    expected = (flat @ T[:3, :3].T + T[:3, 3]).reshape(plain.shape).astype(np.float32)
    np.testing.assert_array_equal(transform_points(T, plain), expected)


def test_depth_to_mm_edge_values() -> None:
    d = np.array([[np.nan, np.inf, -np.inf, 0.0, -0.5, 0.0004, 0.0005, 1.2345, 65.535, 65.5354, 70.0]])
    for dtype in (np.float32, np.float64):
        got = depth_to_mm(d.astype(dtype))
        x = d.astype(dtype).astype(np.float64)
        expected = np.clip(np.where(np.isfinite(x) & (x > 0), np.round(x * 1000.0), 0.0), 0, 65535)
        np.testing.assert_array_equal(got, expected.astype(np.uint16))
        assert got.dtype == np.uint16
