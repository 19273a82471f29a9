"""TfBuffer: chaining, interpolation (slerp), static edges, and its errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from interseg_cli.io.tf import TfBuffer, TfError, slerp
from interseg_cli.io.types import Transform


def _t(stamp: int, parent: str, child: str, xyz, rotvec=(0, 0, 0), static: bool = False) -> Transform:
    q = Rotation.from_rotvec(rotvec).as_quat()
    return Transform(stamp, parent, child, np.asarray(xyz, float), q, static)


def test_slerp_matches_scipy() -> None:
    r = Rotation.from_rotvec([[0.1, 0.2, -0.3], [1.0, -0.5, 2.0]])
    ref = Slerp([0, 1], r)
    for a in (0.0, 0.25, 0.5, 0.9, 1.0):
        q = slerp(r[0].as_quat(), r[1].as_quat(), a)
        assert Rotation.from_quat(q).approx_equal(ref([a])[0], atol=1e-9)


def test_chain_through_the_tree_and_inverse() -> None:
    buf = TfBuffer(
        [
            _t(0, "base_link", "head", [0, 0, 1], static=True),
            _t(0, "head", "/camera", [0.1, 0, 0], [0, np.pi / 2, 0], static=True),
            _t(0, "base_link", "hand", [0.5, 0.2, 0.3]),
            _t(100, "base_link", "hand", [0.7, 0.2, 0.3]),
        ]
    )
    T = buf.lookup("base_link", "camera", 50)
    np.testing.assert_allclose(T[:3, 3], [0.1, 0, 1], atol=1e-12)
    # camera z axis (its optical axis) points along base x after the 90 degree pitch
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    # pose of the hand in the camera frame = inv(base_T_camera) @ base_T_hand
    H = buf.lookup("camera", "hand", 50)
    np.testing.assert_allclose(H, np.linalg.inv(T) @ buf.lookup("base_link", "hand", 50), atol=1e-12)
    np.testing.assert_allclose(buf.lookup("hand", "camera", 50), np.linalg.inv(H), atol=1e-12)
    np.testing.assert_array_equal(buf.lookup("hand", "hand", 50), np.eye(4))
    assert buf.frames == ["base_link", "camera", "hand", "head"]


def test_interpolates_translation_linearly_and_rotation_by_slerp() -> None:
    buf = TfBuffer([_t(0, "w", "a", [0, 0, 0], [0, 0, 0]), _t(1000, "w", "a", [2, 0, 0], [0, 0, np.pi / 2])])
    T = buf.lookup("w", "a", 250)
    np.testing.assert_allclose(T[:3, 3], [0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(Rotation.from_matrix(T[:3, :3]).as_rotvec(), [0, 0, np.pi / 8], atol=1e-12)
    np.testing.assert_allclose(buf.lookup("w", "a", None)[:3, 3], [2, 0, 0])  # None = latest


def test_out_of_order_samples_are_sorted() -> None:
    buf = TfBuffer([_t(100, "w", "a", [1, 0, 0]), _t(0, "w", "a", [0, 0, 0]), _t(50, "w", "a", [0.2, 0, 0])])
    np.testing.assert_allclose(buf.lookup("w", "a", 25)[:3, 3], [0.1, 0, 0])
    np.testing.assert_allclose(buf.lookup("w", "a", 75)[:3, 3], [0.6, 0, 0])


def test_extrapolation_beyond_the_tolerance_is_an_error() -> None:
    buf = TfBuffer(
        [_t(1_000_000_000, "w", "a", [0, 0, 0]), _t(2_000_000_000, "w", "a", [1, 0, 0])],
        tolerance_ns=10_000_000,
    )
    np.testing.assert_allclose(buf.lookup("w", "a", 2_005_000_000)[:3, 3], [1, 0, 0])  # held within tolerance
    with pytest.raises(
        TfError,
        match=r"cannot look up 'w' -> 'a' at 2\.500000 s: data covers "
        r"\[1\.000000, 2\.000000\] s \(tolerance 10 ms\)",
    ):
        buf.lookup("w", "a", 2_500_000_000)


def test_unknown_and_disconnected_frames() -> None:
    buf = TfBuffer([_t(0, "w", "a", [0, 0, 0], static=True), _t(0, "map", "b", [0, 0, 0], static=True)])
    with pytest.raises(TfError, match=r"tf: unknown frame 'nowhere' \(known: a, b, map, w\)"):
        buf.lookup("w", "nowhere", 0)
    with pytest.raises(TfError, match=r"tf: frames 'a' and 'b' are not connected \(roots 'w' and 'map'\)"):
        buf.lookup("a", "b", 0)
    assert not buf.can_transform("a", "b") and buf.can_transform("w", "a")


def test_latest_static_wins() -> None:
    buf = TfBuffer([_t(0, "w", "a", [1, 0, 0], static=True), _t(5, "w", "a", [2, 0, 0], static=True)])
    np.testing.assert_allclose(buf.lookup("w", "a", 10**12)[:3, 3], [2, 0, 0])
