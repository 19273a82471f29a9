"""The candidate action space on the toy world: locations, reachability filtering, the oracle
chooser, and record/replay parity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from online_fakes import (
    FakeBackend,
    FakeRobot,
    RecordingFake,
    make_world,
    object_of,
    pile_graph,
)

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.online.candidates import Candidate, eligible, queue_locations
from interseg_cli.online.choosers import MaxEntChooser, OracleChooser, RandomChooser
from interseg_cli.online.config import ActionSpace, OnlineConfig
from interseg_cli.online.loop import OnlineLoop
from interseg_cli.online.queue import GraphQueue
from interseg_cli.online.sources import RecordingSource, RobotSource

D = 6 + len(PRIMITIVES)
CFG = OnlineConfig(action_space=ActionSpace.CANDIDATES, max_actions=6, patience=10)


class CandidateBackend(FakeBackend):
    """The toy perception with candidates: grasp is unreachable everywhere (its approach is
    'blocked'); phi = the vertex features plus a one-hot of the primitive."""

    def candidates(self, scene, locations, scene_queued, *, with_features=True):
        cands, rows = [], []
        for key, loc in locations:
            base = self.features(scene, loc.graph, loc.vertex)
            for a, prim in enumerate(PRIMITIVES):
                ok = prim != "grasp"
                cands.append(Candidate(key, loc, a, ok, "" if ok else "approach blocked"))
                rows.append(np.concatenate([base, np.eye(len(PRIMITIVES))[a]]))
        return cands, np.array(rows) if with_features else None


@dataclass
class Weights:
    W: np.ndarray
    b: np.ndarray

    def standardize(self, f):
        return np.asarray(f, dtype=np.float64)

    def scores(self, f):
        return np.asarray(f) @ self.W.T + self.b

    def with_row(self, a, w):
        W = self.W.copy()
        W[a] = w
        return Weights(W, self.b.copy())


def weights(seed: int = 3) -> Weights:
    rng = np.random.default_rng(seed)
    return Weights(rng.normal(size=(len(PRIMITIVES), D)), np.zeros(len(PRIMITIVES)))


def test_locations_start_with_the_top_graphs_max_degree_vertex_and_include_hypotheses() -> None:
    world = make_world([[1, 2, 3], [4, 5], [6]])
    q = GraphQueue()
    graphs = [pile_graph(world, p, c) for c, p in enumerate(world.piles)]
    keys = [q.push(g).key for g in graphs]
    q.pop_rigid(keys[2])  # [6]: one object, an object hypothesis
    locs = queue_locations(q, 1)
    top = q.top()
    assert locs[0][0] == top.key and locs[0][1].vertex == top.graph.max_degree_vertex()
    assert [loc.queued for _, loc in locs] == [True, True, False]
    assert locs[2][0] == keys[2]
    assert len(queue_locations(q, 2)) == 6  # two vertices per graph


def test_eligible_is_the_reachable_candidates_or_all_when_none_is() -> None:
    world = make_world([[1, 2]])
    q = GraphQueue()
    q.push(pile_graph(world, world.piles[0], 0))
    ((key, loc),) = queue_locations(q, 1)
    some = [Candidate(key, loc, a, a != 0) for a in range(5)]
    assert eligible(some).tolist() == [1, 2, 3, 4]
    none = [Candidate(key, loc, a, False) for a in range(5)]
    assert eligible(none).tolist() == [0, 1, 2, 3, 4]


def _run(chooser, *, oracle=None, seed=4, piles=([1, 2, 3], [4, 5]), w=None):
    robot = FakeRobot(make_world([list(p) for p in piles]))
    loop = OnlineLoop(CandidateBackend(robot.states), chooser, w, CFG, adapt=False, seed=seed, oracle=oracle)
    return loop.run(RobotSource(robot, policy=chooser.name)), robot


def test_unreachable_candidates_are_never_chosen_and_every_graph_is_a_location() -> None:
    res, _ = _run(RandomChooser(), seed=9)
    assert res.steps
    assert all(s["executed"] != "grasp" for s in res.steps)
    first = res.steps[0]["candidates"]
    assert first["count"] == 5 * first["locations"] and first["locations"] == 2
    assert first["reachable"] == 4 * first["locations"]


@dataclass
class Effect:
    label: int


def test_oracle_chooser_takes_a_candidate_the_simulation_calls_good() -> None:
    seen = []

    def oracle(obs, candidates):  # good: pushing left in the pile of objects 4 and 5
        out = [
            Effect(
                int(
                    c.primitive == "push_left"
                    and object_of(c.location.graph.vertices[c.location.vertex].id) in (4, 5)
                )
            )
            for c in candidates
        ]
        seen.append(out)
        return out

    res, robot = _run(OracleChooser(), oracle=oracle)
    s0 = res.steps[0]
    assert s0["executed"] == "push_left" and s0["candidates"]["chosen_label"] == 1
    assert [4, 5] not in robot.states[-1].piles and len(seen) == len(res.steps)  # split


def test_record_replay_parity_in_the_candidate_space() -> None:
    robot = FakeRobot(make_world([[1, 2, 3], [4, 5]]))
    recorder = RecordingFake(robot)
    chooser = MaxEntChooser(1.0, "sample")
    live = OnlineLoop(CandidateBackend(robot.states), chooser, weights(), CFG, adapt=False, seed=11).run(
        RobotSource(recorder, policy="maxent", recorder=recorder)
    )
    assert len(live.steps) >= 3
    # the chosen locations are not all the top graph's max-degree vertex
    assert any(s["candidates"]["chosen"] >= 5 for s in live.steps)
    episode = recorder.episode()
    replay = OnlineLoop(CandidateBackend(robot.states), chooser, weights(), CFG, adapt=False, seed=11).run(
        RecordingSource(episode)
    )
    assert len(replay.steps) == len(live.steps)
    for r, lv, ev in zip(replay.steps, live.steps, episode.actions):
        assert r["chosen"] == ev.primitive == r["executed"]
        assert r["candidates"]["chosen"] == lv["candidates"]["chosen"]
        assert r["graph"] == lv["graph"] and r["target"] == lv["target"]
        np.testing.assert_allclose(r["probabilities"], ev.probabilities, atol=1e-12)


def test_a_candidate_that_changed_nothing_is_not_offered_again_until_the_scene_changes() -> None:
    blocked_some = False
    for seed in range(8):
        res, _ = _run(RandomChooser(), seed=seed, piles=([1, 2],))
        no_effect: set[tuple[int, str]] = set()
        for s in res.steps:
            assert (s["graph"], s["executed"]) not in no_effect
            if s["children"] != [s["graph"]]:
                no_effect.clear()  # the graph split: the scene changed
            else:
                no_effect.add((s["graph"], s["executed"]))
                blocked_some = True
    assert blocked_some


class CopyWeights(Weights):
    def copy(self) -> "CopyWeights":
        return CopyWeights(self.W.copy(), self.b.copy())


def test_online_update_in_the_candidate_space_uses_the_candidates_and_their_labels() -> None:
    """The natural estimator's score runs over every candidate (its rows by primitive), and with
    counterfactual effects the update's cosine is measured against the expected-label
    direction; pgpe acts with perturbed weights in this space too."""
    from interseg_cli.online.config import Estimator

    def oracle(obs, candidates):
        return [Effect(int(c.primitive == "push_left")) for c in candidates]

    w0 = CopyWeights(weights().W * 0.1, np.zeros(len(PRIMITIVES)))
    for kind in ("natural", "pgpe", "paper"):
        cfg = OnlineConfig(
            action_space=ActionSpace.CANDIDATES,
            max_actions=5,
            patience=10,
            estimator=Estimator(kind),
            return_reading="norm_drop",
            alpha=0.5,
        )
        robot = FakeRobot(make_world([[1, 2, 3, 4], [5, 6, 7]]))
        loop = OnlineLoop(
            CandidateBackend(robot.states),
            MaxEntChooser(mode="sample"),
            w0,
            cfg,
            adapt=True,
            seed=3,
            oracle=oracle,
        )
        res = loop.run(RobotSource(robot, policy="maxent"))
        ups = [s["update"] for s in res.steps if s["success"]]
        assert ups and all(u["estimator"] == kind for u in ups)
        assert not np.allclose(res.weights.W, w0.W), kind
        cos = [u["label_cosine"] for u in ups if u.get("label_cosine") is not None]
        assert cos and all(
            u.get("label_source") == "counterfactual" for u in ups if u.get("label_cosine") is not None
        )
        assert all(-1.0 <= c <= 1.0 for c in cos)
        assert all("decision_changed" in s["diagnostics"] for s in res.steps)
