"""Geometry for drawing a perceived scene: graph nodes/edges in pixels and in 3-D, dynamic-edge
masks, the support-plane patch. Pure numpy, shared by the Rerun log and the PNG plots so both
draw the same thing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from interseg_cli.io.geometry import project_points, transform_points
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph
from interseg_cli.viz.errors import VizError

DynamicEdges = Mapping[int, np.ndarray] | Sequence[np.ndarray | None]
"""Dynamic edges per graph (index into ``scene.graphs``): either an (E,) bool mask over that
graph's ``edges`` or a (D, 2) int array of vertex-position pairs. A mapping may omit graphs; a
sequence is aligned with ``scene.graphs`` (``None`` = no dynamic edge)."""


@dataclass(frozen=True)
class GraphDrawing:
    """Every node and edge of every graph of a scene, flattened for drawing.

    ``nodes_px`` (N, 2) float (u, v) pixel centroid of each superpixel vertex; ``nodes_xyz``
    (N, 3) base-frame centroids; ``node_graph``/``node_cluster`` (N,) int; ``node_labels``
    ``"g<graph>/v<position>"``. ``edges_px`` (M, 2, 2) and ``edges_xyz`` (M, 2, 3) segment end
    points; ``edge_dynamic`` (M,) bool; ``edge_graph`` (M,) int.
    """

    nodes_px: np.ndarray
    nodes_xyz: np.ndarray
    node_graph: np.ndarray
    node_cluster: np.ndarray
    node_labels: list[str]
    edges_px: np.ndarray
    edges_xyz: np.ndarray
    edge_dynamic: np.ndarray
    edge_graph: np.ndarray


def _edge_array(graph: SceneGraph, gi: int) -> np.ndarray:
    edges = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)
    n = len(graph.vertices)
    if len(edges) and (edges.min() < 0 or edges.max() >= n):
        raise VizError(f"scene graph {gi}: edge refers to a vertex position outside 0..{n - 1}")
    return edges


def dynamic_edge_masks(scene: PerceivedScene, dynamic_edges: DynamicEdges | None) -> list[np.ndarray]:
    """One (E_g,) bool mask per graph of ``scene``: True where the edge is dynamic."""
    masks = [np.zeros(len(_edge_array(g, i)), dtype=bool) for i, g in enumerate(scene.graphs)]
    if dynamic_edges is None:
        return masks
    items: list[tuple[int, np.ndarray | None]]
    if isinstance(dynamic_edges, Mapping):
        items = list(dynamic_edges.items())
    else:
        if len(dynamic_edges) != len(scene.graphs):
            raise VizError(
                f"dynamic_edges: sequence of {len(dynamic_edges)} entries for "
                f"{len(scene.graphs)} graphs (give one per graph, or a dict graph index -> edges)"
            )
        items = list(enumerate(dynamic_edges))
    for gi, value in items:
        if value is None:
            continue
        if not 0 <= int(gi) < len(scene.graphs):
            raise VizError(f"dynamic_edges: graph index {gi} outside 0..{len(scene.graphs) - 1}")
        edges = _edge_array(scene.graphs[gi], gi)
        arr = np.asarray(value)
        if arr.dtype == bool:
            if arr.shape != (len(edges),):
                raise VizError(
                    f"dynamic_edges[{gi}]: bool mask of shape {arr.shape}, graph has {len(edges)} edges"
                )
            masks[gi] = arr.copy()
            continue
        pairs = np.sort(arr.astype(np.int64).reshape(-1, 2), axis=1)
        keys = {(int(a), int(b)) for a, b in pairs}
        known = {(int(min(a, b)), int(max(a, b))) for a, b in edges}
        unknown = keys - known
        if unknown:
            raise VizError(f"dynamic_edges[{gi}]: {sorted(unknown)[:3]} are not edges of graph {gi}")
        masks[gi] = np.array([(int(min(a, b)), int(max(a, b))) in keys for a, b in edges], dtype=bool)
    return masks


def vertex_pixel_centroid(pixels: np.ndarray, width: int, bbox: tuple[int, int, int, int]) -> np.ndarray:
    """(2,) float (u, v) mean pixel of a superpixel given as flat row-major indices; the bbox
    centre when the vertex has no pixels."""
    pixels = np.asarray(pixels, dtype=np.int64).reshape(-1)
    if pixels.size == 0:
        x0, y0, x1, y1 = bbox
        return np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])
    return np.array([(pixels % width).mean(), (pixels // width).mean()])


def graph_drawing(scene: PerceivedScene, dynamic_edges: DynamicEdges | None = None) -> GraphDrawing:
    """Flatten the graphs of ``scene`` into node/edge arrays (see :class:`GraphDrawing`)."""
    h, w = scene.rgb.shape[:2]
    masks = dynamic_edge_masks(scene, dynamic_edges)
    px, xyz, ngraph, ncluster, labels = [], [], [], [], []
    epx, exyz, edyn, egraph = [], [], [], []
    for gi, graph in enumerate(scene.graphs):
        g_px = np.zeros((len(graph.vertices), 2))
        g_xyz = np.zeros((len(graph.vertices), 3))
        for pos, v in enumerate(graph.vertices):
            pix = np.asarray(v.pixels).reshape(-1)
            if pix.size and (pix.min() < 0 or pix.max() >= h * w):
                raise VizError(f"scene graph {gi} vertex {pos}: pixel index outside the {w}x{h} image")
            g_px[pos] = vertex_pixel_centroid(pix, w, v.bbox)
            g_xyz[pos] = np.asarray(v.centroid, dtype=np.float64).reshape(3)
            labels.append(f"g{gi}/v{pos}")
        px.append(g_px)
        xyz.append(g_xyz)
        ngraph.append(np.full(len(graph.vertices), gi))
        ncluster.append(np.full(len(graph.vertices), graph.cluster))
        edges = _edge_array(graph, gi)
        if len(edges):
            epx.append(g_px[edges])
            exyz.append(g_xyz[edges])
            edyn.append(masks[gi])
            egraph.append(np.full(len(edges), gi))

    def cat(parts: list[np.ndarray], shape: tuple[int, ...], dtype: type) -> np.ndarray:
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype=dtype)

    return GraphDrawing(
        nodes_px=cat(px, (0, 2), np.float64),
        nodes_xyz=cat(xyz, (0, 3), np.float64),
        node_graph=cat(ngraph, (0,), np.int64),
        node_cluster=cat(ncluster, (0,), np.int64),
        node_labels=labels,
        edges_px=cat(epx, (0, 2, 2), np.float64),
        edges_xyz=cat(exyz, (0, 2, 3), np.float64),
        edge_dynamic=cat(edyn, (0,), bool),
        edge_graph=cat(egraph, (0,), np.int64),
    )


def plane_patch(
    plane: Plane, points: np.ndarray, valid: np.ndarray | None = None, *, max_points: int = 20000
) -> np.ndarray:
    """(4, 3) corners of a square patch of the support plane under the observed points
    ((..., 3) base frame, NaN = missing; at most ``max_points`` of them are used).

    The patch is centred on the projection of the points' median onto the plane and spans their
    2nd-98th percentile extent in the plane (at least 0.2 m, at most 4 m), so it shows where the
    table is without drawing an infinite plane.
    """
    n = np.asarray(plane.normal, dtype=np.float64).reshape(3)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm < 1e-9:
        raise VizError(f"support plane normal {n.tolist()} is not a direction")
    n = n / norm
    pts = np.asarray(points).reshape(-1, 3)
    keep = np.isfinite(pts).all(axis=1)
    if valid is not None:
        keep &= np.asarray(valid, dtype=bool).reshape(-1)
    idx = np.flatnonzero(keep)
    # A regular subsample is plenty for percentiles, and keeps this cheap at 640x480.
    pts = pts[idx[:: max(1, len(idx) // max_points)]].astype(np.float64)
    # Two in-plane axes: the one closest to base x first, so the patch looks aligned.
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = ref - (ref @ n) * n
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    if len(pts) == 0:
        centre, half_a, half_b = -plane.offset * n, 0.5, 0.5
    else:
        med = np.median(pts, axis=0)
        centre = med - (med @ n + plane.offset) * n
        ca, cb = (pts - centre) @ a, (pts - centre) @ b
        half_a = float(np.clip(np.percentile(np.abs(ca), 98), 0.1, 2.0))
        half_b = float(np.clip(np.percentile(np.abs(cb), 98), 0.1, 2.0))
    return np.array(
        [
            centre - half_a * a - half_b * b,
            centre + half_a * a - half_b * b,
            centre + half_a * a + half_b * b,
            centre - half_a * a + half_b * b,
        ]
    )


def project_to_image(
    xyz_base: np.ndarray, K: np.ndarray, base_T_camera: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixel coordinates of (N, 3) base-frame points and an (N,) bool "in front of the
    camera" mask (pixels of points behind the camera are NaN)."""
    pts = np.asarray(xyz_base, dtype=np.float64).reshape(-1, 3)
    cam = transform_points(np.linalg.inv(base_T_camera), pts).astype(np.float64)
    front = cam[:, 2] > 1e-6
    uv = np.full((len(pts), 2), np.nan)
    if front.any():
        uv[front] = project_points(cam[front], np.asarray(K, dtype=np.float64))
    return uv, front
