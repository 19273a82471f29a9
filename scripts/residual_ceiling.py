"""What a linear residual on the ranker's score could gain at identical states, with perfect labels.

Reads the labelled candidates of `interseg evaluate --counterfactual` (``counterfactual_<driver>.parquet``:
every candidate of every visited state tried in simulation) and a ranker. For each scene, a
residual ``theta_a . z(phi) + b_a`` (the online update's model, :meth:`Ranker.residual_weights`)
is fitted on the *other* scenes' ground-truth labels by the outcome critic's ridge regression
(per primitive, targets = label minus the mean label) and added to the ranker's score at this
scene's states; the good share of the argmax is compared with the ranker's alone. Two label sets:
every reachable candidate (more than any online update sees) and the executed candidates only
(what a session's update sees, with a perfect reward). The best of all settings is reported
too: chosen on the same states, it is an optimistic bound. If no residual beats the ranker here,
no online update of that residual can.

    python scripts/residual_ceiling.py CF.parquet RANKER.json [--standardization W.json] [--out X.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning.ranker import load_ranker
from interseg_cli.learning.standardize import standardize
from interseg_cli.learning.table import features_matrix, read_table, state_groups
from interseg_cli.online.feature_gradient import regression_gradient

BIAS_FEATURE = PipelineConfig().online.bias_feature  # the constant feature the residual's bias weighs
RIDGES = (1.0, 20.0, 100.0, 1000.0)
GAINS = (0.5, 1.0, 5.0, 20.0)


def fit_residual(
    Z: np.ndarray, a: np.ndarray, target: np.ndarray, rows: np.ndarray, ridge: float, bias_only: bool
) -> np.ndarray:
    """(A, D + 1) ridge regression of ``target`` on ``Z`` per primitive over ``rows``, the online
    critic's solve (:func:`~interseg_cli.online.feature_gradient.regression_gradient`)."""
    theta = np.zeros((len(PRIMITIVES), Z.shape[1]))
    for p in range(len(PRIMITIVES)):
        r = rows[a[rows] == p]
        if not len(r):
            continue
        X = Z[r][:, -1:] if bias_only else Z[r]
        w = regression_gradient(X, target[r], ridge)
        if bias_only:
            theta[p, -1] = w[0]
        else:
            theta[p] = w
    return theta


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rows", type=Path)
    ap.add_argument("ranker", type=Path)
    ap.add_argument(
        "--standardization", type=Path, help="weights JSON whose mean/std to use when the ranker has none"
    )
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    t = read_table(args.rows)
    ranker = load_ranker(args.ranker)
    X = features_matrix(t)
    a = np.array([PRIMITIVES.index(p) for p in t.column("primitive").to_pylist()])
    y = np.asarray(t.column("label").to_pylist(), dtype=np.float64)
    reach = np.asarray(t.column("reachable").to_pylist(), dtype=bool)
    chosen = np.asarray(t.column("chosen").to_pylist(), dtype=bool)
    scene = np.asarray(t.column("episode").to_pylist())
    st = ranker.standardization
    if st is None:
        if args.standardization is None:
            raise SystemExit(f"{args.ranker}: no standardization; pass --standardization W.json")
        doc = json.loads(args.standardization.read_text())
        st = {"mean": doc["mean"], "std": doc["std"]}
    Z = standardize(X, np.asarray(st["mean"]), np.asarray(st["std"]))
    Z = np.hstack([Z, np.full((len(Z), 1), BIAS_FEATURE)])
    base = ranker.scores(X, a)
    states = [q[reach[q]] if reach[q].any() else q for q in state_groups(t)]
    state_mean = np.zeros(len(y))
    for q in states:
        state_mean[q] = y[q].mean()

    def share(score: np.ndarray, qs: list[np.ndarray]) -> float:
        return float(np.mean([y[q][np.argmax(score[q])] for q in qs]))

    report: dict[str, Any] = {
        "rows": str(args.rows),
        "ranker": str(args.ranker),
        "states": len(states),
        "scenes": len(np.unique(scene)),
        "ranker_good_share": share(base, states),
        "oracle_good_share": float(np.mean([y[q].max() for q in states])),
        "residuals": [],
    }
    for labels in ("every reachable candidate", "executed candidates"):
        for target_name in ("label - mean label", "label - state mean"):
            for bias_only in (True, False):
                for ridge in RIDGES:
                    for gain in GAINS:
                        picks = []
                        for s in np.unique(scene):
                            pool = (scene != s) & reach & (y >= 0)
                            if labels == "executed candidates":
                                pool &= chosen
                            rows = np.flatnonzero(pool)
                            target = y - (
                                y[rows].mean() if target_name == "label - mean label" else state_mean
                            )
                            theta = fit_residual(Z, a, target, rows, ridge, bias_only)
                            score = base + gain * np.einsum("cd,cd->c", Z, theta[a])
                            qs = [q for q in states if scene[q[0]] == s]
                            picks += [y[q][np.argmax(score[q])] for q in qs]
                        report["residuals"].append(
                            {
                                "labels": labels,
                                "target": target_name,
                                "features": "bias" if bias_only else "all",
                                "ridge": ridge,
                                "gain": gain,
                                "good_share": float(np.mean(picks)),
                            }
                        )
    best = max(report["residuals"], key=lambda r: r["good_share"])
    report["best_residual"] = best
    text = json.dumps(report, indent=1) + "\n"
    if args.out:
        args.out.write_text(text)
    print(
        f"{report['states']} states: ranker {report['ranker_good_share']:.3f}, oracle "
        f"{report['oracle_good_share']:.3f}, best of {len(report['residuals'])} residuals "
        f"{best['good_share']:.3f} ({best['labels']}, {best['target']}, {best['features']}, "
        f"ridge {best['ridge']}, gain {best['gain']})"
    )


if __name__ == "__main__":
    main()
