"""The task executor: results by task, one retry, failures by name, the same output under the
process pool and Ray (the Ray cases skip with a message when the optional extra is missing)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from interseg_cli.errors import ConfigError
from interseg_cli.executor import Executor, ray_available, run_tasks

NO_RAY = "ray is not installed: pip install 'interseg[ray]' to run the Ray executor tests"


def square_or_fail(x: int) -> int:
    """Task: x squared; 3 always fails."""
    if x == 3:
        raise ValueError("three is not allowed")
    return x * x


def fails_once(arg: tuple[str, int]) -> int:
    """Task: fails on its first attempt (marker file absent), then returns its number."""
    marker, x = arg
    path = Path(f"{marker}.{x}")
    if not path.exists():
        path.write_text("tried")
        raise RuntimeError(f"transient failure of {x}")
    return x


def test_results_by_task_and_a_failing_task_is_retried_once_then_named() -> None:
    done: list[int] = []
    report = run_tasks(
        square_or_fail,
        [0, 1, 2, 3, 4],
        names=[f"t{i}" for i in range(5)],
        executor=Executor("process", 1),
        on_done=lambda i, r: done.append(i),
    )
    assert report.results == {0: 0, 1: 1, 2: 4, 4: 16}
    assert sorted(done) == [0, 1, 2, 4]
    assert [(f.name, f.attempts) for f in report.failures] == [("t3", 2)]
    assert report.failures[0].error == "ValueError: three is not allowed"
    assert report.failure_summary("episode") == (
        "1 episode(s) failed after 2 attempt(s): t3: ValueError: three is not allowed"
    )


def test_process_pool_retries_a_transient_failure_and_keeps_task_order(tmp_path: Path) -> None:
    marker = str(tmp_path / "m")
    args = [(marker, i) for i in range(4)]
    report = run_tasks(fails_once, args, names=[str(i) for i in range(4)], executor=Executor("process", 2))
    assert report.failures == []
    assert [report.results[i] for i in range(4)] == [0, 1, 2, 3]
    no_retry = run_tasks(
        fails_once, [(str(tmp_path / "n"), 7)], names=["seven"], executor=Executor("process", 1, retries=0)
    )
    assert no_retry.results == {} and no_retry.failures[0].name == "seven"


def test_bad_executor_settings_are_user_errors() -> None:
    with pytest.raises(ConfigError, match="--executor 'dask': choose from process, ray"):
        Executor("dask")
    with pytest.raises(ConfigError, match="--ray-address needs --executor ray"):
        Executor("process", 2, "auto")
    with pytest.raises(ConfigError, match="--jobs 0: must be >= 1"):
        Executor("process", 0)


def test_evaluate_with_ray_missing_says_how_to_install_it(monkeypatch, tmp_path: Path) -> None:
    import interseg_cli.executor as executor_mod
    from interseg_cli.cli import app

    monkeypatch.setattr(executor_mod, "ray_available", lambda: False)
    r = CliRunner().invoke(
        app,
        [
            "evaluate",
            "--episodes",
            "1",
            "--policies",
            "static",
            "--executor",
            "ray",
            "--out",
            str(tmp_path / "s"),
        ],
    )
    assert r.exit_code == 2
    assert "error: --executor ray: Ray is not installed (pip install 'interseg[ray]')" in r.output


@pytest.mark.skipif(not ray_available(), reason=NO_RAY)
def test_ray_retries_once_and_names_the_task_that_keeps_failing(monkeypatch) -> None:
    # the workers import this module's task functions: put the tests folder on their path
    here = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [os.environ.get("PYTHONPATH"), here])))
    report = run_tasks(square_or_fail, [1, 2, 3], names=["one", "two", "three"], executor=Executor("ray", 2))
    assert report.results == {0: 1, 1: 4}
    assert [(f.name, f.attempts, f.error) for f in report.failures] == [
        ("three", 2, "ValueError: three is not allowed")
    ]


@pytest.mark.slow
@pytest.mark.skipif(not ray_available(), reason=NO_RAY)
def test_evaluate_on_ray_writes_the_same_results_as_the_process_pool(tmp_path: Path) -> None:
    from interseg_cli.cli import app

    os.environ.setdefault("MUJOCO_GL", "egl")
    study = [
        "evaluate",
        "--episodes",
        "2",
        "--policies",
        "static,heuristic",
        "--objects",
        "3-3",
        "--max-actions",
        "1",
        "--no-noise",
        "--jobs",
        "2",
    ]
    runner = CliRunner()
    proc = runner.invoke(app, [*study, "--out", str(tmp_path / "process")])
    assert proc.exit_code == 0, proc.output
    ray_run = runner.invoke(app, [*study, "--executor", "ray", "--out", str(tmp_path / "ray")])
    assert ray_run.exit_code == 0, ray_run.output
    a = (tmp_path / "process" / "results.parquet").read_bytes()
    b = (tmp_path / "ray" / "results.parquet").read_bytes()
    assert a == b
    episodes = sorted((tmp_path / "process" / "episodes").rglob("*.json"))
    assert len(episodes) == 4
    for p in episodes:
        ra = json.loads(p.read_text())
        rb = json.loads((tmp_path / "ray" / p.relative_to(tmp_path / "process")).read_text())
        ra.pop("wall_s"), rb.pop("wall_s")
        assert ra == rb, p.name


@pytest.mark.slow
@pytest.mark.skipif(not ray_available(), reason=NO_RAY)
def test_demonstrate_on_ray_writes_the_same_rows_and_weights_as_the_process_pool(tmp_path: Path) -> None:
    from interseg_cli.cli import app

    os.environ.setdefault("MUJOCO_GL", "egl")
    demo = ["demonstrate", "--rounds", "1", "--episodes", "2", "--objects", "3-3", "--max-actions", "2"]
    demo += ["--lambda", "1", "--seed", "3", "--jobs", "2"]
    runner = CliRunner()
    proc = runner.invoke(app, [*demo, "--out", str(tmp_path / "process")])
    assert proc.exit_code == 0, proc.output
    ray_run = runner.invoke(app, [*demo, "--executor", "ray", "--out", str(tmp_path / "ray")])
    assert ray_run.exit_code == 0, ray_run.output
    for name in ("round0.parquet", "weights_candidates.json"):
        a = (tmp_path / "process" / name).read_bytes()
        assert len(a) > 0
        assert a == (tmp_path / "ray" / name).read_bytes(), name
