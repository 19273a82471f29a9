"""The JSON report of an online run, and segmentation against ground truth over time.

Report keys: ``policy``, ``adapt``, ``seed``, ``config`` (the ``[online]`` table, + its hash),
``pipeline_hash`` (of the whole pipeline config), ``reward_reading``,
``steps`` (the per-step log of :class:`~interseg_cli.online.loop.OnlineLoop`),
``stopped_because``, ``n_actions``, ``hypotheses``, ``weights`` (initial/final row norms, total
change), and when ground truth is present ``segmentation: {before: {...}, after: {...}}`` with
``overlap_f``, ``boundary_f``, ``f75``, ``singulated`` (+ the metrics' other fields).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli import __version__
from interseg_cli.atomic import atomic_path
from interseg_cli.config import canonical_hash
from interseg_cli.jsonsafe import jsonable
from interseg_cli.online.config import OnlineConfig
from interseg_cli.online.loop import LoopResult


def build_report(
    result: LoopResult,
    *,
    policy: str,
    adapt: bool,
    seed: int,
    config: OnlineConfig,
    pipeline_hash: str | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The report dict of one run (see module docstring); ``pipeline_hash`` is the hash of
    the run's whole pipeline config."""
    report: dict[str, Any] = {
        "interseg_version": __version__,
        "policy": policy,
        "adapt": bool(adapt),
        "seed": int(seed),
        "config": dataclasses.asdict(config),
        "config_hash": canonical_hash(config),
        "pipeline_hash": pipeline_hash,
        "reward_reading": config.reward.value,
        "n_actions": len(result.steps),
        "stopped_because": result.stopped_because,
        "hypotheses": result.hypotheses,
        "steps": result.steps,
    }
    if result.weights is not None and result.initial_weights is not None:
        W0 = np.asarray(result.initial_weights.W)
        W1 = np.asarray(result.weights.W)
        report["weights"] = {
            "initial_row_norms": np.linalg.norm(W0, axis=1),
            "final_row_norms": np.linalg.norm(W1, axis=1),
            "total_change": float(np.linalg.norm(W1 - W0)),
        }
    before = result.segmentation_before
    after = result.steps[-1].get("segmentation") if result.steps else before
    if before is not None:
        report["segmentation"] = {"before": before, "after": after}
    if extra:
        report.update(extra)
    return jsonable(report)


def write_report(report: dict[str, Any], path: str | Path) -> Path:
    """Write the report JSON atomically."""
    path = Path(path)
    with atomic_path(path, suffix=".json") as tmp:
        tmp.write_text(json.dumps(jsonable(report), indent=1) + "\n")
    return path
