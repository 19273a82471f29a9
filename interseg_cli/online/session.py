"""A session: the online update carried from one episode to the next.

Without carrying, every episode starts from the offline weights with a fresh estimator (the
paper's setting). A :class:`Session` keeps the adapted weights *and* the estimator's state
(regression buffer, running-mean baseline) between episodes, with the trajectory of every update,
and writes them as a weights JSON (loadable by :func:`~interseg_cli.learning.weights.load_weights`)
with a ``session`` block: the episodes, the per-update trajectory and the estimator state, so a
session can be resumed exactly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jsonsafe import jsonable
from interseg_cli.learning.weights import Layout, Weights
from interseg_cli.online.config import OnlineConfig
from interseg_cli.online.estimator import Estimator

SESSION_KEY = "session"


def _fresh_estimator(config: OnlineConfig, weights: Weights) -> Estimator:
    from interseg_cli.online.loop import make_estimator

    return make_estimator(config, len(PRIMITIVES), int(np.asarray(weights.W).shape[1]))


@dataclass
class Session:
    """Adapted weights, the offline ones they started from, the estimator and the trajectory.

    ``carry`` False: :meth:`begin_episode` resets weights and estimator (each episode alone)."""

    offline: Weights
    weights: Weights
    estimator: Estimator
    config: OnlineConfig
    carry: bool = True
    episodes: list[int] = field(default_factory=list)
    trajectory: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def start(cls, weights: Weights, config: OnlineConfig, *, carry: bool = True) -> Session:
        return cls(weights, weights, _fresh_estimator(config, weights), config, carry)

    def begin_episode(self) -> None:
        """Reset to the offline weights unless the session carries them."""
        if not self.carry:
            self.weights = self.offline
            self.estimator = _fresh_estimator(self.config, self.offline)

    def absorb(self, episode: int, steps: list[dict[str, Any]], weights: Weights) -> None:
        """Take the episode's final weights and append its updates to the trajectory."""
        self.weights = weights
        self.episodes.append(int(episode))
        for s in steps:
            up = s.get("update") or {}
            self.trajectory.append(
                {
                    "episode": int(episode),
                    "step": int(s["step"]),
                    "executed": s.get("executed"),
                    "success": bool(s.get("success")),
                    "delta_norm": float(up.get("delta_norm") or 0.0),
                    "return": up.get("observed_return"),
                    "return_difference": up.get("return_difference"),
                    "label_cosine": up.get("label_cosine"),
                    "decision_changed": (s.get("diagnostics") or {}).get("decision_changed"),
                }
            )

    def document(self) -> dict[str, Any]:
        """The weights JSON with the ``session`` block."""
        doc = self.weights.to_json()
        W0, W1 = np.asarray(self.offline.W), np.asarray(self.weights.W)
        doc[SESSION_KEY] = jsonable(
            {
                "carry": self.carry,
                "episodes": self.episodes,
                "estimator": self.config.estimator.value,
                "return_reading": self.config.return_reading,
                "change_from_offline": {
                    "W": float(np.linalg.norm(W1 - W0)),
                    "b": float(np.linalg.norm(np.asarray(self.weights.b) - np.asarray(self.offline.b))),
                },
                "offline": {"W": W0, "b": self.offline.b},
                "trajectory": self.trajectory,
                "estimator_state": self.estimator.state(),
            }
        )
        return doc

    def save(self, path: str | Path) -> Path:
        """Write :meth:`document` atomically."""
        from interseg_cli.atomic import atomic_path

        path = Path(path)
        with atomic_path(path, suffix=".json") as tmp:
            tmp.write_text(json.dumps(self.document()) + "\n")
        return path

    @classmethod
    def resume(cls, path: str | Path, config: OnlineConfig, *, layout: Layout | None = None) -> Session:
        """The session written by :meth:`save` (its weights, offline weights, estimator state,
        episodes and trajectory)."""
        from interseg_cli.learning.errors import LearningError
        from interseg_cli.learning.weights import load_weights
        from interseg_cli.online.errors import OnlineError

        weights = load_weights(path, layout=layout)
        doc = json.loads(Path(path).read_text())
        block = doc.get(SESSION_KEY)
        if not isinstance(block, dict):
            raise LearningError(f"{path}: a weights file without a session block")
        offline = weights.copy()
        offline.W = np.asarray(block["offline"]["W"], dtype=np.float64)
        offline.b = np.asarray(block["offline"]["b"], dtype=np.float64)
        est = _fresh_estimator(config, weights)
        try:
            est.load_state(block["estimator_state"])
        except (KeyError, OnlineError) as err:
            raise LearningError(f"{path}: session estimator state does not fit ({err})") from err
        return cls(
            offline,
            weights,
            est,
            config,
            bool(block.get("carry", True)),
            [int(e) for e in block.get("episodes", [])],
            list(block.get("trajectory", [])),
        )
