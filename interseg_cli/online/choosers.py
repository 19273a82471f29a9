"""Action choosers of the online loop: the max-ent Gibbs policy and the push-away heuristic.

Both answer ``choose(features, rng, *, graph, vertex) -> (action index, (5,) probabilities)`` in
:data:`~interseg_cli.io.types.PRIMITIVES` order; the loop owns the weights and hands the current
ones to the Gibbs policy at every step (they change under the feature-gradient update).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.perception.types import SceneGraph
from interseg_cli.online.errors import OnlineError

# Push directions in the base frame (+x forward, -x backward, +y left, -y right), per primitive.
PUSH_DIRECTIONS: dict[str, np.ndarray] = {
    "push_forward": np.array([1.0, 0.0]),
    "pull_backward": np.array([-1.0, 0.0]),
    "push_left": np.array([0.0, 1.0]),
    "push_right": np.array([0.0, -1.0]),
}


class Chooser(Protocol):
    """What the loop asks of a policy."""

    name: str
    needs_features: bool

    def choose(self, features: np.ndarray | None, rng: np.random.Generator, *, weights: Any,
               graph: SceneGraph, vertex: int) -> tuple[int, np.ndarray]: ...


class MaxEntChooser:
    """Gibbs policy ``pi(a|s) ~ exp(w_a . f / T)`` over the current weights (paper Section V-A)."""

    needs_features = True

    def __init__(self, temperature: float = 1.0, mode: str = "sample", name: str = "maxent") -> None:
        self.temperature = temperature
        self.mode = mode
        self.name = name

    def choose(self, features: np.ndarray | None, rng: np.random.Generator, *, weights: Any,
               graph: SceneGraph, vertex: int) -> tuple[int, np.ndarray]:
        from interseg_cli.learning.gibbs import GibbsPolicy

        if features is None:
            raise OnlineError("the max-ent policy needs the features of the vertex (a backend with features)")
        index, probs = GibbsPolicy(weights, self.temperature).choose(features, rng, self.mode)
        return int(index), np.asarray(probs, dtype=np.float64)


def cluster_centroid(graph: SceneGraph) -> np.ndarray:
    """(3,) pixel-count weighted mean of the vertex centroids of ``graph`` (base frame)."""
    cents = np.stack([np.asarray(v.centroid, dtype=np.float64) for v in graph.vertices])
    sizes = np.array([max(len(v.pixels), 1) for v in graph.vertices], dtype=np.float64)
    return (cents * sizes[:, None]).sum(axis=0) / sizes.sum()


def push_away(graph: SceneGraph, vertex: int) -> int:
    """Index of the push primitive whose base-frame direction is most aligned with
    ``vertex centroid - cluster centroid`` (push_forward when the two coincide)."""
    away = np.asarray(graph.vertices[vertex].centroid, dtype=np.float64)[:2]
    away = away - cluster_centroid(graph)[:2]
    names = list(PUSH_DIRECTIONS)
    if np.linalg.norm(away) < 1e-9:
        return PRIMITIVES.index("push_forward")
    best = int(np.argmax([PUSH_DIRECTIONS[n] @ away for n in names]))
    return PRIMITIVES.index(names[best])


class HeuristicChooser:
    """Hand-designed baseline: push the max-degree vertex away from its cluster centroid."""

    name = "heuristic"
    needs_features = False

    def choose(self, features: np.ndarray | None, rng: np.random.Generator, *, weights: Any,
               graph: SceneGraph, vertex: int) -> tuple[int, np.ndarray]:
        index = push_away(graph, vertex)
        probs = np.zeros(len(PRIMITIVES))
        probs[index] = 1.0
        return index, probs


class RandomChooser:
    """Baseline: a primitive drawn uniformly (seeded) at the max-degree vertex."""

    name = "random"
    needs_features = False

    def choose(self, features: np.ndarray | None, rng: np.random.Generator, *, weights: Any,
               graph: SceneGraph, vertex: int) -> tuple[int, np.ndarray]:
        probs = np.full(len(PRIMITIVES), 1.0 / len(PRIMITIVES))
        return int(rng.integers(len(PRIMITIVES))), probs
