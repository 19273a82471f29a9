"""Headless cameras: the Xtion (rgb, registered depth with a structured-light noise model,
ground-truth instance ids) and the Bumblebee2 left camera (rectified colour).

Renderers are created once per resolution and reused across frames (shadows are off in the
model: on llvmpipe they cost ~35 ms a frame). Depth noise (Nguyen et al. 2012 axial sigma,
1/8 px disparity quantisation, dropouts at discontinuities and grazing angles) is drawn from a
Generator owned by the caller, so a recording is reproducible from its seed.
"""

from __future__ import annotations

import os
import weakref
from dataclasses import dataclass

import numpy as np

from interseg_cli.sim.errors import SimError
from interseg_cli.io.types import CameraInfo
from interseg_cli.sim.config import SimConfig


def ensure_gl_backend() -> str:
    """Pick MuJoCo's headless GL before mujoco is imported: $MUJOCO_GL if set, else EGL when
    libEGL loads, else OSMesa. (MuJoCo reads the variable once, at import.)"""
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        import ctypes.util

        backend = "egl" if ctypes.util.find_library("EGL") else "osmesa"
        os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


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
    to ``disparity_step`` px, readings dropped outside the range, at grazing angles and, with
    probability ``edge_dropout``, next to depth discontinuities. For P = z (x, y, 1) the normal
    is n = (-fx z_u, -fy z_v, (u - cx) z_u + (v - cy) z_v + z) and n . (x, y, 1) = z, so the
    cosine to the ray is z / (|n| |(x, y, 1)|): no cross products needed.
    """
    z = np.asarray(depth, np.float32)
    h, w = z.shape
    valid = np.isfinite(z) & (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    zv = np.where(valid, z, np.float32(0))
    zu = np.zeros_like(zv)
    zd = np.zeros_like(zv)
    zu[:, 1:-1] = (zv[:, 2:] - zv[:, :-2]) * 0.5
    zd[1:-1, :] = (zv[2:, :] - zv[:-2, :]) * 0.5
    fx, fy, cx, cy = (np.float32(K[0, 0]), np.float32(K[1, 1]), np.float32(K[0, 2]), np.float32(K[1, 2]))
    du = np.arange(w, dtype=np.float32)[None, :] - cx
    dv = np.arange(h, dtype=np.float32)[:, None] - cy
    nz = du * zu + dv * zd + zv
    nn = np.sqrt((fx * zu) ** 2 + (fy * zd) ** 2 + nz**2)
    rr = np.sqrt((du / fx) ** 2 + (dv / fy) ** 2 + 1)
    cos = zv / np.maximum(nn * rr, np.float32(1e-12))
    grazing = cos < np.float32(np.cos(np.deg2rad(cfg.grazing_angle)))
    # discontinuities: relative jump to a 4-neighbour (either side of the edge)
    tol = np.float32(cfg.edge_jump)
    jh = np.abs(zv[:, 1:] - zv[:, :-1]) > tol * np.minimum(zv[:, 1:], zv[:, :-1])
    jv = np.abs(zv[1:, :] - zv[:-1, :]) > tol * np.minimum(zv[1:, :], zv[:-1, :])
    jump = np.zeros((h, w), bool)
    jump[:, 1:] |= jh
    jump[:, :-1] |= jh
    jump[1:, :] |= jv
    jump[:-1, :] |= jv
    # the neighbours of invalid pixels are gradients of garbage: their grazing test is skipped
    grazing &= ~jump
    edge_drop = jump & (rng.random((h, w), dtype=np.float32) < cfg.edge_dropout)
    sigma = np.float32(0.0012) + np.float32(0.0019) * (zv - np.float32(0.4)) ** 2
    noisy = zv + rng.standard_normal((h, w), dtype=np.float32) * sigma
    fb = np.float32(cfg.disparity_focal * cfg.disparity_baseline)
    step = np.float32(cfg.disparity_step)
    disp = np.round(fb / np.where(valid, noisy, np.float32(1)) / step) * step
    keep = valid & ~grazing & ~edge_drop & (disp > 0)
    return np.where(keep, fb / np.where(keep, disp, np.float32(1)), np.float32(np.nan)).astype(np.float32)


def ideal_depth(depth: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """Noise-free depth with only the range limits applied (NaN outside), float32 metres."""
    z = depth.astype(np.float32)
    ok = (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    return np.where(ok, z, np.nan).astype(np.float32)


def _close_all(*renderers) -> None:
    for r in renderers:
        r.close()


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
        # close the GL contexts at exit even if the owner forgets (OSMesa complains otherwise)
        self._finalizer = weakref.finalize(self, _close_all, self._xtion, self._bb)
        # segmentation id -> object id lookup (geoms only; everything else is 0)
        self._geom_object = np.concatenate([geom_object.astype(np.uint16), [0]])
        self._K = xtion_info(cfg).K
        self._model = model

    def render_xtion(self, data, rng: np.random.Generator | None, *, visible: np.ndarray | None = None) -> XtionFrame:
        """Render rgb, depth and instances from the Xtion pose; ``rng`` None = no depth noise.
        ``visible`` (N + 1,) bool masks ids that count as in the scene (removed objects -> 0)."""
        r = self._xtion
        r.update_scene(data, "xtion")
        rgb = r.render().copy()
        raw, seg = self._depth_and_segmentation(r)
        geom = np.where(seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        inst = self._geom_object[geom]  # index -1 hits the trailing 0
        if visible is not None:
            inst = np.where(visible[inst], inst, 0).astype(np.uint16)
        depth = depth_noise(raw, self._K, self.cfg, rng) if rng is not None else ideal_depth(raw, self.cfg)
        return XtionFrame(rgb, depth, inst)

    def _depth_and_segmentation(self, r) -> tuple[np.ndarray, np.ndarray]:
        """Metric depth (H, W) float32 and (H, W, 2) [object id, object type] from ONE render
        pass in segmentation mode (the public Renderer API needs two). Falls back to the public
        API if the Renderer internals this relies on change."""
        mj = self._mj
        try:
            scene, ctx, rect = r._scene, r._mjr_context, r._rect  # noqa: SLF001
        except AttributeError:
            r.enable_depth_rendering()
            depth = r.render().copy()
            r.enable_segmentation_rendering()
            seg = r.render().copy()
            r.disable_segmentation_rendering()
            return depth, seg
        h, w = r.height, r.width
        flags = scene.flags.copy()
        scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            if getattr(r, "_gl_context", None):
                r._gl_context.make_current()  # noqa: SLF001
            rgb = np.empty((h, w, 3), np.uint8)
            zbuf = np.empty((h, w), np.float32)
            mj.mjr_render(rect, scene, ctx)
            mj.mjr_readPixels(rgb, zbuf, rect, ctx)
        finally:
            np.copyto(scene.flags, flags)
        # reverse-Z buffer -> metric depth, as mujoco.Renderer does (float64 for precision)
        m = self._model
        near = np.float32(m.vis.map.znear * m.stat.extent)
        far = np.float32(m.vis.map.zfar * m.stat.extent)
        c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        depth = (d / (zbuf.astype(np.float64) + c)).astype(np.float32)
        segid = rgb[..., 0].astype(np.int32) + rgb[..., 1].astype(np.int32) * 256 + rgb[..., 2].astype(np.int32) * 65536
        ngeom = scene.ngeom
        lut = np.full((ngeom + 1, 2), -1, np.int32)
        for g in scene.geoms[:ngeom]:
            if g.segid != -1:
                lut[g.segid + 1] = (g.objid, g.objtype)
        seg = lut[np.clip(segid, 0, ngeom)]
        # EGL/OSMesa read the framebuffer bottom-up
        return np.flipud(depth), np.flipud(seg)

    def render_bumblebee(self, data) -> np.ndarray:
        """(768, 1024, 3) uint8 rectified left image (rendered with the rectified P intrinsics)."""
        self._bb.update_scene(data, "bumblebee")
        return self._bb.render().copy()

    def render_bumblebee_instances(self, data, *, visible: np.ndarray | None = None) -> np.ndarray:
        """(768, 1024) uint16 ground-truth object id per pixel of the Bumblebee image (0 = none;
        ``visible`` as in :meth:`render_xtion`). Not published by the robot: for measuring how
        well masks projected into that camera land."""
        r = self._bb
        r.update_scene(data, "bumblebee")
        _, seg = self._depth_and_segmentation(r)
        geom = np.where(seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        inst = self._geom_object[geom]
        if visible is not None:
            inst = np.where(visible[inst], inst, 0).astype(np.uint16)
        return inst

    def close(self) -> None:
        self._finalizer()
