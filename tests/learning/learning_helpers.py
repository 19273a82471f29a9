"""Helpers of the learning tests: a typer app with our two commands, tables, fake frames."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import typer

from interseg_cli.commands import label as label_cmd
from interseg_cli.commands import train_maxent as train_cmd
from interseg_cli.io.types import CameraInfo, Observation
from interseg_cli.learning.synthetic import make_features_table


def app() -> typer.Typer:
    """Only the commands under test (the full CLI imports every engineer's modules)."""
    a = typer.Typer(pretty_exceptions_enable=False)
    label_cmd.register(a)
    train_cmd.register(a)
    return a


def write_features(path: Path, n: int = 300, seed: int = 0, **kw: Any) -> pa.Table:
    table = make_features_table(n, np.random.default_rng(seed), **kw)
    pq.write_table(table, path)
    return table


def fake_observation(value: int, stamp_ns: int = 0) -> Observation:
    """A 24x32 grey RGB-D view with a flat depth of 1 m."""
    K = np.array([[30.0, 0, 16], [0, 30.0, 12], [0, 0, 1]])
    info = CameraInfo(
        stamp_ns, "cam", 32, 24, "plumb_bob", K, np.zeros(5), np.eye(3), np.hstack([K, np.zeros((3, 1))])
    )
    return Observation(
        stamp_ns=stamp_ns,
        rgb=np.full((24, 32, 3), value, np.uint8),
        depth=np.ones((24, 32), np.float32),
        camera_info=info,
        base_T_camera=np.eye(4),
    )


def fake_frames(calls: list[dict[str, Any]] | None = None):
    """FrameSource returning synthetic before/after views (records the rows asked for)."""

    def frames(row: dict[str, Any]) -> tuple[Observation, Observation]:
        if calls is not None:
            calls.append(row)
        return fake_observation(40), fake_observation(200)

    return frames


def labels_of(path: Path) -> list[int]:
    return pq.read_table(path).column("label").to_pylist()


def sources_of(path: Path) -> list[str]:
    return pq.read_table(path).column("label_source").to_pylist()
