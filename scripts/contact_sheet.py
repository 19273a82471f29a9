"""Write a PNG contact sheet of one recording: to look at what the simulator records.

Row per action: the Xtion view before, three frames while the primitive runs, the view after;
then depth (turbo colormap, black = no reading), ground-truth instances and the Bumblebee2 image
of the first observation. Usage:

    python scripts/contact_sheet.py fixtures/bags/sim_3obj_full.mcap docs/contact_sheet.png
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cv2
import numpy as np

TILE = (320, 240)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    out = cv2.resize(img, TILE, interpolation=cv2.INTER_AREA)
    cv2.rectangle(out, (0, 0), (TILE[0], 18), (0, 0, 0), -1)
    cv2.putText(out, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def _depth_rgb(depth: np.ndarray) -> np.ndarray:
    ok = np.isfinite(depth)
    lo, hi = np.percentile(depth[ok], [1, 99]) if ok.any() else (0.0, 1.0)
    norm = np.clip((np.nan_to_num(depth, nan=hi) - lo) / max(hi - lo, 1e-6), 0, 1)
    col = cv2.applyColorMap((255 * norm).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1].copy()
    col[~ok] = 0
    return col


def _instances_rgb(inst: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng(0)
    lut = rng.integers(60, 255, size=(int(inst.max()) + 1, 3)).astype(np.uint8)
    lut[0] = 0
    return lut[inst]


def contact_sheet(recording: str | Path, out: str | Path, max_actions: int = 3) -> Path:
    """Compose the sheet of ``recording`` and write it (atomically) to ``out``."""
    from interseg_cli.atomic import atomic_path
    from interseg_cli.io.episode import load_episode

    ep = load_episode(recording)
    rows = []
    for a in ep.actions[:max_actions]:
        before, after = ep.observation_before(a), ep.observation_after(a)
        during = ep.frames_during(a)
        picks = [during[int(i)] for i in np.linspace(0, len(during) - 1, 3)] if during else []
        tiles = [_label(before.rgb, f"step {a.step} before: {a.primitive} (obj {a.target_object})")]
        for i, f in enumerate(picks):
            tiles.append(_label(f.rgb, f"during +{(f.stamp_ns - a.stamp_ns) / 1e9:.1f} s"))
        while len(tiles) < 4:
            tiles.append(np.zeros((TILE[1], TILE[0], 3), np.uint8))
        tiles.append(_label(after.rgb, f"after: label {a.label}, success {a.success}"))
        rows.append(np.hstack(tiles))
    first = ep.observations[0]
    extra = [_label(_depth_rgb(first.depth), "depth (turbo, black = no reading)")]
    if first.instances is not None:
        extra.append(_label(_instances_rgb(first.instances), "ground-truth instance ids"))
    if first.bumblebee is not None:
        extra.append(_label(first.bumblebee.array, "Bumblebee2 left (rectified)"))
    while len(extra) < 5:
        extra.append(np.zeros((TILE[1], TILE[0], 3), np.uint8))
    rows.append(np.hstack(extra[:5]))
    sheet = np.vstack(rows)
    with atomic_path(out) as tmp:
        ok, buf = cv2.imencode(".png", sheet[..., ::-1])
        tmp.write_bytes(buf.tobytes())
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording")
    ap.add_argument("out", nargs="?", default="docs/contact_sheet.png")
    ap.add_argument("--actions", type=int, default=3)
    args = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    from interseg_cli.errors import InterSegError

    try:
        path = contact_sheet(args.recording, args.out, args.actions)
    except InterSegError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
