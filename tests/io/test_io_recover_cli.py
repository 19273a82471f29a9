"""--recover on every command that reads a recording: one `warning:` line, no Python warning."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from interseg_cli.cli import app


@pytest.fixture(scope="module")
def cut_mcap(fixture_bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    full = fixture_bags / "sim_3obj_full.mcap"
    out = tmp_path_factory.mktemp("cut") / "cut.mcap"
    out.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.85)])
    return out


def _one_warning(stderr: str, path: Path) -> None:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    warn = [ln for ln in lines if ln.startswith("warning: ")]
    assert len(warn) == 1 and warn[0].startswith(f"warning: {path} is truncated: reading its "), stderr
    assert "TruncationWarning" not in stderr and "warnings.warn" not in stderr


def test_segment_recover(cut_mcap: Path) -> None:
    res = CliRunner().invoke(app, ["segment", str(cut_mcap), "--json"])
    assert res.exit_code == 2 and "pass --recover to use them" in res.stderr
    res = CliRunner().invoke(app, ["segment", str(cut_mcap), "--json", "--recover"])
    assert res.exit_code == 0, res.output
    _one_warning(res.stderr, cut_mcap)


def test_extract_features_recover(cut_mcap: Path, tmp_path: Path) -> None:
    out = tmp_path / "f.parquet"
    res = CliRunner().invoke(app, ["extract-features", str(cut_mcap), "--out", str(out), "--recover"])
    assert res.exit_code == 0, res.output
    _one_warning(res.stderr, cut_mcap)
    assert out.exists()


def test_replay_online_accepts_recover(cut_mcap: Path, tmp_path: Path) -> None:
    # no weights file: the command must get past option parsing and fail on the weights
    res = CliRunner().invoke(
        app,
        [
            "replay-online",
            str(cut_mcap),
            "--weights",
            str(tmp_path / "none.json"),
            "--recover",
            "--no-verify",
        ],
    )
    assert res.exit_code == 2 and "No such option" not in res.output
    assert res.stderr.startswith("error: ") and "none.json" in res.stderr
