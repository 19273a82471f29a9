"""Per-scene work shared by every vertex of one PerceivedScene (computed lazily, once).

The online loop asks for features at many vertices of the same view; colour conversion, Gabor
responses, texton assignments (of the Xtion image and of the Bumblebee2 image with the scene
projected into it), camera-frame depth and the scene's FPFH cloud do not depend on the vertex, so
:class:`SceneCache` computes each at most once per scene.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from interseg_cli.features.action import ObjectCloud
from interseg_cli.features.colour_view import ColourView, projected_view, xtion_view
from interseg_cli.features.config import ColourSource, FeatureConfig
from interseg_cli.features.fpfh import fpfh_at, prepare_cloud
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.io.geometry import finite_rows
from interseg_cli.perception.types import PerceivedScene


def plane_basis(normal: np.ndarray, x_hint: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) rows (x, y, n): an orthonormal frame with z = plane normal and x along the
    projection of ``x_hint`` (base x when None or parallel to the normal)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    for hint in ((x_hint,) if x_hint is not None else ()) + (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        x = np.asarray(hint, dtype=np.float64) - np.dot(hint, n) * n
        if np.linalg.norm(x) > 1e-6:
            break
    x = x / np.linalg.norm(x)
    return np.stack((x, np.cross(n, x), n))


class FpfhCloud:
    """Voxel-downsampled object points of the scene; FPFH computed per point on first request
    (a push box needs a few hundred of the scene's thousands) and kept."""

    def __init__(self, pcd: Any, config: FeatureConfig) -> None:
        self.pcd = pcd
        self.config = config
        self.points = np.asarray(pcd.points, dtype=np.float64).reshape(-1, 3)  # (M, 3) base frame
        self._fpfh = np.zeros((len(self.points), 33), dtype=np.float32)
        self._done = np.zeros(len(self.points), dtype=bool)

    def fpfh_of(self, indices: np.ndarray) -> np.ndarray:
        """(len(indices), 33) float32 FPFH of cloud points ``indices``."""
        idx = np.asarray(indices, dtype=np.int64)
        todo = np.unique(idx[~self._done[idx]])
        if len(todo):
            self._fpfh[todo] = fpfh_at(self.pcd, todo, self.config)
            self._done[todo] = True
        return self._fpfh[idx]


class SceneCache:
    """Lazily computed per-scene arrays for :class:`~interseg_cli.features.vector.FeatureExtractor`."""

    def __init__(self, scene: PerceivedScene, config: FeatureConfig, codebook: TextonCodebook) -> None:
        self.scene = scene
        self.config = config
        self.codebook = codebook
        self.h, self.w = scene.rgb.shape[:2]
        self._xtion: ColourView | None = None
        self._second: ColourView | None = None
        self._cam_z: np.ndarray | None = None
        self._fpfh: FpfhCloud | None = None
        self.object_cloud: ObjectCloud | None = None  # built on first use
        self.vertex_features: dict[int, np.ndarray] = {}  # vertex id -> its feature vector
        # perception's ``valid`` may be looser than "finite point": keep only finite points
        self.valid = np.asarray(scene.valid, dtype=bool) & finite_rows(np.asarray(scene.points))
        self.cam_pos = np.asarray(scene.base_T_camera, dtype=np.float64)[:3, 3]
        self.camera_T_base = np.linalg.inv(np.asarray(scene.base_T_camera, dtype=np.float64))

    @property
    def xtion_view(self) -> ColourView:
        """The Xtion colour image (HSV, textons) of the scene."""
        if self._xtion is None:
            self._xtion = xtion_view(self.scene, self.codebook)
        return self._xtion

    @property
    def hsv_flat(self) -> np.ndarray:
        """(H*W, 3) uint8 HSV of the Xtion image."""
        return self.xtion_view.hsv_flat

    @property
    def texton_labels(self) -> np.ndarray:
        """(H*W,) int16 nearest codeword per pixel of an object cluster of the Xtion image, -1
        elsewhere."""
        return self.xtion_view.texton_labels

    def texton_labels_at(self, pixels: np.ndarray) -> np.ndarray:
        """Codeword indices at flat Xtion pixel indices (outside the clusters assigned too)."""
        return self.xtion_view.texton_labels_at(pixels)

    @property
    def second_view(self) -> ColourView | None:
        """The Bumblebee2 view of the scene when it has one and ``colour_camera`` is ``auto``."""
        cam = self.scene.colour_camera
        if cam is None or self.config.colour_camera is ColourSource.XTION:
            return None
        if self._second is None:
            self._second = projected_view(self.scene, cam, self.codebook)
        return self._second

    def colour_patch(self, xtion_pixels: np.ndarray) -> tuple[ColourView, np.ndarray]:
        """The view and its pixels the colour, texton and entropy blocks of a patch of Xtion
        pixels are computed on: the Bumblebee2 image when the scene has it and the patch covers
        at least ``colour_min_pixels`` of its pixels there, else the Xtion image."""
        view = self.second_view
        if view is not None:
            px = view.pixels_of(xtion_pixels)
            if len(px) >= self.config.colour_min_pixels:
                return view, px
        return self.xtion_view, np.asarray(xtion_pixels, dtype=np.int64)

    @property
    def cam_z(self) -> np.ndarray:
        """(H, W) float64 depth along the optical axis of each pixel's point (NaN = missing)."""
        if self._cam_z is None:
            pts = np.asarray(self.scene.points, dtype=np.float64).reshape(-1, 3)
            R, t = self.camera_T_base[:3, :3], self.camera_T_base[:3, 3]
            self._cam_z = (pts @ R[2] + t[2]).reshape(self.h, self.w)
        return self._cam_z

    @property
    def fpfh_cloud(self) -> FpfhCloud:
        """The voxel-downsampled object-cluster points with normals (once per scene)."""
        if self._fpfh is None:
            obj = (np.asarray(self.scene.cluster_labels).reshape(-1) >= 0) & self.valid.reshape(-1)
            pts = np.asarray(self.scene.points).reshape(-1, 3)[obj].astype(np.float64)
            self._fpfh = FpfhCloud(prepare_cloud(pts, self.cam_pos, self.config), self.config)
        return self._fpfh

    def project(self, pts_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) (u, v) and camera depth (N,) of (N, 3) base-frame points."""
        p = np.asarray(pts_base, dtype=np.float64) @ self.camera_T_base[:3, :3].T + self.camera_T_base[:3, 3]
        z = p[:, 2]
        K = np.asarray(self.scene.K, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack((K[0, 0] * p[:, 0] / z + K[0, 2], K[1, 1] * p[:, 1] / z + K[1, 2]), axis=1)
        return uv, z

    def roi(
        self,
        centre: np.ndarray,
        frame: np.ndarray,
        radius: float,
        heights: tuple[float, float] = (-0.02, 0.25),
    ) -> tuple[int, int, int, int]:
        """Pixel bbox (x0, y0, x1, y1), exclusive, of the box ``centre +- radius`` in the plane
        axes of ``frame`` and ``heights`` along its normal: only these pixels can fall inside."""
        corners = np.array(
            [
                centre + sx * radius * frame[0] + sy * radius * frame[1] + hz * frame[2]
                for sx in (-1, 1)
                for sy in (-1, 1)
                for hz in heights
            ]
        )
        uv, z = self.project(corners)
        if (z <= 1e-6).any() or not np.isfinite(uv).all():
            return 0, 0, self.w, self.h
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        return max(0, x0), max(0, y0), min(self.w, max(0, x1)), min(self.h, max(0, y1))

    def roi_points(self, bbox: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Valid base-frame points (N, 3) float64 in a pixel bbox and their flat pixel indices."""
        x0, y0, x1, y1 = bbox
        if x1 <= x0 or y1 <= y0:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        ok = np.asarray(self.valid[y0:y1, x0:x1]).reshape(-1)
        sub = np.asarray(self.scene.points[y0:y1, x0:x1]).reshape(-1, 3)[ok].astype(np.float64)
        ys, xs = np.divmod(np.flatnonzero(ok), x1 - x0)
        return sub, (ys + y0) * self.w + (xs + x0)
