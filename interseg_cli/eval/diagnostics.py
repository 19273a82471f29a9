"""Diagnostics of the online adaptation over a study's episodes.

Per policy, from the per-step traces of ``results.parquet`` rows:

- ``reading_auc``: for every reward reading (:data:`interseg_cli.online.progress.READINGS`, and
  ``paper``: the paper estimator's ``J_obs``), the ROC AUC of the reading against the
  ground-truth label of the executed action (steps with a known label; ties count one half);
- ``decision_changed_share``: share of steps at which the weights the policy acted with chose
  another action than the offline weights would have with the same random draw;
- ``policy_tv``: mean total variation between the acting and the offline policy at the visited
  states;
- ``label_cosine``: mean and median cosine of each update with the direction that raises the
  executed action's true label (:func:`interseg_cli.online.estimator.label_direction`), and the
  share of updates with a positive cosine.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from interseg_cli.online.progress import READINGS

READING_COLUMNS: tuple[str, ...] = tuple(f"reading_{n}_trace" for n in READINGS) + ("reading_paper_trace",)


def auc(scores: Sequence[float] | np.ndarray, labels: Sequence[int] | np.ndarray) -> float:
    """ROC AUC of ``scores`` for ``labels`` in {0, 1} (Mann-Whitney, ties one half); NaN when a
    class is missing."""
    from scipy.stats import rankdata

    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=np.int64)
    pos, neg = int((y == 1).sum()), int((y == 0).sum())
    if pos == 0 or neg == 0:
        return float("nan")
    r = rankdata(s)
    return float((r[y == 1].sum() - pos * (pos + 1) / 2) / (pos * neg))


def _steps(rows: Sequence[dict[str, Any]], column: str) -> list[float]:
    return [float(x) for r in rows for x in (r.get(column) or [])]


def _finite(values: list[float]) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    return a[np.isfinite(a)]


def policy_diagnostics(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The diagnostics of one policy's rows (module docstring)."""
    labels = np.asarray(_steps(rows, "label_trace"), dtype=np.float64)
    known = labels >= 0
    out: dict[str, Any] = {
        "steps": int(labels.size),
        "labelled_steps": int(known.sum()),
        "good_share": float(labels[known].mean()) if known.any() else None,
    }
    aucs = {}
    for col in READING_COLUMNS:
        vals = np.asarray(_steps(rows, col), dtype=np.float64)
        if vals.size == labels.size and known.any():
            aucs[col[len("reading_") : -len("_trace")]] = auc(vals[known], labels[known].astype(int))
    out["reading_auc"] = aucs
    changed = _finite(_steps(rows, "decision_changed_trace"))
    out["decision_changed_share"] = float(changed.mean()) if changed.size else None
    tv = _finite(_steps(rows, "policy_tv_trace"))
    out["policy_tv"] = float(tv.mean()) if tv.size else None
    cos = _finite(_steps(rows, "label_cosine_trace"))
    out["label_cosine"] = (
        {
            "mean": float(cos.mean()),
            "median": float(np.median(cos)),
            "positive_share": float((cos > 0).mean()),
            "n": int(cos.size),
        }
        if cos.size
        else None
    )
    return out


def study_diagnostics(rows: Sequence[dict[str, Any]], policies: Sequence[str]) -> dict[str, Any]:
    """:func:`policy_diagnostics` of every policy that acted."""
    return {p: policy_diagnostics([r for r in rows if r["policy"] == p]) for p in policies if p != "static"}
