"""``replay-online``: the online loop over a recorded episode.

Actions come from the recording; at every step the loop still computes what its policy would
have chosen (with the same weights, seed and feature-gradient updates), so the report shows the
decisions next to what was executed, the rewards, the weight updates and the segmentation over
time. On a recording made by ``drive-robot --policy maxent`` with the same weights and seed the
decisions equal the recorded ones (parity): ``report["parity"]`` says whether they did.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.io.episode import load_episode
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.profile import load_profile
from interseg_cli.io.types import Episode
from interseg_cli.jobs.drive import check_weights_config, perception_backend, policy_label, run_online_loop
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning.weights import load_weights
from interseg_cli.online.choosers import MaxEntChooser
from interseg_cli.online.loop import PerceptionBackend
from interseg_cli.online.report import build_report
from interseg_cli.online.sources import RecordingSource, event_summary


def parity_summary(steps: list[dict[str, Any]], atol: float = 1e-6) -> dict[str, Any]:
    """Agreement of the replayed decisions with the recorded ones: chosen == executed, and the
    recomputed probabilities equal the recorded ones (where the recording carries them)."""
    agree = [bool(s["agree"]) for s in steps]
    comparable = [s for s in steps if s.get("recorded_probabilities")]
    max_dp = max(
        (
            float(np.max(np.abs(np.subtract(s["probabilities"], s["recorded_probabilities"]))))
            for s in comparable
            if len(s["recorded_probabilities"]) == len(s["probabilities"])
        ),
        default=None,
    )
    return {
        "steps": len(steps),
        "same_action": int(sum(agree)),
        "with_recorded_probabilities": len(comparable),
        "max_probability_difference": max_dp,
        "equal": bool(steps) and all(agree) and (max_dp is None or max_dp <= atol),
    }


def replay_episode(
    episode: Episode,
    *,
    weights: Path,
    adapt: bool = True,
    seed: int = 0,
    rrd: Path | None = None,
    pipeline: PipelineConfig | None = None,
    backend: PerceptionBackend | None = None,
    allow_config_mismatch: bool = False,
) -> dict[str, Any]:
    """Run the loop over ``episode`` (actions from the recording) and return the report dict
    (``pipeline``, ``backend``, ``allow_config_mismatch``: as for ``drive_online``)."""
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    cfg = pipeline.online
    # a replay runs as long as the recording does (its recorded run had its own limit)
    cfg = replace(
        cfg,
        max_actions=max(cfg.max_actions, len(episode.actions)),
        max_actions_per_graph=max(cfg.max_actions_per_graph, len(episode.actions) + 1),
        patience=max(cfg.patience, len(episode.actions) + 1),
    )
    if backend is None:
        backend = perception_backend(pipeline, with_features=True)
    from interseg_cli.online.config import ActionSpace

    layout_of = "candidate_layout" if cfg.action_space is ActionSpace.CANDIDATES else "layout"
    w = load_weights(weights, layout=getattr(backend, layout_of, None))
    warnings = check_weights_config(w, pipeline, str(weights), allow_config_mismatch)
    source = RecordingSource(episode)
    result = run_online_loop(
        source,
        backend,
        MaxEntChooser(cfg.temperature, cfg.mode.value),
        w,
        cfg,
        adapt=adapt,
        seed=seed,
        rrd=rrd,
        recording_id=f"replay-{Path(episode.path).name}-{seed}",
    )
    recorded_policy = sorted({a.policy for a in episode.actions})
    extra = {
        "recording": str(episode.path),
        "recorded_actions": len(episode.actions),
        "recorded_policy": recorded_policy,
        "actions": [event_summary(a) for a in episode.actions],
        "weights_path": str(weights),
        "rrd": None if rrd is None else str(rrd),
        "parity": parity_summary(result.steps),
        "warnings": warnings,
    }
    return build_report(
        result,
        policy=policy_label("maxent", adapt),
        adapt=adapt,
        seed=seed,
        config=cfg,
        pipeline_hash=pipeline.hash(),
        extra=extra,
    )


def replay_online(
    path: str | Path,
    *,
    weights: Path,
    adapt: bool = True,
    seed: int = 0,
    rrd: Path | None = None,
    pipeline: PipelineConfig | None = None,
    allow_config_mismatch: bool = False,
    recover: bool = False,
    verify: bool = True,
) -> dict[str, Any]:
    """Load the recording at ``path`` with the pipeline's topic profile and ``[sync]`` table
    and replay it (see :func:`replay_episode`); ``recover`` / ``verify`` as for
    :func:`interseg_cli.io.reader.open_recording`."""
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    load_weights(weights)  # a bad weights file fails before the (slower) recording is read
    ep = load_episode(
        path, profile=load_profile(pipeline.profile), sync=pipeline.sync, recover=recover, verify=verify
    )
    if not ep.actions:
        raise RecordingError(f"{path}: the recording holds no ActionEvent to replay")
    return replay_episode(
        ep,
        weights=weights,
        adapt=adapt,
        seed=seed,
        rrd=rrd,
        pipeline=pipeline,
        allow_config_mismatch=allow_config_mismatch,
    )
