"""Synthetic RGB-D tabletop scenes with exact answers: boxes on a plane, ray-cast in numpy.

Used by the perception tests and the benchmark where the simulator is not needed: the table is
the base plane z = 0, every box has a known instance id, and a box can be moved to make the
frames of a push for tracking. Colour = box colour x Lambert shading x per-box stripes + noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from interseg_cli.io.types import CameraInfo, Observation


@dataclass(frozen=True)
class Box:
    """An upright box standing on the table: centre (x, y) metres, size (sx, sy, sz), yaw rad."""

    center: tuple[float, float]
    size: tuple[float, float, float]
    yaw: float
    color: tuple[int, int, int]
    stripes: float = 0.0  # stripe period in metres (0 = plain)

    def moved(self, dx: float, dy: float) -> Box:
        return replace(self, center=(self.center[0] + dx, self.center[1] + dy))


def look_at(eye: Sequence[float], target: Sequence[float]) -> np.ndarray:
    """(4, 4) base_T_camera of an optical frame (z forward, x right, y down) at ``eye``."""
    eye_a, tgt = np.asarray(eye, float), np.asarray(target, float)
    z = tgt - eye_a
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack((x, y, z), axis=1)
    T[:3, 3] = eye_a
    return T


def default_camera(width: int = 640, height: int = 480) -> tuple[CameraInfo, np.ndarray]:
    """An Xtion-like camera (f = 525 px at 640x480) 0.75 m from the table centre, 50 deg down."""
    f = 525.0 * width / 640.0
    K = np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1]])
    info = CameraInfo(
        0,
        "camera_rgb_optical_frame",
        width,
        height,
        "plumb_bob",
        K,
        np.zeros(5),
        np.eye(3),
        np.hstack((K, np.zeros((3, 1)))),
    )
    return info, look_at((0.0, -0.48, 0.58), (0.0, 0.0, 0.0))


def render(
    boxes: Sequence[Box],
    info: CameraInfo,
    base_T_camera: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    depth_noise: float = 0.001,
    table_half: tuple[float, float] = (0.6, 0.45),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray-cast the scene: rgb (H, W, 3) uint8, depth (H, W) float32 metres (NaN = no hit),
    instances (H, W) uint16 (box i -> id i + 1, table/background 0)."""
    h, w = info.height, info.width
    K = info.K
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    d_cam = np.stack(((u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)), -1)
    R, o = base_T_camera[:3, :3], base_T_camera[:3, 3]
    d = d_cam.reshape(-1, 3) @ R.T  # ray directions in base; parameter t is the depth
    depth = np.full(h * w, np.inf)
    inst = np.zeros(h * w, dtype=np.uint16)
    normal = np.zeros((h * w, 3))
    # table top z = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t_tab = -o[2] / d[:, 2]
    hit = o[None, :] + t_tab[:, None] * d
    on_tab = (t_tab > 0) & (np.abs(hit[:, 0]) < table_half[0]) & (np.abs(hit[:, 1]) < table_half[1])
    depth[on_tab] = t_tab[on_tab]
    normal[on_tab] = (0, 0, 1)
    base_col = np.zeros((h * w, 3))
    base_col[on_tab] = (150, 135, 110)
    for i, b in enumerate(boxes):
        c, s = np.cos(b.yaw), np.sin(b.yaw)
        Rb = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        ctr = np.array([b.center[0], b.center[1], b.size[2] / 2])
        ol = (o - ctr) @ Rb  # ray origin, direction in the box frame
        dl = d @ Rb
        half = np.asarray(b.size) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - ol) / dl
            t2 = (half - ol) / dl
        tlo, thi = np.minimum(t1, t2), np.maximum(t1, t2)
        tmin, tmax = tlo.max(axis=1), thi.min(axis=1)
        hitb = (tmax >= tmin) & (tmin > 0) & (tmin < depth)
        if not hitb.any():
            continue
        axis = tlo[hitb].argmax(axis=1)
        nl = np.zeros((int(hitb.sum()), 3))
        nl[np.arange(len(axis)), axis] = -np.sign(dl[hitb][np.arange(len(axis)), axis])
        depth[hitb] = tmin[hitb]
        inst[hitb] = i + 1
        normal[hitb] = nl @ Rb.T
        col = np.tile(np.asarray(b.color, float), (int(hitb.sum()), 1))
        if b.stripes > 0:
            p = ol[None, :] + tmin[hitb][:, None] * dl[hitb]
            band = (np.floor((p[:, 0] + p[:, 1] + p[:, 2]) / b.stripes) % 2).astype(bool)
            col[band] *= 0.55
        base_col[hitb] = col
    light = np.array([0.3, -0.5, 0.8])
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.clip(normal @ light, 0, 1)
    rgb = base_col * shade[:, None]
    rng = rng if rng is not None else np.random.default_rng(0)
    rgb += rng.normal(0, 3.0, rgb.shape)
    rgb = np.clip(rgb, 0, 255).astype(np.uint8).reshape(h, w, 3)
    finite = np.isfinite(depth)
    if depth_noise > 0:
        depth[finite] += rng.normal(0, depth_noise, int(finite.sum())) * depth[finite] ** 2
    depth[~finite] = np.nan
    return rgb, depth.astype(np.float32).reshape(h, w), inst.reshape(h, w)


def observation(
    boxes: Sequence[Box],
    rng: np.random.Generator | None = None,
    *,
    width: int = 640,
    height: int = 480,
    depth_noise: float = 0.001,
) -> Observation:
    """An Observation (with ground-truth ``instances``) of ``boxes`` from the default camera."""
    info, T = default_camera(width, height)
    rgb, depth, inst = render(boxes, info, T, rng, depth_noise=depth_noise)
    return Observation(stamp_ns=0, rgb=rgb, depth=depth, camera_info=info, base_T_camera=T, instances=inst)


def demo_boxes() -> list[Box]:
    """Five boxes: a touching pair, a touching triple in a row (one striped) and nothing else."""
    return [
        Box((-0.12, 0.02), (0.08, 0.06, 0.10), 0.3, (200, 40, 40)),
        Box(
            (-0.12 + 0.04 * np.cos(0.3) + 0.035, 0.02 + 0.04 * np.sin(0.3) + 0.01),
            (0.06, 0.07, 0.06),
            0.3,
            (40, 170, 60),
            0.02,
        ),
        Box((0.10, 0.08), (0.07, 0.07, 0.12), 0.0, (40, 70, 200)),
        Box((0.17, 0.08), (0.07, 0.05, 0.05), 0.0, (220, 190, 40)),
        Box((0.05, -0.12), (0.10, 0.05, 0.04), -0.5, (160, 60, 180), 0.015),
    ]


def push_sequence(
    n: int = 8, *, index: int = 3, step: float = 0.01, seed: int = 0
) -> tuple[Observation, list[Observation]]:
    """A push with known motion: the demo scene, then ``n`` views with box ``index`` (the
    yellow one, touching the blue) moved ``step`` metres further along +x each."""
    rng = np.random.default_rng(seed)
    boxes = demo_boxes()
    first = observation(boxes, rng)
    frames = []
    for k in range(1, n + 1):
        moved = list(boxes)
        moved[index] = boxes[index].moved(step * k, 0.0)
        frames.append(observation(moved, rng))
    return first, frames
