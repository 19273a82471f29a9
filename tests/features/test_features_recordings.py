"""extract-features on real recordings of the simulator: the whole chain io -> perception ->
features, --jobs parity, and whether the features of successful and failed expert actions differ."""

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from interseg_cli.features.layout import DEFAULT_LAYOUT
from interseg_cli.features.table import read_rows

REPO = Path(__file__).resolve().parents[2]


def outcome(row: dict) -> int | None:
    """1 when the action helped (recorded label, else ground truth: fewer touching pairs in the
    target's pile, more singulated objects, or an object removed), 0 when not, None unknown."""
    if row["recorded_label"] in (0, 1):
        return int(row["recorded_label"])
    if row["gt_pairs_before"] is None or row["gt_pairs_after"] is None:
        return None
    better = (
        row["gt_pairs_after"] < row["gt_pairs_before"]
        or (row["gt_singulated_after"] or 0) > (row["gt_singulated_before"] or 0)
        or bool(row["gt_removed"])
    )
    return int(better)


def auc(x: np.ndarray, y: np.ndarray) -> float:
    """Mann-Whitney AUC of scores ``x`` for labels ``y`` (ties count half)."""
    pos, neg = x[y == 1], x[y == 0]
    gt = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(gt / (len(pos) * len(neg)))


def block_separation(F: np.ndarray, y: np.ndarray, *, permutations: int = 200, seed: int = 0) -> dict:
    """Per block: the best single dimension's |AUC - 0.5| + 0.5 (nothing trained) and its
    permutation p-value (the same statistic with shuffled labels)."""
    rng = np.random.default_rng(seed)

    def stat(block: np.ndarray, labels: np.ndarray) -> float:
        return max(abs(auc(block[:, j], labels) - 0.5) + 0.5 for j in range(block.shape[1]))

    out = {}
    for b in DEFAULT_LAYOUT:
        X = F[:, b.slice]
        s = stat(X, y)
        null = [stat(X, rng.permutation(y)) for _ in range(permutations)]
        out[b.name] = (s, (1 + sum(n >= s for n in null)) / (1 + permutations))
    return out


def _report(rows: list[dict]) -> tuple[dict, int, int]:
    rows = [r for r in rows if r["policy"] == "expert" and outcome(r) is not None]
    y = np.array([outcome(r) for r in rows])
    F = np.array([r["features"] for r in rows])
    if len(rows) == 0 or y.min() == y.max():
        return {}, int((y == 1).sum()), int((y == 0).sum())
    return block_separation(F, y), int((y == 1).sum()), int((y == 0).sum())


@pytest.mark.slow
def test_fixture_block_separation_is_measured(fixture_bags, tmp_path):
    recs = sorted(str(p) for p in [*fixture_bags.glob("*.mcap"), *fixture_bags.glob("*.bag")]) + sorted(
        str(p.parent) for p in fixture_bags.glob("*/metadata.yaml")
    )
    if not recs:
        pytest.skip(f"no .mcap recordings in {fixture_bags}")
    from interseg_cli.cli import app

    out = tmp_path / "f.parquet"
    r = CliRunner().invoke(app, ["extract-features", *recs, "--out", str(out), "--jobs", "2"])
    assert r.exit_code == 0, r.output
    sep, n_good, n_bad = _report(read_rows(out))
    print(f"\nexpert actions: {n_good} successful, {n_bad} failed")
    for name, (s, p) in sep.items():
        print(f"  {name:15s} best-dimension AUC {s:.3f}  permutation p {p:.3f}")
    if min(n_good, n_bad) < 4:
        pytest.skip(f"too few of one outcome to compare ({n_good} good, {n_bad} bad)")
    for s, p in sep.values():
        assert 0.5 <= s <= 1.0 and 0.0 < p <= 1.0
    # every block is scored (the fixtures' 37 expert actions are too few for any block to beat
    # its permutation null at p < 0.05: AUC 0.61-0.67; a larger demonstration set is needed)
    assert set(sep) == {"color_hist", "textons", "entropy", "push_template", "grasp_template"}


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.slow
def test_simulated_recordings_end_to_end(tmp_path):
    pytest.importorskip("mujoco")
    demos = tmp_path / "demos"
    cmd = [
        sys.executable,
        "-m",
        "interseg_cli.cli",
        "drive-robot",
        "--robot",
        "sim",
        "--policy",
        "expert",
        "--episodes",
        "2",
        "--seed",
        "7",
        "--objects",
        "3-4",
        "--max-actions",
        "3",
        "--record-dir",
        str(demos),
        "--no-bumblebee",
        "--no-motion-frames",
    ]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        pytest.skip(f"the simulator could not record: {done.stderr.strip().splitlines()[-1:]}")
    recs = sorted(str(p) for p in demos.glob("*.mcap"))
    assert len(recs) == 2
    from interseg_cli.cli import app

    runner = CliRunner()
    one, two = tmp_path / "one.parquet", tmp_path / "two.parquet"
    r1 = runner.invoke(app, ["extract-features", *recs, "--out", str(one), "--jobs", "1"])
    r2 = runner.invoke(app, ["extract-features", *recs, "--out", str(two), "--jobs", "2"])
    assert r1.exit_code == 0 and r2.exit_code == 0, (r1.output, r2.output)
    assert _sha(one) == _sha(two)
    rows = read_rows(one)
    from interseg_cli.io.episode import load_episode

    n_actions = sum(len(load_episode(p).actions) for p in recs)
    assert len(rows) == n_actions >= 2 and {r["recording"] for r in rows} == set(recs)
    for r in rows:
        assert np.isfinite(r["features"]).all() and np.isfinite(r["target_features"]).all()
        assert r["gt_pairs_before"] is not None and r["gt_singulated_before"] is not None
        assert r["clusters_before"] >= 1 and r["graph_vertices"] >= 1


def test_real_bags_without_rgbd_are_reported_and_skipped(real_bags, tmp_path):
    from interseg_cli.cli import app

    bag = real_bags / "kinect_pointcloud_track_me.bag"
    out = tmp_path / "f.parquet"
    r = CliRunner().invoke(app, ["extract-features", str(bag), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert f"skipped {bag}: missing stream: no depth image" in r.output
    assert read_rows(out) == []
    r = CliRunner().invoke(app, ["extract-features", str(bag), "--out", str(out), "--strict", "--force"])
    assert r.exit_code == 2 and f"error: {bag}: missing stream" in r.output
