"""Queue rules of the online loop: rigid popping needs two different primitives; priority kinds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from online_fakes import FakeBackend, FakeRobot, make_world

from interseg_cli.errors import ConfigError
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jobs.pipeline import load_pipeline
from interseg_cli.online.config import OnlineConfig, Priority
from interseg_cli.online.loop import Association, OnlineLoop
from interseg_cli.online.queue import GraphQueue, graph_priority
from interseg_cli.online.sources import RobotSource
from interseg_cli.perception.types import SceneGraph, Vertex


class Scripted:
    """Chooses the given primitives in order (then repeats the last)."""

    name = "scripted"
    needs_features = False

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.calls = 0

    def choose(self, features, rng, *, weights, graph, vertex):
        name = self.names[min(self.calls, len(self.names) - 1)]
        self.calls += 1
        p = np.zeros(len(PRIMITIVES))
        p[PRIMITIVES.index(name)] = 1.0
        return PRIMITIVES.index(name), p


def run(names: list[str], piles, **cfg):
    robot = FakeRobot(make_world([list(p) for p in piles]))
    config = OnlineConfig(patience=50, max_actions_per_graph=10, **cfg)
    loop = OnlineLoop(FakeBackend(robot.states), Scripted(names), None, config, adapt=False)
    return loop.run(RobotSource(robot, policy="scripted"))


def test_one_object_is_not_popped_after_one_primitive_but_after_two_different_ones():
    # one object (two superpixels, one rigid edge): pushes leave it as it is
    res = run(["push_left", "push_left", "push_right"], [[1]], max_actions=10)
    assert [s["executed"] for s in res.steps] == ["push_left", "push_left", "push_right"]
    assert [s["popped"] for s in res.steps] == [[], [], [0]]
    assert res.steps[1]["queue"][0]["unchanged_by"] == [PRIMITIVES.index("push_left")]
    assert res.stopped_because == "queue_empty" and res.hypotheses == 1


def test_one_primitive_is_enough_when_configured():
    res = run(["push_left"], [[1]], max_actions=10, rigid_primitives=1)
    assert [s["popped"] for s in res.steps] == [[0]]


def test_a_change_restarts_the_evidence():
    q = GraphQueue()
    key = q.push(_star(3)).key
    left, right = PRIMITIVES.index("push_left"), PRIMITIVES.index("push_right")
    assert not q.after_action(key, left, True, 2)
    assert not q.after_action(key, right, False, 2)  # it lost an edge: a new structure
    assert q.unchanged_by(key) == frozenset()
    assert not q.after_action(key, right, True, 2)
    assert q.after_action(key, left, True, 2) and not q.in_queue(key)
    assert key in q.hypotheses


def _vertex(i: int) -> Vertex:
    return Vertex(
        i, np.arange(3), (0, 0, 1, 1), np.array([0.1 * i, 0.0, 0.0]), np.zeros(3), np.full(4, 0.25), 0
    )


def _star(leaves: int) -> SceneGraph:
    """Centre 0 joined to ``leaves`` leaves: max degree = leaves, spectral norm = sqrt(leaves)."""
    edges = np.array([(0, i) for i in range(1, leaves + 1)], dtype=np.int64)
    return SceneGraph(0, [_vertex(i) for i in range(leaves + 1)], edges)


def _complete(n: int) -> SceneGraph:
    """K_n: max degree n - 1, spectral norm n - 1."""
    edges = np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)
    return SceneGraph(1, [_vertex(i) for i in range(n)], edges)


def test_priority_kinds_order_the_queue_differently():
    star, k4 = _star(4), _complete(4)  # star: degree 4, norm 2, 5 vertices; K4: 3, 3, 4
    assert graph_priority(star, Priority.MAX_DEGREE) == (4, 5)
    assert graph_priority(k4, Priority.MAX_DEGREE) == (3, 4)
    assert graph_priority(star, Priority.SPECTRAL_NORM) == (pytest.approx(2.0), 5)
    assert graph_priority(k4, Priority.SPECTRAL_NORM) == (pytest.approx(3.0), 4)
    for kind, first in (
        (Priority.MAX_DEGREE, "star"),
        (Priority.SPECTRAL_NORM, "k4"),
        (Priority.SIZE, "star"),
    ):
        q = GraphQueue(kind)
        keys = {"star": q.push(star).key, "k4": q.push(k4).key}
        assert q.top().key == keys[first], kind
        assert [e.key for e in q.order()] == [keys[first], keys[{"star": "k4", "k4": "star"}[first]]]


class StarAndClique(FakeBackend):
    """Every view shows the same two graphs, a 4-leaf star (key 0) and K4 (key 1)."""

    def perceive(self, obs):
        scene = super().perceive(obs)
        return replace(scene, graphs=[_star(4), _complete(4)])

    def associate(self, scene, keyed, frames, after, observed):
        return Association([(0, observed.graphs[0]), (1, observed.graphs[1])])


def test_the_loop_acts_first_on_the_graph_the_priority_puts_on_top():
    for kind, first in ((Priority.MAX_DEGREE, 0), (Priority.SPECTRAL_NORM, 1)):
        robot = FakeRobot(make_world([[1]]))
        config = OnlineConfig(max_actions=1, priority=kind)
        loop = OnlineLoop(StarAndClique(robot.states), Scripted(["push_left"]), None, config, adapt=False)
        res = loop.run(RobotSource(robot, policy="scripted"))
        assert res.steps[0]["graph"] == first, kind
        assert [e["key"] for e in res.steps[0]["queue"]] == [first, 1 - first]


def test_priority_and_rigid_count_come_from_the_online_table(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text('[online]\npriority = "spectral_norm"\nrigid_primitives = 3\n')
    cfg = load_pipeline(p).online
    assert cfg.priority is Priority.SPECTRAL_NORM and cfg.rigid_primitives == 3
    assert load_pipeline(None, ['online.priority="spectral_norm"']).online.priority is Priority.SPECTRAL_NORM
    p.write_text('[online]\npriority = "norm"\n')
    with pytest.raises(ConfigError, match="online.priority"):
        load_pipeline(p)
    p.write_text("[online]\nrigid_primitives = 0\n")
    with pytest.raises(ConfigError, match="online.rigid_primitives"):
        load_pipeline(p)
