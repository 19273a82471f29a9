"""Results of the experiment: ``results.parquet``, ``summary.json``, ``report.md`` and PNG plots.

The report states from the numbers whether the paper's claims hold (the learned policy needs
fewer actions than random and the heuristic; online adaptation improves on the offline weights),
whichever way they fall.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from interseg_cli import __version__
from interseg_cli.atomic import atomic_path
from interseg_cli.eval.errors import EvalError
from interseg_cli.eval.stats import mean_ci, paired_comparison
from interseg_cli.jsonsafe import jsonable

SUMMARY_METRICS: tuple[str, ...] = (
    "actions",
    "overlap_f_before",
    "overlap_f_after",
    "boundary_f_before",
    "boundary_f_after",
    "f75_before",
    "f75_after",
    "singulated_before",
    "singulated_after",
    "all_singulated",
    "actions_to_singulate",
    "actions_to_singulate_censored",
    "action_efficiency",
    "edge_rigid_precision_before",
    "edge_rigid_precision_after",
    "edges_between_objects_before",
    "edges_between_objects_after",
    "decision_changed_share",
    "wall_s",
)
# (metric, higher is better) compared pairwise: the full method against each other policy.
COMPARED: tuple[tuple[str, bool], ...] = (
    ("overlap_f_after", True),
    ("f75_after", True),
    ("singulated_after", True),
    ("actions", False),
    ("actions_to_singulate_censored", False),
)
NONDETERMINISTIC = ("wall_s",)
LIST_COLUMNS = (
    "overlap_f_trace",
    "singulated_trace",
    "reward_trace",
    "delta_norm_trace",
    "weight_change_trace",
    "primitives",
)


def rows_to_table(rows: Sequence[dict[str, Any]], meta: dict[str, Any]) -> pa.Table:
    """One row per episode, columns in a fixed order, settings in the schema metadata."""
    if not rows:
        raise EvalError("no episode results to tabulate")
    # wall time varies run to run: it stays in the episode files and summary.json, not here,
    # so that the same seed gives a byte-identical table.
    names = [n for n in rows[0].keys() if n not in NONDETERMINISTIC]
    cols: dict[str, pa.Array] = {}
    for n in names:
        values = [r.get(n) for r in rows]
        if n in LIST_COLUMNS or n.endswith("_trace"):
            typ = pa.list_(pa.string()) if n == "primitives" else pa.list_(pa.float64())
            cols[n] = pa.array(values, type=typ)
        else:
            cols[n] = pa.array(values)
    table = pa.table(cols)
    md = {
        b"interseg.version": __version__.encode(),
        b"interseg.experiment": json.dumps(meta, sort_keys=True, default=str).encode(),
    }
    return table.replace_schema_metadata(md)


def write_results(rows: Sequence[dict[str, Any]], out: Path, meta: dict[str, Any]) -> Path:
    """Write ``out/results.parquet`` atomically (deterministic: no timestamps inside)."""
    table = rows_to_table(rows, meta)
    target = out / "results.parquet"
    with atomic_path(target, suffix=".parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return target


def _col(rows: Sequence[dict[str, Any]], policy: str, key: str) -> np.ndarray:
    return np.array(
        [float(r[key]) if r.get(key) is not None else np.nan for r in rows if r["policy"] == policy],
        dtype=np.float64,
    )


def with_censored(rows: Sequence[dict[str, Any]], max_actions: int) -> list[dict[str, Any]]:
    """Rows plus ``actions_to_singulate_censored``: the actions until every object was
    singulated, ``max_actions + 1`` when the episode never got there, so that comparing policies
    does not drop the scenes a policy failed on (plain ``actions_to_singulate`` is NaN there)."""
    out = []
    for r in rows:
        v = r.get("actions_to_singulate")
        v = float(v) if v is not None and np.isfinite(float(v)) else float(max_actions + 1)
        out.append({**r, "actions_to_singulate_censored": v})
    return out


REFERENCES = ("ranker-cand-fg", "ranker-cand", "maxent-cand-fg", "maxent-cand", "maxent-fg")
"""Policies compared (paired) with every other one: the candidate-space policies (the ranker's
with and without its online residual, the linear max-ent one with and without the update),
the paper's."""

ADAPTED_PAIRS = (("ranker-cand-fg", "ranker-cand"), ("maxent-cand-fg", "maxent-cand"))
"""(adapting policy, the offline policy it starts from) in the candidate action space."""


def summarize(
    rows: Sequence[dict[str, Any]], policies: Sequence[str], *, max_actions: int | None = None
) -> dict[str, Any]:
    """Means with 95% CIs per policy and paired comparisons of each of :data:`REFERENCES`
    present against the other policies."""
    if max_actions is None:
        max_actions = max((int(r["actions"]) for r in rows), default=0)
    rows = with_censored(rows, max_actions)
    # per policy: metric -> mean and CI, and the "episodes" / "interactions" counts
    per_policy: dict[str, dict[str, dict[str, float | int] | int]] = {
        p: {m: mean_ci(_col(rows, p, m)).as_dict() for m in SUMMARY_METRICS} for p in policies
    }
    for p in policies:
        per_policy[p]["episodes"] = int(sum(r["policy"] == p for r in rows))
        per_policy[p]["interactions"] = int(sum(r["actions"] for r in rows if r["policy"] == p))
    comparisons = []
    for ref in [p for p in REFERENCES if p in policies]:
        ref_rows = sorted((r for r in rows if r["policy"] == ref), key=lambda r: r["episode"])
        for other in policies:
            if other == ref or (other in REFERENCES and REFERENCES.index(other) < REFERENCES.index(ref)):
                continue
            oth = {r["episode"]: r for r in rows if r["policy"] == other}
            pairs = [(r, oth[r["episode"]]) for r in ref_rows if r["episode"] in oth]
            for metric, _ in COMPARED:
                a = np.array([float(x[metric]) for x, _ in pairs], dtype=np.float64)
                b = np.array([float(y[metric]) for _, y in pairs], dtype=np.float64)
                comparisons.append(paired_comparison(metric, ref, a, other, b).as_dict())
    from interseg_cli.eval.diagnostics import study_diagnostics

    return {
        "policies": per_policy,
        "comparisons": comparisons,
        "diagnostics": study_diagnostics(rows, policies),
        "episode_time_s": float(sum(float(r.get("wall_s") or 0.0) for r in rows)),
        "interactions": int(sum(r["actions"] for r in rows)),
        "episodes": len(rows),
    }


def _fmt(ci: dict[str, Any], digits: int = 2) -> str:
    if not ci or ci.get("n", 0) == 0 or ci["mean"] is None or not np.isfinite(ci["mean"]):
        return "–"
    return f"{ci['mean']:.{digits}f} [{ci['low']:.{digits}f}, {ci['high']:.{digits}f}]"


def _mean(summary: dict[str, Any], policy: str, metric: str) -> float:
    v = summary["policies"].get(policy, {}).get(metric, {}).get("mean")
    return float(v) if v is not None else float("nan")


def _claim(summary: dict[str, Any], a: str, b: str, metric: str, lower_better: bool) -> str:
    """One sentence: does ``a`` beat ``b`` on ``metric`` (paired, same scenes)?"""
    comp = next(
        (c for c in summary["comparisons"] if c["a"] == a and c["b"] == b and c["metric"] == metric), None
    )
    ma, mb = _mean(summary, a, metric), _mean(summary, b, metric)
    if comp is None or not np.isfinite(ma) or not np.isfinite(mb) or comp["n"] == 0:
        return f"- {a} vs {b} on {metric}: not measured."
    # judged on the paired difference (same scenes), not on the two unpaired means
    better = comp["mean_diff"] < 0 if lower_better else comp["mean_diff"] > 0
    p = comp["p_wilcoxon"]
    sig = p is not None and np.isfinite(p) and p < 0.05
    verdict = (
        "holds"
        if better and sig
        else "points the right way but is not significant"
        if better
        else "does not hold"
    )
    rel = f", {100 * comp['mean_diff'] / mb:+.1f}% of {b}'s mean" if mb else ""
    return (
        f"- {a} vs {b} on `{metric}`: {ma:.3f} vs {mb:.3f} (paired mean difference "
        f"{comp['mean_diff']:+.3f}{rel}, 95% CI [{comp['ci_low']:+.3f}, {comp['ci_high']:+.3f}], "
        f"Wilcoxon p = {p:.3g}, n = {comp['n']}): the claim **{verdict}**."
    )


def write_report(
    out: Path,
    summary: dict[str, Any],
    settings: dict[str, Any],
    command: str,
    wall_s: float,
    plots: Sequence[str],
) -> Path:
    """``out/report.md``: setup, the table, the comparisons and an honest reading."""
    pols = list(summary["policies"])
    lines = [
        "# Results: interactive segmentation in simulation",
        "",
        "## Setup",
        "",
        f"- Command: `{command}`",
        f"- interseg {__version__}; {summary['episodes']} episodes, "
        f"{summary['interactions']} interactions in total; wall time of this invocation "
        f"{wall_s / 60:.1f} min (episodes already in the output folder are reused, not rerun); "
        f"the episodes' own run times add up to {summary.get('episode_time_s', 0.0) / 60:.1f} min.",
        f"- Settings: `{json.dumps(settings, sort_keys=True, default=str)}`",
        f"- Test scenes: shift **{settings.get('shift', 'none')}** "
        f"({_shift_text(settings.get('shift', 'none'))}); the weights were trained on the default "
        f"distribution. Adapting policies' weights carried across episodes (one session each): "
        f"**{'yes' if settings.get('carry_weights') else 'no'}**.",
        "- Every policy runs on the same scenes (same seeds); training scenes of the learned "
        "weights come from a disjoint seed stream. Segmentation is the object-hypothesis image "
        "(connected components of the current scene graphs) against the simulator's instance "
        "ids; metrics as defined in `../shared/design/METHOD.md` (overlap/boundary F, %F75, "
        "singulation). Values: mean [95% CI]. *Actions to singulate (censored)*: actions until "
        "every object touched no other, counted as max-actions + 1 for an episode that never got "
        "there. Claims are judged on the paired difference with a Wilcoxon signed-rank test.",
        "",
        "## Table",
        "",
        "| policy | episodes | actions | overlap F before | overlap F after | boundary F after | "
        "%F75 after | singulated after | all singulated | actions to singulate (censored) | "
        "edge rigid precision before / after |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in pols:
        s = summary["policies"][p]
        lines.append(
            f"| {p} | {s['episodes']} | {_fmt(s['actions'], 1)} | {_fmt(s['overlap_f_before'])} | "
            f"{_fmt(s['overlap_f_after'])} | {_fmt(s['boundary_f_after'])} | {_fmt(s['f75_after'])} | "
            f"{_fmt(s['singulated_after'])} | {_fmt(s['all_singulated'])} | "
            f"{_fmt(s['actions_to_singulate_censored'], 1)} | {_fmt(s['edge_rigid_precision_before'])} / "
            f"{_fmt(s['edge_rigid_precision_after'])} |"
        )
    lines += [
        "",
        "## Paired comparisons (policy minus the other policy, same scenes)",
        "",
        "| policy | metric | other | n | mean diff [95% CI] | Wilcoxon p | wins/losses/ties |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in summary["comparisons"]:
        lines.append(
            f"| {c['a']} | {c['metric']} | {c['b']} | {c['n']} | {c['mean_diff']:+.3f} "
            f"[{c['ci_low']:+.3f}, {c['ci_high']:+.3f}] | {c['p_wilcoxon']:.3g} | "
            f"{c['wins']}/{c['losses']}/{c['ties']} |"
        )
    lines += ["", "## Reading", "", "The paper's claims, checked against these numbers:", ""]
    for other in ("random", "heuristic", "maxent", "maxent-cand"):
        if "ranker-cand" in pols and other in pols:
            lines.append(_claim(summary, "ranker-cand", other, "actions_to_singulate_censored", True))
            lines.append(_claim(summary, "ranker-cand", other, "overlap_f_after", False))
    for other in ("random", "heuristic", "maxent"):
        if "maxent-cand" in pols and other in pols:
            lines.append(_claim(summary, "maxent-cand", other, "actions_to_singulate_censored", True))
            lines.append(_claim(summary, "maxent-cand", other, "overlap_f_after", False))
    for other in ("random", "heuristic"):
        if "maxent-fg" in pols and other in pols:
            lines.append(_claim(summary, "maxent-fg", other, "actions_to_singulate_censored", True))
            lines.append(_claim(summary, "maxent-fg", other, "overlap_f_after", False))
    if "maxent-fg" in pols and "maxent" in pols:
        lines.append(_claim(summary, "maxent-fg", "maxent", "overlap_f_after", False))
        lines.append(_claim(summary, "maxent-fg", "maxent", "actions_to_singulate_censored", True))
    for adapting, offline in ADAPTED_PAIRS:
        if adapting in pols and offline in pols:
            lines.append(_claim(summary, adapting, offline, "actions_to_singulate_censored", True))
            lines.append(_claim(summary, adapting, offline, "overlap_f_after", False))
    n_claims = sum(1 for line in lines if line.startswith("- ") and " vs " in line and "the claim" in line)
    if n_claims:
        lines += [
            "",
            f"These are {n_claims} tests without correction for multiple comparisons: at a "
            f"Bonferroni threshold of 0.05/{n_claims} = {0.05 / n_claims:.4f}, a claim marked "
            "*holds* with a larger p, or with a t-interval that touches zero, is weak evidence.",
        ]
    lines += _diagnostics_lines(summary)
    lines += ["", "## Plots", ""] + [f"![{Path(p).stem}]({Path(p).name})" for p in plots] + [""]
    target = out / "report.md"
    with atomic_path(target, suffix=".md") as tmp:
        tmp.write_text("\n".join(lines))
    return target


def _shift_text(name: str) -> str:
    from interseg_cli.sim.shifts import SHIFTS

    return SHIFTS[name].description if name in SHIFTS else "unknown shift"


def _num(v: Any, digits: int = 3) -> str:
    return "–" if v is None or not np.isfinite(float(v)) else f"{float(v):.{digits}f}"


def _diagnostics_lines(summary: dict[str, Any]) -> list[str]:
    """The diagnostics section: reward-reading AUCs per policy and the update's effect."""
    diag = summary.get("diagnostics") or {}
    if not diag:
        return []
    readings = sorted({k for d in diag.values() for k in d.get("reading_auc", {})})
    lines = [
        "",
        "## Diagnostics of the online adaptation",
        "",
        "AUC of each reward reading against the ground-truth label of the executed action "
        "(all steps of the policy; 0.5 = uninformative):",
        "",
        "| policy | labelled steps | good share | " + " | ".join(readings) + " |",
        "|---|---|---|" + "---|" * len(readings),
    ]
    for p, d in diag.items():
        lines.append(
            f"| {p} | {d['labelled_steps']} | {_num(d['good_share'])} | "
            + " | ".join(_num(d["reading_auc"].get(r)) for r in readings)
            + " |"
        )
    lines += [
        "",
        "| policy | decisions changed by the update | policy TV vs offline | "
        "cosine of update with the true-label direction (mean / median / share > 0, n) |",
        "|---|---|---|---|",
    ]
    for p, d in diag.items():
        c = d.get("label_cosine")
        cs = f"{c['mean']:+.3f} / {c['median']:+.3f} / {c['positive_share']:.2f}, {c['n']}" if c else "–"
        lines.append(f"| {p} | {_num(d['decision_changed_share'])} | {_num(d['policy_tv'])} | {cs} |")
    return lines


def _figure(w: int = 800, h: int = 500) -> tuple[Figure, Any]:
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    return fig, fig.add_subplot(1, 1, 1)


def _save_png(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")


def _pad(traces: list[list[float]], length: int) -> np.ndarray:
    """Traces padded with their last value (an episode that stopped keeps its final score)."""
    out = np.full((len(traces), length), np.nan)
    for i, t in enumerate(traces):
        if t:
            out[i, : len(t)] = t[:length]
            out[i, len(t) :] = t[-1]
    return out


def write_plots(
    rows: Sequence[dict[str, Any]], policies: Sequence[str], out: Path, *, max_actions: int | None = None
) -> list[str]:
    """F-measure against actions per policy, actions to singulate by pile size, and the
    learning curve of the online adaptation; returns the PNG paths."""
    if max_actions is None:
        max_actions = max((int(r["actions"]) for r in rows), default=0)
    rows = with_censored(rows, max_actions)
    paths = []
    horizon = max((len(r["overlap_f_trace"]) for r in rows), default=1)
    fig, ax = _figure()
    for p in policies:
        tr = _pad([r["overlap_f_trace"] for r in rows if r["policy"] == p], horizon)
        if tr.size:
            m = np.nanmean(tr, axis=0)
            ax.plot(np.arange(horizon), m, marker="o", markersize=3, label=p)
    ax.set_xlabel("actions executed")
    ax.set_ylabel("overlap F (mean over scenes)")
    ax.set_title("Segmentation quality against number of actions")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(out / "f_vs_actions.png")
    _save_png(fig, paths[-1])

    fig, ax = _figure()
    sizes = sorted({int(r["n_objects"]) for r in rows})
    width = 0.8 / max(len(policies), 1)
    for j, p in enumerate(policies):
        means, errs = [], []
        for n in sizes:
            ci = mean_ci(
                [r["actions_to_singulate_censored"] for r in rows if r["policy"] == p and r["n_objects"] == n]
            )
            means.append(ci.mean if ci.n else np.nan)
            errs.append(ci.high - ci.mean if ci.n > 1 else 0.0)
        ax.bar(np.arange(len(sizes)) + j * width, means, width, yerr=errs, label=p, capsize=2)
    ax.set_xticks(np.arange(len(sizes)) + width * (len(policies) - 1) / 2, [str(s) for s in sizes])
    ax.set_xlabel("objects in the pile")
    ax.set_ylabel("actions until every object is singulated")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Actions to singulate by pile size (never singulated = {max_actions + 1})")
    ax.legend(fontsize=8)
    paths.append(out / "actions_to_singulate.png")
    _save_png(fig, paths[-1])

    fig, ax = _figure()
    for p in [q for q in policies if q in ("maxent", "maxent-fg", "svm")]:
        # interactions in study order: episode by episode, step by step
        rew = [
            x
            for r in sorted((r for r in rows if r["policy"] == p), key=lambda r: r["episode"])
            for x in r["reward_trace"]
        ]
        if rew:
            k = max(1, len(rew) // 20)
            smooth = np.convolve(rew, np.ones(k) / k, mode="valid")
            ax.plot(np.arange(smooth.size), smooth, label=f"{p} (moving mean of {k})")
    ax.set_xlabel("interaction (all episodes, in order)")
    ax.set_ylabel("observed reward")
    ax.set_title("Learning curve of the online adaptation")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    paths.append(out / "learning_curve.png")
    _save_png(fig, paths[-1])
    return [str(p) for p in paths]


def write_summary(out: Path, summary: dict[str, Any], settings: dict[str, Any]) -> Path:
    target = out / "summary.json"
    with atomic_path(target, suffix=".json") as tmp:
        tmp.write_text(
            json.dumps(jsonable({"settings": settings, **summary}), indent=1, allow_nan=False) + "\n"
        )
    return target
