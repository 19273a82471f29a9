"""Headless cameras: the Xtion (rgb, registered depth with a structured-light noise model,
ground-truth instance ids) and the Bumblebee2 left camera (rectified colour).

Renderers are created once per resolution and reused across frames (shadows are off in the
model: on llvmpipe they cost ~35 ms a frame). Depth noise (Nguyen et al. 2012 axial sigma,
1/8 px disparity quantisation, dropouts at discontinuities and grazing angles) is drawn from a
Generator owned by the caller, so a recording is reproducible from its seed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from interseg_cli.errors import SimError
from interseg_cli.io.types import CameraInfo
from interseg_cli.sim.config import SimConfig


def ensure_gl_backend() -> str:
    """Pick MuJoCo's headless GL: $MUJOCO_GL if set, else EGL, falling back to OSMesa."""
    backend = os.environ.get("MUJOCO_GL")
    if backend:
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
        return backend
    for candidate in ("egl", "osmesa"):
        os.environ["MUJOCO_GL"] = candidate
        os.environ["PYOPENGL_PLATFORM"] = candidate
        try:
            import mujoco  # noqa: F401  (the backend is chosen at first context creation)

            from mujoco import gl_context  # noqa: F401

            return candidate
        except Exception:  # noqa: BLE001 - try the next backend
            continue
    raise SimError("no headless OpenGL backend: neither EGL nor OSMesa could be loaded")


def xtion_info(cfg: SimConfig, stamp_ns: int = 0) -> CameraInfo:
    """Pinhole CameraInfo of the simulated Xtion (no distortion), frame camera_rgb_optical_frame."""
    w, h = cfg.xtion_size
    f = cfg.xtion_focal
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraInfo(stamp_ns, "camera_rgb_optical_frame", w, h, "plumb_bob", K, np.zeros(5), np.eye(3), P)


def bumblebee_info(cfg: SimConfig, stamp_ns: int = 0) -> CameraInfo:
    """The real BB2 left calibration: K and D of the raw camera, P of the rectified image we publish."""
    w, h = cfg.bumblebee_size
    return CameraInfo(
        stamp_ns, "bumblebee_left_optical_frame", w, h, "plumb_bob",
        np.array(cfg.bumblebee_K, float).reshape(3, 3), np.array(cfg.bumblebee_D, float),
        np.eye(3), np.array(cfg.bumblebee_P, float).reshape(3, 4),
    )


def depth_noise(depth: np.ndarray, K: np.ndarray, cfg: SimConfig, rng: np.random.Generator) -> np.ndarray:
    """Structured-light depth from ideal ``depth`` (H, W) float32 metres; NaN = no reading.

    Axial Gaussian noise sigma_z = 0.0012 + 0.0019 (z - 0.4)^2, disparity d = f b / z quantised
    to ``disparity_step`` px, readings dropped outside the range, at grazing angles (normal from
    depth gradients) and, with probability ``edge_dropout``, next to depth discontinuities.
    """
    z = depth.astype(np.float64)
    valid = np.isfinite(z) & (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    # grazing angle: normal of the back-projected surface against the view ray
    h, w = z.shape
    fx, fy = K[0, 0], K[1, 1]
    zc = np.where(valid, z, np.nan)
    dzdu = np.gradient(zc, axis=1)
    dzdv = np.gradient(zc, axis=0)
    u = (np.arange(w) - K[0, 2])[None, :] / fx
    v = (np.arange(h) - K[1, 2])[:, None] / fy
    # surface normal of (u z, v z, z) ~ cross of its u and v derivatives
    tu = np.stack([z / fx + u * dzdu, v * dzdu, dzdu], -1)
    tv = np.stack([u * dzdv, z / fy + v * dzdv, dzdv], -1)
    n = np.cross(tu, tv)
    ray = np.stack([u * np.ones_like(z), v * np.ones_like(z), np.ones_like(z)], -1)
    cos = np.abs((n * ray).sum(-1)) / (np.linalg.norm(n, axis=-1) * np.linalg.norm(ray, axis=-1) + 1e-12)
    grazing = np.nan_to_num(cos, nan=1.0) < np.cos(np.deg2rad(cfg.grazing_angle))
    # discontinuities: relative jump to a 4-neighbour
    jump = np.zeros_like(valid)
    rel = lambda a, b: np.abs(a - b) > cfg.edge_jump * np.minimum(a, b)  # noqa: E731
    jump[:, 1:] |= rel(z[:, 1:], z[:, :-1])
    jump[:, :-1] |= rel(z[:, 1:], z[:, :-1])
    jump[1:, :] |= rel(z[1:, :], z[:-1, :])
    jump[:-1, :] |= rel(z[1:, :], z[:-1, :])
    edge_drop = jump & (rng.random(z.shape) < cfg.edge_dropout)
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    noisy = z + rng.standard_normal(z.shape) * np.where(valid, sigma, 0.0)
    fb = cfg.disparity_focal * cfg.disparity_baseline
    disp = fb / np.where(valid, noisy, 1.0)
    disp = np.round(disp / cfg.disparity_step) * cfg.disparity_step
    out = fb / disp
    keep = valid & ~grazing & ~edge_drop
    return np.where(keep, out, np.nan).astype(np.float32)


def ideal_depth(depth: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """Noise-free depth with only the range limits applied (NaN outside), float32 metres."""
    z = depth.astype(np.float32)
    ok = (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    return np.where(ok, z, np.nan).astype(np.float32)


@dataclass
class XtionFrame:
    """One rendered Xtion view: rgb (H, W, 3) uint8, depth (H, W) float32 m (NaN = none),
    instances (H, W) uint16 object ids (0 = none)."""

    rgb: np.ndarray
    depth: np.ndarray
    instances: np.ndarray


class Cameras:
    """Reusable renderers of the two head cameras of one compiled model."""

    def __init__(self, model, cfg: SimConfig, geom_object: np.ndarray) -> None:
        ensure_gl_backend()
        import mujoco

        self._mj = mujoco
        self.cfg = cfg
        w, h = cfg.xtion_size
        bw, bh = cfg.bumblebee_size
        try:
            self._xtion = mujoco.Renderer(model, h, w)
            self._bb = mujoco.Renderer(model, bh, bw)
        except Exception as err:  # noqa: BLE001 - GL failures surface as many exception types
            raise SimError(f"cannot create an offscreen renderer ({os.environ.get('MUJOCO_GL')}): {err}") from err
        # segmentation id -> object id lookup (geoms only; everything else is 0)
        self._geom_object = np.concatenate([geom_object.astype(np.uint16), [0]])
        self._K = xtion_info(cfg).K

    def render_xtion(self, data, rng: np.random.Generator | None, *, visible: np.ndarray | None = None) -> XtionFrame:
        """Render rgb, depth and instances from the Xtion pose; ``rng`` None = no depth noise.
        ``visible`` (N + 1,) bool masks ids that count as in the scene (removed objects -> 0)."""
        r = self._xtion
        r.update_scene(data, "xtion")
        rgb = r.render().copy()
        r.enable_depth_rendering()
        raw = r.render().copy()
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        inst = self._geom_object[geom]  # index -1 hits the trailing 0
        if visible is not None:
            inst = np.where(visible[inst], inst, 0).astype(np.uint16)
        depth = depth_noise(raw, self._K, self.cfg, rng) if rng is not None else ideal_depth(raw, self.cfg)
        return XtionFrame(rgb, depth, inst)

    def render_bumblebee(self, data) -> np.ndarray:
        """(768, 1024, 3) uint8 rectified left image (rendered with the rectified P intrinsics)."""
        self._bb.update_scene(data, "bumblebee")
        return self._bb.render().copy()

    def close(self) -> None:
        self._xtion.close()
        self._bb.close()
