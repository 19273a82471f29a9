"""Write what the pipeline sees and decides into a Rerun ``.rrd`` recording.

One :class:`RerunLog` owns one ``rerun.RecordingStream`` (never the global one, so several logs
and tests can coexist in one process) with a file sink on a temporary path that is renamed onto
the target on a successful close: a failed job never leaves a half-written log. Entity paths
and timelines are documented in docs/cli/rerun.md; open a log with ``rerun out.rrd``.

Timelines: ``frame`` (sequence: observation index), ``step`` (sequence: action step) and
``stamp`` (timestamp: the recording's stamp). Wall-clock ``log_time``/``log_tick`` are off, so
the content of a log depends on its inputs only.
"""

from __future__ import annotations

import functools
import re
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr

from interseg_cli.atomic import atomic_path
from interseg_cli.io.geometry import transform_points, unproject_depth
from interseg_cli.io.types import PRIMITIVES, CameraInfo, Observation
from interseg_cli.perception.types import PerceivedScene
from interseg_cli.viz import palette
from interseg_cli.viz.errors import VizError
from interseg_cli.viz.layout import DynamicEdges, graph_drawing, plane_patch, project_to_image

XTION = "world/camera/xtion"
XTION_IMAGE = f"{XTION}/image"
BUMBLEBEE = "world/camera/bumblebee"
LEVELS = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$")
_MAX_CLASS_ID = 65535  # Rerun class ids are u16


def _check_name(kind: str, name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise VizError(f"{kind} {name!r} is not a valid entity path part (letters, digits, _ . - and /)")
    return name


def _rigid(T: np.ndarray, what: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise VizError(f"{what} must be a finite (4, 4) matrix, got shape {T.shape}")
    return T


def _class_image(labels: np.ndarray, offset: int, what: str) -> np.ndarray:
    """(H, W) uint16 Rerun class ids: ``label + offset`` (labels below ``-offset`` are invalid)."""
    labels = np.asarray(labels)
    if labels.ndim != 2 or not np.issubdtype(labels.dtype, np.integer):
        raise VizError(f"{what} must be an (H, W) integer label image, got {labels.dtype} {labels.shape}")
    ids = labels.astype(np.int64) + offset
    if ids.size and (ids.min() < 0 or ids.max() > _MAX_CLASS_ID):
        raise VizError(
            f"{what}: labels must lie in {-offset}..{_MAX_CLASS_ID - offset}, "
            f"got {int(labels.min())}..{int(labels.max())}"
        )
    return ids.astype(np.uint16)


@functools.lru_cache(maxsize=64)
def _annotation_context_cached(present: tuple[int, ...], offset: int, prefix: str) -> rr.AnnotationContext:
    infos = [rr.AnnotationInfo(id=0, label="none", color=(0, 0, 0, 0))]
    for cid in present:
        label = cid - offset
        infos.append(rr.AnnotationInfo(id=cid, label=f"{prefix} {label}", color=palette.label_color(label)))
    return rr.AnnotationContext(infos)


def _annotation_context(class_ids: np.ndarray, offset: int, prefix: str) -> rr.AnnotationContext:
    """Names and colours of the class ids present: class 0 is "none" (transparent); class ``c``
    is label ``c - offset`` in the colour :func:`palette.label_color` gives it in the plots.
    Cached: the same label set (e.g. superpixels of a static scene) is converted once."""
    present = np.flatnonzero(np.bincount(np.asarray(class_ids, dtype=np.int64).reshape(-1)))
    return _annotation_context_cached(tuple(int(c) for c in present if c != 0), offset, prefix)


class RerunLog:
    """Context manager writing one ``.rrd`` file.

    Parameters
    ----------
    path : Path
        Target ``.rrd``; written to a temporary file next to it, renamed on :meth:`close`.
    application_id, recording_id : str
        Rerun store identity (``recording_id=None``: a random one).
    jpeg_quality : int or None
        JPEG-compress colour images at this quality (None: lossless raw RGB).
    points_stride : int
        Keep every ``points_stride``-th row and column of organised clouds (file size).
    arrow_length : float
        Length (metres) of the action arrow.
    blueprint : bool
        Store the default viewer layout (:mod:`interseg_cli.viz.blueprint`) in the file.
    """

    def __init__(
        self,
        path: Path,
        *,
        application_id: str = "interseg",
        recording_id: str | None = None,
        jpeg_quality: int | None = 90,
        points_stride: int = 4,
        arrow_length: float = 0.1,
        blueprint: bool = True,
    ) -> None:
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise VizError(f"Rerun log {self.path}: the file name must end in .rrd")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise VizError(f"jpeg_quality must be in 1..100 or None, got {jpeg_quality}")
        if points_stride < 1:
            raise VizError(f"points_stride must be >= 1, got {points_stride}")
        if not arrow_length > 0:
            raise VizError(f"arrow_length must be > 0 metres, got {arrow_length}")
        self.jpeg_quality = jpeg_quality
        self.points_stride = int(points_stride)
        self.arrow_length = float(arrow_length)
        self._camera: tuple[np.ndarray, np.ndarray] | None = None  # (K, base_T_camera)
        self._stack = ExitStack()
        try:
            tmp = self._stack.enter_context(atomic_path(self.path, suffix=".rrd"))
        except OSError as err:
            raise VizError(f"Rerun log {self.path}: cannot create: {err}") from err
        try:
            self._stream = rr.RecordingStream(application_id, recording_id=recording_id)
            self._stream.set_log_time_enabled(False)
            self._stream.set_log_tick_enabled(False)
            layout = None
            if blueprint:
                from interseg_cli.viz.blueprint import default_blueprint

                layout = default_blueprint()
            self._stream.save(tmp, default_blueprint=layout)
        except Exception as err:
            self._stack.close()  # no half-written file left behind
            raise VizError(f"Rerun log {self.path}: cannot start the recording: {err}") from err
        self._closed = False
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> RerunLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self._finish(exc_type, exc, tb)

    def close(self) -> None:
        """Flush the stream and move the finished file onto ``path`` (idempotent)."""
        self._finish(None, None, None)

    def _finish(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._stream.flush()
            self._stream.disconnect()
        finally:
            self._stack.__exit__(exc_type, exc, tb)

    def _log(self, entity: str, *archetypes: Any, static: bool = False) -> None:
        if self._closed:
            raise VizError(f"Rerun log {self.path} is already closed")
        try:
            self._stream.log(entity, *archetypes, static=static, strict=True)
        except Exception as err:  # rerun raises assorted types on bad data in strict mode
            raise VizError(f"Rerun log {self.path}: cannot log {entity}: {err}") from err

    # -- timelines -------------------------------------------------------------------------
    def set_frame(self, frame_index: int, stamp_ns: int) -> None:
        """Put what follows at observation ``frame_index`` and recording time ``stamp_ns``."""
        if int(frame_index) < 0 or int(stamp_ns) < 0:
            raise VizError(f"set_frame: frame {frame_index} and stamp {stamp_ns} must be >= 0")
        self._stream.set_time("frame", sequence=int(frame_index))
        self._stream.set_time("stamp", timestamp=np.datetime64(int(stamp_ns), "ns"))

    def set_step(self, step: int) -> None:
        """Put what follows at action step ``step``."""
        if int(step) < 0:
            raise VizError(f"set_step: step must be >= 0, got {step}")
        self._stream.set_time("step", sequence=int(step))

    # -- sensors ---------------------------------------------------------------------------
    def _log_camera(
        self, entity: str, T: np.ndarray | None, info: CameraInfo | None, hw: tuple[int, int]
    ) -> None:
        if T is not None:
            T = _rigid(T, f"{entity} pose")
            self._log(
                entity,
                rr.Transform3D(
                    translation=T[:3, 3], mat3x3=T[:3, :3], relation=rr.TransformRelation.ParentFromChild
                ),
            )
        if info is not None:
            K = np.asarray(info.K, dtype=np.float64)
            if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
                raise VizError(f"{entity}: camera_info.K must be a finite (3, 3) intrinsic matrix")
            self._log(
                f"{entity}/image",
                rr.Pinhole(image_from_camera=K, resolution=[hw[1], hw[0]], camera_xyz=rr.ViewCoordinates.RDF),
            )

    def _color_image(self, rgb: np.ndarray, what: str) -> rr.Image | rr.EncodedImage:
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or not (rgb.ndim == 2 or (rgb.ndim == 3 and rgb.shape[2] == 3)):
            raise VizError(f"{what} must be (H, W, 3) or (H, W) uint8, got {rgb.dtype} {rgb.shape}")
        img = rr.Image(np.ascontiguousarray(rgb), color_model="L" if rgb.ndim == 2 else "RGB")
        return img.compress(jpeg_quality=self.jpeg_quality) if self.jpeg_quality else img

    def log_observation(self, obs: Observation, *, frame: int | None = None) -> None:
        """Log one view: Xtion pose, intrinsics, colour, depth, base-frame points; the Bumblebee
        image and ground truth when present. Also sets the frame timeline (``frame`` or
        ``obs.index``) and the stamp (``obs.stamp_ns``). A view without depth (organised cloud
        only) logs the cloud's points; a view with neither logs no points."""
        rgb = np.asarray(obs.rgb)
        hw = rgb.shape[:2]
        depth = None if obs.depth is None else np.asarray(obs.depth, dtype=np.float32)
        if depth is not None and (depth.ndim != 2 or depth.shape != hw):
            raise VizError(f"observation {obs.index}: rgb {rgb.shape} and depth {depth.shape} sizes differ")
        T = _rigid(obs.base_T_camera, f"observation {obs.index} base_T_camera")
        self.set_frame(obs.index if frame is None else frame, obs.stamp_ns)
        self._camera = (np.asarray(obs.camera_info.K, dtype=np.float64), T)
        self._log_camera(XTION, T, obs.camera_info, hw)
        self._log(f"{XTION_IMAGE}/rgb", self._color_image(rgb, f"observation {obs.index} rgb"))
        if depth is not None:
            mm: np.ndarray = np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0, neginf=0.0)
            self._log(
                f"{XTION_IMAGE}/depth",
                rr.DepthImage(np.clip(np.round(mm), 0, 65535).astype(np.uint16), meter=1000.0),
            )
        if obs.cloud is not None or depth is not None:
            pts, cols = self._base_points(obs, T)
            self._log("world/points", rr.Points3D(pts, colors=cols, radii=0.002))
        if obs.bumblebee is not None:
            bb = np.asarray(obs.bumblebee.array)
            self._log_camera(BUMBLEBEE, obs.base_T_bumblebee, obs.bumblebee_info, bb.shape[:2])
            self._log(f"{BUMBLEBEE}/image/rgb", self._color_image(bb, "bumblebee image"))
        if obs.instances is not None:
            ids = _class_image(obs.instances, 0, "ground-truth instances")
            if ids.shape != hw:
                raise VizError(f"ground-truth instances {ids.shape} differ from the image {hw}")
            self._log(
                f"{XTION_IMAGE}/ground_truth",
                rr.SegmentationImage(ids, opacity=0.5),
                _annotation_context(ids, 0, "object"),
            )
        if obs.contacts is not None and len(obs.contacts.object_ids):
            self._log_contacts(obs)

    def _base_points(self, obs: Observation, T: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Subsampled finite base-frame points (N, 3) and colours (N, 3) uint8 (or None).

        A cloud whose frame is not ``obs.base_frame`` is taken to be in the Xtion optical frame
        (as recorded by the OpenNI2 driver) and moved by ``base_T_camera``."""
        s = self.points_stride
        cloud = obs.cloud
        if cloud is not None:
            xyz = np.asarray(cloud.xyz, dtype=np.float32)
            rgb = cloud.rgb
            if rgb is None and cloud.organized and xyz.shape[:2] == obs.rgb.shape[:2]:
                rgb = obs.rgb
            in_base = cloud.frame_id == obs.base_frame
        else:
            xyz, rgb, in_base = unproject_depth(obs.depth, obs.camera_info.K), obs.rgb, False
        if xyz.ndim == 3:
            xyz = xyz[::s, ::s].reshape(-1, 3)
            rgb = None if rgb is None else np.asarray(rgb)[::s, ::s].reshape(-1, 3)
        else:
            xyz = xyz.reshape(-1, 3)[:: s * s]
            rgb = None if rgb is None else np.asarray(rgb).reshape(-1, 3)[:: s * s]
        if rgb is not None and len(rgb) != len(xyz):
            rgb = None  # colours of another resolution: leave the points uncoloured
        keep = np.isfinite(xyz).all(axis=1)
        xyz = xyz[keep]
        if not in_base:
            xyz = transform_points(T, xyz)
        return xyz, None if rgb is None else rgb[keep].astype(np.uint8)

    def _log_contacts(self, obs: Observation) -> None:
        c = obs.contacts
        assert c is not None
        ids = np.asarray(c.object_ids, dtype=np.int64).reshape(-1)
        poses = np.asarray(c.poses, dtype=np.float64).reshape(-1, 7)
        if len(poses) != len(ids):
            raise VizError(f"contacts: {len(ids)} object ids but {len(poses)} poses")
        where = {int(i): poses[k, :3] for k, i in enumerate(ids)}
        self._log(
            "world/ground_truth/objects",
            rr.Points3D(
                poses[:, :3],
                colors=palette.label_colors(ids),
                radii=0.008,
                labels=[f"object {i}" for i in ids],
            ),
        )
        pairs = np.asarray(c.pairs, dtype=np.int64).reshape(-1, 2)
        strips = [np.stack([where[a], where[b]]) for a, b in pairs if a in where and b in where]
        self._log("world/ground_truth/contacts", rr.LineStrips3D(strips, radii=0.002))

    # -- perception ------------------------------------------------------------------------
    def log_segmentation(self, name: str, labels: np.ndarray) -> None:
        """Log an (H, W) int label image (-1 = none), e.g. object hypotheses, at
        ``world/camera/xtion/image/<name>``; class id = label + 1."""
        _check_name("segmentation name", name)
        ids = _class_image(labels, 1, f"segmentation {name!r}")
        self._log(
            f"{XTION_IMAGE}/{name}",
            rr.SegmentationImage(ids, opacity=0.5),
            _annotation_context(ids, 1, name.split("/")[-1]),
        )

    def log_scene(self, scene: PerceivedScene, *, dynamic_edges: DynamicEdges | None = None) -> None:
        """Log static perception: clusters and superpixels as segmentation images, the scene
        graph over the image and in 3-D (dynamic edges red), cluster points, the support plane."""
        T = _rigid(scene.base_T_camera, "scene base_T_camera")
        self._camera = (np.asarray(scene.K, dtype=np.float64), T)
        self.log_segmentation("clusters", scene.cluster_labels)
        self.log_segmentation("superpixels", scene.superpixels)
        d = graph_drawing(scene, dynamic_edges)
        node_rgb = palette.label_colors(np.maximum(d.node_cluster, 0))
        edge_rgba = np.where(
            d.edge_dynamic[:, None], palette.DYNAMIC_EDGE_RGBA, palette.RIGID_EDGE_RGBA
        ).astype(np.uint8)
        edge_names = ["dynamic" if x else "rigid" for x in d.edge_dynamic]
        self._log(
            f"{XTION_IMAGE}/graph/nodes",
            rr.Points2D(d.nodes_px, colors=node_rgb, radii=3.0, labels=d.node_labels, show_labels=False),
        )
        self._log(
            f"{XTION_IMAGE}/graph/edges",
            rr.LineStrips2D(
                list(d.edges_px), colors=edge_rgba, radii=1.0, labels=edge_names, show_labels=False
            ),
        )
        self._log(
            "world/graph/nodes",
            rr.Points3D(d.nodes_xyz, colors=node_rgb, radii=0.005, labels=d.node_labels, show_labels=False),
        )
        self._log(
            "world/graph/edges",
            rr.LineStrips3D(
                list(d.edges_xyz), colors=edge_rgba, radii=0.0015, labels=edge_names, show_labels=False
            ),
        )
        labels = np.asarray(scene.cluster_labels)
        pts = np.asarray(scene.points, dtype=np.float32)
        s = self.points_stride
        sub_l, sub_p = labels[::s, ::s].reshape(-1), pts[::s, ::s].reshape(-1, 3)
        keep = (sub_l >= 0) & np.isfinite(sub_p).all(axis=1)
        self._log(
            "world/clusters",
            rr.Points3D(sub_p[keep], colors=palette.label_colors(sub_l[keep]), radii=0.003),
        )
        corners = plane_patch(scene.plane, pts, scene.valid)
        centre = corners.mean(axis=0)
        self._log(
            "world/plane",
            rr.Mesh3D(
                vertex_positions=corners,
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                albedo_factor=palette.PLANE_RGBA,
            ),
        )
        normal = np.asarray(scene.plane.normal, dtype=np.float64)
        self._log(
            "world/plane/normal",
            rr.Arrows3D(origins=[centre], vectors=[normal / np.linalg.norm(normal) * 0.1], radii=0.003),
        )
        self.log_scalars(
            "scene",
            {
                "graphs": len(scene.graphs),
                "vertices": len(d.nodes_px),
                "edges": len(d.edge_dynamic),
                "dynamic_edges": int(d.edge_dynamic.sum()),
            },
        )

    # -- decisions, series, text -----------------------------------------------------------
    def log_decision(
        self,
        step: int,
        *,
        graph_index: int,
        vertex_pos: int,
        vertex_centroid: np.ndarray,
        primitive: str,
        direction: np.ndarray | None,
        probabilities: dict[str, float],
    ) -> None:
        """Log one choice of the policy at action ``step``: the chosen vertex, the primitive as an
        arrow (push direction from the vertex; grasps approach from above, base +z up) in 3-D and
        over the image, and the action probabilities as time series."""
        if primitive not in PRIMITIVES:
            raise VizError(f"log_decision: unknown primitive {primitive!r} (one of {', '.join(PRIMITIVES)})")
        for name, p in probabilities.items():
            if name not in PRIMITIVES:
                raise VizError(f"log_decision: probability for unknown primitive {name!r}")
            if not (np.isfinite(p) and -1e-9 <= p <= 1 + 1e-9):
                raise VizError(f"log_decision: probability of {name} is {p}, not in [0, 1]")
        c = np.asarray(vertex_centroid, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise VizError(f"log_decision: vertex_centroid must be finite (3,), got {c.tolist()}")
        if direction is None:
            vec = np.array([0.0, 0.0, -self.arrow_length])
            origin = c - vec
        else:
            d = np.asarray(direction, dtype=np.float64).reshape(-1)
            n = float(np.linalg.norm(d)) if d.shape == (3,) else float("nan")
            if not np.isfinite(n) or n < 1e-12:
                raise VizError(f"log_decision: direction must be a non-zero (3,) vector, got {d.tolist()}")
            vec, origin = d / n * self.arrow_length, c
        self.set_step(step)
        tag = f"g{graph_index}/v{vertex_pos}"
        self._log(
            "world/action",
            rr.Arrows3D(
                origins=[origin], vectors=[vec], colors=[palette.ACTION_RGBA], radii=0.004, labels=[primitive]
            ),
        )
        self._log(
            "world/action/vertex", rr.Points3D([c], colors=[palette.ACTION_RGBA], radii=0.01, labels=[tag])
        )
        if self._camera is not None:
            uv, front = project_to_image(np.stack([origin, origin + vec]), *self._camera)
            if front.all():
                self._log(
                    f"{XTION_IMAGE}/action",
                    rr.Arrows2D(
                        origins=[uv[0]],
                        vectors=[uv[1] - uv[0]],
                        colors=[palette.ACTION_RGBA],
                        radii=2.0,
                        labels=[primitive],
                    ),
                )
        self.log_scalars("probabilities", {k: float(v) for k, v in probabilities.items()})
        chosen = probabilities.get(primitive)
        ptxt = "" if chosen is None else f" (p={chosen:.3f})"
        self.log_text(f"step {step}: graph {graph_index} vertex {vertex_pos} -> {primitive}{ptxt}")

    def log_scalars(self, prefix: str, values: dict[str, float]) -> None:
        """Log each value as a time series ``plots/<prefix>/<key>`` (rewards, norms...)."""
        _check_name("scalar prefix", prefix)
        for key, value in values.items():
            _check_name(f"scalar key under {prefix!r}", key)
            try:
                v = float(value)
            except (TypeError, ValueError) as err:
                raise VizError(f"scalar plots/{prefix}/{key}: {value!r} is not a number") from err
            self._log(f"plots/{prefix}/{key}", rr.Scalars(v))

    def log_text(self, text: str, level: str = "INFO") -> None:
        """Append a line to the text log entity ``log``."""
        if level not in LEVELS:
            raise VizError(f"log_text: level {level!r} is not one of {', '.join(LEVELS)}")
        self._log("log", rr.TextLog(str(text), level=level))
