"""Synthetic features tables in the docs/FORMATS.md schema, for tests and benchmarks.

Each primitive a has a sparse true weight vector; an event's outcome is drawn from
sigmoid(w_a . f + b_a), and the ground-truth / reward columns are made consistent with it (a good
action removes a touching pair or an object and lowers the spectral norm), so every label mode
has something real to recover.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pyarrow as pa

from interseg_cli import __version__
from interseg_cli.io.types import PRIMITIVES

DEFAULT_SIZES = (
    ("color_hist", 18),
    ("textons", 24),
    ("entropy", 3),
    ("push_template", 33),
    ("grasp_template", 34),
)


def default_layout() -> list[dict[str, Any]]:
    """The paper's 112-d layout as a JSON-able list of {name, offset, size}."""
    out, pos = [], 0
    for name, size in DEFAULT_SIZES:
        out.append({"name": name, "offset": pos, "size": size})
        pos += size
    return out


def sparse_weights(
    rng: np.random.Generator, dim: int = 112, nnz: int = 4, scale: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """True (A, dim) weights with ``nnz`` non-zeros per primitive, and biases (A,)."""
    W = np.zeros((len(PRIMITIVES), dim))
    for a in range(len(PRIMITIVES)):
        idx = rng.choice(dim, size=nnz, replace=False)
        W[a, idx] = rng.choice([-1.0, 1.0], size=nnz) * rng.uniform(0.6, 1.0, nnz) * scale
    return W, rng.normal(0.0, 0.3, len(PRIMITIVES))


def make_features_table(
    n: int,
    rng: np.random.Generator,
    *,
    W: np.ndarray | None = None,
    b: np.ndarray | None = None,
    primitives: tuple[str, ...] = PRIMITIVES,
    with_gt: bool = True,
    recordings: int = 3,
    layout: list[dict[str, Any]] | None = None,
) -> pa.Table:
    """A features table of ``n`` events (primitive uniform over ``primitives``).

    Raw features are non-standardised (offset and scaled per column) so standardisation matters.
    ``with_gt=False`` leaves the gt_* columns null, as in a real-robot recording."""
    layout = layout or default_layout()
    dim = sum(blk["size"] for blk in layout)
    if W is None or b is None:
        W, b = sparse_weights(rng, dim)
    Zf = rng.normal(size=(n, dim))
    col_scale, col_off = rng.uniform(0.05, 3.0, dim), rng.uniform(-1.0, 1.0, dim)
    feats = (Zf * col_scale + col_off).astype(np.float32)
    prim = rng.choice(np.array(primitives), size=n)
    aidx = np.array([PRIMITIVES.index(p) for p in prim])
    logit = np.einsum("nd,nd->n", Zf, W[aidx]) + b[aidx]
    good = rng.random(n) < 1.0 / (1.0 + np.exp(-logit))
    rec = np.array([f"sim_{i % recordings:02d}.mcap" for i in range(n)])
    step = np.zeros(n, dtype=np.int32)
    for r in np.unique(rec):
        m = rec == r
        step[m] = np.arange(m.sum())
    pairs_before = rng.integers(1, 6, n)
    removed = good & (prim == "grasp")
    pairs_after = np.where(good, np.maximum(pairs_before - 1, 0), pairs_before)
    sing_before = rng.integers(0, 3, n)
    sing_after = sing_before + (good & ~removed).astype(int)
    sn_before = rng.uniform(2.0, 6.0, n)
    sn_after = np.where(good, sn_before * rng.uniform(0.5, 0.85, n), sn_before * rng.uniform(0.97, 1.02, n))
    clusters_before = rng.integers(1, 4, n)
    clusters_after = clusters_before + (good & (rng.random(n) < 0.5)).astype(int)

    def gt(values: np.ndarray, typ: pa.DataType) -> pa.Array:
        return pa.array(values.tolist() if with_gt else [None] * n, type=typ)

    cols = {
        "recording": pa.array(rec.tolist(), pa.string()),
        "episode": pa.array(np.zeros(n, dtype=np.int32)),
        "step": pa.array(step),
        "stamp_ns": pa.array((np.arange(n) * 2_000_000_000).astype(np.int64)),
        "end_stamp_ns": pa.array((np.arange(n) * 2_000_000_000 + 1_500_000_000).astype(np.int64)),
        "primitive": pa.array(prim.tolist(), pa.string()),
        "policy": pa.array(["expert"] * n, pa.string()),
        "recorded_label": pa.array(np.full(n, -1, dtype=np.int8)),
        "action_success": pa.array(np.ones(n, dtype=bool)),
        "target_x": pa.array(rng.uniform(0.4, 0.8, n).astype(np.float32)),
        "target_y": pa.array(rng.uniform(-0.2, 0.2, n).astype(np.float32)),
        "target_z": pa.array(rng.uniform(0.7, 0.8, n).astype(np.float32)),
        "cluster": pa.array(np.zeros(n, dtype=np.int32)),
        "maxdeg_vertex": pa.array(rng.integers(0, 50, n).astype(np.int32)),
        "target_vertex": pa.array(rng.integers(0, 50, n).astype(np.int32)),
        "features": pa.FixedSizeListArray.from_arrays(pa.array(feats.ravel()), dim),
        "target_features": pa.FixedSizeListArray.from_arrays(pa.array(feats.ravel()), dim),
        "colour_source": pa.array(["xtion"] * n, pa.string()),
        "target_colour_source": pa.array(["xtion"] * n, pa.string()),
        "graph_vertices": pa.array(rng.integers(5, 40, n).astype(np.int32)),
        "graph_edges": pa.array(rng.integers(5, 80, n).astype(np.int32)),
        "spectral_norm_before": pa.array(sn_before.astype(np.float32)),
        "spectral_norm_after": pa.array(sn_after.astype(np.float32)),
        "clusters_before": pa.array(clusters_before.astype(np.int32)),
        "clusters_after": pa.array(clusters_after.astype(np.int32)),
        "gt_target_object": gt(rng.integers(1, 8, n), pa.int32()),
        "gt_pairs_before": gt(pairs_before, pa.int32()),
        "gt_pairs_after": gt(pairs_after, pa.int32()),
        "gt_singulated_before": gt(sing_before, pa.int32()),
        "gt_singulated_after": gt(sing_after, pa.int32()),
        "gt_removed": gt(removed, pa.bool_()),
    }
    meta = {
        "interseg.version": __version__,
        "interseg.feature_layout": json.dumps(layout),
        "interseg.config": json.dumps({"synthetic": True}),
        "interseg.config_hash": "synthetic",
        "interseg.textons": "synthetic",
    }
    return pa.table(cols).replace_schema_metadata(meta)
