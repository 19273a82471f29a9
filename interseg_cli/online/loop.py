"""The online loop (paper Sections V, VI-A): one class for the live robot and for replay.

Per step: take the top graph of the priority queue, its max-degree vertex and the features there;
choose a primitive (Gibbs policy, seeded); get it executed (robot) or take the recorded one
(replay); track through the frames, observe, match and update the graphs; pop rigid graphs as
object hypotheses; reward from the change of the acted graph's spectral norm; feature-gradient
update of the executed primitive's weights. Perception, the action source and the logging are
injected, so the loop itself is pure bookkeeping and tests can drive it with small fakes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from interseg_cli.io.types import PRIMITIVES, ActionEvent, Observation
from interseg_cli.online.candidates import Candidate, primitive_marginals, queue_locations
from interseg_cli.online.choosers import Chooser
from interseg_cli.online.config import ActionSpace, OnlineConfig
from interseg_cli.online.feature_gradient import FeatureGradient
from interseg_cli.online.queue import GraphQueue, QueueEntry
from interseg_cli.online.reward import Reward, expected_reward, observed_reward
from interseg_cli.perception.types import PerceivedScene, SceneGraph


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


class PerceptionBackend(Protocol):
    """Perception as the loop uses it (the real one: :mod:`interseg_cli.online.backend`)."""

    def perceive(self, obs: Observation) -> PerceivedScene: ...

    def features(self, scene: PerceivedScene, graph: SceneGraph, vertex: int) -> np.ndarray: ...

    def associate(self, scene: PerceivedScene, keyed: dict[int, SceneGraph],
                  frames: list[Observation], after: Observation,
                  observed: PerceivedScene) -> Association: ...

    def candidates(self, scene: PerceivedScene, locations: list[tuple[int, Any]],
                   scene_queued: int, *, with_features: bool = True
                   ) -> tuple[list[Candidate], np.ndarray | None]: ...


Oracle = Any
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
    effects: list[Any] | None = None

    @property
    def primitive(self) -> str:
        return PRIMITIVES[self.action]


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

    def on_step(self, record: dict[str, Any], decision: Decision, outcome: Outcome,
                before: PerceivedScene, dynamic: dict[int, np.ndarray]) -> None:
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
    weights: Any
    initial_weights: Any
    hypotheses: int
    segmentation_before: dict[str, Any] | None = None


def subsample(frames: list[Observation], n: int) -> list[Observation]:
    """At most ``n`` of ``frames``, evenly spaced, keeping the last
    (:func:`~interseg_cli.robot.protocol.evenly_spaced`). ``n`` = 0 keeps none: flow goes
    straight to the new view."""
    from interseg_cli.robot.protocol import evenly_spaced

    return [frames[i] for i in evenly_spaced(len(frames), n)]


def weight_vector(weights: Any, action: int) -> np.ndarray:
    return np.asarray(weights.W[action], dtype=np.float64)


class OnlineLoop:
    """The loop. ``weights`` may be None for policies that do not use them (heuristic)."""

    def __init__(self, backend: PerceptionBackend, chooser: Chooser, weights: Any,
                 config: OnlineConfig, *, adapt: bool = True, seed: int = 0,
                 observers: list[LoopObserver] | None = None,
                 evaluate: Any = None, oracle: Oracle = None) -> None:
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
        dim = int(np.asarray(weights.W).shape[1]) if weights is not None else 0
        self.fg = FeatureGradient(len(PRIMITIVES), dim, alpha=config.alpha, ridge=config.ridge,
                                  sigma=config.explore_sigma, buffer_size=config.buffer_size)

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
    def _decide_candidate(self, step: int, scene: PerceivedScene, obs: Observation) -> Decision:
        """Score every (location, primitive) candidate of the scene and choose one."""
        cfg = self.config
        locations = queue_locations(self.queue, cfg.locations_per_graph)
        need = self.chooser.needs_features or self.adapt or self.oracle is not None
        cands, phi = self.backend.candidates(scene, locations, len(self.queue), with_features=need)
        # a (graph, primitive) that changed nothing is not offered again until the scene changes
        cands = [replace(c, reachable=False, reason="tried without effect")
                 if (c.key, c.action) in self._no_effect else c for c in cands]
        t0 = time.perf_counter()
        effects = self.oracle(obs, cands) if self.oracle is not None else None
        self._oracle_ms = (time.perf_counter() - t0) * 1e3
        index, probs = self.chooser.choose_candidate(phi, cands, self.rng, weights=self.weights,
                                                     effects=effects)
        chosen = cands[index]
        graph, vpos = chosen.location.graph, chosen.location.vertex
        vertex = graph.vertices[vpos]
        gindex = next((i for i, g in enumerate(scene.graphs) if g is graph), 0)
        return Decision(step, chosen.key, vpos, int(vertex.id), chosen.action,
                        primitive_marginals(cands, probs),
                        np.asarray(vertex.centroid, dtype=np.float64).copy(),
                        None if phi is None else phi[index], gindex, np.asarray(vertex.pixels),
                        candidates=cands, candidate_features=phi, candidate_probabilities=probs,
                        chosen=index, effects=effects)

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

    def _decide(self, step: int, scene: PerceivedScene, entry: QueueEntry,
                obs: Observation | None = None) -> Decision:
        if self.config.action_space is ActionSpace.CANDIDATES:
            assert obs is not None
            return self._decide_candidate(step, scene, obs)
        graph = entry.graph
        vpos = graph.max_degree_vertex()
        feats = None
        if self.chooser.needs_features or self.adapt:
            feats = np.asarray(self.backend.features(scene, graph, vpos), dtype=np.float64)
        action, probs = self.chooser.choose(feats, self.rng, weights=self.weights, graph=graph,
                                            vertex=vpos)
        vertex = graph.vertices[vpos]
        index = next((i for i, g in enumerate(scene.graphs) if g is graph), 0)
        return Decision(step, entry.key, vpos, int(vertex.id), action, probs,
                        np.asarray(vertex.centroid, dtype=np.float64).copy(), feats, index,
                        np.asarray(vertex.pixels))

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
                new = self.queue.push(g, key=key if i == 0 else None,
                                      parent=-1 if i == 0 else key,
                                      actions=entry.actions if i == 0 else 0)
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

    def _reward(self, decision: Decision, executed: int, dw: np.ndarray, norm_before: float,
                norm_after: float) -> Reward:
        """Observed reward under the perturbed weights of the executed primitive, with the
        expected reward of the current weights as the baseline of the return difference."""
        cfg = self.config
        if self.weights is None or decision.features is None:
            expected = baseline = 0.0
        else:
            w = weight_vector(self.weights, executed)
            perturbed = self.weights.with_row(executed, w + dw).scores(decision.features)[executed]
            current = self.weights.scores(decision.features)[executed]
            expected = expected_reward(perturbed, cfg.expected)
            baseline = expected_reward(current, cfg.expected)
        return observed_reward(expected, norm_before, norm_after, reading=cfg.reward,
                               beta=cfg.beta, eps=cfg.eps, baseline=baseline)

    def _update_weights(self, executed: int, dw: np.ndarray, reward: Reward) -> float:
        """Feature-gradient step on the executed primitive's weights; returns ||delta w||."""
        dj = reward.return_difference
        if not self.adapt or dj is None:
            return 0.0
        self.fg.record(executed, dw, dj)
        w_old = weight_vector(self.weights, executed)
        w_new = self.fg.step(executed, w_old)
        self.weights = self.weights.with_row(executed, w_new)
        return float(np.linalg.norm(w_new - w_old))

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
            decision = self._decide(step, scene, entry, obs)
            dw = self.fg.perturbation(self.rng) if self.weights is not None else np.zeros(0)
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
            observed = self.backend.perceive(outcome.after)
            timings["perceive"] = (time.perf_counter() - t) * 1e3
            t = time.perf_counter()
            keyed = self._plausible(observed)
            track_frames = subsample(outcome.frames, cfg.max_track_frames)
            assoc = self.backend.associate(scene, keyed, track_frames, outcome.after, observed)
            assoc.stats = {**assoc.stats, "plausible_graphs": len(keyed),
                           "known_graphs": len(self.queue.all_entries())}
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
            if entry.key in assoc.changed:
                unchanged = len(children) == 1 and not assoc.changed[entry.key]
            else:
                unchanged = (len(children) == 1 and abs(norm_after - norm_before) < cfg.eps
                             and len(children[0].graph.edges) == n_edges)
            if cfg.action_space is ActionSpace.CANDIDATES:
                if len(children) != 1 or any(assoc.changed.values()):
                    self._no_effect.clear()  # the scene changed: everything may work again
                if unchanged or not outcome.success:
                    self._no_effect.add((entry.key, executed))
            if outcome.success:
                dwn = self._update_weights(executed, dw, reward)
                if children:  # the first child carries the acted graph's key
                    self.queue.after_action(children[0].key, executed, unchanged,
                                            cfg.rigid_primitives)
            else:
                dwn = 0.0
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
            quiet = quiet + 1 if (abs(reward.delta) < cfg.eps and dwn < cfg.weight_tol) else 0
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
                "weight_change": dwn,
                "weight_norms": ([float(np.linalg.norm(r)) for r in np.asarray(self.weights.W)]
                                 if self.weights is not None else []),
                "timings_ms": {k: round(v, 3) for k, v in timings.items()},
                "colour_source": (getattr(self.backend, "last_colour_source", None)
                                  if decision.features is not None else None),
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
        return LoopResult(steps, stopped, scene, first_scene, first_obs, obs, self.weights,
                          self.initial_weights, len(self.queue.hypotheses), seg0)
