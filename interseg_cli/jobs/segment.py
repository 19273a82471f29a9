"""``segment``: static perception of RGB-D views and what a user keeps from it.

Inputs are recordings (every synchronised observation, or one), RGB-D frame folders
(``rgb.png``, ``depth.png``, ``camera.json``), folders of such folders, and glob patterns of
any of these. Per frame the job returns a JSON-able summary (plane, clusters, graphs, and per
object hypothesis its pixel count, 3-D centroid and bounding boxes) and can write an overlay PNG
(clusters, superpixel edges, graph) and two 16-bit label PNGs (object hypotheses and clusters,
0 = none), each written atomically.
"""

from __future__ import annotations

import glob
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.atomic import atomic_path
from interseg_cli.errors import InterSegError
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.types import Episode, Observation
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import graph_stats, object_hypotheses
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.realrgbd import is_rgbd_folder, load_rgbd_folder
from interseg_cli.perception.types import PerceivedScene


@dataclass(frozen=True)
class FrameRef:
    """One frame to segment: ``source`` path and observation index ``frame`` in it."""

    source: Path
    frame: int

    @property
    def name(self) -> str:
        """File-name stem of this frame's outputs: ``<source name>_<frame:04d>``."""
        stem = self.source.name if self.source.is_dir() else self.source.stem
        return f"{stem}_{self.frame:04d}"


def expand_inputs(patterns: list[str]) -> list[Path]:
    """Paths named by ``patterns``: existing paths as they are, a folder holding RGB-D frame
    folders (and no frame of its own) as its sorted frame folders, otherwise a glob pattern's
    sorted matches. A pattern matching nothing is an error naming it."""
    out: list[Path] = []
    for pat in patterns:
        p = Path(pat)
        if p.exists():
            matches = [p]
        else:
            matches = [Path(m) for m in sorted(glob.glob(pat))]
            if not matches:
                raise RecordingError(f"{pat}: no such file or folder")
        for m in matches:
            if m.is_dir() and not is_rgbd_folder(m) and not _is_bag_dir(m):
                subs = sorted(d for d in m.iterdir() if is_rgbd_folder(d))
                if subs:
                    out.extend(subs)
                    continue
            out.append(m)
    return list(dict.fromkeys(out))


def _is_bag_dir(path: Path) -> bool:
    """A ROS 2 bag folder (metadata.yaml)."""
    return (path / "metadata.yaml").is_file()


class FrameSource:
    """Observations of the inputs: every frame with ``all_frames``, else frame ``frame`` of each
    input. Recordings are opened once, when ``refs`` lists them, with the topic profile and
    ``[sync]`` of ``pipeline`` (the defaults without one); ``recover`` reads what is whole of a
    truncated recording, ``verify`` checks its CRCs."""

    def __init__(
        self,
        paths: list[Path],
        *,
        frame: int = 0,
        all_frames: bool = False,
        pipeline: PipelineConfig | None = None,
        recover: bool = False,
        verify: bool = True,
    ) -> None:
        self._pipeline = pipeline
        self._recover, self._verify = recover, verify
        self._episodes: dict[Path, Episode] = {}
        self.refs: list[FrameRef] = []
        for path in paths:
            if is_rgbd_folder(path):
                if frame != 0 and not all_frames:
                    raise InterSegError(f"--frame {frame}: {path} is a single RGB-D frame (use --frame 0)")
                self.refs.append(FrameRef(path, 0))
                continue
            if path.is_dir() and (path / "rgb.png").exists():
                load_rgbd_folder(path)  # raises the error naming what is missing
            episode = self._episode(path)
            n = len(episode.observations)
            if n == 0:
                raise RecordingError(f"{path}: the recording holds no synchronised RGB-D observation")
            if all_frames:
                self.refs.extend(FrameRef(path, k) for k in range(n))
            elif not -n <= frame < n:
                raise InterSegError(f"--frame {frame}: {path} has {n} observation(s) (0..{n - 1})")
            else:
                self.refs.append(FrameRef(path, frame % n))

    def _episode(self, path: Path) -> Episode:
        if path not in self._episodes:
            from interseg_cli.io.episode import load_episode
            from interseg_cli.io.profile import load_profile

            if self._pipeline is None:
                self._episodes[path] = load_episode(path, recover=self._recover, verify=self._verify)
            else:
                self._episodes[path] = load_episode(
                    path,
                    profile=load_profile(self._pipeline.profile),
                    sync=self._pipeline.sync,
                    recover=self._recover,
                    verify=self._verify,
                )
        return self._episodes[path]

    def observation(self, ref: FrameRef) -> Observation:
        """The observation of one frame."""
        if is_rgbd_folder(ref.source):
            return load_rgbd_folder(ref.source)
        return self._episode(ref.source).observations[ref.frame]


def column_quantiles(p: np.ndarray, qs: tuple[float, ...]) -> list[np.ndarray]:
    """Per quantile in ``qs`` (0..1) the (3,) float64 column quantiles of (N, 3) finite float
    ``p`` with the values and arithmetic of ``np.quantile`` of ``p`` as float64, axis 0 (linear
    method; q = 0.5: ``np.median``, the mean of the two middle values): one partition for all of
    them, in ``p``'s own type (float32 order statistics are those of the float64 values), and no
    ``numpy.ma`` import (``np.percentile`` and ``np.median`` load it on first use, ~15 ms of a
    cold ``segment``)."""
    n = len(p)
    spots = []
    for q in qs:
        v = (n - 1) * q
        i0 = min(int(np.floor(v)), n - 1)
        spots.append((i0, min(i0 + 1, n - 1), v - i0))
    part = np.partition(p, sorted({i for a, b, _ in spots for i in (a, b)}), axis=0)
    out = []
    for q, (i0, i1, g) in zip(qs, spots):
        a, b = part[i0].astype(np.float64), part[i1].astype(np.float64)
        if q == 0.5:
            out.append((a + b) / 2 if n % 2 == 0 else a)
            continue
        d = b - a
        out.append(a + d * g if g < 0.5 else b - d * (1 - g))
    return out


def object_table(scene: PerceivedScene, labels: np.ndarray) -> list[dict[str, Any]]:
    """Per object hypothesis (label >= 1 of ``labels``): its id, cluster, pixel count, 3-D
    centroid (median of its valid points, base frame, metres), pixel bounding box [x0, y0, x1,
    y1) and 3-D axis-aligned bounding box (2nd-98th percentile of its valid points)."""
    flat = labels.ravel()
    idx = np.flatnonzero(flat > 0)
    if len(idx) == 0:
        return []
    order = idx[np.argsort(flat[idx], kind="stable")]
    lab = flat[order]
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    ends = np.r_[starts[1:], len(order)]
    w = labels.shape[1]
    pts = scene.points.reshape(-1, 3)
    clusters = scene.cluster_labels.ravel()
    out = []
    for s, e in zip(starts.tolist(), ends.tolist()):
        pix = order[s:e]
        ys, xs = pix // w, pix % w
        p = pts[pix]
        # finite rows, column by column (numpy's reduction over a length-3 axis is slower)
        p = p[np.isfinite(p[:, 0]) & np.isfinite(p[:, 1]) & np.isfinite(p[:, 2])]
        row: dict[str, Any] = {
            "id": int(lab[s]),
            "cluster": int(np.bincount(np.maximum(clusters[pix], 0)).argmax()),
            "pixels": int(e - s),
            "bbox_px": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1],
        }
        if len(p):
            lo, med, hi = column_quantiles(p, (0.02, 0.5, 0.98))
            row["centroid"] = [round(float(v), 4) for v in med]
            row["bbox_3d"] = {
                "min": [round(float(v), 4) for v in lo],
                "max": [round(float(v), 4) for v in hi],
            }
        else:
            row["centroid"] = None
            row["bbox_3d"] = None
        out.append(row)
    return out


def summary(scene: PerceivedScene, ref: FrameRef) -> dict[str, Any]:
    """The JSON object of one perceived frame."""
    labels = object_hypotheses(scene)
    graphs = [graph_stats(g) for g in scene.graphs]
    return {
        "source": str(ref.source),
        "frame": ref.frame,
        "image": {"width": int(scene.rgb.shape[1]), "height": int(scene.rgb.shape[0])},
        "plane": {"normal": [float(x) for x in scene.plane.normal], "offset": float(scene.plane.offset)},
        "noise_scale": round(float(scene.noise_scale), 3),
        "clusters": len(scene.graphs),
        "superpixels": int(scene.superpixels.max()) + 1 if (scene.superpixels >= 0).any() else 0,
        "edges": int(sum(g["edges"] for g in graphs)),
        "objects": int(labels.max()) if (labels > 0).any() else 0,
        "object_list": object_table(scene, labels),
        "graphs": graphs,
        "timings_ms": {k: round(float(v), 2) for k, v in scene.timings_ms.items()},
    }


def write_label_png(path: Path, labels: np.ndarray) -> None:
    """A 16-bit single-channel PNG of ``labels`` + 1 (so -1 = none is 0), written atomically."""
    import cv2

    if labels.max(initial=-1) >= 65535:
        raise InterSegError(f"{path}: {int(labels.max())} labels do not fit a 16-bit PNG")
    img = (np.maximum(labels, -1) + 1).astype(np.uint16)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            written = cv2.imwrite(str(tmp), img)
            if not written:
                raise InterSegError(f"{path}: cannot write the label image: the PNG encoder failed")
    except OSError as err:
        raise InterSegError(f"{path}: cannot write the label image: {err}") from err


def write_masks(out_dir: Path, ref: FrameRef, scene: PerceivedScene) -> list[Path]:
    """``<name>_objects.png`` (object hypotheses 1..N) and ``<name>_clusters.png`` (cluster id
    + 1) under ``out_dir``; 0 = none in both."""
    objects = object_hypotheses(scene)
    paths = [out_dir / f"{ref.name}_objects.png", out_dir / f"{ref.name}_clusters.png"]
    write_label_png(paths[0], np.where(objects > 0, objects - 1, -1))
    write_label_png(paths[1], scene.cluster_labels)
    return paths


def write_overlay(path: Path, ref: FrameRef, scene: PerceivedScene) -> None:
    """The overlay PNG of one frame: clusters tinted, superpixel edges, graph vertices and edges,
    titled with the source, frame and counts."""
    from interseg_cli.viz.plots import save_graph_overlay

    n_obj = int(object_hypotheses(scene).max(initial=0))
    title = f"{ref.source.name} #{ref.frame}: {len(scene.graphs)} clusters, {n_obj} objects"
    save_graph_overlay(path, scene, title=title)


def overlay_path(png: Path, ref: FrameRef, several: bool) -> Path:
    """Where a frame's overlay goes: ``png`` itself for one frame, ``<png stem>_<frame name>.png``
    next to it for several."""
    return png.with_name(f"{png.stem}_{ref.name}.png") if several else png


def segment_frames(
    source: FrameSource,
    config: PerceptionConfig,
    *,
    png: Path | None = None,
    masks: Path | None = None,
    on_frame: Callable[[FrameRef, dict[str, Any]], None] | None = None,
) -> Iterator[tuple[FrameRef, PerceivedScene, dict[str, Any]]]:
    """Perceive every frame of ``source``; write its overlay (``png``) and label images
    (``masks``); yield (frame, scene, summary) with the written paths under ``"outputs"``."""
    if png is not None and png.suffix.lower() != ".png":
        raise InterSegError(f"--png {png}: the file name must end in .png")
    if masks is not None and masks.exists() and not masks.is_dir():
        raise InterSegError(f"--masks {masks}: exists and is not a folder")
    several = len(source.refs) > 1
    for ref in source.refs:
        obs = source.observation(ref)
        scene = perceive(obs, config)
        info = summary(scene, ref)
        outputs: dict[str, Any] = {}
        if png is not None:
            target = overlay_path(png, ref, several)
            write_overlay(target, ref, scene)
            outputs["png"] = str(target)
        if masks is not None:
            outputs["masks"] = [str(p) for p in write_masks(masks, ref, scene)]
        if outputs:
            info["outputs"] = outputs
        if on_frame is not None:
            on_frame(ref, info)
        yield ref, scene, info
