"""Action-conditioned features ``phi(s, l, a)`` and the reachability of a candidate action.

The 112-d vertex features of Section IV-A carry no direction (the push template's FPFH is rotation
invariant, the grasp heightmap lives in the vertex's own frame), while four of the five primitives
are base-frame directions. This module adds one block per candidate, computed in the candidate
primitive's own frame: base-frame ``+x`` rotated onto the push direction (grasp: the hand frame,
fingers closing along base ``y``). Everything is read from one :class:`ObjectCloud` per scene (the
object-cluster points with their height above the support plane, cluster and superpixel ids), so
scoring tens of candidates of one view costs one cloud and a few hundred vectorised point tests.

Block ``action_v1`` (:data:`ACTION_NAMES`, in this order):

- ``hm_<i>_<j>``: max height above the table of the object points in a ``HM_ALONG x HM_ACROSS``
  grid of ``HM_CELL`` cells around the location, rows along the push direction (behind -> ahead),
  columns left -> right of it (the push box's heightmap rotated into the push direction);
- ``own_ahead`` / ``other_ahead`` / ``own_behind`` / ``other_behind``: occupied share of the
  gripper-wide corridor ahead (0..push distance + margin) and behind (the hand's standoff), split
  into points of the location's own cluster and of other clusters;
- ``other_ahead_dist``: distance along the push direction to the first point of another cluster in
  the corridor (``FAR`` when none);
- ``approach_clearance``: how far object points rise above the fingertips where the hand comes
  down (pushes: the freest of the standoffs; grasp: both open fingers), negative = free;
- ``touch_cluster_ahead`` / ``touch_cluster_behind``: points of the own cluster within
  ``TOUCH_GAP`` of another cluster, ahead of / behind the location (shares);
- ``touch_segment_ahead`` / ``touch_segment_behind``: graph neighbours of the location's
  superpixel whose centroid lies ahead of / behind it;
- ``height``: the location's height above the table; ``cluster_height`` / ``cluster_width_across``
  / ``cluster_length_along``: the own cluster's extent (the grasp needs it narrower than the
  opening across the fingers);
- ``cluster_gap``: gap from the own cluster to the nearest other cluster (clipped at ``FAR``);
- ``graph_vertices`` / ``graph_edges`` / ``vertex_degree`` / ``queued``: the location's graph
  (queued = still in the queue, not an object hypothesis);
- ``scene_touching_clusters``: cluster pairs of the scene closer than ``TOUCH_GAP`` (is the scene
  otherwise singulated?), ``scene_queued``: graphs still in the queue.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.perception.types import PerceivedScene, SceneGraph

ACTION_BLOCK = "action_v1"
HM_ALONG, HM_ACROSS, HM_CELL = 6, 3, 0.04
FAR = 0.2
TOUCH_GAP = 0.012

# Base-frame (x, y) direction of each primitive's frame: pushes move along it; the grasp's frame is
# the hand's (fingers close along base y, so "across" is the closing axis).
PRIMITIVE_FRAMES: dict[str, np.ndarray] = {
    "grasp": np.array([1.0, 0.0]),
    "push_forward": np.array([1.0, 0.0]),
    "pull_backward": np.array([-1.0, 0.0]),
    "push_left": np.array([0.0, 1.0]),
    "push_right": np.array([0.0, -1.0]),
}

_SCALARS = (
    "own_ahead",
    "other_ahead",
    "own_behind",
    "other_behind",
    "other_ahead_dist",
    "approach_clearance",
    "touch_cluster_ahead",
    "touch_cluster_behind",
    "touch_segment_ahead",
    "touch_segment_behind",
    "height",
    "cluster_height",
    "cluster_width_across",
    "cluster_length_along",
    "cluster_gap",
    "graph_vertices",
    "graph_edges",
    "vertex_degree",
    "queued",
    "scene_touching_clusters",
    "scene_queued",
)
ACTION_NAMES: tuple[str, ...] = (
    tuple(f"hm_{i}_{j}" for i in range(HM_ALONG) for j in range(HM_ACROSS)) + _SCALARS
)
ACTION_SIZE = len(ACTION_NAMES)


@dataclass(frozen=True)
class HandGeometry:
    """The hand as the reachability test and the clearance feature see it (metres; defaults =
    the simulated hand of :mod:`interseg_cli.sim.scene`)."""

    finger_half: tuple[float, float] = (0.012, 0.010)  # finger footprint half sizes (x, y)
    finger_thickness: float = 0.014  # along the closing axis
    gripper_opening: float = 0.14
    push_standoffs: tuple[float, ...] = (0.04, 0.06, 0.08, 0.10, 0.12)
    push_distance: float = 0.08
    push_depth: float = 0.015  # pusher fingertips this far below the location's height
    grasp_depth: float = 0.03  # grasp fingertips this far below it
    min_tip_height: float = 0.012  # fingertips never below this height above the table
    clearance_margin: float = 0.005  # points this much above the fingertips block the approach
    table_margin: float = 0.02  # targets / push ends this far inside the seen table


@dataclass
class ObjectCloud:
    """Object points of one scene in the support plane's frame, with their ids.

    ``xy`` (N, 2) base-frame x, y; ``h`` (N,) height above the plane; ``cluster`` / ``segment``
    (N,) the Euclidean cluster and superpixel of each point; ``gap`` (N,) distance (x, y) to the
    nearest point of another cluster; ``table_box`` (x0, y0, x1, y1) of the table points seen.
    """

    xy: np.ndarray
    h: np.ndarray
    cluster: np.ndarray
    segment: np.ndarray
    gap: np.ndarray
    table_box: tuple[float, float, float, float]
    cluster_pairs: int
    tree: cKDTree = field(repr=False)

    @classmethod
    def from_scene(cls, scene: PerceivedScene, stride: int = 2) -> ObjectCloud:
        """Every ``stride``-th pixel row and column of the scene's object clusters."""
        pts = np.asarray(scene.points)[::stride, ::stride].reshape(-1, 3).astype(np.float64)
        lab = np.asarray(scene.cluster_labels)[::stride, ::stride].reshape(-1)
        seg = np.asarray(scene.superpixels)[::stride, ::stride].reshape(-1)
        ok = np.asarray(scene.valid)[::stride, ::stride].reshape(-1) & np.isfinite(pts).all(axis=1)
        height = np.asarray(scene.plane.signed_distance(pts))
        table = ok & (lab < 0) & (np.abs(height) < 0.01)
        if table.any():
            tx, ty = pts[table, 0], pts[table, 1]
            box = (float(tx.min()), float(ty.min()), float(tx.max()), float(ty.max()))
        else:
            box = (-np.inf, -np.inf, np.inf, np.inf)
        obj = ok & (lab >= 0)
        xy, h, cl, sg = pts[obj, :2], height[obj], lab[obj].astype(np.int64), seg[obj].astype(np.int64)
        gap = np.full(len(xy), FAR)
        pairs = set()
        for k in np.unique(cl):
            mine, others = cl == k, cl != k
            if not others.any():
                continue
            d, j = cKDTree(xy[others]).query(xy[mine], k=1, distance_upper_bound=FAR)
            gap[mine] = np.minimum(d, FAR)
            near = d < TOUCH_GAP
            for o in np.unique(cl[others][j[near]]):
                pairs.add((min(int(k), int(o)), max(int(k), int(o))))
        return cls(xy, h, cl, sg, gap, box, len(pairs), cKDTree(xy if len(xy) else np.zeros((1, 2))))

    def near(self, centre: np.ndarray, radius: float) -> np.ndarray:
        """Indices of the points within ``radius`` (x, y) of ``centre`` (2,)."""
        if len(self.xy) == 0:
            return np.zeros(0, dtype=np.int64)
        return np.asarray(self.tree.query_ball_point(np.asarray(centre)[:2], radius), dtype=np.int64)

    def on_table(self, xy: np.ndarray, margin: float) -> bool:
        x0, y0, x1, y1 = self.table_box
        return bool(x0 + margin <= xy[0] <= x1 - margin and y0 + margin <= xy[1] <= y1 - margin)


@dataclass(frozen=True)
class Location:
    """A place to act: vertex ``vertex`` of ``graph`` (queued or a hypothesis)."""

    graph: SceneGraph
    vertex: int
    queued: bool


def _frame(primitive: str) -> tuple[np.ndarray, np.ndarray]:
    d = PRIMITIVE_FRAMES[primitive]
    return d, np.array([-d[1], d[0]])


def _rise(cloud: ObjectCloud, centre: np.ndarray, half: tuple[float, float], tip: float) -> float:
    """Highest object point above height ``tip`` in the axis-aligned box ``centre +- half``
    (negative: how far below the fingertips the highest point is; -1 when there is none)."""
    idx = cloud.near(centre, float(np.hypot(*half)))
    if len(idx) == 0:
        return -1.0
    rel = np.abs(cloud.xy[idx] - np.asarray(centre)[:2])
    inside = idx[(rel[:, 0] <= half[0]) & (rel[:, 1] <= half[1])]
    return float(cloud.h[inside].max() - tip) if len(inside) else -1.0


def tip_height(height: float, primitive: str, hand: HandGeometry) -> float:
    """Fingertip height above the table at the bottom of the approach (as the robot does it)."""
    depth = hand.grasp_depth if primitive == "grasp" else hand.push_depth
    floor = hand.min_tip_height / 2 if primitive == "grasp" else hand.min_tip_height
    return max(floor, height - depth)


def approach_clearance(
    cloud: ObjectCloud, centroid: np.ndarray, height: float, primitive: str, hand: HandGeometry
) -> float:
    """How far object points rise above the fingertips where the hand descends (metres; <= 0:
    free). Pushes: the freest standoff behind the location; grasp: the worse of the two open
    fingers (base ``y`` +- half the opening)."""
    tip = tip_height(height, primitive, hand)
    c = np.asarray(centroid, dtype=np.float64)[:2]
    if primitive == "grasp":
        off = hand.gripper_opening / 2 + hand.finger_thickness / 2
        half = (hand.finger_half[0], hand.finger_thickness / 2)
        return max(_rise(cloud, c + [0.0, off], half, tip), _rise(cloud, c - [0.0, off], half, tip))
    d, _ = _frame(primitive)
    return min(_rise(cloud, c - d * s, hand.finger_half, tip) for s in hand.push_standoffs)


def reachable(
    cloud: ObjectCloud, centroid: np.ndarray, primitive: str, hand: HandGeometry
) -> tuple[bool, str]:
    """(ok, reason): the target (and a push's end) lies on the table seen, and the approach is
    clear of object points above the fingertips."""
    c = np.asarray(centroid, dtype=np.float64)
    if not cloud.on_table(c[:2], hand.table_margin):
        return False, "target is not over the table"
    if primitive != "grasp":
        d, _ = _frame(primitive)
        if not cloud.on_table(c[:2] + d * hand.push_distance, hand.table_margin):
            return False, "the push would end off the table"
    idx = cloud.near(c, 0.02)
    height = float(np.median(cloud.h[idx])) if len(idx) else 0.0
    if approach_clearance(cloud, c, height, primitive, hand) > hand.clearance_margin:
        return False, "approach blocked"
    return True, ""


def action_block(
    cloud: ObjectCloud, loc: Location, primitive: str, *, scene_queued: int, hand: HandGeometry
) -> np.ndarray:
    """(ACTION_SIZE,) float32 features of doing ``primitive`` at ``loc`` (see the module doc)."""
    graph, vpos = loc.graph, loc.vertex
    vertex = graph.vertices[vpos]
    c = np.asarray(vertex.centroid, dtype=np.float64)
    d, left = _frame(primitive)
    idx = cloud.near(c, 0.25)
    rel = cloud.xy[idx] - c[:2]
    u, v = rel @ d, rel @ left
    h = cloud.h[idx]
    own = np.isin(cloud.segment[idx], [int(x.id) for x in graph.vertices])
    out = np.zeros(ACTION_SIZE, dtype=np.float64)
    # heightmap rotated into the primitive's frame
    i = np.floor(u / HM_CELL + HM_ALONG / 2).astype(np.int64)
    j = np.floor(-v / HM_CELL + HM_ACROSS / 2).astype(np.int64)  # column 0 = left of the push
    ok = (i >= 0) & (i < HM_ALONG) & (j >= 0) & (j < HM_ACROSS)
    hm = np.zeros((HM_ALONG, HM_ACROSS))
    np.maximum.at(hm, (i[ok], j[ok]), np.maximum(h[ok], 0.0))
    n = HM_ALONG * HM_ACROSS
    out[:n] = hm.reshape(-1)
    half_w = 0.04
    corridor = np.abs(v) <= half_w
    ahead = corridor & (u > 0.01) & (u <= hand.push_distance + 0.04)
    behind = corridor & (u < -0.01) & (u >= -max(hand.push_standoffs))
    area_pts = max(1.0, float(len(idx)))
    s = {
        "own_ahead": (ahead & own).sum() / area_pts,
        "other_ahead": (ahead & ~own).sum() / area_pts,
        "own_behind": (behind & own).sum() / area_pts,
        "other_behind": (behind & ~own).sum() / area_pts,
    }
    oa = corridor & (u > 0) & ~own
    s["other_ahead_dist"] = float(min(FAR, u[oa].min())) if oa.any() else FAR
    here = cloud.near(c, 0.02)
    height = float(np.median(cloud.h[here])) if len(here) else float(max(h.max(initial=0.0), 0.0))
    s["approach_clearance"] = approach_clearance(cloud, c, height, primitive, hand)
    touching = own & (cloud.gap[idx] < TOUCH_GAP)
    n_own = max(1.0, float(own.sum()))
    s["touch_cluster_ahead"] = (touching & (u > 0)).sum() / n_own
    s["touch_cluster_behind"] = (touching & (u < 0)).sum() / n_own
    nb = [
        int(b) if int(a) == vpos else int(a)
        for a, b in np.asarray(graph.edges).reshape(-1, 2)
        if vpos in (int(a), int(b))
    ]
    ahead_n = behind_n = 0
    for k in nb:
        r = np.asarray(graph.vertices[k].centroid, dtype=np.float64)[:2] - c[:2]
        dist = float(np.linalg.norm(r))
        if dist > 1e-9:
            cos = float(r @ d) / dist
            ahead_n += cos > 0.5
            behind_n += cos < -0.5
    s["touch_segment_ahead"], s["touch_segment_behind"] = float(ahead_n), float(behind_n)
    s["height"] = height
    s["cluster_height"] = float(h[own].max()) if own.any() else height
    s["cluster_width_across"] = float(np.ptp(v[own])) if own.any() else 0.0
    s["cluster_length_along"] = float(np.ptp(u[own])) if own.any() else 0.0
    s["cluster_gap"] = float(cloud.gap[idx][own].min()) if own.any() else FAR
    s["graph_vertices"] = float(len(graph.vertices))
    s["graph_edges"] = float(len(graph.edges))
    s["vertex_degree"] = float(len(nb))
    s["queued"] = float(loc.queued)
    s["scene_touching_clusters"] = float(cloud.cluster_pairs)
    s["scene_queued"] = float(scene_queued)
    for k, name in enumerate(_SCALARS):
        out[n + k] = s[name]
    return out.astype(np.float32)


def location_order(graph: SceneGraph) -> list[int]:
    """Vertex positions by degree (then superpixel size), highest first; the first is
    :meth:`SceneGraph.max_degree_vertex`."""
    deg = graph.degrees()
    sizes = np.array([len(v.pixels) for v in graph.vertices])
    return [int(i) for i in np.lexsort((-sizes, -deg))]


__all__ = [
    "ACTION_BLOCK",
    "ACTION_NAMES",
    "ACTION_SIZE",
    "PRIMITIVES",
    "HandGeometry",
    "Location",
    "ObjectCloud",
    "action_block",
    "approach_clearance",
    "location_order",
    "reachable",
]
