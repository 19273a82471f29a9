"""Contact sheet of `interseg segment` on the real RGB-D frames: one overlay per frame.

Each tile is the frame with its object hypotheses tinted, superpixel edges darkened and the
scene graph drawn (vertices at superpixel centroids, edges white), titled with the frame's
cluster and hypothesis counts and its eye count from the folder's README. Usage:

    python scripts/real_contact_sheet.py ../shared/real-rgbd docs/real_rgbd_overlays.png
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import cv2
import numpy as np

TILE = (640, 480)


def tile(scene, title: str) -> np.ndarray:
    """One overlay tile (RGB uint8): hypotheses, superpixel edges, graph, title band."""
    from interseg_cli.perception.graph import object_hypotheses
    from interseg_cli.viz.layout import graph_drawing
    from interseg_cli.viz.plots import overlay_labels

    labels = object_hypotheses(scene)
    img = overlay_labels(scene.rgb, np.where(labels > 0, labels, -1), alpha=0.5)
    sp = scene.superpixels
    edge = np.zeros(sp.shape, bool)
    edge[:, 1:] |= (sp[:, 1:] != sp[:, :-1]) & (sp[:, 1:] >= 0) & (sp[:, :-1] >= 0)
    edge[1:, :] |= (sp[1:, :] != sp[:-1, :]) & (sp[1:, :] >= 0) & (sp[:-1, :] >= 0)
    img[edge] = (img[edge] * 0.35).astype(np.uint8)
    d = graph_drawing(scene)
    for seg in d.edges_px:
        (x0, y0), (x1, y1) = seg
        cv2.line(img, (round(x0), round(y0)), (round(x1), round(y1)), (255, 255, 255), 1, cv2.LINE_AA)
    for x, y in d.nodes_px:
        cv2.circle(img, (round(x), round(y)), 3, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(img, (round(x), round(y)), 2, (255, 255, 255), -1, cv2.LINE_AA)
    out = cv2.resize(img, TILE, interpolation=cv2.INTER_AREA)
    cv2.rectangle(out, (0, 0), (TILE[0], 26), (0, 0, 0), -1)
    cv2.putText(out, title, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("out", type=Path)
    a = ap.parse_args(argv)
    from interseg_cli.atomic import atomic_path
    from interseg_cli.perception.graph import object_hypotheses
    from interseg_cli.perception.pipeline import perceive
    from interseg_cli.perception.realrgbd import is_rgbd_folder, load_rgbd_folder

    readme = a.folder / "README.md"
    eye = (
        {
            m.group(1): int(m.group(2))
            for m in re.finditer(r"\|\s*(scene_\d+)\s*\|\s*(\d+)\s*\|", readme.read_text())
        }
        if readme.exists()
        else {}
    )
    tiles = []
    for frame in sorted(p for p in a.folder.iterdir() if is_rgbd_folder(p)):
        scene = perceive(load_rgbd_folder(frame))
        n_obj = int(object_hypotheses(scene).max(initial=0))
        by_eye = f", eye {eye[frame.name]}" if frame.name in eye else ""
        tiles.append(tile(scene, f"{frame.name}: {len(scene.graphs)} clusters, {n_obj} objects{by_eye}"))
    if not tiles:
        print(f"error: {a.folder}: no RGB-D frame folders", file=sys.stderr)
        return 2
    cols = 2
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[i : i + cols]) for i in range(0, len(tiles), cols)])
    with atomic_path(a.out, suffix=".png") as tmp:
        cv2.imwrite(str(tmp), sheet[:, :, ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 6])
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
