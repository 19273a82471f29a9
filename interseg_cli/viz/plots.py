"""PNG figures other commands write next to their results: segmentation overlays, scene-graph
overlays, curves and contact sheets.

Matplotlib's object API with the Agg canvas (no pyplot, no global state: safe in workers and
tests). Image figures are exactly the image's pixel size plus a title band, so overlays can be
compared pixel for pixel with the input. Files are written atomically.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from interseg_cli.atomic import atomic_path
from interseg_cli.perception.types import PerceivedScene
from interseg_cli.viz import palette
from interseg_cli.viz.errors import VizError
from interseg_cli.viz.layout import DynamicEdges, graph_drawing

DPI = 100
TITLE_PX = 28
"""Height of the title band above an image, pixels."""


def _png_target(path: str | Path) -> Path:
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise VizError(f"{p}: plot file names must end in .png")
    return p


def _save(fig: Figure, path: str | Path) -> None:
    """Render with Agg and encode with OpenCV (several times faster than matplotlib's PNG
    writer at the same pixels)."""
    import cv2

    target = _png_target(path)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # type: ignore[no-untyped-call]  # matplotlib's stubs leave FigureCanvasAgg untyped
    rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
    bgr = np.ascontiguousarray(rgba[:, :, 2::-1])
    try:
        with atomic_path(target, suffix=".png") as tmp:
            if not cv2.imwrite(str(tmp), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3]):
                raise VizError(f"{target}: cannot write the plot: the PNG encoder failed")
    except OSError as err:
        raise VizError(f"{target}: cannot write the plot: {err}") from err


def _as_rgb(image: np.ndarray, what: str) -> np.ndarray:
    """(H, W, 3) uint8 for display: uint8 RGB/grey as is; signed-integer label images (-1 =
    none) in the label colours; float or unsigned maps (depth in m or mm) through viridis,
    NaN black."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        return img
    if img.ndim == 2 and img.dtype == np.uint8:
        return np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim == 2 and np.issubdtype(img.dtype, np.signedinteger) and img.size and img.min() >= -1:
        return palette.colorize_labels(img, none_label=-1)[0]
    if img.ndim == 2 and (np.issubdtype(img.dtype, np.floating) or np.issubdtype(img.dtype, np.integer)):
        from matplotlib import colormaps

        f = img.astype(np.float64)
        ok = np.isfinite(f)
        out = np.zeros(img.shape + (3,), dtype=np.uint8)
        if ok.any():
            lo, hi = np.percentile(f[ok], [1, 99])
            norm = np.clip((f - lo) / (hi - lo if hi > lo else 1.0), 0, 1)
            out[ok] = (colormaps["viridis"](norm[ok])[:, :3] * 255).astype(np.uint8)
        return out
    raise VizError(
        f"{what} must be (H, W, 3) uint8, (H, W) uint8 or a (H, W) numeric map; got {img.dtype} {img.shape}"
    )


def _image_figure(h: int, w: int, title: str | None) -> tuple[Figure, Any]:
    """A figure of exactly w x (h + title band) pixels with an axes covering the image area."""
    band = TITLE_PX if title else 0
    fig = Figure(figsize=(w / DPI, (h + band) / DPI), dpi=DPI)
    ax = fig.add_axes((0.0, 0.0, 1.0, h / (h + band)))
    ax.set_axis_off()
    if title:
        fig.text(0.5, 1 - band / 2 / (h + band), title, ha="center", va="center", fontsize=11)
    return fig, ax


def overlay_labels(
    rgb: np.ndarray, labels: np.ndarray, *, alpha: float = 0.45, none_label: int = -1
) -> np.ndarray:
    """(H, W, 3) uint8: ``rgb`` tinted with each label's colour, label boundaries drawn opaque."""
    from skimage.segmentation import find_boundaries

    base = _as_rgb(rgb, "rgb")
    labels = np.asarray(labels)
    if labels.shape != base.shape[:2]:
        raise VizError(f"labels {labels.shape} and image {base.shape[:2]} sizes differ")
    if not 0.0 <= alpha <= 1.0:
        raise VizError(f"alpha must be in [0, 1], got {alpha}")
    col, mask = palette.colorize_labels(labels, none_label=none_label)
    out = base.astype(np.float32)
    out[mask] = (1 - alpha) * out[mask] + alpha * col[mask]
    # scikit-image declares find_boundaries without annotations
    inner = find_boundaries(np.where(mask, labels, none_label), mode="inner", background=none_label)  # type: ignore[no-untyped-call]
    edges = inner & mask
    out[edges] = col[edges]
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def save_segmentation_overlay(
    path: str | Path, rgb: np.ndarray, labels: np.ndarray, title: str | None = None, *, none_label: int = -1
) -> None:
    """Write ``rgb`` (H, W, 3) uint8 tinted by ``labels`` (H, W) int (``none_label`` = untinted)
    as a W x (H + 28 if title) PNG."""
    img = overlay_labels(rgb, labels, none_label=none_label)
    fig, ax = _image_figure(img.shape[0], img.shape[1], title)
    ax.imshow(img, interpolation="nearest", extent=(-0.5, img.shape[1] - 0.5, img.shape[0] - 0.5, -0.5))
    _save(fig, path)


def save_graph_overlay(
    path: str | Path,
    scene: PerceivedScene,
    dynamic_edges: DynamicEdges | None = None,
    *,
    title: str | None = None,
) -> None:
    """Write the scene graphs over the colour image: clusters tinted, superpixel boundaries,
    vertices at superpixel centroids (cluster colours), rigid edges white, dynamic edges red."""
    from skimage.segmentation import find_boundaries

    rgb = _as_rgb(scene.rgb, "scene rgb")
    h, w = rgb.shape[:2]
    img = overlay_labels(rgb, scene.cluster_labels, alpha=0.35)
    sp = np.asarray(scene.superpixels)
    if sp.shape != (h, w):
        raise VizError(f"superpixels {sp.shape} and image {(h, w)} sizes differ")
    sp_edges = find_boundaries(sp, mode="inner", background=-1) & (sp >= 0)  # type: ignore[no-untyped-call]
    img[sp_edges] = (img[sp_edges] * 0.4).astype(np.uint8)
    d = graph_drawing(scene, dynamic_edges)
    if title is None:
        title = (
            f"{len(scene.graphs)} graphs, {len(d.nodes_px)} vertices, {len(d.edge_dynamic)} edges "
            f"({int(d.edge_dynamic.sum())} dynamic)"
        )
    fig, ax = _image_figure(h, w, title)
    ax.imshow(img, interpolation="nearest", extent=(-0.5, w - 0.5, h - 0.5, -0.5))
    if len(d.edges_px):
        colors = np.where(d.edge_dynamic[:, None], palette.DYNAMIC_EDGE_RGBA, palette.RIGID_EDGE_RGBA) / 255.0
        widths = np.where(d.edge_dynamic, 2.0, 1.0)
        ax.add_collection(LineCollection(list(d.edges_px), colors=colors, linewidths=widths, zorder=2))
    if len(d.nodes_px):
        cols = palette.label_colors(np.maximum(d.node_cluster, 0)) / 255.0
        ax.scatter(
            d.nodes_px[:, 0], d.nodes_px[:, 1], s=14, c=cols, edgecolors="black", linewidths=0.6, zorder=3
        )
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    _save(fig, path)


def save_curves(
    path: str | Path,
    series: Mapping[str, Sequence[float]],
    xlabel: str,
    ylabel: str,
    title: str,
    *,
    size: tuple[int, int] = (800, 500),
) -> None:
    """Write line plots of named series against their index (NaN = gap) as a ``size`` (W, H)
    pixel PNG."""
    if not series:
        raise VizError(f"{path}: no series to plot")
    w, h = size
    if w < 100 or h < 100:
        raise VizError(f"{path}: plot size {size} is too small (at least 100 x 100 pixels)")
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    ax = fig.add_subplot(1, 1, 1)
    for name, values in series.items():
        try:
            y = np.asarray(values, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise VizError(f"{path}: series {name!r} is not a list of numbers") from err
        if y.size == 0:
            raise VizError(f"{path}: series {name!r} is empty")
        ax.plot(np.arange(y.size), y, marker="o" if y.size < 30 else None, markersize=3, label=str(name))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def save_contact_sheet(
    path: str | Path,
    images: Sequence[np.ndarray],
    titles: Sequence[str],
    cols: int,
    *,
    cell_width: int = 320,
) -> None:
    """Write images in a grid of ``min(cols, n)`` columns, each scaled into a ``cell_width``
    wide cell (aspect kept, cell height from the tallest image) under its title. Images:
    (H, W, 3) uint8 RGB, (H, W) uint8 grey, (H, W) signed-int labels (-1 = none, label colours),
    (H, W) float/unsigned maps such as depth (viridis, NaN black).

    PNG size: ``cols * cell_width`` x ``rows * (cell_height + 28)`` pixels.
    """
    if len(images) == 0:
        raise VizError(f"{path}: no images for the contact sheet")
    if len(titles) != len(images):
        raise VizError(f"{path}: {len(images)} images but {len(titles)} titles")
    if cols < 1 or cell_width < 16:
        raise VizError(f"{path}: cols must be >= 1 and cell_width >= 16 (got {cols}, {cell_width})")
    rgbs = [_as_rgb(im, f"contact sheet image {i}") for i, im in enumerate(images)]
    ncols = min(cols, len(rgbs))
    nrows = math.ceil(len(rgbs) / ncols)
    cell_h = max(int(round(cell_width * im.shape[0] / im.shape[1])) for im in rgbs)
    W, H = ncols * cell_width, nrows * (cell_h + TITLE_PX)
    fig = Figure(figsize=(W / DPI, H / DPI), dpi=DPI)
    for i, (im, title) in enumerate(zip(rgbs, titles, strict=True)):
        r, c = divmod(i, ncols)
        top = r * (cell_h + TITLE_PX)
        ax = fig.add_axes((c * cell_width / W, 1 - (top + TITLE_PX + cell_h) / H, cell_width / W, cell_h / H))
        ax.set_axis_off()
        ax.imshow(im, interpolation="antialiased", aspect="equal")
        fig.text(
            (c + 0.5) * cell_width / W,
            1 - (top + TITLE_PX / 2) / H,
            str(title),
            ha="center",
            va="center",
            fontsize=9,
        )
    _save(fig, path)
