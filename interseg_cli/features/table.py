"""The features table (docs/FORMATS.md): Arrow schema, row -> table, Parquet read/write.

Rows are plain dicts; the table is sorted by (recording, episode, step, stamp_ns) so that output
does not depend on the order workers finish, and is written without timestamps so the same rows
give byte-identical Parquet.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from interseg_cli import __version__
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.layout import FeatureLayout

SORT_KEYS = ("recording", "episode", "step", "stamp_ns")
META_VERSION = "interseg.version"
META_LAYOUT = "interseg.feature_layout"
META_CONFIG = "interseg.config"
META_HASH = "interseg.config_hash"
META_TEXTONS = "interseg.textons"
META_RECORDINGS = "interseg.recordings"


def schema(layout: FeatureLayout) -> pa.Schema:
    """Arrow schema of the features table for vectors of ``layout.total`` floats."""
    vec = pa.list_(pa.float32(), layout.total)
    i32, i64, f32 = pa.int32(), pa.int64(), pa.float32()
    return pa.schema(
        [
            ("recording", pa.string()),
            ("episode", i32),
            ("step", i32),
            ("stamp_ns", i64),
            ("end_stamp_ns", i64),
            ("obs_stamp_ns", i64),
            ("after_stamp_ns", i64),
            ("primitive", pa.string()),
            ("policy", pa.string()),
            ("recorded_label", pa.int8()),
            ("action_success", pa.bool_()),
            ("target_x", f32),
            ("target_y", f32),
            ("target_z", f32),
            ("cluster", i32),
            ("maxdeg_vertex", i32),
            ("target_vertex", i32),
            ("features", vec),
            ("target_features", vec),
            ("colour_source", pa.string()),
            ("target_colour_source", pa.string()),
            ("graph_vertices", i32),
            ("graph_edges", i32),
            ("spectral_norm_before", f32),
            ("spectral_norm_after", f32),
            ("clusters_before", i32),
            ("clusters_after", i32),
            ("gt_target_object", i32),
            ("gt_pairs_before", i32),
            ("gt_pairs_after", i32),
            ("gt_singulated_before", i32),
            ("gt_singulated_after", i32),
            ("gt_removed", pa.bool_()),
            ("gt_scene_pairs_before", i32),
            ("gt_scene_pairs_after", i32),
            ("gt_target_degree_before", i32),
            ("gt_target_degree_after", i32),
            ("gt_grasped", i32),
            ("gt_grasped_degree_before", i32),
            ("gt_fallen", i32),
        ]
    )


@dataclass(frozen=True)
class TableMeta:
    """What the schema metadata records (all JSON-serialisable)."""

    layout: FeatureLayout
    config: dict[str, Any]
    config_hash: str
    textons: dict[str, Any]
    recordings: dict[str, str] = field(default_factory=dict)  # path -> content fingerprint

    def to_metadata(self) -> dict[bytes, bytes]:
        return {
            META_RECORDINGS.encode(): json.dumps(self.recordings, sort_keys=True).encode(),
            META_VERSION.encode(): json.dumps(__version__).encode(),
            META_LAYOUT.encode(): self.layout.to_json().encode(),
            META_CONFIG.encode(): json.dumps(self.config, sort_keys=True, default=str).encode(),
            META_HASH.encode(): json.dumps(self.config_hash).encode(),
            META_TEXTONS.encode(): json.dumps(self.textons, sort_keys=True).encode(),
        }


def rows_to_table(rows: list[dict[str, Any]], meta: TableMeta) -> pa.Table:
    """Sorted Arrow table of ``rows`` with ``meta`` in the schema metadata."""
    sch = schema(meta.layout)
    rows = sorted(rows, key=lambda r: tuple(r[k] for k in SORT_KEYS))
    cols: dict[str, Any] = {}
    for f in sch:
        vals = [r.get(f.name) for r in rows]
        if pa.types.is_fixed_size_list(f.type):
            flat = np.asarray(vals, dtype=np.float32).reshape(-1)
            cols[f.name] = pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float32()), meta.layout.total)
        else:
            cols[f.name] = pa.array(vals, type=f.type)
    return pa.Table.from_pydict(cols, schema=sch.with_metadata(meta.to_metadata()))


def write_table(table: pa.Table, path: str | Path) -> None:
    """Write Parquet deterministically (no statistics timestamps; zstd; one row group)."""
    pq.write_table(
        table,
        str(path),
        compression="zstd",
        row_group_size=max(1, table.num_rows),
        write_statistics=True,
        store_schema=True,
    )


def read_meta(path: str | Path) -> tuple[TableMeta, pa.Schema]:
    """Metadata of an existing features table; FeatureError naming the file if it is not one."""
    p = Path(path)
    try:
        sch = pq.read_schema(str(p))
    except (OSError, pa.ArrowInvalid) as err:
        raise FeatureError(f"{p}: not a readable Parquet features table: {err}") from err
    md = sch.metadata or {}
    try:
        layout = FeatureLayout.from_json(md[META_LAYOUT.encode()].decode())
        meta = TableMeta(
            layout=layout,
            config=json.loads(md[META_CONFIG.encode()]),
            config_hash=json.loads(md[META_HASH.encode()]),
            textons=json.loads(md[META_TEXTONS.encode()]),
            recordings=json.loads(md.get(META_RECORDINGS.encode(), b"{}")),
        )
    except (KeyError, ValueError) as err:
        raise FeatureError(f"{p}: Parquet file has no interseg feature metadata ({err})") from err
    return meta, sch


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """All rows of a features table as dicts (vectors as float32 arrays)."""
    t = pq.read_table(str(path))
    rows = t.to_pylist()
    for r in rows:
        for k in ("features", "target_features"):
            r[k] = np.asarray(r[k], dtype=np.float32)
    return rows


def read_features(path: str | Path, *, expect: FeatureLayout | None = None) -> tuple[pa.Table, TableMeta]:
    """Read a features table, checking its layout against ``expect`` (for downstream readers)."""
    meta, _ = read_meta(path)
    if expect is not None:
        expect.check(meta.layout, what=str(path))
    return pq.read_table(str(path)), meta
