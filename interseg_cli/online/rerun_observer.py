"""Rerun logging of the online loop: every view (frames during motions too), the scene graphs
with the edges removed by matching marked dynamic, the object hypotheses, each decision as an
arrow, rewards, action probabilities and weight norms as time series.

A :class:`~interseg_cli.online.loop.LoopObserver` over :class:`interseg_cli.viz.rerun_log.RerunLog`
(imported lazily: rerun is heavy).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.io.types import PRIMITIVES, Observation
from interseg_cli.online.choosers import PUSH_DIRECTIONS
from interseg_cli.online.loop import Decision, Outcome
from interseg_cli.perception.types import PerceivedScene


def action_direction(primitive: str) -> np.ndarray | None:
    """(3,) base-frame direction of a push primitive, None for a grasp (drawn from above)."""
    d = PUSH_DIRECTIONS.get(primitive)
    return None if d is None else np.array([d[0], d[1], 0.0])


class RerunObserver:
    """Writes one ``.rrd``; call :meth:`close` (or use as a context manager) to finish it."""

    def __init__(self, path: str | Path, *, recording_id: str | None = None) -> None:
        from interseg_cli.viz.rerun_log import RerunLog

        self.log = RerunLog(Path(path), recording_id=recording_id)
        self.frame = 0

    def __enter__(self) -> RerunObserver:
        return self

    def __exit__(self, *exc: Any) -> None:
        if exc[0] is None:
            self.close()
        else:
            self.log.__exit__(*exc)

    def close(self) -> None:
        self.log.close()

    def _observation(self, obs: Observation) -> None:
        self.log.log_observation(obs, frame=self.frame)
        self.frame += 1

    def on_view(self, step: int, obs: Observation, scene: PerceivedScene) -> None:
        from interseg_cli.perception.graph import object_hypotheses

        self._observation(obs)
        self.log.set_step(step)
        self.log.log_scene(scene)
        self.log.log_segmentation("hypotheses", object_hypotheses(scene))

    def on_step(
        self,
        record: dict[str, Any],
        decision: Decision,
        outcome: Outcome,
        before: PerceivedScene,
        dynamic: dict[int, np.ndarray],
    ) -> None:
        log = self.log
        log.set_step(record["step"])
        # the graphs the decision was made on, with the edges this action broke in red
        dyn = {i: m for i, m in dynamic.items() if len(m) == len(before.graphs[i].edges)}
        log.log_scene(before, dynamic_edges=dyn)
        log.log_decision(
            record["step"],
            graph_index=int(decision.graph_index),
            vertex_pos=int(decision.vertex),
            vertex_centroid=decision.target,
            primitive=decision.primitive,
            direction=action_direction(decision.primitive),
            probabilities={p: float(v) for p, v in zip(PRIMITIVES, decision.probabilities)},
        )
        rew = record["reward"]
        log.log_scalars(
            "reward",
            {
                k: float(rew[k])
                for k in (
                    "norm_before",
                    "norm_after",
                    "delta_norm",
                    "expected",
                    "observed",
                    "return_difference",
                )
                if rew.get(k) is not None
            },
        )
        if record["weight_norms"]:
            log.log_scalars(
                "weights",
                {
                    **{f"norm_{p}": v for p, v in zip(PRIMITIVES, record["weight_norms"])},
                    "change": float(record["weight_change"]),
                },
            )
        log.log_scalars("queue", {"graphs": record["queue_after"], "hypotheses": record["hypotheses"]})
        seg = record.get("segmentation")
        if seg:
            log.log_scalars(
                "segmentation", {k: float(v) for k, v in seg.items() if isinstance(v, (int, float, bool))}
            )
        log.log_text(
            f"step {record['step']}: executed {record['executed']} "
            f"(chosen {record['chosen']}), popped {record['popped']}"
        )
        for f in outcome.frames:  # the frames tracking followed, on the frame timeline
            self._observation(f)
