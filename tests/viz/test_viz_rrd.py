"""rrd helpers: verification through the shipped CLI, reading entity paths back, bad files."""

from __future__ import annotations

from pathlib import Path

import pytest

from interseg_cli.viz.errors import VizError
from interseg_cli.viz.rerun_log import RerunLog
from interseg_cli.viz.rrd import (
    rerun_executable,
    rrd_column,
    rrd_differences,
    rrd_entity_paths,
    verify_rrd,
)


def _small_log(path: Path) -> Path:
    with RerunLog(path) as log:
        log.set_step(0)
        log.log_scalars("reward", {"observed": 1.0, "expected": 2.0})
        log.log_text("hello")
    return path


def test_the_wheel_ships_a_rerun_executable() -> None:
    assert rerun_executable().name == "rerun"


def test_verify_and_read_back(tmp_path: Path) -> None:
    path = _small_log(tmp_path / "s.rrd")
    verify_rrd(path)
    assert rrd_entity_paths(path) == {"world", "plots/reward/observed", "plots/reward/expected", "log"}
    assert [float(v[0]) for v in rrd_column(path, "plots/reward/expected", "Scalars:scalars")] == [2.0]


def test_truncated_file_fails_verification(tmp_path: Path) -> None:
    good = _small_log(tmp_path / "s.rrd")
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(VizError, match=r"cut\.rrd: rerun rrd verify failed \(exit 1\)"):
        verify_rrd(cut)


def test_junk_file_is_a_user_error(tmp_path: Path) -> None:
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"this is not a rerun recording" * 20)
    with pytest.raises(VizError, match=r"junk\.rrd: rerun rrd verify failed.*Not an RRD file"):
        verify_rrd(junk)
    with pytest.raises(VizError, match=r"junk\.rrd: cannot read the Rerun recording"):
        rrd_entity_paths(junk)


def test_missing_file_and_entity(tmp_path: Path) -> None:
    with pytest.raises(VizError, match=r"nope\.rrd: no such \.rrd file"):
        verify_rrd(tmp_path / "nope.rrd")
    path = _small_log(tmp_path / "s.rrd")
    with pytest.raises(VizError, match="no entity 'plots/absent'"):
        rrd_column(path, "plots/absent", "Scalars:scalars")


def test_differences_between_logs(tmp_path: Path) -> None:
    """Same inputs and recording id -> same data (start time ignored); one more value -> not."""

    def write(path: Path, extra: bool) -> Path:
        with RerunLog(path, recording_id="parity") as log:
            for step in range(3):
                log.set_step(step)
                log.log_scalars("reward", {"observed": 0.1 * step})
            if extra:
                log.log_text("one more line")
        return path

    a, b, c = (
        write(tmp_path / "a.rrd", False),
        write(tmp_path / "b.rrd", False),
        write(tmp_path / "c.rrd", True),
    )
    assert rrd_differences(a, b) == ""
    diff = rrd_differences(a, c)
    assert "could not be matched" in diff
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"nope" * 100)
    with pytest.raises(VizError, match=r"junk\.rrd: cannot read"):
        rrd_differences(a, junk)


def test_the_packages_rerun_cli_runs_have_analytics_off(tmp_path, monkeypatch) -> None:
    """rerun_cli_env() gives the CLI a private config in which `rerun analytics disable` ran."""
    import json
    import subprocess

    from interseg_cli.viz.rrd import rerun_cli_env, rerun_executable

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    env = rerun_cli_env()
    assert env["XDG_CONFIG_HOME"] == str(tmp_path / "interseg" / "rerun-config")
    saved = json.loads((tmp_path / "interseg" / "rerun-config" / "rerun" / "analytics.json").read_text())
    assert saved["analytics_enabled"] is False
    out = subprocess.run(
        [str(rerun_executable()), "analytics", "config"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    assert json.loads(out[out.index("{") :])["analytics_enabled"] is False
