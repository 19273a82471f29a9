"""The experiment runner: shared scenes, disjoint seeds, resumable and deterministic output."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from interseg_cli.errors import ConfigError
from interseg_cli.eval import report as rp
from interseg_cli.jobs import study as ex


def test_every_policy_gets_the_same_scenes_and_training_seeds_are_disjoint() -> None:
    jobs = ex.plan_jobs(
        ["static", "random", "maxent"],
        5,
        seed=3,
        objects=(3, 5),
        max_actions=4,
        weights="w.json",
        svm_weights=None,
    )
    by_episode: dict[int, set[int]] = {}
    for j in jobs:
        by_episode.setdefault(j.episode, set()).add(j.scene_seed)
    assert all(len(s) == 1 for s in by_episode.values())
    assert len({next(iter(s)) for s in by_episode.values()}) == 5
    train = {ex.scene_seed(ex.TRAIN_STREAM, 3, k) for k in range(200)}
    evals = {ex.scene_seed(ex.EVAL_STREAM, 3, k) for k in range(200)}
    assert not train & evals
    assert [j.weights for j in jobs if j.policy == "maxent"] == ["w.json"] * 5
    assert all(j.weights is None for j in jobs if j.policy != "maxent")


def test_unknown_policy_is_a_user_error() -> None:
    with pytest.raises(ConfigError, match="--policies 'static,bogus': choose from"):
        ex.parse_policies("static,bogus")


def test_summary_pairs_episodes_by_scene() -> None:
    def row(policy: str, ep: int, actions: int, f: float) -> dict:
        r = {"policy": policy, "episode": ep, "actions": actions, "n_objects": 3}
        r.update({m: f for m in rp.SUMMARY_METRICS if m != "actions"})
        return r

    rows = [
        row("maxent-fg", 0, 2, 0.9),
        row("maxent-fg", 1, 3, 0.8),
        row("random", 0, 5, 0.5),
        row("random", 1, 6, 0.6),
    ]
    s = rp.summarize(rows, ["random", "maxent-fg"])
    comp = next(c for c in s["comparisons"] if c["metric"] == "actions" and c["b"] == "random")
    assert comp["n"] == 2 and comp["mean_diff"] == pytest.approx(-3.0)
    assert s["policies"]["random"]["actions"]["mean"] == pytest.approx(5.5)
    assert s["interactions"] == 16


@pytest.mark.slow
def test_tiny_study_is_resumable_and_deterministic(tmp_path: Path) -> None:
    jobs = ex.plan_jobs(
        ["static", "heuristic"],
        1,
        seed=0,
        objects=(3, 3),
        max_actions=1,
        weights=None,
        svm_weights=None,
        noise=False,
    )
    out = tmp_path / "study"
    rows = ex.run_jobs(jobs, out)
    assert [r["policy"] for r in rows] == ["static", "heuristic"]
    static, heur = rows
    assert static["actions"] == 0 and heur["actions"] == 1
    assert static["overlap_f_before"] == static["overlap_f_after"]
    assert heur["overlap_f_before"] == pytest.approx(static["overlap_f_before"])
    assert 0.0 <= heur["overlap_f_after"] <= 1.0
    rp.write_results(rows, out, {"seed": 0})
    first = (out / "results.parquet").read_bytes()
    # resume: nothing is rerun, the episode files are read back
    seen: list = []
    again = ex.run_jobs(jobs, out, on_done=lambda job, row: seen.append(row))
    assert seen == [None, None]
    rp.write_results(again, out, {"seed": 0})
    assert (out / "results.parquet").read_bytes() == first
    # a fresh run of the same seed gives the same table
    out2 = tmp_path / "study2"
    rp.write_results(ex.run_jobs(jobs, out2), out2, {"seed": 0})
    assert (out2 / "results.parquet").read_bytes() == first
    table = pq.read_table(out / "results.parquet")
    assert "wall_s" not in table.column_names
    assert json.loads(table.schema.metadata[b"interseg.experiment"]) == {"seed": 0}


def _rows(policy: str, actions: list[int], f_after: list[float]) -> list[dict]:
    rows = []
    for ep, (a, f) in enumerate(zip(actions, f_after)):
        r = {
            "policy": policy,
            "episode": ep,
            "actions": a,
            "n_objects": 3 + ep % 3,
            "wall_s": 1.0,
            "actions_to_singulate": float(a) if a < 8 else float("nan"),
        }
        r.update({m: 0.5 for m in rp.SUMMARY_METRICS if m not in r})
        r["overlap_f_after"] = f
        r["overlap_f_trace"] = [0.5] + [f] * a
        r["reward_trace"] = [0.1] * a
        rows.append(r)
    return rows


def test_report_states_claims_from_paired_differences(tmp_path: Path) -> None:
    n = 12
    rows = (
        _rows("random", [8] * n, [0.5 + 0.01 * i for i in range(n)])
        + _rows("maxent-fg", [3] * n, [0.7 + 0.01 * i for i in range(n)])
        + _rows("maxent", [3] * n, [0.7 + 0.01 * i for i in range(n)])
    )
    names = ["random", "maxent", "maxent-fg"]
    summary = rp.summarize(rows, names, max_actions=8)
    # random never singulates: censored at max_actions + 1 = 9
    assert summary["policies"]["random"]["actions_to_singulate_censored"]["mean"] == 9.0
    plots = rp.write_plots(rows, names, tmp_path, max_actions=8)
    assert all(Path(p).stat().st_size > 1000 for p in plots)
    text = rp.write_report(tmp_path, summary, {"seed": 0}, "interseg evaluate", 60.0, plots).read_text()
    assert (
        "maxent-fg vs random on `actions_to_singulate_censored`: 3.000 vs 9.000" in text
        and "the claim **holds**" in text
    )
    # identical policies: the online update "does not hold" (no paired difference)
    assert "maxent-fg vs maxent on `overlap_f_after`" in text
    assert text.count("the claim **does not hold**") >= 2
    assert "Bonferroni threshold of 0.05/4" in text  # 2 claims vs random, 2 vs maxent


def test_a_study_folder_refuses_another_pipeline(tmp_path: Path) -> None:
    from interseg_cli.errors import ConfigError
    from interseg_cli.jobs.pipeline import load_pipeline

    out = tmp_path / "study"
    toml_a = load_pipeline(overrides=["perception.min_cluster_points=200"])
    toml_b = load_pipeline(overrides=["perception.min_cluster_points=300"])
    settings = {"episodes": 2, "seed": 0, "jobs": 2}
    ex.claim_study_dir(out, ex.study_manifest(settings, toml_a))
    (out / "episodes").mkdir()
    (out / "episodes" / "x.json").write_text("{}")
    # same study again (other --jobs): resumes
    ex.claim_study_dir(out, ex.study_manifest({**settings, "jobs": 1}, toml_a))
    assert (out / "episodes" / "x.json").exists()
    with pytest.raises(
        ConfigError, match=r"study: holds a study run with different pipeline config; .*--fresh"
    ):
        ex.claim_study_dir(out, ex.study_manifest(settings, toml_b))
    with pytest.raises(ConfigError, match="different settings or pipeline config"):
        ex.claim_study_dir(out, ex.study_manifest({**settings, "seed": 1}, toml_a))
    ex.claim_study_dir(out, ex.study_manifest(settings, toml_b), fresh=True)
    assert not (out / "episodes").exists()
    assert json.loads((out / ex.MANIFEST).read_text()) == ex.study_manifest(settings, toml_b)


def test_evaluate_cli_names_the_folder_when_it_holds_another_study(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from interseg_cli.cli import app

    out = tmp_path / "study"
    (out / "episodes").mkdir(parents=True)
    res = CliRunner().invoke(app, ["evaluate", "--policies", "static", "--episodes", "1", "--out", str(out)])
    assert res.exit_code == 2
    assert f"{out}: holds episodes of an unrecorded study" in res.stderr


def test_episode_row_traces_come_from_the_step_records() -> None:
    """delta_norm_trace is the spectral-norm change each step recorded (key ``delta_norm``);
    labels, readings and diagnostics reach the row step by step."""
    from interseg_cli.online.progress import READINGS

    job = ex.EpisodeJob("maxent-fg", 0, 1, (3, 3), 4, "w.json", shift="friction3x", carry=True)
    steps = []
    for k, (dn, changed) in enumerate([(-0.5, True), (0.0, False), (-1.25, False)]):
        steps.append(
            {
                "step": k,
                "executed": "push_left",
                "reward": {"delta_norm": dn, "observed": 0.1 * k},
                "readings": {n: 0.01 * k + i for i, n in enumerate(READINGS)},
                "weight_change": 0.2,
                "update": {"label_cosine": 0.5 if k else None},
                "diagnostics": {"decision_changed": changed, "policy_tv": 0.1},
            }
        )
    rep = {
        "steps": steps,
        "actions": [{"label": 1}, {"label": 0}, {"label": 1}],
        "n_objects": 3,
        "stopped_because": "max_actions",
    }
    row = ex.episode_row(job, rep, 1.0)
    assert row["delta_norm_trace"] == [-0.5, 0.0, -1.25]
    assert row["label_trace"] == [1.0, 0.0, 1.0]
    assert row[f"reading_{READINGS[1]}_trace"] == pytest.approx([1.0, 1.01, 1.02])
    assert row["reading_paper_trace"] == pytest.approx([0.0, 0.1, 0.2])
    assert row["decision_changed_share"] == pytest.approx(1 / 3)
    assert row["label_cosine_trace"][0] != row["label_cosine_trace"][0]  # NaN: no update
    assert row["shift"] == "friction3x" and row["carry"] is True


def test_reading_auc_against_labels() -> None:
    from interseg_cli.eval.diagnostics import auc, policy_diagnostics

    assert auc([0.1, 0.2, 0.8, 0.9], [0, 0, 1, 1]) == 1.0
    assert auc([0.9, 0.8, 0.2, 0.1], [0, 0, 1, 1]) == 0.0
    assert auc([0.5, 0.5], [0, 1]) == 0.5  # ties count one half
    rows = [
        {
            "policy": "maxent",
            "label_trace": [1.0, 0.0, -1.0],
            "reading_progress_trace": [0.9, 0.1, 0.5],
            "reading_split_trace": [0.0, 1.0, 0.0],
        }
    ]
    d = policy_diagnostics(rows)
    assert d["labelled_steps"] == 2 and d["good_share"] == 0.5
    assert d["reading_auc"]["progress"] == 1.0 and d["reading_auc"]["split"] == 0.0


def test_plan_jobs_marks_the_session_and_shift() -> None:
    jobs = ex.plan_jobs(
        ["maxent", "maxent-fg"],
        3,
        seed=0,
        objects=(3, 5),
        max_actions=4,
        weights="w.json",
        svm_weights=None,
        shift="heavy",
        carry=True,
    )
    assert {j.shift for j in jobs} == {"heavy"}
    assert [j.carry for j in jobs if j.policy == "maxent-fg"] == [True] * 3
    assert not any(j.carry for j in jobs if j.policy == "maxent")
