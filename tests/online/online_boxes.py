"""A Robot over perception's ray-cast box scenes: real perception, tracking and matching behind
the online loop without the simulator. A push moves the box under the target by 6 cm in the
push direction over four frames; a grasp removes it; boxes do not push each other."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from interseg_cli.io.types import PRIMITIVES, Observation
from interseg_cli.learning.weights import Weights
from interseg_cli.online.choosers import PUSH_DIRECTIONS
from interseg_cli.perception import synthetic as syn
from interseg_cli.robot.protocol import ExecutionResult

WIDTH, HEIGHT = 320, 240


def box_weights(seed: int = 0, scale: float = 0.2) -> Weights:
    """Random max-ent-shaped weights over the default 112-d feature layout; grasps are made
    unlikely (bias -3) so episodes push boxes apart over several steps."""
    from interseg_cli.features.config import FeatureConfig

    layout = FeatureConfig().layout
    rng = np.random.default_rng(seed)
    d = layout.total
    return Weights(
        PRIMITIVES,
        rng.normal(scale=scale, size=(len(PRIMITIVES), d)),
        np.array([-3.0, 0.0, 0.0, 0.0, 0.0]),
        np.full(d, 0.05),
        np.full(d, 0.1),
        0.0,
        "maxent",
        layout.to_list(),
    )


class BoxRobot:
    """Robot protocol over a list of :class:`interseg_cli.perception.synthetic.Box`."""

    def __init__(self, boxes: list[syn.Box] | None = None, seed: int = 0) -> None:
        self.boxes = list(boxes if boxes is not None else syn.demo_boxes())
        self.present = [True] * len(self.boxes)
        self.rng = np.random.default_rng(seed)
        self.t = 1_000_000_000
        self.count = 0

    def _obs(self) -> Observation:
        shown = [b if p else replace(b, center=(5.0, 5.0)) for b, p in zip(self.boxes, self.present)]
        o = syn.observation(shown, self.rng, width=WIDTH, height=HEIGHT)
        self.count += 1
        return replace(o, stamp_ns=self.t, index=self.count)

    def observe(self) -> Observation:
        return self._obs()

    def _box_at(self, target: np.ndarray) -> int:
        d = [
            np.hypot(b.center[0] - target[0], b.center[1] - target[1]) if p else np.inf
            for b, p in zip(self.boxes, self.present)
        ]
        return int(np.argmin(d))

    def execute(self, primitive, target, *, on_frame=None) -> ExecutionResult:
        start = self.t
        k = self._box_at(np.asarray(target))
        frames = []
        if primitive == "grasp":
            self.present[k] = False
        else:
            step = PUSH_DIRECTIONS[primitive] * 0.015
            for _ in range(4):
                self.boxes[k] = self.boxes[k].moved(*step)
                self.t += 100_000_000
                frames.append(self._obs())
        self.t += 100_000_000
        end = self.t
        frames.append(self._obs())
        return ExecutionResult(True, start, end, frames, removed_object=k + 1 if primitive == "grasp" else 0)

    def close(self) -> None:
        pass
