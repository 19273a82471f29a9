"""The online loop (paper Sections V, VI-A): one class for the live robot and for replay.

Per step: take the top graph of the priority queue, its max-degree vertex and the features there;
choose a primitive (Gibbs policy, seeded); get it executed (robot) or take the recorded one
(replay); track through the frames, observe, match and update the graphs; pop rigid graphs as
object hypotheses; rewards from the change of the acted graph (spectral norm, progress readings);
the online update of the weights by the configured estimator (:mod:`interseg_cli.online.estimator`;
the policy may act with perturbed weights). Perception, the action source, the logging and the
estimator (a session carries it across episodes) are injected, so the loop itself is pure
bookkeeping and tests can drive it with small fakes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from interseg_cli.features.action import Location
from interseg_cli.io.types import PRIMITIVES, ActionEvent, Observation
from interseg_cli.online.candidates import (
    Candidate,
    primitive_marginals,
    queue_locations,
)
from interseg_cli.online.choosers import Chooser
from interseg_cli.online.config import ActionSpace, OnlineConfig
from interseg_cli.online.estimator import (
    Estimator,
    StepData,
    augmented,
    cosine,
    expected_label_direction,
    label_direction,
)
from interseg_cli.online.progress import cluster_count, progress_readings
from interseg_cli.online.queue import GraphQueue, QueueEntry
from interseg_cli.online.reward import Reward, expected_reward, observed_reward
from interseg_cli.perception.types import PerceivedScene, SceneGraph

if TYPE_CHECKING:
    from interseg_cli.learning.weights import Weights
    from interseg_cli.robot.counterfactual import Effect


@dataclass
class Association:
    """Result of following the scene through one action.

    ``children``: the updated graphs of the new view, each with the key of the queue graph it
    descends from (-1: appeared). Several children of one key = the graph split; a key without
    children = its object left the view. ``stats``: tracking / matching statistics for the log.
    ``changed`` / ``norm_after`` (optional, per old key): whether the graph lost an edge and the
    spectral norm of its adjacency after the action on its own vertex set; when absent the loop
    compares the children's structure with the old graph instead.
    """

    children: list[tuple[int, SceneGraph]]
    stats: dict[str, Any] = field(default_factory=dict)
    changed: dict[int, bool] = field(default_factory=dict)  # per old key: lost an edge
    norm_after: dict[int, float] = field(default_factory=dict)  # per old key: ||A_t+1||
    dynamic: dict[int, np.ndarray] = field(default_factory=dict)  # per old key: (E,) bool
    displacement: dict[int, np.ndarray] = field(default_factory=dict)  # per old key: (V, 2) px
    # per old key: (V,) index of the observed graph (Euclidean cluster) each vertex matched, -1
    observed_cluster: dict[int, np.ndarray] = field(default_factory=dict)


class PerceptionBackend(Protocol):
    """Perception as the loop uses it (the real one: :mod:`interseg_cli.online.backend`)."""

    def perceive(self, obs: Observation) -> PerceivedScene: ...

    def features(self, scene: PerceivedScene, graph: SceneGraph, vertex: int) -> np.ndarray: ...

    def associate(
        self,
        scene: PerceivedScene,
        keyed: dict[int, SceneGraph],
        frames: list[Observation],
        after: Observation,
        observed: PerceivedScene,
    ) -> Association: ...

    def candidates(
        self,
        scene: PerceivedScene,
        locations: list[tuple[int, Location]],
        scene_queued: int,
        *,
        with_features: bool = True,
    ) -> tuple[list[Candidate], np.ndarray | None]: ...


Oracle = Callable[[Observation, list[Candidate]], "list[Effect]"]
"""callable(observation, candidates) -> list of effects (``.label`` 0/1), e.g. the simulator's
counterfactual labeller: what each candidate would do, tried on a copy of the physics."""


@dataclass
class Decision:
    """What the policy chose at one step (before execution)."""

    step: int
    graph_key: int
    vertex: int  # position in the graph
    vertex_id: int  # superpixel id
    action: int  # index into PRIMITIVES
    probabilities: np.ndarray  # (5,)
    target: np.ndarray  # (3,) base frame
    features: np.ndarray | None  # (D,)
    graph_index: int = 0  # position of the graph in the scene's ``graphs`` (for drawing)
    pixels: np.ndarray | None = None  # (M,) flat pixel indices of the chosen vertex
    # candidate action space only: every candidate, its features, the policy's distribution over
    # them, the chosen one's index, and (with an oracle) the candidates' simulated effects
    candidates: list[Candidate] | None = None
    candidate_features: np.ndarray | None = None
    candidate_probabilities: np.ndarray | None = None
    chosen: int = -1
    effects: list[Effect] | None = None

    @property
    def primitive(self) -> str:
        return PRIMITIVES[self.action]


def decision_at(
    step: int,
    scene: PerceivedScene,
    key: int,
    graph: SceneGraph,
    vpos: int,
    action: int,
    probabilities: np.ndarray,
    features: np.ndarray | None,
    *,
    candidates: list[Candidate] | None = None,
    candidate_features: np.ndarray | None = None,
    candidate_probabilities: np.ndarray | None = None,
    chosen: int = -1,
    effects: list[Effect] | None = None,
) -> Decision:
    """The Decision to run ``action`` at vertex position ``vpos`` of ``graph`` (queue key
    ``key``): target the vertex centroid, its pixels, the graph's position in ``scene.graphs``
    (0 when it is not there)."""
    vertex = graph.vertices[vpos]
    return Decision(
        step,
        key,
        vpos,
        int(vertex.id),
        action,
        probabilities,
        np.asarray(vertex.centroid, dtype=np.float64).copy(),
        features,
        next((i for i, g in enumerate(scene.graphs) if g is graph), 0),
        np.asarray(vertex.pixels),
        candidates=candidates,
        candidate_features=candidate_features,
        candidate_probabilities=candidate_probabilities,
        chosen=chosen,
        effects=effects,
    )


@dataclass
class Outcome:
    """What happened: the executed primitive (replay: the recorded one), tracking frames
    (strictly during the motion) and the settled view after it."""

    action: int
    success: bool
    frames: list[Observation]
    after: Observation
    event: ActionEvent | None = None


class ActionSource(Protocol):
    """Live robot (choose then execute) or recording (take the recorded action)."""

    def initial(self) -> Observation: ...

    def has_next(self, step: int) -> bool: ...

    def act(self, decision: Decision) -> Outcome: ...


class LoopObserver(Protocol):
    """Receives everything the loop does (Rerun logging, progress output)."""

    def on_view(self, step: int, obs: Observation, scene: PerceivedScene) -> None: ...

    def on_step(
        self,
        record: dict[str, Any],
        decision: Decision,
        outcome: Outcome,
        before: PerceivedScene,
        dynamic: dict[int, np.ndarray],
    ) -> None:
        """``before``: the view the decision was made on; ``dynamic``: per graph index of
        ``before.graphs``, (E,) bool, the edges the action broke."""
        ...


class SourceStopped(Exception):
    """Raised by a source's ``act`` when the episode must end there (e.g. the robot did not
    answer): the loop stops with ``stopped_because`` = ``reason``."""

    def __init__(self, reason: str, message: str = "") -> None:
        super().__init__(message or reason)
        self.reason = reason


@dataclass
class LoopResult:
    steps: list[dict[str, Any]]
    stopped_because: str
    scene: PerceivedScene  # last view, graphs = the current (updated) graphs
    first_scene: PerceivedScene
    first_observation: Observation
    last_observation: Observation
    weights: Weights | None
    initial_weights: Weights | None
    hypotheses: int
    segmentation_before: dict[str, Any] | None = None


def subsample(frames: list[Observation], n: int) -> list[Observation]:
    """At most ``n`` of ``frames``, evenly spaced, keeping the last
    (:func:`~interseg_cli.robot.protocol.evenly_spaced`). ``n`` = 0 keeps none: flow goes
    straight to the new view."""
    from interseg_cli.robot.protocol import evenly_spaced

    return [frames[i] for i in evenly_spaced(len(frames), n)]


def weight_vector(weights: Weights, action: int) -> np.ndarray:
    return np.asarray(weights.W[action], dtype=np.float64)


def make_estimator(config: OnlineConfig, n_actions: int, dim: int) -> Estimator:
    """The estimator of ``config`` (fresh buffers and baseline: one episode, or a session's
    start)."""
    return Estimator(
        config.estimator.value,
        n_actions,
        dim,
        alpha=config.alpha,
        ridge=config.ridge,
        sigma=config.explore_sigma,
        buffer_size=config.buffer_size,
        baseline_rate=config.baseline_rate,
        temperature=config.temperature,
        bias_feature=config.bias_feature,
        critic_ridge=config.critic_ridge,
        critic_gain=config.critic_gain,
        critic_rows=config.critic_rows,
    )


class OnlineLoop:
    """The loop. ``weights`` may be None for policies that do not use them (heuristic).
    ``estimator``: the online update's state (buffers, baseline); pass the previous episode's
    to carry it across episodes, else a fresh one from ``config``. ``reference_weights``: the
    weights the diagnostics compare the decisions with (default: ``weights``, e.g. the offline
    ones of a session)."""

    def __init__(
        self,
        backend: PerceptionBackend,
        chooser: Chooser,
        weights: Weights | None,
        config: OnlineConfig,
        *,
        adapt: bool = True,
        seed: int = 0,
        observers: list[LoopObserver] | None = None,
        evaluate: Callable[[PerceivedScene, Observation], dict[str, Any] | None] | None = None,
        oracle: Oracle | None = None,
        estimator: Estimator | None = None,
        reference_weights: Weights | None = None,
    ) -> None:
        self.backend = backend
        self.chooser = chooser
        self.weights = weights
        self.initial_weights = weights
        self.config = config
        self.adapt = adapt and weights is not None
        self.rng = np.random.default_rng(seed)
        self.observers = observers or []
        self.evaluate = evaluate  # callable(scene, obs) -> dict, segmentation over time
        self.oracle = oracle
        self._oracle_ms = 0.0
        self._no_effect: set[tuple[int, int]] = set()  # (graph key, primitive) without effect
        self.queue = GraphQueue(config.priority)
        self.reference_weights = reference_weights if reference_weights is not None else weights
        dim = int(np.asarray(weights.W).shape[1]) if weights is not None else 0
        self.estimator = estimator or make_estimator(config, len(PRIMITIVES), dim)

    # -- the scene as the loop knows it ------------------------------------------------------
    def _current(self, scene: PerceivedScene) -> PerceivedScene:
        """``scene`` with its graphs replaced by the loop's updated graphs (queue + hypotheses)."""
        return replace(scene, graphs=[e.graph for e in self.queue.all_entries()])

    def _plausible(self, observed: PerceivedScene) -> dict[int, SceneGraph]:
        """The known graphs (queue + hypotheses) with a vertex within ``gate_m`` plus the push
        distance of an observed vertex: only these are tracked and matched with the new view;
        the others left the view (grasped away, fallen) and are forgotten."""
        pts = [np.asarray(v.centroid, dtype=np.float64) for g in observed.graphs for v in g.vertices]
        gate = self.config.gate_m + self.config.push_distance
        keys = set(self.queue.plausible(np.array(pts).reshape(-1, 3), gate))
        return {e.key: e.graph for e in self.queue.all_entries() if e.key in keys}

    def _seed_queue(self, scene: PerceivedScene) -> None:
        for g in scene.graphs:
            if g.vertices:
                self.queue.push(g)

    # -- one step ----------------------------------------------------------------------------
    def _decide_candidate(
        self, step: int, scene: PerceivedScene, obs: Observation, weights: Weights | None
    ) -> Decision:
        """Score every (location, primitive) candidate of the scene and choose one."""
        cfg = self.config
        locations = queue_locations(self.queue, cfg.locations_per_graph)
        need = self.chooser.needs_features or self.adapt or self.oracle is not None
        cands, phi = self.backend.candidates(scene, locations, len(self.queue), with_features=need)
        # a (graph, primitive) that changed nothing is not offered again until the scene changes
        cands = [
            replace(c, reachable=False, reason="tried without effect")
            if (c.key, c.action) in self._no_effect
            else c
            for c in cands
        ]
        t0 = time.perf_counter()
        effects = self.oracle(obs, cands) if self.oracle is not None else None
        self._oracle_ms = (time.perf_counter() - t0) * 1e3
        index, probs = self.chooser.choose_candidate(phi, cands, self.rng, weights=weights, effects=effects)
        chosen = cands[index]
        return decision_at(
            step,
            scene,
            chosen.key,
            chosen.location.graph,
            chosen.location.vertex,
            chosen.action,
            primitive_marginals(cands, probs),
            None if phi is None else phi[index],
            candidates=cands,
            candidate_features=phi,
            candidate_probabilities=probs,
            chosen=index,
            effects=effects,
        )

    def _acted_key(self, decision: Decision, outcome: Outcome) -> int:
        """Queue key of the graph the executed action was at: the decision's, or (replay of
        another policy's choice) the candidate location nearest the recorded target."""
        if decision.candidates is None or outcome.event is None:
            return decision.graph_key
        done = np.asarray(outcome.event.target, dtype=np.float64)
        if np.linalg.norm(done - decision.target) <= 1e-6:
            return decision.graph_key
        dist = [float(np.linalg.norm(c.target - done)) for c in decision.candidates]
        return decision.candidates[int(np.argmin(dist))].key

    def _decide(
        self,
        step: int,
        scene: PerceivedScene,
        entry: QueueEntry,
        weights: Weights | None,
        obs: Observation | None = None,
    ) -> Decision:
        """Choose with ``weights`` (the estimator's acting weights)."""
        if self.config.action_space is ActionSpace.CANDIDATES:
            assert obs is not None
            return self._decide_candidate(step, scene, obs, weights)
        graph = entry.graph
        vpos = graph.max_degree_vertex()
        feats = None
        if self.chooser.needs_features or self.adapt:
            feats = np.asarray(self.backend.features(scene, graph, vpos), dtype=np.float64)
        action, probs = self.chooser.choose(feats, self.rng, weights=weights, graph=graph, vertex=vpos)
        return decision_at(step, scene, entry.key, graph, vpos, action, probs, feats)

    def _apply_children(self, assoc: Association, acted: int) -> list[QueueEntry]:
        """Replace the queue's graphs (and hypotheses) by their children in the new view;
        returns the acted graph's children."""
        by_parent: dict[int, list[SceneGraph]] = {}
        for parent, g in assoc.children:
            by_parent.setdefault(parent, []).append(g)
        old = {e.key: e for e in self.queue.all_entries()}
        acted_children: list[QueueEntry] = []
        for key, entry in old.items():
            kids = [g for g in by_parent.get(key, []) if g.vertices]
            was_queued = self.queue.in_queue(key)
            self.queue.discard(key)
            for i, g in enumerate(kids):
                # the first child keeps the lineage key; the others are new graphs split off it
                new = self.queue.push(
                    g,
                    key=key if i == 0 else None,
                    parent=-1 if i == 0 else key,
                    actions=entry.actions if i == 0 else 0,
                )
                if not was_queued and self.queue.in_queue(new.key) and key != acted:
                    # a popped hypothesis stays popped unless it was split by the action
                    if len(kids) == 1:
                        self.queue.pop_rigid(new.key)
                if key == acted:
                    acted_children.append(new)
        for g in by_parent.get(-1, []):
            if g.vertices:
                self.queue.push(g)
        return acted_children

    def _reward(
        self, decision: Decision, executed: int, dw: np.ndarray | None, norm_before: float, norm_after: float
    ) -> Reward:
        """The paper's observed reward under the perturbed weights of the executed primitive
        (``dw`` None: unperturbed), with the expected reward of the current weights as the
        baseline of the return difference."""
        cfg = self.config
        if dw is None and self.weights is not None:
            dw = np.zeros(int(np.asarray(self.weights.W).shape[1]))
        if self.weights is None or decision.features is None or dw is None:
            expected = baseline = 0.0
        else:
            w = weight_vector(self.weights, executed)
            perturbed = self.weights.with_row(executed, w + dw).scores(decision.features)[executed]
            current = self.weights.scores(decision.features)[executed]
            expected = expected_reward(perturbed, cfg.expected)
            baseline = expected_reward(current, cfg.expected)
        return observed_reward(
            expected,
            norm_before,
            norm_after,
            reading=cfg.reward,
            beta=cfg.beta,
            eps=cfg.eps,
            baseline=baseline,
        )

    def _executed_candidate(self, decision: Decision, executed: int) -> int:
        """Index of the executed candidate: the chosen one, or (replay of another choice) the
        candidate of the executed primitive nearest the chosen target; -1 when none."""
        cands = decision.candidates
        assert cands is not None
        if executed == decision.action:
            return decision.chosen
        same = [i for i, c in enumerate(cands) if c.action == executed]
        if not same:
            return -1
        return min(same, key=lambda i: float(np.linalg.norm(cands[i].target - decision.target)))

    def _policy_inputs(
        self, decision: Decision, executed: int
    ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray | None] | None:
        """(augmented features, probabilities, executed index, weight row per candidate) of
        the distribution the action was drawn from, in either action space; None when the
        features (or the weights) are missing."""
        cfg = self.config
        if self.weights is None:
            return None
        if decision.candidates is not None:
            if decision.candidate_features is None or decision.candidate_probabilities is None:
                return None
            k = self._executed_candidate(decision, executed)
            if k < 0:
                return None
            z = augmented(self.weights, decision.candidate_features, cfg.bias_feature)
            rows = np.array([c.action for c in decision.candidates], dtype=np.int64)
            return z, np.asarray(decision.candidate_probabilities, dtype=np.float64), k, rows
        if decision.features is None:
            return None
        return (
            augmented(self.weights, decision.features, cfg.bias_feature),
            decision.probabilities,
            executed,
            None,
        )

    def _update_weights(
        self, decision: Decision, executed: int, reward: Reward, readings: dict[str, float], label: int | None
    ) -> dict[str, Any]:
        """The estimator's step on the weights; returns the log entry (``delta_norm`` = the
        change of ``[W | b]``, ``label_cosine``: cosine of that change with the direction that
        raises the true label: the expected counterfactual label over the candidates when the
        decision carries them, else the executed action's ground-truth label)."""
        if not self.adapt:
            return {"delta_norm": 0.0}
        inputs = self._policy_inputs(decision, executed)
        if inputs is None:
            return {"delta_norm": 0.0}
        cfg = self.config
        z, probs, k, rows = inputs
        data = StepData(
            z=z,
            probabilities=probs,
            executed=k,
            row=executed,
            observed_return=cfg.beta * readings[cfg.return_reading],
            paper_difference=reward.return_difference,
            rows=rows,
        )
        assert self.weights is not None  # _policy_inputs gave inputs
        up = self.estimator.update(self.weights, data)
        self.weights = up.weights
        info = {**up.info, "delta_norm": float(np.linalg.norm(up.delta))}
        n_actions = len(PRIMITIVES)
        if decision.effects is not None and rows is not None:
            labels = np.array([int(e.label) for e in decision.effects], dtype=np.float64)
            d = expected_label_direction(z, probs, labels, cfg.temperature, rows=rows, n_actions=n_actions)
            info["label_cosine"] = cosine(up.delta, d)
            info["label_source"] = "counterfactual"
        elif label is not None and label >= 0:
            d = label_direction(z, probs, k, label, cfg.temperature, rows=rows, n_actions=n_actions)
            info["label_cosine"] = cosine(up.delta, d)
            info["label_source"] = "executed"
        return info

    def _reference_choice(
        self, decision: Decision, state: Mapping[str, Any], graph: SceneGraph
    ) -> tuple[bool, float]:
        """(would the reference weights have chosen another action with the same random draw,
        total variation between the two policies at this state)."""
        rng = np.random.Generator(type(self.rng.bit_generator)())
        rng.bit_generator.state = state
        if decision.candidates is not None:
            index, probs = self.chooser.choose_candidate(
                decision.candidate_features,
                decision.candidates,
                rng,
                weights=self.reference_weights,
                effects=decision.effects,
            )
            acting = np.asarray(decision.candidate_probabilities)
            tv = 0.5 * float(np.abs(np.asarray(probs) - acting).sum())
            return index != decision.chosen, tv
        action, probs = self.chooser.choose(
            decision.features, rng, weights=self.reference_weights, graph=graph, vertex=decision.vertex
        )
        tv = 0.5 * float(np.abs(np.asarray(probs) - decision.probabilities).sum())
        return action != decision.action, tv

    # -- the episode -------------------------------------------------------------------------
    def run(self, source: ActionSource) -> LoopResult:
        """Run one episode from ``source``'s first view until a stopping rule holds.

        BLAS and OpenCV are limited to ``config.blas_threads`` threads meanwhile: the loop's
        linear algebra is many small products (point transforms, 112-d solves) and its optical
        flow runs on crops of a half-resolution image, which threads only slow down when the
        machine's cores are busy (a study runs one episode per core): measured 0.24 s -> 5 ms per
        640x480 point transform and 83 -> 69 ms per Farneback flow on a loaded 2-core machine.
        """
        if self.config.blas_threads <= 0:
            return self._run(source)
        import cv2
        from threadpoolctl import threadpool_limits

        cv_threads = cv2.getNumThreads()
        cv2.setNumThreads(self.config.blas_threads)
        try:
            with threadpool_limits(limits=self.config.blas_threads, user_api="blas"):
                return self._run(source)
        finally:
            cv2.setNumThreads(cv_threads)

    def _run(self, source: ActionSource) -> LoopResult:
        cfg = self.config
        first_obs = source.initial()
        scene = self.backend.perceive(first_obs)
        first_scene = scene
        clusters = cluster_count(scene.cluster_labels)
        self._seed_queue(scene)
        scene = self._current(scene)
        for ob in self.observers:
            ob.on_view(0, first_obs, scene)
        seg0 = self.evaluate(scene, first_obs) if self.evaluate else None
        steps: list[dict[str, Any]] = []
        quiet = 0
        obs = first_obs
        stopped = "max_actions"
        step = 0
        while True:
            if not self.queue:
                stopped = "queue_empty"
                break
            if step >= cfg.max_actions:
                stopped = "max_actions"
                break
            if not source.has_next(step):
                stopped = getattr(source, "stop_reason", None) or "recording_ended"
                break
            timings: dict[str, float] = {}
            t = time.perf_counter()
            queue_before = self.queue.snapshot()
            hyp_before = set(self.queue.hypotheses)
            keys_before = [e.key for e in self.queue.all_entries()]  # = scene.graphs order
            queued_before = {e["key"] for e in queue_before}
            entry = self.queue.top()
            assert entry is not None
            acting = self.estimator.acting_weights(self.weights, self.rng) if self.adapt else self.weights
            rng_state = self.rng.bit_generator.state
            decision = self._decide(step, scene, entry, acting, obs)
            dw = self.estimator.after_decision(self.rng) if self.adapt else None
            timings["choose"] = (time.perf_counter() - t) * 1e3
            if decision.effects is not None:  # the oracle's simulation is not the policy's cost
                timings["choose"] -= self._oracle_ms
                timings["counterfactual"] = self._oracle_ms
            try:
                outcome = source.act(decision)
            except SourceStopped as stop:
                stopped = stop.reason
                break
            acted = self.queue.get(self._acted_key(decision, outcome))
            entry = acted if acted is not None else entry
            t = time.perf_counter()
            track_frames = subsample(outcome.frames, cfg.max_track_frames)
            # tracking does not need the new view's perception: a backend that can (and is set
            # to) starts it now on every known graph; association takes it when they are the
            # plausible ones
            prefetch = getattr(self.backend, "prefetch_tracking", None)
            pending = (
                prefetch(
                    scene, {e.key: e.graph for e in self.queue.all_entries()}, track_frames, outcome.after
                )
                if prefetch is not None
                else None
            )
            try:
                observed = self.backend.perceive(outcome.after)
                timings["perceive"] = (time.perf_counter() - t) * 1e3
                t = time.perf_counter()
                keyed = self._plausible(observed)
                extra = {"prefetched": pending} if pending is not None else {}
                assoc = self.backend.associate(scene, keyed, track_frames, outcome.after, observed, **extra)
            finally:
                if pending is not None:
                    pending.close()
            assoc.stats = {
                **assoc.stats,
                "plausible_graphs": len(keyed),
                "known_graphs": len(self.queue.all_entries()),
            }
            norm_before = entry.graph.spectral_norm()
            n_edges = len(entry.graph.edges)
            entry.actions += 1
            acted_actions = entry.actions
            children = self._apply_children(assoc, entry.key)
            if entry.key in assoc.norm_after:
                norm_after = assoc.norm_after[entry.key]
            else:  # the block-diagonal union of the children: its norm is their max
                norm_after = max((c.graph.spectral_norm() for c in children), default=0.0)
            timings["associate"] = (time.perf_counter() - t) * 1e3
            t = time.perf_counter()
            executed = outcome.action
            reward = self._reward(decision, executed, dw, norm_before, norm_after)
            separated = sum(1 for c in children if not self.queue.in_queue(c.key))
            clusters_after = cluster_count(observed.cluster_labels)
            readings = progress_readings(
                entry.graph,
                decision.vertex,
                norm_before=norm_before,
                norm_after=norm_after,
                dynamic=assoc.dynamic.get(entry.key),
                children=len(children),
                separated=separated,
                displacement=assoc.displacement.get(entry.key),
                child_vertices=sum(len(c.graph.vertices) for c in children),
                observed_cluster=assoc.observed_cluster.get(entry.key),
                motion_scale_px=cfg.motion_scale_px,
                eps=cfg.eps,
                clusters_before=clusters,
                clusters_after=clusters_after,
            )
            clusters = clusters_after
            label = int(outcome.event.label) if outcome.event is not None else None
            diag: dict[str, Any] = {}
            has_features = decision.features is not None or decision.candidate_features is not None
            if self.adapt and has_features:
                changed_choice, tv = self._reference_choice(decision, rng_state, entry.graph)
                diag = {"decision_changed": changed_choice, "policy_tv": tv}
            if entry.key in assoc.changed:
                unchanged = len(children) == 1 and not assoc.changed[entry.key]
            else:
                unchanged = (
                    len(children) == 1
                    and abs(norm_after - norm_before) < cfg.eps
                    and len(children[0].graph.edges) == n_edges
                )
            if cfg.action_space is ActionSpace.CANDIDATES:
                if len(children) != 1 or any(assoc.changed.values()):
                    self._no_effect.clear()  # the scene changed: everything may work again
                if unchanged or not outcome.success:
                    self._no_effect.add((entry.key, executed))
            if outcome.success:
                update = self._update_weights(decision, executed, reward, readings, label)
                if children:  # the first child carries the acted graph's key
                    self.queue.after_action(children[0].key, executed, unchanged, cfg.rigid_primitives)
            else:
                update = {"delta_norm": 0.0}
            dwn = float(update["delta_norm"])
            for c in children:  # a graph that resists every attempt is an object hypothesis too
                c.actions = acted_actions if c.key == entry.key else c.actions
                if self.queue.in_queue(c.key) and c.actions >= cfg.max_actions_per_graph:
                    self.queue.pop_rigid(c.key)
            # popped: queue graphs that became object hypotheses (rigid under the action,
            # resisting, or left with one vertex); new parts that appeared as hypotheses are
            # counted apart
            new_hyp = set(self.queue.hypotheses) - hyp_before
            popped = sorted(new_hyp & queued_before)
            timings["update"] = (time.perf_counter() - t) * 1e3
            scene_before = scene
            scene = self._current(observed)
            obs = outcome.after
            # the stop rule watches the scene only: consecutive actions that changed no graph
            quiet = quiet + 1 if abs(reward.delta) < cfg.eps else 0
            record: dict[str, Any] = {
                "step": step,
                "queue": queue_before,
                "graph": decision.graph_key,
                "cluster": int(entry.graph.cluster),
                "vertex": decision.vertex,
                "vertex_id": decision.vertex_id,
                "target": [float(x) for x in decision.target],
                "probabilities": [float(p) for p in decision.probabilities],
                "chosen": decision.primitive,
                "executed": PRIMITIVES[executed],
                "agree": executed == decision.action,
                "success": bool(outcome.success),
                "association": assoc.stats,
                "children": [c.key for c in children],
                "popped": popped,
                "new_hypotheses": len(new_hyp) - len(popped),
                "queue_after": len(self.queue),
                "hypotheses": len(self.queue.hypotheses),
                "reward": reward.as_dict(),
                "readings": readings,
                "weight_change": dwn,
                "update": update,
                "diagnostics": diag,
                "weight_norms": (
                    [float(np.linalg.norm(r)) for r in np.asarray(self.weights.W)]
                    if self.weights is not None
                    else []
                ),
                "timings_ms": {k: round(v, 3) for k, v in timings.items()},
                "colour_source": (
                    getattr(self.backend, "last_colour_source", None)
                    if decision.features is not None
                    else None
                ),
            }
            if decision.candidates is not None:
                record["candidates"] = {
                    "count": len(decision.candidates),
                    "reachable": int(sum(c.reachable for c in decision.candidates)),
                    "locations": len({id(c.location) for c in decision.candidates}),
                    "chosen": decision.chosen,
                    "chosen_queued": bool(decision.candidates[decision.chosen].location.queued),
                }
                if decision.effects is not None:
                    record["candidates"]["chosen_label"] = int(decision.effects[decision.chosen].label)
                    record["candidates"]["good"] = int(sum(e.label for e in decision.effects))
            if outcome.event is not None:
                record["recorded_probabilities"] = [float(p) for p in outcome.event.probabilities]
            if self.evaluate:
                record["segmentation"] = self.evaluate(scene, obs)
            steps.append(record)
            dynamic = {i: assoc.dynamic[k] for i, k in enumerate(keys_before) if k in assoc.dynamic}
            for ob in self.observers:
                ob.on_step(record, decision, outcome, scene_before, dynamic)
                ob.on_view(step + 1, obs, scene)
            step += 1
            if quiet >= cfg.patience:
                stopped = "converged"
                break
        return LoopResult(
            steps,
            stopped,
            scene,
            first_scene,
            first_obs,
            obs,
            self.weights,
            self.initial_weights,
            len(self.queue.hypotheses),
            seg0,
        )
