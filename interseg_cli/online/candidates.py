"""The candidate action space: (location, primitive) pairs over every graph the loop knows.

Locations are the highest-degree vertices (``locations_per_graph`` of them, the first being the
max-degree vertex) of every queued graph, in queue priority order, then of every object
hypothesis; each is paired with the five primitives. A candidate whose target is not over the
table or whose approach is blocked (features.action.reachable) is kept in the list but marked
unreachable: the policies choose among the reachable ones only, and the diagnostics can still
see what the paper's fixed location would have offered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.features.action import Location, location_order
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.online.queue import GraphQueue


@dataclass(frozen=True)
class Candidate:
    """One candidate action: ``primitive`` (index) at ``location`` of queue entry ``key``."""

    key: int
    location: Location
    action: int
    reachable: bool = True
    reason: str = ""

    @property
    def primitive(self) -> str:
        return PRIMITIVES[self.action]

    @property
    def target(self) -> np.ndarray:
        """(3,) base-frame centroid of the location's vertex."""
        return np.asarray(self.location.graph.vertices[self.location.vertex].centroid, dtype=np.float64)


def queue_locations(queue: GraphQueue, per_graph: int) -> list[tuple[int, Location]]:
    """(queue key, location) pairs: queued graphs in priority order, then the hypotheses by key;
    per graph its ``per_graph`` highest-degree vertices. The first location is the paper's (the
    top graph's max-degree vertex)."""
    out: list[tuple[int, Location]] = []
    entries = [(e, True) for e in queue.order()]
    entries += [(queue.hypotheses[k], False) for k in sorted(queue.hypotheses)]
    for entry, queued in entries:
        if not entry.graph.vertices:
            continue
        for v in location_order(entry.graph)[:per_graph]:
            out.append((entry.key, Location(entry.graph, v, queued)))
    return out


def eligible(candidates: list[Candidate]) -> np.ndarray:
    """Indices the policies may choose from: the reachable candidates, or all of them when none
    is reachable (the robot then reports the failure, as for the paper's mode)."""
    idx = np.flatnonzero([c.reachable for c in candidates])
    return idx if len(idx) else np.arange(len(candidates))


def primitive_marginals(candidates: list[Candidate], probs: np.ndarray) -> np.ndarray:
    """(5,) probability of each primitive under a distribution ``probs`` over candidates."""
    out = np.zeros(len(PRIMITIVES))
    for c, p in zip(candidates, probs):
        out[c.action] += p
    return out
