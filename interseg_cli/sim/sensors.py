"""Headless cameras: the Xtion (rgb, registered depth with a structured-light noise model,
ground-truth instance ids) and the Bumblebee2 left camera (rectified colour).

One offscreen GL context per thread is shared by every :class:`Cameras` (a fresh context costs
~0.2 s on llvmpipe); each Cameras holds one MjrContext for both cameras, and each camera one
MjvScene and reused readback buffers (shadows are off in the model: on llvmpipe they cost ~35 ms
a frame). Depth noise (Nguyen et al. 2012 axial sigma,
1/8 px disparity quantisation, dropouts at discontinuities and grazing angles) is drawn from a
Generator owned by the caller, so a recording is reproducible from its seed.
"""

from __future__ import annotations

import atexit
import os
import threading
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


def draw_noise(shape: tuple[int, int], rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The random numbers :func:`depth_noise` takes from ``rng`` for one (H, W) frame, in its
    order: a uniform and a standard normal float32 array. Drawn ahead (e.g. on a worker thread
    while physics runs) and passed as ``draws``, they give the same depth as drawing inline."""
    return rng.random(shape, dtype=np.float32), rng.standard_normal(shape, dtype=np.float32)


def depth_noise(
    depth: np.ndarray,
    K: np.ndarray,
    cfg: SimConfig,
    rng: np.random.Generator | None,
    draws: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Structured-light depth from ideal ``depth`` (H, W) float32 metres; NaN = no reading.

    Axial Gaussian noise sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 (``io.depth_noise.axial_sigma``), disparity d = f b / z quantised
    to ``disparity_step`` px, readings dropped outside the range, at grazing angles and, with
    probability ``edge_dropout``, next to depth discontinuities. For P = z (x, y, 1) the normal
    is n = (-fx z_u, -fy z_v, (u - cx) z_u + (v - cy) z_v + z) and n . (x, y, 1) = z, so the
    cosine to the ray is z / (|n| |(x, y, 1)|): no cross products needed.

    Whole-image float32 array operations, in place where possible; every frame draws exactly one
    uniform and one normal (H, W) float32 array from ``rng`` (or takes them from ``draws``, see
    :func:`draw_noise`), so the noise stream depends only on how many frames were drawn.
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
    if draws is None:
        if rng is None:
            raise SimError("depth_noise needs a Generator or the frame's draws")
        draws = draw_noise((h, w), rng)
    uniform, normal = draws
    if uniform.shape != (h, w) or normal.shape != (h, w):
        raise SimError(f"noise draws of shape {uniform.shape} for a {(h, w)} depth image")
    edge_drop = uniform < cfg.edge_dropout
    edge_drop &= jump
    sigma = axial_sigma(zv)
    noisy = normal * sigma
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


def ideal_depth(depth: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """Noise-free depth with only the range limits applied (NaN outside), float32 metres."""
    z = depth.astype(np.float32)
    ok = (z > cfg.depth_range[0]) & (z < cfg.depth_range[1])
    return np.where(ok, z, np.nan).astype(np.float32)


_GL = threading.local()  # this thread's shared offscreen GL context (``.ctx``)
_LIVE: list[list[Any]] = []  # [GL context, MjrContext] of every open Cameras, freed at exit


def _shared_gl_context(width: int, height: int) -> Any:
    """This thread's offscreen GL context, made current (None when MuJoCo has no headless GL
    context class, e.g. MUJOCO_GL=glfw without a display). Created once per thread and shared by
    every :class:`Cameras`: on a software renderer (llvmpipe) a fresh context costs ~0.2 s before
    its first frame, a further MjrContext in a warm one ~25 ms. Every Cameras renders into its own
    MjrContext's offscreen framebuffer, so the context's own surface size does not matter."""
    ctx = getattr(_GL, "ctx", None)
    if ctx is None:
        from mujoco import gl_context

        if gl_context.GLContext is None:
            return None
        ctx = gl_context.GLContext(max(int(width), 1), max(int(height), 1))
        _GL.ctx = ctx
        # registered after the context (and the EGL display MuJoCo terminates at exit), so
        # it runs before that: exit handlers run last-registered first
        atexit.register(_free_all)
    ctx.make_current()
    return ctx


def _free_mjr(holder: list[Any]) -> None:
    """Free the MjrContext of ``holder`` ([GL context, MjrContext]) on its GL context, once."""
    ctx, con = holder
    if con is None:
        return
    holder[1] = None
    if holder in _LIVE:
        _LIVE.remove(holder)
    try:
        if ctx is not None:
            ctx.make_current()
        con.free()
    except Exception:  # noqa: BLE001 - at exit the display may be gone: the process frees it all
        pass


def _free_all() -> None:
    """At exit: every MjrContext still open, then this thread's shared GL context."""
    for holder in list(_LIVE):
        _free_mjr(holder)
    ctx = getattr(_GL, "ctx", None)
    if ctx is not None:
        _GL.ctx = None
        try:
            ctx.free()
        except Exception:  # noqa: BLE001 - the process is ending either way
            pass


class _View:
    """One camera's view of a model: its own MjvScene and rect, rendered with the shared
    MjrContext of its :class:`Cameras` (what ``mujoco.Renderer`` holds, without a GL context and
    MjrContext of its own)."""

    def __init__(self, mj: Any, model: Any, camera: str, height: int, width: int) -> None:
        self.height, self.width = int(height), int(width)
        # room for every model geom plus decorations (Renderer's 10000 costs ~20 ms to allocate)
        self.scene = mj.MjvScene(model=model, maxgeom=2 * int(model.ngeom) + 256)
        self.option = mj.MjvOption()
        self.rect = mj.MjrRect(0, 0, self.width, self.height)
        cam_id = mj.mj_name2id(model, mj.mjtObj.mjOBJ_CAMERA.value, camera)
        if cam_id < 0:
            raise SimError(f"the model has no camera {camera!r}")
        self.camera = mj.MjvCamera()
        self.camera.type = mj.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = cam_id
        # per-frame buffers, reused (the images handed out are always fresh arrays)
        self.rgb = np.empty((self.height, self.width, 3), np.uint8)
        self.zbuf = np.empty((self.height, self.width), np.float32)
        self.ids = np.zeros((self.height, self.width, 4), np.uint8)  # rgb ids + a zero byte
        self.ids3 = np.empty((self.height, self.width, 3), np.uint8)


@dataclass
class XtionFrame:
    """One rendered Xtion view: rgb (H, W, 3) uint8, depth (H, W) float32 m (NaN = none),
    instances (H, W) uint16 object ids (0 = none; None when not rendered)."""

    rgb: np.ndarray
    depth: np.ndarray
    instances: np.ndarray | None


class Cameras:
    """Reusable renderers of the two head cameras of one compiled model: one MjrContext (made
    on the thread's shared GL context, see :func:`_shared_gl_context`) and one MjvScene per
    camera."""

    def __init__(self, model: Any, cfg: SimConfig, geom_object: np.ndarray) -> None:
        ensure_gl_backend()
        import mujoco

        self._mj = mujoco
        self._model = model
        self.cfg = cfg
        w, h = cfg.xtion_size
        bw, bh = cfg.bumblebee_size
        bufw, bufh = model.vis.global_.offwidth, model.vis.global_.offheight
        if max(w, bw) > bufw or max(h, bh) > bufh:
            raise SimError(f"camera images larger than the model's {bufw}x{bufh} offscreen framebuffer")
        try:
            ctx = _shared_gl_context(bufw, bufh)
            con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        except Exception as err:  # noqa: BLE001 - GL failures surface as many exception types
            raise SimError(
                f"cannot create an offscreen renderer ({os.environ.get('MUJOCO_GL')}): {err}"
            ) from err
        con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._gl = [ctx, con]
        _LIVE.append(self._gl)
        # free the MjrContext at exit even if the owner forgets (OSMesa complains otherwise)
        self._finalizer = weakref.finalize(self, _free_mjr, self._gl)
        self._xtion = _View(mujoco, model, "xtion", h, w)
        self._bb: _View | None = None  # created on the first Bumblebee2 render: many never ask
        self._bb_size = (bh, bw)
        # segmentation id -> object id lookup (geoms only; everything else is 0)
        self._geom_object = np.concatenate([geom_object.astype(np.uint16), [0]])
        self._K = xtion_info(cfg).K
        m = model
        near = np.float32(m.vis.map.znear * m.stat.extent)
        far = np.float32(m.vis.map.zfar * m.stat.extent)
        self._zc = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        self._zd = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))

    def _bumblebee_view(self) -> _View:
        if self._bb is None:
            self._bb = _View(self._mj, self._model, "bumblebee", *self._bb_size)
        return self._bb

    def _update(self, view: _View, data: Any) -> None:
        """Geometry of ``data`` seen from ``view``'s camera (mjv_updateScene, as Renderer does)."""
        mj = self._mj
        mj.mjv_updateScene(
            self._model, data, view.option, None, view.camera, mj.mjtCatBit.mjCAT_ALL.value, view.scene
        )

    def _context(self) -> Any:
        """The MjrContext, with its GL context current and its offscreen framebuffer bound."""
        ctx, con = self._gl
        if con is None:
            raise SimError("the cameras are closed")
        if ctx is not None:
            ctx.make_current()
        self._mj.mjr_setBuffer(self._mj.mjtFramebuffer.mjFB_OFFSCREEN.value, con)
        return con

    def render_xtion(
        self,
        data: Any,
        rng: np.random.Generator | None,
        *,
        visible: np.ndarray | None = None,
        instances: bool = True,
        draws: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> XtionFrame:
        """Render rgb, depth and instances from the Xtion pose; ``rng`` None = no depth noise
        (``draws``: the frame's noise drawn ahead from ``rng``, see :func:`draw_noise`).
        ``visible`` (N + 1,) bool masks ids that count as in the scene (removed objects -> 0).
        ``instances`` False skips the segmentation pass (one render instead of two) and returns
        ``instances`` None: colour and depth come from the same pass either way."""
        v = self._xtion
        self._update(v, data)
        rgb, raw = self._colour_pass(v, depth=True)
        assert raw is not None
        inst = self._instance_pass(v, visible) if instances else None
        if rng is None and draws is None:
            depth = ideal_depth(raw, self.cfg)
        else:
            depth = depth_noise(raw, self._K, self.cfg, rng, draws)
        return XtionFrame(rgb, depth, inst)

    def _colour_pass(self, v: _View, *, depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb (H, W, 3) uint8, metric depth (H, W) float32 or None) read back from ONE colour
        pass of the scene last updated into ``v`` (the public Renderer API needs two passes)."""
        mj = self._mj
        con = self._context()
        mj.mjr_render(v.rect, v.scene, con)
        mj.mjr_readPixels(v.rgb, v.zbuf if depth else None, v.rect, con)
        # EGL/OSMesa read the framebuffer bottom-up
        rgb = v.rgb[::-1].copy()
        if not depth:
            return rgb, None
        # reverse-Z buffer -> metric depth, as mujoco.Renderer does (float64 for precision)
        z = v.zbuf[::-1].astype(np.float64)
        z += self._zc
        np.divide(self._zd, z, out=z)
        return rgb, z.astype(np.float32)

    def _instance_pass(self, v: _View, visible: np.ndarray | None) -> np.ndarray:
        """(H, W) uint16 object id per pixel (0 = none; ``visible`` masks ids out) from one
        segmentation pass of the scene last updated into ``v``: the id colours are decoded
        straight to object ids through one per-frame lookup table."""
        mj = self._mj
        scene = v.scene
        con = self._context()
        flags = scene.flags.copy()
        scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mj.mjr_render(v.rect, scene, con)
            mj.mjr_readPixels(v.ids3, None, v.rect, con)
        finally:
            np.copyto(scene.flags, flags)
        ngeom = scene.ngeom
        # segid + 1 -> object id: geoms of an object, 0 for background and anything else
        lut = np.zeros(ngeom + 1, np.uint16)
        geom_type = int(mj.mjtObj.mjOBJ_GEOM)
        for g in scene.geoms[:ngeom]:
            if g.segid != -1 and g.objtype == geom_type:
                lut[g.segid + 1] = self._geom_object[g.objid]
        if visible is not None:
            lut = np.where(visible[lut], lut, 0).astype(np.uint16)
        v.ids[..., :3] = v.ids3
        segid = v.ids.view("<u4")[..., 0]  # r + 256 g + 65536 b
        np.minimum(segid, ngeom, out=segid)
        return lut[segid[::-1]]

    def render_bumblebee(self, data: Any) -> np.ndarray:
        """(768, 1024, 3) uint8 rectified left image (rendered with the rectified P intrinsics)."""
        v = self._bumblebee_view()
        self._update(v, data)
        rgb, _ = self._colour_pass(v, depth=False)
        return rgb

    def gl_renderer(self) -> str:
        """The OpenGL renderer and version the cameras render with (e.g. llvmpipe = software,
        a GPU's name under hardware EGL), "unknown" if PyOpenGL cannot ask."""
        try:
            from OpenGL import GL

            self._context()
            name, version = GL.glGetString(GL.GL_RENDERER), GL.glGetString(GL.GL_VERSION)
            return f"{os.environ.get('MUJOCO_GL', '?')}: {name.decode()} ({version.decode()})"
        except Exception:  # noqa: BLE001 - informational only
            return f"{os.environ.get('MUJOCO_GL', '?')}: unknown"

    def render_bumblebee_instances(self, data: Any, *, visible: np.ndarray | None = None) -> np.ndarray:
        """(768, 1024) uint16 ground-truth object id per pixel of the Bumblebee image (0 = none;
        ``visible`` as in :meth:`render_xtion`). Not published by the robot: for measuring how
        well masks projected into that camera land."""
        v = self._bumblebee_view()
        self._update(v, data)
        return self._instance_pass(v, visible)

    def close(self) -> None:
        self._finalizer()
