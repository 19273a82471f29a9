"""Action choosers of the online loop: the max-ent Gibbs policy, the push-away heuristic, random
and (candidates only) the candidate ranker's Gibbs policy and the counterfactual oracle.

In the paper's action space every chooser answers ``choose(features, rng, *, graph, vertex) ->
(action index, (5,) probabilities)`` in :data:`~interseg_cli.io.types.PRIMITIVES` order. In the
candidate action space it answers ``choose_candidate(features, candidates, rng, *, weights,
effects) -> (candidate index, (C,) probabilities)``, where ``features`` (C, D) holds
``phi(s, l, a)`` of every candidate; only reachable candidates get probability. The loop owns the
weights and hands the current ones over at every step (they change under the feature-gradient
update).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.online.candidates import Candidate, eligible
from interseg_cli.online.errors import OnlineError
from interseg_cli.perception.types import SceneGraph

if TYPE_CHECKING:
    from interseg_cli.learning.ranker import Ranker
    from interseg_cli.learning.weights import Weights
    from interseg_cli.robot.counterfactual import Effect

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

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]: ...

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]: ...


def candidate_scores(weights: Weights, features: np.ndarray, candidates: list[Candidate]) -> np.ndarray:
    """(C,) ``w_a . z(phi(s, l, a)) + b_a`` of every candidate (a = its primitive)."""
    z = weights.standardize(np.asarray(features, dtype=np.float64))
    rows = np.array([c.action for c in candidates], dtype=np.int64)
    W, b = np.asarray(weights.W), np.asarray(weights.b)
    return np.einsum("cd,cd->c", z, W[rows]) + b[rows]


def gibbs_over(scores: np.ndarray, allowed: np.ndarray, temperature: float) -> np.ndarray:
    """(C,) softmax of ``scores / T`` over the ``allowed`` indices, 0 elsewhere."""
    probs = np.zeros(len(scores))
    s = np.asarray(scores, dtype=np.float64)[allowed] / temperature
    e = np.exp(s - s.max())
    probs[allowed] = e / e.sum()
    return probs


def gibbs_choice(
    scores: np.ndarray, candidates: list[Candidate], rng: np.random.Generator, temperature: float, mode: str
) -> tuple[int, np.ndarray]:
    """(chosen index, (C,) Gibbs probabilities over the reachable candidates): ``greedy`` takes the
    highest score among them (ties: the first), otherwise a seeded draw from the probabilities."""
    allowed = eligible(candidates)
    probs = gibbs_over(scores, allowed, temperature)
    if mode == "greedy":
        return int(allowed[int(np.argmax(np.asarray(scores)[allowed]))]), probs
    return int(rng.choice(len(candidates), p=probs)), probs


def uniform_over(n: int, allowed: np.ndarray) -> np.ndarray:
    probs = np.zeros(n)
    probs[allowed] = 1.0 / len(allowed)
    return probs


class MaxEntChooser:
    """Gibbs policy ``pi(a|s) ~ exp(w_a . f / T)`` over the current weights (paper Section V-A)."""

    needs_features = True

    def __init__(self, temperature: float = 1.0, mode: str = "sample", name: str = "maxent") -> None:
        self.temperature = temperature
        self.mode = mode
        self.name = name

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        from interseg_cli.learning.gibbs import GibbsPolicy

        if features is None:
            raise OnlineError("the max-ent policy needs the features of the vertex (a backend with features)")
        if weights is None:
            raise OnlineError("the max-ent policy needs weights")
        index, probs = GibbsPolicy(weights, self.temperature).choose(features, rng, self.mode)
        return int(index), np.asarray(probs, dtype=np.float64)

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        """Gibbs policy over the reachable candidates: ``pi(l, a | s) ~ exp(score / T)``;
        greedy takes the highest score (ties: the first candidate)."""
        if features is None:
            raise OnlineError("the max-ent policy needs the features of the candidates")
        if weights is None:
            raise OnlineError("the max-ent policy needs weights")
        return gibbs_choice(
            candidate_scores(weights, features, candidates), candidates, rng, self.temperature, self.mode
        )


class RankerChooser:
    """Gibbs policy over the candidate ranker's scores, ``pi(l, a | s) ~ exp(s(l, a) / T)``
    (candidates only) with ``s = f(phi, a) + theta_a . z(phi) + b_a``: the ranker's score plus
    the loop's linear weights as a residual (:meth:`~interseg_cli.learning.ranker.Ranker.residual_weights`,
    zero offline; the online update adapts them). Without weights ``s = f``."""

    needs_features = True

    def __init__(
        self, ranker: Ranker, temperature: float = 1.0, mode: str = "greedy", name: str = "ranker"
    ) -> None:
        self.ranker = ranker
        self.temperature = temperature
        self.mode = mode
        self.name = name

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        raise OnlineError('the ranker policy scores candidates: set online.action_space = "candidates"')

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        """Greedy: the highest-scoring reachable candidate (ties: the first); sampled: a draw from
        the Gibbs distribution over the reachable ones."""
        if features is None:
            raise OnlineError("the ranker policy needs the features of the candidates")
        actions = np.array([c.action for c in candidates], dtype=np.int64)
        scores = self.ranker.scores(np.asarray(features, dtype=np.float64), actions)
        if weights is not None:
            scores = scores + candidate_scores(weights, features, candidates)
        return gibbs_choice(scores, candidates, rng, self.temperature, self.mode)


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

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        index = push_away(graph, vertex)
        probs = np.zeros(len(PRIMITIVES))
        probs[index] = 1.0
        return index, probs

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        """The push-away primitive at the first location (the top graph's max-degree vertex)."""
        loc = candidates[0].location
        action = push_away(loc.graph, loc.vertex)
        index = next(i for i, c in enumerate(candidates) if c.location is loc and c.action == action)
        probs = np.zeros(len(candidates))
        probs[index] = 1.0
        return index, probs


class RandomChooser:
    """Baseline: a primitive drawn uniformly (seeded) at the max-degree vertex."""

    name = "random"
    needs_features = False

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        probs = np.full(len(PRIMITIVES), 1.0 / len(PRIMITIVES))
        return int(rng.integers(len(PRIMITIVES))), probs

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        """A reachable candidate drawn uniformly (seeded)."""
        allowed = eligible(candidates)
        return int(rng.choice(allowed)), uniform_over(len(candidates), allowed)


class OracleChooser:
    """The counterfactual expert (candidates only): a reachable candidate whose simulated
    effect is good, drawn uniformly (seeded); a uniform reachable candidate when none is. With
    ``explore`` > 0 it takes a uniform reachable candidate with that probability instead (the
    mixture of DAgger's first round: longer episodes, states off the expert's path)."""

    name = "expert"
    needs_features = False

    def __init__(self, explore: float = 0.0) -> None:
        if not 0.0 <= explore <= 1.0:
            raise OnlineError(f"expert exploration {explore} must be in [0, 1]")
        self.explore = float(explore)

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        raise OnlineError("the counterfactual expert acts in the candidate action space only")

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        if effects is None:
            raise OnlineError("the counterfactual expert needs the candidates' simulated effects")
        allowed = eligible(candidates)
        good = np.array([i for i in allowed if effects[i].label == 1], dtype=np.int64)
        pool = good if len(good) else allowed
        explore = self.explore > 0 and rng.random() < self.explore
        if explore:
            pool = allowed
        return int(rng.choice(pool)), uniform_over(len(candidates), pool)


class AtMaxDegreeVertex:
    """A paper-mode chooser run inside the candidate action space: it sees the first location
    only (the top graph's max-degree vertex) with the vertex features (the first ``base_dim``
    values of ``phi``) and picks the primitive as it would in the paper's loop, reachable or not.
    Lets the counterfactual diagnostic visit the states a paper-mode policy visits."""

    def __init__(self, inner: Chooser, base_dim: int) -> None:
        self.inner = inner
        self.base_dim = int(base_dim)
        self.name = inner.name
        self.needs_features = inner.needs_features

    def choose(
        self,
        features: np.ndarray | None,
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        graph: SceneGraph,
        vertex: int,
    ) -> tuple[int, np.ndarray]:
        return self.inner.choose(features, rng, weights=weights, graph=graph, vertex=vertex)

    def choose_candidate(
        self,
        features: np.ndarray | None,
        candidates: list[Candidate],
        rng: np.random.Generator,
        *,
        weights: Weights | None,
        effects: list[Effect] | None = None,
    ) -> tuple[int, np.ndarray]:
        loc = candidates[0].location
        rows = [i for i, c in enumerate(candidates) if c.location is loc]
        f = None if features is None else np.asarray(features)[rows[0], : self.base_dim]
        action, probs5 = self.inner.choose(f, rng, weights=weights, graph=loc.graph, vertex=loc.vertex)
        probs = np.zeros(len(candidates))
        for i in rows:
            probs[i] = probs5[candidates[i].action]
        return next(i for i in rows if candidates[i].action == action), probs
