"""Readings of an action's progress towards singulation, from what the robot observes only.

The spectral-norm readings (:mod:`interseg_cli.online.reward`) say how much the acted graph's
adjacency shrank. These readings look at the same step from the graph update and the tracking:

- ``broken_edges``: share of the acted graph's edges the action broke (found dynamic);
- ``split``: 1 when the acted graph came apart into two or more graphs, else 0;
- ``separated``: 1 when a part of the acted graph left it as an object hypothesis of its own
  (split off and popped), else 0;
- ``cluster_split``: share of the acted graph's matched vertices that now lie in another
  observed Euclidean cluster than the acted vertex (the pushed object's points came apart from
  the rest of its pile in 3-D); 0 when the acted vertex was not matched;
- ``removed``: share of the acted graph's vertices that are gone from its children (an object
  grasped away or pushed out of view), ``max(0, 1 - V_children / V)``;
- ``relative_motion``: how differently the acted vertex moved from its graph neighbours in the
  image, ``m / (m + motion_scale_px)`` with ``m = || d_v - median_{u in N(v)} d_u ||`` (pixels;
  a rigid object moves as one, so a separating push moves the pushed segment alone);
- ``progress``: the mean of ``broken_edges``, ``split``, ``separated``, ``cluster_split``,
  ``removed`` and ``relative_motion``, in [0, 1];
- ``clusters_gained``: 1 when the view after the action has more Euclidean clusters (separate
  piles in 3-D) than the view before, else 0: objects that touch fall in one cluster, so a push
  that parts two piles adds one (not part of ``progress``);
- ``separation``: the mean of ``clusters_gained`` and ``removed``: the pile came apart in 3-D
  or the acted graph lost part of itself (grasped away, pushed off).

``norm_drop`` is the spectral-norm change normalised by the norm before, without the expected
reward factor: ``(||A_t|| - ||A_t+1||) / ||A_t||`` (0 for an edgeless graph).
"""

from __future__ import annotations

import numpy as np

from interseg_cli.perception.types import SceneGraph

READINGS: tuple[str, ...] = (
    "norm_drop",
    "broken_edges",
    "split",
    "separated",
    "cluster_split",
    "removed",
    "relative_motion",
    "progress",
    "clusters_gained",
    "separation",
)


def cluster_count(cluster_labels: np.ndarray) -> int:
    """Number of distinct Euclidean clusters in a (H, W) label image (-1 = no cluster)."""
    labels = np.asarray(cluster_labels)
    return int(len(np.unique(labels[labels >= 0])))


def cluster_split(vertex: int, observed_cluster: np.ndarray | None) -> float:
    """Share of the other matched vertices whose observed cluster differs from ``vertex``'s;
    ``observed_cluster`` (V,) per vertex, -1 = not matched."""
    if observed_cluster is None:
        return 0.0
    oc = np.asarray(observed_cluster, dtype=np.int64).ravel()
    if vertex >= len(oc) or oc[vertex] < 0:
        return 0.0
    others = np.delete(oc, vertex)
    others = others[others >= 0]
    return float((others != oc[vertex]).mean()) if len(others) else 0.0


def relative_motion(
    graph: SceneGraph, vertex: int, displacement: np.ndarray | None, scale_px: float
) -> float:
    """``m / (m + scale_px)`` of the acted ``vertex``'s image motion against the median motion of
    its neighbours in ``graph``; ``displacement`` (V, 2) per vertex, NaN rows = not tracked.
    0 when the vertex or all its neighbours were not tracked, or it has no neighbour."""
    if displacement is None:
        return 0.0
    d = np.asarray(displacement, dtype=np.float64).reshape(-1, 2)
    if vertex >= len(d) or not np.all(np.isfinite(d[vertex])):
        return 0.0
    nbrs = sorted({j for i, j in graph.edges if i == vertex} | {i for i, j in graph.edges if j == vertex})
    nd = d[nbrs] if nbrs else np.zeros((0, 2))
    nd = nd[np.all(np.isfinite(nd), axis=1)]
    if len(nd) == 0:
        return 0.0
    m = float(np.linalg.norm(d[vertex] - np.median(nd, axis=0)))
    return m / (m + float(scale_px))


def progress_readings(
    graph: SceneGraph,
    vertex: int,
    *,
    norm_before: float,
    norm_after: float,
    dynamic: np.ndarray | None,
    children: int,
    separated: int,
    displacement: np.ndarray | None,
    child_vertices: int | None = None,
    observed_cluster: np.ndarray | None = None,
    motion_scale_px: float = 10.0,
    eps: float = 1e-6,
    clusters_before: int | None = None,
    clusters_after: int | None = None,
) -> dict[str, float]:
    """Every reading of :data:`READINGS` for one executed action on ``graph`` at ``vertex``.

    ``dynamic`` (E,) bool: the edges the action broke (None: compare nothing, 0);
    ``children``: graphs the acted graph became; ``separated``: those popped as hypotheses of
    their own when it split; ``child_vertices``: vertices of those graphs together (None: as
    many as before); ``observed_cluster``: (V,) observed cluster each vertex matched (-1 none);
    ``clusters_before`` / ``clusters_after``: Euclidean clusters of the views around the action
    (None: unknown, ``clusters_gained`` 0)."""
    n_edges = len(graph.edges)
    broken = (
        float(np.asarray(dynamic, dtype=bool).sum()) / n_edges if dynamic is not None and n_edges > 0 else 0.0
    )
    out = {
        "norm_drop": 0.0 if norm_before < eps else float((norm_before - norm_after) / norm_before),
        "broken_edges": broken,
        "split": 1.0 if children >= 2 else 0.0,
        "separated": 1.0 if children >= 2 and separated > 0 else 0.0,
        "cluster_split": cluster_split(vertex, observed_cluster),
        "removed": (
            max(0.0, 1.0 - child_vertices / len(graph.vertices))
            if child_vertices is not None and graph.vertices
            else 0.0
        ),
        "relative_motion": relative_motion(graph, vertex, displacement, motion_scale_px),
    }
    out["clusters_gained"] = (
        1.0
        if clusters_before is not None and clusters_after is not None and clusters_after > clusters_before
        else 0.0
    )
    out["separation"] = 0.5 * (out["clusters_gained"] + out["removed"])
    out["progress"] = float(
        np.mean(
            [
                out[k]
                for k in ("broken_edges", "split", "separated", "cluster_split", "removed", "relative_motion")
            ]
        )
    )
    return out
