"""The committed simulator recordings (fixtures/bags) open, inspect clean and load as episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.io.episode import load_episode
from interseg_cli.io.reader import open_recording


def _recordings(d: Path) -> list[Path]:
    return sorted(
        p
        for p in d.iterdir()
        if not p.name.startswith(".")  # a writer's temp file
        and (p.suffix in (".mcap", ".bag") or (p / "metadata.yaml").exists())
    )


def test_fixture_recordings_open_and_load(fixture_bags: Path) -> None:
    recs = _recordings(fixture_bags)
    assert recs, f"no recordings in {fixture_bags}"
    for path in recs:
        rec = open_recording(path)
        assert rec.message_count > 0
        res = CliRunner().invoke(app, ["inspect", str(path), "--json"])
        assert res.exit_code == 0, res.output
        report = json.loads(res.stdout)
        assert report["roles"]["xtion_rgb"] and report["roles"]["xtion_depth"]
        ep = load_episode(path)
        assert ep.observations, path
        o = ep.observations[0]
        assert o.rgb.shape[:2] == o.depth.shape and o.depth.dtype == np.float32
        assert np.isfinite(o.base_T_camera).all()
        stamps = [x.stamp_ns for x in ep.observations]
        assert stamps == sorted(stamps)
