"""PNG plots: sizes, pixel content of overlays, deterministic colours, user errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from interseg_cli.viz import palette
from interseg_cli.viz.errors import VizError
from interseg_cli.viz.plots import (
    TITLE_PX,
    overlay_labels,
    save_contact_sheet,
    save_curves,
    save_graph_overlay,
    save_segmentation_overlay,
)


def _read(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None, f"{path} is not a readable PNG"
    return img[:, :, ::-1]  # RGB


def test_palette_is_deterministic_and_distinct() -> None:
    cols = [palette.label_color(i) for i in range(24)]
    assert cols == [palette.label_color(i) for i in range(24)]
    assert len(set(cols)) == 24
    rgb, mask = palette.colorize_labels(np.array([[-1, 3], [3, 0]]))
    assert mask.tolist() == [[False, True], [True, True]]
    assert tuple(rgb[0, 1]) == palette.label_color(3) and tuple(rgb[0, 0]) == (0, 0, 0)
    with pytest.raises(VizError, match=">= 0"):
        palette.label_color(-3)


def test_overlay_pixels(scene) -> None:
    out = overlay_labels(scene.rgb, scene.cluster_labels, alpha=0.5)
    assert out.shape == scene.rgb.shape and out.dtype == np.uint8
    assert (out[0, 0] == scene.rgb[0, 0]).all()  # unlabelled: untouched
    inner = 0.5 * scene.rgb[12, 20].astype(float) + 0.5 * np.array(palette.label_color(0))
    assert np.abs(out[12, 20].astype(float) - inner).max() <= 1
    assert tuple(out[8, 10]) == palette.label_color(0)  # boundary: opaque label colour
    assert (overlay_labels(scene.rgb, scene.cluster_labels, alpha=0.0)[12, 20] == scene.rgb[12, 20]).all()


@pytest.mark.parametrize(("h", "w"), [(48, 64), (61, 97)])
def test_segmentation_overlay_keeps_the_image_size(tmp_path: Path, h: int, w: int) -> None:
    rgb = np.full((h, w, 3), 200, dtype=np.uint8)
    labels = np.full((h, w), -1)
    labels[10:30, 10:40] = 2
    path = tmp_path / "seg.png"
    save_segmentation_overlay(path, rgb, labels, "hypotheses")
    img = _read(path)
    assert img.shape == (h + TITLE_PX, w, 3)
    save_segmentation_overlay(tmp_path / "bare.png", rgb, labels)
    bare = _read(tmp_path / "bare.png")
    assert bare.shape == (h, w, 3)
    assert np.abs(bare.astype(int) - overlay_labels(rgb, labels).astype(int)).max() <= 2


def test_graph_overlay_draws_nodes_and_dynamic_edges(tmp_path: Path, scene) -> None:
    path = tmp_path / "graph.png"
    save_graph_overlay(path, scene, {0: np.array([[1, 2]])})
    img = _read(path)
    assert img.shape == (48 + TITLE_PX, 64, 3)
    body = img[TITLE_PX:].astype(int)
    red = (body[:, :, 0] > 200) & (body[:, :, 1] < 90) & (body[:, :, 2] < 90)
    assert red[10:18, 18:34].any()  # the dynamic edge between vertices 1 and 2 (row ~13.5)
    assert not red[30:40, 40:60].any()  # cluster 1 has rigid edges only
    save_graph_overlay(tmp_path / "plain.png", scene, title="")
    assert _read(tmp_path / "plain.png").shape == (48, 64, 3)


def test_curves_and_contact_sheet_sizes(tmp_path: Path, scene) -> None:
    save_curves(
        tmp_path / "c.png",
        {"reward": [0.0, 0.5, 0.2], "norm": [1.0, float("nan"), 2.0]},
        "step",
        "value",
        "rewards",
    )
    assert _read(tmp_path / "c.png").shape == (500, 800, 3)
    save_curves(tmp_path / "c2.png", {"x": list(range(100))}, "i", "x", "t", size=(640, 360))
    assert _read(tmp_path / "c2.png").shape == (360, 640, 3)
    depth = scene.points[:, :, 2].copy()
    images = [scene.rgb, scene.cluster_labels, depth, np.zeros((96, 64), np.uint8), scene.rgb]
    save_contact_sheet(
        tmp_path / "sheet.png", images, ["rgb", "clusters", "height", "tall", "again"], cols=2, cell_width=160
    )
    # tallest image 96x64 -> cell height 240; 3 rows of (240 + title band)
    sheet = _read(tmp_path / "sheet.png")
    assert sheet.shape == (3 * (240 + TITLE_PX), 2 * 160, 3)
    # the cluster cell (row 0, col 1) shows cluster 0 in its label colour (image scaled x2.5)
    cell = sheet[TITLE_PX : TITLE_PX + 240, 160:320].reshape(-1, 3).astype(int)
    assert (np.abs(cell - np.array(palette.label_color(0))).max(axis=1) <= 3).sum() > 500


def test_plot_user_errors(tmp_path: Path, scene) -> None:
    with pytest.raises(VizError, match=r"x\.jpg: plot file names must end in \.png"):
        save_curves(tmp_path / "x.jpg", {"a": [1.0]}, "x", "y", "t")
    with pytest.raises(VizError, match="series 'a' is empty"):
        save_curves(tmp_path / "x.png", {"a": []}, "x", "y", "t")
    with pytest.raises(VizError, match="2 images but 1 titles"):
        save_contact_sheet(tmp_path / "s.png", [scene.rgb, scene.rgb], ["one"], cols=2)
    with pytest.raises(VizError, match=r"labels \(3, 3\) and image \(48, 64\) sizes differ"):
        save_segmentation_overlay(tmp_path / "o.png", scene.rgb, np.zeros((3, 3), int), "t")
    with pytest.raises(VizError, match="contact sheet image 0 must be"):
        save_contact_sheet(tmp_path / "s.png", [np.zeros((4, 4, 4))], ["bad"], cols=1)
    assert not list(tmp_path.glob("*.png"))
