"""Reading and writing the features / labelled Parquet tables (schema: docs/FORMATS.md).

The learning layer sees a table as a pyarrow Table plus its feature layout (schema metadata key
``interseg.feature_layout``). A labelled table is the features table plus ``label`` (int8) and
``label_source`` (string); the schema metadata is carried over unchanged.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from interseg_cli.atomic import atomic_path
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.weights import layout_key

LAYOUT_KEY = b"interseg.feature_layout"
REQUIRED = ("recording", "episode", "step", "primitive", "features")
LABEL_SOURCES = ("recording", "ground-truth", "reward", "csv", "human", "skipped")


def read_table(path: str | Path) -> pa.Table:
    """Read a features or labelled table, checking the columns learning needs and the layout."""
    path = Path(path)
    if not path.is_file():
        raise LearningError(f"{path}: table does not exist")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise LearningError(f"{path}: not a readable Parquet table ({err})") from err
    missing = [c for c in REQUIRED if c not in table.column_names]
    if missing:
        raise LearningError(
            f"{path}: features table lacks column(s) {', '.join(missing)} (see docs/FORMATS.md)"
        )
    layout = feature_layout(table, str(path))
    dim = feature_dim(table, str(path))
    total = sum(s for *_, s in layout_key(layout))
    if dim is not None and total != dim:
        raise LearningError(
            f"{path}: feature layout sums to {total} values but column 'features' holds {dim}"
        )
    return table


def state_groups(table: pa.Table) -> list[np.ndarray]:
    """Row indices of each visited state (same recording, episode and step) of a candidate table,
    in first-seen order."""
    keys = zip(
        table.column("recording").to_pylist(),
        table.column("episode").to_pylist(),
        table.column("step").to_pylist(),
    )
    order: dict[tuple[Any, ...], list[int]] = {}
    for i, k in enumerate(keys):
        order.setdefault(tuple(k), []).append(i)
    return [np.array(v, dtype=np.int64) for v in order.values()]


def reachable_rows(table: pa.Table) -> pa.Table:
    """The rows a candidate-space policy can choose (``reachable`` True); a table without that
    column (demonstrations of executed actions) unchanged."""
    if "reachable" not in table.column_names:
        return table
    import pyarrow.compute as pc

    return table.filter(pc.equal(table.column("reachable"), True))


def feature_layout(table: pa.Table, where: str = "table") -> list[dict[str, Any]]:
    """The JSON feature layout in the schema metadata (LearningError when absent/corrupt)."""
    meta = table.schema.metadata or {}
    if LAYOUT_KEY not in meta:
        raise LearningError(f"{where}: schema metadata lacks {LAYOUT_KEY.decode()!r}")
    try:
        layout = json.loads(meta[LAYOUT_KEY])
    except (ValueError, UnicodeDecodeError) as err:
        raise LearningError(f"{where}: {LAYOUT_KEY.decode()} is not JSON ({err})") from err
    if not isinstance(layout, list):
        raise LearningError(f"{where}: {LAYOUT_KEY.decode()} is not a JSON list")
    layout_key(layout)
    return layout


def feature_dim(table: pa.Table, where: str = "table") -> int | None:
    """Length of the fixed-size ``features`` list column (None if variable-size lists)."""
    t = table.schema.field("features").type
    if pa.types.is_fixed_size_list(t):
        return int(t.list_size)
    if not (pa.types.is_list(t) or pa.types.is_large_list(t)):
        raise LearningError(f"{where}: column 'features' has type {t}, expected a list of floats")
    return None


def features_matrix(table: pa.Table, column: str = "features") -> np.ndarray:
    """(N, D) float64 of a list column; null rows become NaN rows (standardised to 0 later)."""
    col = table.column(column).combine_chunks()
    n = len(col)
    if n == 0:
        dim = feature_dim(table) or 0
        return np.zeros((0, dim))
    if col.null_count:
        lengths = [len(v) for v in col.to_pylist() if v is not None]
        dim = lengths[0] if lengths else 0
        rows = [v if v is not None else [np.nan] * dim for v in col.to_pylist()]
        return np.asarray(rows, dtype=np.float64).reshape(n, dim)
    flat = col.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
    if flat.size % n:
        raise LearningError(f"column {column!r} has rows of different lengths")
    return flat.reshape(n, flat.size // n)


def column(table: pa.Table, name: str, fill: Any = None) -> np.ndarray:
    """Column as a numpy object/number array; missing column -> all ``fill``; nulls -> ``fill``."""
    if name not in table.column_names:
        return np.array([fill] * table.num_rows, dtype=object)
    return np.array([fill if v is None else v for v in table.column(name).to_pylist()], dtype=object)


def with_labels(table: pa.Table) -> pa.Table:
    """Ensure ``label``/``label_source`` columns: a features table starts from ``recorded_label``
    (source ``recording``) where that is 0/1, else -1 with an empty source."""
    if "label" in table.column_names and "label_source" in table.column_names:
        return table
    rec = column(table, "recorded_label", -1)
    labels = np.array([int(v) if int(v) in (0, 1) else -1 for v in rec], dtype=np.int8)
    sources = ["recording" if v >= 0 else "" for v in labels]
    return set_labels(table, labels, sources)


def set_labels(table: pa.Table, labels: np.ndarray, sources: list[str]) -> pa.Table:
    """Replace (or add) the ``label`` and ``label_source`` columns, keeping the metadata."""
    meta = table.schema.metadata
    for name in ("label", "label_source"):
        if name in table.column_names:
            table = table.drop_columns([name])
    table = table.append_column(
        pa.field("label", pa.int8()), pa.array(np.asarray(labels, dtype=np.int8), type=pa.int8())
    )
    table = table.append_column(
        pa.field("label_source", pa.string()), pa.array(list(sources), type=pa.string())
    )
    return table.replace_schema_metadata(meta)


def write_table(table: pa.Table, path: str | Path) -> Path:
    """Write ``table`` atomically (temp file + rename), zstd-compressed."""
    path = Path(path)
    with atomic_path(path, suffix=".parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


@dataclass(frozen=True)
class LabeledArrays:
    """Training data as arrays: ``X`` (N, D) raw features, ``primitive`` (N,) str,
    ``label`` (N,) int in {-1, 0, 1}, and the feature ``layout``."""

    X: np.ndarray
    primitive: np.ndarray
    label: np.ndarray
    layout: list[dict[str, Any]]

    @classmethod
    def from_table(cls, table: pa.Table, where: str = "table") -> LabeledArrays:
        if "label" not in table.column_names:
            raise LearningError(f"{where}: no 'label' column; run `interseg label` first")
        return cls(
            X=features_matrix(table),
            primitive=np.array([str(p) for p in column(table, "primitive", "")], dtype=object),
            label=np.array([int(v) for v in column(table, "label", -1)], dtype=np.int64),
            layout=feature_layout(table, where),
        )
