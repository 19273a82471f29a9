"""Priority queue of per-cluster scene graphs (paper Section VI-A).

Each entry keeps its graph and the 3-D (base frame) locations of its vertices, so a graph of a new
view is matched only against the queue graphs that are plausible given where their vertices are.
A graph leaves the queue as an object hypothesis once enough different primitives acted on it
without changing its structure (:meth:`GraphQueue.after_action`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from interseg_cli.online.config import Priority
from interseg_cli.perception.types import SceneGraph


def graph_locations(graph: SceneGraph) -> np.ndarray:
    """(V, 3) float64 vertex centroids of ``graph`` in the base frame."""
    if not graph.vertices:
        return np.zeros((0, 3))
    return np.stack([np.asarray(v.centroid, dtype=np.float64) for v in graph.vertices])


def graph_priority(graph: SceneGraph, kind: Priority = Priority.MAX_DEGREE) -> tuple[float, int]:
    """Sort key (higher first) of :class:`Priority` ``kind``: (max degree, vertices),
    (spectral norm, vertices) or (vertices, max degree)."""
    n = len(graph.vertices)
    deg = int(graph.degrees().max()) if n else 0
    if kind is Priority.MAX_DEGREE:
        return (deg, n)
    if kind is Priority.SPECTRAL_NORM:
        return (graph.spectral_norm() if n else 0.0, n)
    return (n, deg)


@dataclass
class QueueEntry:
    """One graph in the queue. ``key`` is stable across updates (lineage of the graph);
    ``actions`` counts the actions spent on it; ``parent`` is the key it split from (-1)."""

    key: int
    graph: SceneGraph
    locations: np.ndarray
    actions: int = 0
    parent: int = -1

    @property
    def spectral_norm(self) -> float:
        return self.graph.spectral_norm()


class GraphQueue:
    """Graphs still to be acted on, plus the object hypotheses already popped."""

    def __init__(self, priority: Priority = Priority.MAX_DEGREE) -> None:
        self.priority = priority
        self._entries: dict[int, QueueEntry] = {}
        self.hypotheses: dict[int, QueueEntry] = {}
        self._next_key = 0
        # per lineage key: the primitives that acted on the graph without changing it since it
        # last changed (kept by key, so it survives the graph being replaced by its update)
        self._unchanged_by: dict[int, set[int]] = {}

    def __len__(self) -> int:
        return len(self._entries)

    def __bool__(self) -> bool:
        return bool(self._entries)

    def push(
        self, graph: SceneGraph, *, key: int | None = None, parent: int = -1, actions: int = 0
    ) -> QueueEntry:
        """Insert (or replace, with ``key``) a graph; a graph with fewer than two vertices cannot
        change by an action and goes straight to the hypotheses."""
        if key is None:
            key = self._next_key
            self._next_key += 1
        else:
            self._next_key = max(self._next_key, key + 1)
        entry = QueueEntry(key, graph, graph_locations(graph), actions=actions, parent=parent)
        self._entries.pop(key, None)
        self.hypotheses.pop(key, None)
        if len(graph.vertices) < 2 or len(graph.edges) == 0:
            self.hypotheses[key] = entry
        else:
            self._entries[key] = entry
        return entry

    def order(self) -> list[QueueEntry]:
        """Entries, highest priority first (ties: lower key first, so the order is stable)."""
        return sorted(
            self._entries.values(),
            key=lambda e: (tuple(-p for p in graph_priority(e.graph, self.priority)), e.key),
        )

    def top(self) -> QueueEntry | None:
        """The entry to act on next (it stays in the queue until :meth:`pop_rigid`)."""
        order = self.order()
        return order[0] if order else None

    def get(self, key: int) -> QueueEntry | None:
        return self._entries.get(key) or self.hypotheses.get(key)

    def in_queue(self, key: int) -> bool:
        return key in self._entries

    def pop_rigid(self, key: int) -> QueueEntry:
        """Move entry ``key`` from the queue to the object hypotheses."""
        entry = self._entries.pop(key)
        self.hypotheses[key] = entry
        return entry

    def unchanged_by(self, key: int) -> frozenset[int]:
        """Primitives (indices) that left graph ``key`` unchanged since it last changed."""
        return frozenset(self._unchanged_by.get(key, ()))

    def after_action(self, key: int, primitive: int, unchanged: bool, needed: int) -> bool:
        """Record the outcome of a (successful) ``primitive`` on queue graph ``key``: unchanged
        adds the primitive to the graph's evidence, a change clears it (a new structure has to be
        tested anew). The graph is popped as rigid once ``needed`` different primitives left it
        unchanged; returns whether it was popped."""
        if not unchanged:
            self._unchanged_by.pop(key, None)
            return False
        seen = self._unchanged_by.setdefault(key, set())
        seen.add(int(primitive))
        if len(seen) >= needed and self.in_queue(key):
            self.pop_rigid(key)
            return True
        return False

    def discard(self, key: int) -> None:
        """Forget a graph (its object left the scene, e.g. grasped away)."""
        self._entries.pop(key, None)
        self.hypotheses.pop(key, None)

    def all_entries(self) -> list[QueueEntry]:
        """Queue entries then hypotheses, each by key."""
        return sorted(self._entries.values(), key=lambda e: e.key) + sorted(
            self.hypotheses.values(), key=lambda e: e.key
        )

    def plausible(self, points: np.ndarray, gate_m: float) -> list[int]:
        """Keys of all graphs (queue and hypotheses) with a vertex within ``gate_m`` metres of
        one of ``points`` (M, 3): the only candidates a new graph is matched against."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]  # a vertex without depth has no place to match
        if len(pts) == 0:
            return []
        tree = cKDTree(pts)
        keys = []
        for entry in self.all_entries():
            locations = np.asarray(entry.locations, dtype=np.float64).reshape(-1, 3)
            locations = locations[np.isfinite(locations).all(axis=1)]
            if len(locations) == 0:
                continue
            d, _ = tree.query(locations, k=1, distance_upper_bound=gate_m)
            if np.any(np.isfinite(d)):
                keys.append(entry.key)
        return keys

    def snapshot(self) -> list[dict[str, object]]:
        """JSON-able view for the per-step log: key, cluster, vertices, edges, norm, priority,
        actions, and the primitives that left it unchanged."""
        out = []
        for e in self.order():
            out.append(
                {
                    "key": e.key,
                    "cluster": int(e.graph.cluster),
                    "vertices": len(e.graph.vertices),
                    "edges": int(len(e.graph.edges)),
                    "spectral_norm": round(e.spectral_norm, 6),
                    "priority": list(graph_priority(e.graph, self.priority)),
                    "actions": e.actions,
                    "unchanged_by": sorted(self._unchanged_by.get(e.key, ())),
                }
            )
        return out
