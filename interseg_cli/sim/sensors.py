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
from functools import lru_cache
from typing import Any

import numpy as np

from interseg_cli.io.depth_noise import axial_sigma
from interseg_cli.io.types import CameraInfo
from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.errors import SimError
from interseg_cli.sim.gl import ensure_gl_backend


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
        stamp_ns,
        "bumblebee_left_optical_frame",
        w,
        h,
        "plumb_bob",
        np.array(cfg.bumblebee_K, float).reshape(3, 3),
        np.array(cfg.bumblebee_D, float),
        np.eye(3),
        np.array(cfg.bumblebee_P, float).reshape(3, 4),
    )


@lru_cache(maxsize=8)
def _ray_geometry(
    h: int, w: int, fx: float, fy: float, cx: float, cy: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(du, dv, |(x, y, 1)|) of an (h, w) pinhole image, float32, read-only: the per-pixel
    offsets from the principal point and the ray-length factor, the same for every frame."""
    fx32, fy32, cx32, cy32 = (np.float32(v) for v in (fx, fy, cx, cy))
    du = np.arange(w, dtype=np.float32)[None, :] - cx32
    dv = np.arange(h, dtype=np.float32)[:, None] - cy32
    rr = np.sqrt((du / fx32) ** 2 + (dv / fy32) ** 2 + 1)
    for a in (du, dv, rr):
        a.setflags(write=False)
    return du, dv, rr


def depth_noise(depth: np.ndarray, K: np.ndarray, cfg: SimConfig, rng: np.random.Generator) -> np.ndarray:
    """Structured-light depth from ideal ``depth`` (H, W) float32 metres; NaN = no reading.

    Axial Gaussian noise sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 (``io.depth_noise.axial_sigma``), disparity d = f b / z quantised
    to ``disparity_step`` px, readings dropped outside the range, at grazing angles and, with
    probability ``edge_dropout``, next to depth discontinuities. For P = z (x, y, 1) the normal
    is n = (-fx z_u, -fy z_v, (u - cx) z_u + (v - cy) z_v + z) and n . (x, y, 1) = z, so the
    cosine to the ray is z / (|n| |(x, y, 1)|): no cross products needed.

    Whole-image float32 array operations, in place where possible; every frame draws exactly one
    uniform and one normal (H, W) float32 array from ``rng``, so the noise stream depends only on
    how many frames were drawn.
    """
    z = np.asarray(depth, np.float32)
    h, w = z.shape
    valid = (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])  # False for NaN and inf
    invalid = ~valid
    zv = z.copy()
    np.copyto(zv, np.float32(0), where=invalid)
    fx, fy = np.float32(K[0, 0]), np.float32(K[1, 1])
    du, dv, rr = _ray_geometry(h, w, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    zu = np.zeros_like(zv)
    zd = np.zeros_like(zv)
    np.subtract(zv[:, 2:], zv[:, :-2], out=zu[:, 1:-1])
    zu *= np.float32(0.5)
    np.subtract(zv[2:, :], zv[:-2, :], out=zd[1:-1, :])
    zd *= np.float32(0.5)
    nz = du * zu  # (u - cx) z_u + (v - cy) z_v + z
    nz += dv * zd
    nz += zv
    np.multiply(zu, fx, out=zu)  # |n|^2 = (fx z_u)^2 + (fy z_v)^2 + nz^2, accumulated in zu
    np.square(zu, out=zu)
    np.multiply(zd, fy, out=zd)
    np.square(zd, out=zd)
    zu += zd
    np.square(nz, out=nz)
    zu += nz
    nn = np.sqrt(zu, out=zu)
    nn *= rr
    np.maximum(nn, np.float32(1e-12), out=nn)
    cos = np.divide(zv, nn, out=nn)
    grazing = cos < np.float32(np.cos(np.deg2rad(cfg.grazing_angle)))
    # discontinuities: relative jump to a 4-neighbour (either side of the edge)
    tol = np.float32(cfg.edge_jump)
    right, left = zv[:, 1:], zv[:, :-1]
    jh = np.abs(right - left) > tol * np.minimum(right, left)
    below, above = zv[1:, :], zv[:-1, :]
    jv = np.abs(below - above) > tol * np.minimum(below, above)
    jump = np.zeros((h, w), bool)
    jump[:, 1:] |= jh
    jump[:, :-1] |= jh
    jump[1:, :] |= jv
    jump[:-1, :] |= jv
    # the neighbours of invalid pixels are gradients of garbage: their grazing test is skipped
    grazing &= ~jump
    edge_drop = rng.random((h, w), dtype=np.float32) < cfg.edge_dropout
    edge_drop &= jump
    sigma = axial_sigma(zv)
    noisy = rng.standard_normal((h, w), dtype=np.float32)
    noisy *= sigma
    noisy += zv
    fb = np.float32(cfg.disparity_focal * cfg.disparity_baseline)
    step = np.float32(cfg.disparity_step)
    np.copyto(noisy, np.float32(1), where=invalid)
    disp = np.divide(fb, noisy, out=noisy)  # disparity quantised to 1/step px
    disp /= step
    np.round(disp, out=disp)
    disp *= step
    drop = invalid | grazing
    drop |= edge_drop
    drop |= disp <= 0
    np.copyto(disp, np.float32(1), where=drop)
    out = np.divide(fb, disp, out=disp)
    np.copyto(out, np.float32(np.nan), where=drop)
    return out


def skip_noise(shape: tuple[int, int], rng: np.random.Generator) -> None:
    """Advance ``rng`` exactly as :func:`depth_noise` does for one (H, W) frame, without
    computing it: a frame that is not rendered leaves the noise of later frames unchanged."""
    rng.random(shape, dtype=np.float32)
    rng.standard_normal(shape, dtype=np.float32)


def ideal_depth(depth: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """Noise-free depth with only the range limits applied (NaN outside), float32 metres."""
    z = depth.astype(np.float32)
    ok = (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    return np.where(ok, z, np.nan).astype(np.float32)


def _close_all(renderers: list) -> None:
    for r in renderers:
        r.close()
    renderers.clear()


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
        self._model = model
        self.cfg = cfg
        w, h = cfg.xtion_size
        bw, bh = cfg.bumblebee_size
        self._renderers: list = []
        # close the GL contexts at exit even if the owner forgets (OSMesa complains otherwise)
        self._finalizer = weakref.finalize(self, _close_all, self._renderers)
        self._xtion = self._renderer(model, h, w)
        self._bb: Any = None  # created on the first Bumblebee2 render: many consumers never ask
        self._bb_size = (bh, bw)
        # segmentation id -> object id lookup (geoms only; everything else is 0)
        self._geom_object = np.concatenate([geom_object.astype(np.uint16), [0]])
        self._K = xtion_info(cfg).K

    def render_xtion(
        self,
        data,
        rng: np.random.Generator | None,
        *,
        visible: np.ndarray | None = None,
        instances: bool = True,
    ) -> XtionFrame:
        """Render rgb, depth and instances from the Xtion pose; ``rng`` None = no depth noise.
        ``visible`` (N + 1,) bool masks ids that count as in the scene (removed objects -> 0).
        ``instances`` False skips the segmentation pass (one render instead of two) and returns
        ``instances`` None: colour and depth come from the same pass either way."""
        r = self._xtion
        r.update_scene(data, "xtion")
        rgb, raw, seg = self._render_passes(r, instances)
        inst = None
        if seg is not None:
            geom = np.where(seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
            inst = self._geom_object[geom]  # index -1 hits the trailing 0
            if visible is not None:
                inst = np.where(visible[inst], inst, 0).astype(np.uint16)
        depth = depth_noise(raw, self._K, self.cfg, rng) if rng is not None else ideal_depth(raw, self.cfg)
        return XtionFrame(rgb, depth, inst)  # type: ignore[arg-type]

    def _render_passes(self, r, segmentation: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(rgb (H, W, 3) uint8, metric depth (H, W) float32, [object id, object type] (H, W, 2)
        or None): colour and depth read back from ONE colour pass, the ids from one pass in
        segmentation mode (the public Renderer API needs three passes). Falls back to the public
        API if the Renderer internals this relies on change."""
        mj = self._mj
        try:
            scene, ctx, rect = r._scene, r._mjr_context, r._rect  # noqa: SLF001
        except AttributeError:
            rgb = r.render().copy()
            r.enable_depth_rendering()
            depth = r.render().copy()
            r.disable_depth_rendering()
            seg = None
            if segmentation:
                r.enable_segmentation_rendering()
                seg = r.render().copy()
                r.disable_segmentation_rendering()
            return rgb, depth, seg
        h, w = r.height, r.width
        if getattr(r, "_gl_context", None):
            r._gl_context.make_current()  # noqa: SLF001
        rgb = np.empty((h, w, 3), np.uint8)
        zbuf = np.empty((h, w), np.float32)
        mj.mjr_render(rect, scene, ctx)
        mj.mjr_readPixels(rgb, zbuf, rect, ctx)
        seg = None
        if segmentation:
            flags = scene.flags.copy()
            scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
            scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True
            ids = np.empty((h, w, 3), np.uint8)
            try:
                mj.mjr_render(rect, scene, ctx)
                mj.mjr_readPixels(ids, None, rect, ctx)
            finally:
                np.copyto(scene.flags, flags)
            segid = (
                ids[..., 0].astype(np.int32)
                + ids[..., 1].astype(np.int32) * 256
                + ids[..., 2].astype(np.int32) * 65536
            )
            ngeom = scene.ngeom
            lut = np.full((ngeom + 1, 2), -1, np.int32)
            for g in scene.geoms[:ngeom]:
                if g.segid != -1:
                    lut[g.segid + 1] = (g.objid, g.objtype)
            seg = np.flipud(lut[np.clip(segid, 0, ngeom)])
        # reverse-Z buffer -> metric depth, as mujoco.Renderer does (float64 for precision)
        m = self._model
        near = np.float32(m.vis.map.znear * m.stat.extent)
        far = np.float32(m.vis.map.zfar * m.stat.extent)
        c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        depth = (d / (zbuf.astype(np.float64) + c)).astype(np.float32)
        # EGL/OSMesa read the framebuffer bottom-up
        return np.ascontiguousarray(np.flipud(rgb)), np.flipud(depth), seg

    def _renderer(self, model, h: int, w: int):
        """A reusable offscreen renderer (its GL context and buffers live as long as this)."""
        try:
            r = self._mj.Renderer(model, h, w)
        except Exception as err:  # noqa: BLE001 - GL failures surface as many exception types
            raise SimError(
                f"cannot create an offscreen renderer ({os.environ.get('MUJOCO_GL')}): {err}"
            ) from err
        self._renderers.append(r)
        return r

    def render_bumblebee(self, data) -> np.ndarray:
        """(768, 1024, 3) uint8 rectified left image (rendered with the rectified P intrinsics)."""
        if self._bb is None:
            self._bb = self._renderer(self._model, *self._bb_size)
        self._bb.update_scene(data, "bumblebee")
        return self._bb.render().copy()

    def gl_renderer(self) -> str:
        """The OpenGL renderer and version the cameras render with (e.g. llvmpipe = software,
        a GPU's name under hardware EGL), "unknown" if PyOpenGL cannot ask."""
        try:
            from OpenGL import GL

            ctx = getattr(self._xtion, "_gl_context", None)
            if ctx is not None:
                ctx.make_current()
            name, version = GL.glGetString(GL.GL_RENDERER), GL.glGetString(GL.GL_VERSION)
            return f"{os.environ.get('MUJOCO_GL', '?')}: {name.decode()} ({version.decode()})"
        except Exception:  # noqa: BLE001 - informational only
            return f"{os.environ.get('MUJOCO_GL', '?')}: unknown"

    def render_bumblebee_instances(self, data, *, visible: np.ndarray | None = None) -> np.ndarray:
        """(768, 1024) uint16 ground-truth object id per pixel of the Bumblebee image (0 = none;
        ``visible`` as in :meth:`render_xtion`). Not published by the robot: for measuring how
        well masks projected into that camera land."""
        if self._bb is None:
            self._bb = self._renderer(self._model, *self._bb_size)
        r = self._bb
        r.update_scene(data, "bumblebee")
        _, _, seg = self._render_passes(r, True)
        geom = np.where(seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        inst = self._geom_object[geom]
        if visible is not None:
            inst = np.where(visible[inst], inst, 0).astype(np.uint16)
        return inst

    def close(self) -> None:
        self._finalizer()
