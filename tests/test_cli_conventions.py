"""The CLI a robotics user expects: -h everywhere, help without type placeholders and with its
square brackets, completion scripts, tables that stay one row per line when piped."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from interseg_cli.cli import app
from interseg_cli.learning.labels import label_from_ground_truth
from interseg_cli.learning.synthetic import make_features_table
from interseg_cli.learning.table import with_labels

COMMANDS = [
    "inspect",
    "segment",
    "drive-robot",
    "extract-features",
    "label",
    "train-maxent",
    "replay-online",
    "evaluate",
    "config show",
]


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_dash_h_is_help_without_placeholders(command: str) -> None:
    argv = command.split()
    short = CliRunner().invoke(app, [*argv, "-h"], env={"COLUMNS": "160"})
    long = CliRunner().invoke(app, [*argv, "--help"], env={"COLUMNS": "160"})
    assert short.exit_code == 0 and short.stdout == long.stdout
    assert "Usage: interseg" in short.stdout
    assert "<bool>" not in short.stdout
    assert not re.search(r"\{[a-z_]+\}", short.stdout), short.stdout  # usage shows NAME, not {name}


@pytest.mark.parametrize(
    "command, text",
    [
        ("train-maxent", "Default: [learning] lam."),
        ("label", "recording,step,label[,episode]"),
        ("label", "(thresholds: [labels] of the pipeline TOML)"),
        ("drive-robot", "(default: the [sim] table, 3-8)"),
        ("segment", "Pipeline TOML (default: pipelines/default.toml)."),
    ],
)
def test_square_brackets_in_help_are_shown(command: str, text: str) -> None:
    res = CliRunner().invoke(app, [command, "-h"], env={"COLUMNS": "300"})
    assert text in " ".join(res.stdout.split()), res.stdout


def test_usage_line_names_arguments_in_upper_case() -> None:
    res = CliRunner().invoke(app, ["extract-features", "-h"], env={"COLUMNS": "160"})
    assert "Usage: interseg extract-features [OPTIONS] PATHS..." in res.stdout


def test_completion_script_is_offered() -> None:
    res = CliRunner().invoke(app, ["--show-completion", "bash"])
    assert res.exit_code == 0
    assert "_INTERSEG_COMPLETE" in res.stdout and "complete " in res.stdout
    assert "--install-completion" in CliRunner().invoke(app, ["-h"]).stdout


def test_piped_table_keeps_one_row_per_line(tmp_path: Path) -> None:
    table = make_features_table(60, np.random.default_rng(0))
    pq.write_table(label_from_ground_truth(with_labels(table)), tmp_path / "L.parquet")
    out = tmp_path / "a-rather-long-folder-name-for-the-weights" / "weights.json"
    res = CliRunner().invoke(
        app, ["train-maxent", str(tmp_path / "L.parquet"), "--out", str(out)], env={"COLUMNS": "80"}
    )
    assert res.exit_code == 0, res.output
    rows = [ln for ln in res.stdout.splitlines() if "push_forward" in ln or "pull_backward" in ln]
    assert len(rows) == 2  # each primitive's row on one line, however narrow the terminal
    assert all(len(r.split()) >= 8 for r in rows)
    assert str(out) in res.stdout  # the title with the output path is not cut


def test_the_installed_entry_point_prints_one_line(tmp_path: Path) -> None:
    """Through the real console entry point (not CliRunner): one error line, exit 2."""
    import subprocess
    import sys

    src = Path(__file__).resolve().parent.parent
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            "from interseg_cli.cli import main; main()",
            "train-maxent",
            str(tmp_path / "L.parquet"),
            "--out",
            "/proc/w.json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert res.returncode == 2
    assert res.stderr == "error: --out /proc/w.json: cannot write in /proc (No such file or directory)\n"
    assert res.stdout == ""
