"""The real chain on the committed simulator fixtures: extract-features -> label -> train-maxent.

Skips until fixtures/bags holds recordings (`make fixtures`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import typer
from learning_helpers import app, labels_of
from typer.testing import CliRunner

from interseg_cli.learning.labels import agreement, ground_truth_labels, reward_labels
from interseg_cli.learning.table import feature_layout, read_table
from interseg_cli.learning.weights import load_weights

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fixture_features(fixture_bags: Path, tmp_path_factory) -> Path:
    from interseg_cli.commands import extract_features

    recs = sorted([*fixture_bags.glob("*.mcap"), *fixture_bags.glob("*.bag")])
    if not recs:
        pytest.skip("fixtures/bags has no .mcap/.bag recordings")
    a = typer.Typer()
    extract_features.register(a)
    a.command("noop")(lambda: None)  # two commands: keep the sub-command form
    out = tmp_path_factory.mktemp("fx") / "features.parquet"
    r = CliRunner().invoke(a, ["extract-features", *map(str, recs), "--out", str(out), "--jobs", "2"])
    assert r.exit_code == 0, r.output
    return out


def test_fixture_chain_trains_a_policy_better_than_chance(fixture_features: Path, tmp_path: Path):
    lab = tmp_path / "labeled.parquet"
    r = CliRunner().invoke(
        app(), ["label", str(fixture_features), "--out", str(lab), "--from-ground-truth", "--overwrite"]
    )
    assert r.exit_code == 0, r.output
    labels = np.array(labels_of(lab))
    t = read_table(lab)
    agr = agreement(reward_labels(t), ground_truth_labels(t))
    assert agr["rows"] == t.num_rows
    r = CliRunner().invoke(
        app(), ["train-maxent", str(lab), "--out", str(tmp_path / "w.json"), "--seed", "0"]
    )
    assert r.exit_code == 0, r.output
    w = load_weights(tmp_path / "w.json", layout=feature_layout(t))
    good, bad = int((labels == 1).sum()), int((labels == 0).sum())
    if min(good, bad) < 20:
        # a chance AUC has a std of ~0.05 at 20 + 20 rows; below that the test would be a coin toss
        pytest.skip(
            f"fixtures hold {good} good / {bad} bad actions: too few to test held-out "
            "ranking (needs >= 20 of each)"
        )
    assert w.heldout["policy"]["auc"] > 0.5


def test_interactive_reloads_real_frames(fixture_features: Path, tmp_path: Path):
    out = tmp_path / "human.parquet"
    r = CliRunner().invoke(
        app(),
        ["label", str(fixture_features), "--out", str(out), "--interactive", "--overwrite", "--no-rrd"],
        input="good\nquit\n",
    )
    assert r.exit_code == 0, r.output
    pngs = list((tmp_path / "human.review").glob("*_pair.png"))
    assert len(pngs) == 2  # the answered row and the one shown when quitting
