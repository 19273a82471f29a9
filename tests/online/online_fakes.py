"""Small fakes for the online-loop tests: a toy world of piles, its perception and a robot.

World: objects on a line, each seen as two superpixels joined by a rigid edge; objects of one pile
are chained by dynamic edges. A push on a vertex of a pile separates that object from its pile
(it becomes its own pile); a grasp removes it; pull_backward does nothing (an ineffective action).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from interseg_cli.io.types import CameraInfo, Observation
from interseg_cli.online.loop import Association
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph, Vertex
from interseg_cli.robot.protocol import ExecutionResult

H = W = 8


class FakeWeights:
    """Stands in for learning.weights.Weights: W (5, D), b (5,), scores(f) = W f + b."""

    def __init__(self, W: np.ndarray, b: np.ndarray | None = None) -> None:
        self.W = np.asarray(W, dtype=np.float64)
        self.b = np.zeros(len(self.W)) if b is None else np.asarray(b, dtype=np.float64)

    def copy(self) -> "FakeWeights":
        return FakeWeights(self.W.copy(), self.b.copy())

    def with_row(self, a: int, w: np.ndarray) -> "FakeWeights":
        W = self.W.copy()
        W[a] = w
        return FakeWeights(W, self.b.copy())

    def standardize(self, f: np.ndarray) -> np.ndarray:
        return np.asarray(f, dtype=np.float64)

    def scores(self, f: np.ndarray) -> np.ndarray:
        return self.W @ np.asarray(f, dtype=np.float64) + self.b


class FakeGibbs:
    """Gibbs chooser over FakeWeights (softmax of scores / T, seeded sampling)."""

    name = "maxent"
    needs_features = True

    def __init__(self, temperature: float = 1.0) -> None:
        self.temperature = temperature

    def choose(self, features, rng, *, weights, graph, vertex):
        s = weights.scores(features) / self.temperature
        p = np.exp(s - s.max())
        p /= p.sum()
        return int(rng.choice(len(p), p=p)), p


@dataclass
class World:
    """piles: list of lists of object ids; pos: object id -> (x, y)."""

    piles: list[list[int]]
    pos: dict[int, np.ndarray] = field(default_factory=dict)
    removed: set[int] = field(default_factory=set)

    def copy(self) -> "World":
        return World(
            [list(p) for p in self.piles], {k: v.copy() for k, v in self.pos.items()}, set(self.removed)
        )


def make_world(piles: list[list[int]]) -> World:
    w = World(piles)
    for p, pile in enumerate(piles):
        for i, o in enumerate(pile):
            w.pos[o] = np.array([0.5 + 0.05 * i, 0.3 * p - 0.3])
    return w


def pile_graph(world: World, pile: list[int], cluster: int) -> SceneGraph:
    verts = []
    edges = []
    for i, o in enumerate(pile):
        for part in range(2):
            c = np.array([*(world.pos[o] + [0.0, 0.01 * part]), 0.02])
            verts.append(
                Vertex(
                    id=10 * o + part,
                    pixels=np.arange(5 + part + o),
                    bbox=(0, 0, 1, 1),
                    centroid=c,
                    extent=np.full(3, 0.01),
                    hist=np.full(4, 0.25),
                    cluster=cluster,
                )
            )
        edges.append((2 * i, 2 * i + 1))
        if i > 0:
            edges.append((2 * i - 1, 2 * i))  # dynamic: between objects
    return SceneGraph(cluster, verts, np.array(edges, dtype=np.int64).reshape(-1, 2))


def object_of(vertex_id: int) -> int:
    return vertex_id // 10


class FakeRobot:
    """A Robot over a World: observations carry the world in ``index`` (kept in ``states``)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.states: list[World] = []
        self.t = 1_000_000_000

    def _obs(self) -> Observation:
        self.states.append(self.world.copy())
        self.t += 100_000_000
        info = CameraInfo(0, "cam", W, H, "plumb_bob", np.eye(3), np.zeros(5), np.eye(3), np.zeros((3, 4)))
        return Observation(
            self.t,
            np.zeros((H, W, 3), np.uint8),
            np.ones((H, W), np.float32),
            info,
            np.eye(4),
            index=len(self.states) - 1,
        )

    def observe(self) -> Observation:
        return self._obs()

    def execute(self, primitive, target, *, on_frame=None) -> ExecutionResult:
        start = self.t + 1
        # the object whose vertex is closest to the target
        obj = min(
            (o for p in self.world.piles for o in p),
            key=lambda o: np.linalg.norm(self.world.pos[o] - target[:2]),
        )
        frames = [self._obs()]
        pile = next(p for p in self.world.piles if obj in p)
        if primitive == "grasp":
            pile.remove(obj)
            self.world.removed.add(obj)
        elif primitive != "pull_backward" and len(pile) > 1:
            pile.remove(obj)
            self.world.piles.append([obj])
            self.world.pos[obj] = self.world.pos[obj] + np.array([0.0, 0.2])
        self.world.piles = [p for p in self.world.piles if p]
        end = self.t + 50_000_000
        after = self._obs()
        return ExecutionResult(
            True, start, end, frames + [after], removed_object=obj if primitive == "grasp" else 0
        )

    def close(self) -> None:
        pass


class FakeBackend:
    """Perception over the toy world: one graph per pile; association by object identity."""

    def __init__(self, states: list[World], dim: int = 6) -> None:
        self.states = states
        self.dim = dim

    def perceive(self, obs: Observation) -> PerceivedScene:
        world = self.states[obs.index]
        graphs = [pile_graph(world, p, c) for c, p in enumerate(world.piles)]
        z = np.zeros((H, W), np.int32)
        return PerceivedScene(
            obs.rgb,
            np.zeros((H, W, 3), np.float32),
            np.ones((H, W), bool),
            Plane(np.array([0, 0, 1.0]), 0.0),
            z,
            z,
            graphs,
            np.eye(3),
            np.eye(4),
        )

    def features(self, scene, graph, vertex) -> np.ndarray:
        v = graph.vertices[vertex]
        deg = graph.degrees()[vertex]
        f = np.zeros(self.dim)
        f[0] = 1.0
        f[1] = float(deg)
        f[2] = float(len(graph.vertices)) / 10
        f[3:] = np.resize(v.centroid, self.dim - 3)
        return f

    def associate(self, scene, keyed, frames, after, observed) -> Association:
        owner = {}
        for key, g in keyed.items():
            for v in g.vertices:
                owner[object_of(v.id)] = key
        children = []
        for g in observed.graphs:
            keys = [owner.get(object_of(v.id), -1) for v in g.vertices]
            vals, counts = np.unique(keys, return_counts=True)
            children.append((int(vals[np.argmax(counts)]), g))
        return Association(children, {"tracked": len(owner), "frames": len(frames)})


class RecordingFake:
    """Records every observation and action event of a robot into an in-memory Episode."""

    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot
        self.observations: list[Observation] = []
        self.actions = []

    def observe(self) -> Observation:
        o = self.robot.observe()
        self.observations.append(o)
        return o

    def execute(self, primitive, target, *, on_frame=None) -> ExecutionResult:
        r = self.robot.execute(primitive, target)
        self.observations.extend(r.frames)
        return r

    def write_action(self, event) -> None:
        self.actions.append(event)

    def close(self) -> None:
        pass

    def episode(self):
        from interseg_cli.io.types import Episode

        return Episode("memory", sorted(self.observations, key=lambda o: o.stamp_ns), list(self.actions))
