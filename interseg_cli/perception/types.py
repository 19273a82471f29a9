"""Data produced by static perception: plane, clusters, superpixels, scene graphs.

Shared by features, online loop, viz and eval. Arrays are never mutated after construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from interseg_cli.io.types import CameraInfo
from interseg_cli.perception.errors import PerceptionError

if TYPE_CHECKING:
    from interseg_cli.perception.table import TableRegion


@dataclass(frozen=True)
class Plane:
    """Support plane ``normal . p + offset = 0`` in the base frame, ``normal`` unit, pointing up
    (towards the camera side)."""

    normal: np.ndarray  # (3,)
    offset: float

    def signed_distance(self, pts: np.ndarray) -> np.ndarray:
        """Height above the plane of points (..., 3), metres."""
        return pts @ self.normal + self.offset


@dataclass
class Vertex:
    """A superpixel vertex of a scene graph.

    ``pixels``: (M,) flat indices into the Xtion image (row-major); ``bbox``: (x0, y0, x1, y1)
    exclusive; ``centroid``/``extent``: base frame, metres; ``hist``: appearance histogram used
    for Bhattacharyya matching (normalised, sums to 1).
    """

    id: int
    pixels: np.ndarray
    bbox: tuple[int, int, int, int]
    centroid: np.ndarray
    extent: np.ndarray
    hist: np.ndarray
    cluster: int = -1


@dataclass
class SceneGraph:
    """Graph of one Euclidean cluster: vertices = superpixels, edges = touching superpixels.

    ``edges``: (E, 2) int array of vertex *positions* (indices into ``vertices``), i < j.
    """

    cluster: int
    vertices: list[Vertex]
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    def adjacency(self) -> np.ndarray:
        """(V, V) symmetric 0/1 float64 adjacency matrix."""
        n = len(self.vertices)
        A = np.zeros((n, n))
        if len(self.edges):
            A[self.edges[:, 0], self.edges[:, 1]] = 1.0
            A[self.edges[:, 1], self.edges[:, 0]] = 1.0
        return A

    def spectral_norm(self) -> float:
        """Largest singular value of the adjacency matrix (0 for a graph without edges)."""
        if len(self.vertices) == 0 or len(self.edges) == 0:
            return 0.0
        return float(np.linalg.norm(self.adjacency(), ord=2))

    def degrees(self) -> np.ndarray:
        """(V,) vertex degrees."""
        return self.adjacency().sum(axis=1).astype(np.int64)

    def max_degree_vertex(self) -> int:
        """Position of the vertex of maximum degree (ties: the largest superpixel)."""
        if not self.vertices:
            raise PerceptionError("an empty scene graph has no max-degree vertex")
        deg = self.degrees()
        sizes = np.array([len(v.pixels) for v in self.vertices])
        order = np.lexsort((-sizes, -deg))
        return int(order[0])


@dataclass(frozen=True)
class ColourCamera:
    """A second colour camera seen with the scene (the Bumblebee2): its image, calibration and
    pose in the base frame. ``rectified``: the image is the rectified one (ROS ``image_rect*``:
    pixels follow ``info.P``), else the raw one (pixels follow ``info.K`` and ``info.D``)."""

    name: str
    rgb: np.ndarray  # (H', W', 3) uint8
    info: CameraInfo
    base_T_camera: np.ndarray  # (4, 4)
    rectified: bool = True


@dataclass
class PerceivedScene:
    """Everything static perception knows about one observation.

    ``points``: (H, W, 3) float32 base-frame points, NaN where depth is missing.
    ``cluster_labels``: (H, W) int32, -1 = not an object (table, background, no depth).
    ``superpixels``: (H, W) int32 superpixel id per pixel inside cluster masks, -1 elsewhere;
    vertex ``id`` values refer to these ids. ``graphs``: one per cluster. ``table``: the
    table's extent on the plane (None when it could not be told); ``noise_scale``: the table's
    depth noise over the sensor model's (>= 1, scales the height threshold). ``colour_camera``:
    the Bumblebee2 view of the same moment when the observation had it with a calibration and a
    pose.
    """

    rgb: np.ndarray
    points: np.ndarray
    valid: np.ndarray
    plane: Plane
    cluster_labels: np.ndarray
    superpixels: np.ndarray
    graphs: list[SceneGraph]
    K: np.ndarray
    base_T_camera: np.ndarray
    timings_ms: dict[str, float] = field(default_factory=dict)
    table: TableRegion | None = None
    noise_scale: float = 1.0
    colour_camera: ColourCamera | None = None
