"""``interseg label --interactive``: a person judges each unlabelled action on the terminal.

For every pending row the observation before and after the action is reloaded from the
recording, written as PNGs (and an ``.rrd`` for the Rerun viewer), and the person answers
``good/bad/skip/quit``. The table is saved (atomically) after every answer, so quitting loses
nothing and a rerun resumes with the next pending row. Skipped rows are remembered (source
``skipped``) and not asked again; ``--overwrite`` also re-asks rows labelled by other modes.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from interseg_cli.atomic import atomic_path
from interseg_cli.errors import InterSegError
from interseg_cli.io.episode import load_episode
from interseg_cli.io.profile import TopicProfile
from interseg_cli.io.sync import SyncConfig
from interseg_cli.io.types import Observation
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.table import column, set_labels, with_labels, write_table

FrameSource = Callable[[dict[str, Any]], tuple[Observation | None, Observation | None]]
"""row -> (observation before, observation after) of the row's action."""

ANSWERS = {
    "g": "good",
    "good": "good",
    "1": "good",
    "b": "bad",
    "bad": "bad",
    "0": "bad",
    "s": "skip",
    "skip": "skip",
    "q": "quit",
    "quit": "quit",
}
HUMAN_SOURCES = ("human", "skipped")


@dataclass(frozen=True)
class InteractiveSummary:
    """Answers of one session and how many rows are still pending."""

    good: int
    bad: int
    skipped: int
    quit: bool
    pending: int


def pending_rows(table: pa.Table, *, overwrite: bool = False) -> list[int]:
    """Rows still to ask: unlabelled and not skipped (``overwrite``: every row not yet answered
    by a person)."""
    labels = [int(v) for v in column(table, "label", -1)]
    sources = [str(s) for s in column(table, "label_source", "")]
    if overwrite:
        return [i for i, s in enumerate(sources) if s not in HUMAN_SOURCES]
    return [i for i, (lab, s) in enumerate(zip(labels, sources)) if lab < 0 and s != "skipped"]


def episode_frames(profile: TopicProfile | None = None, sync: SyncConfig | None = None) -> FrameSource:
    """FrameSource reading recordings with :func:`interseg_cli.io.episode.load_episode` under
    the run's topic ``profile`` and ``[sync]`` table (each recording loaded once)."""
    cache: dict[str, Any] = {}

    def frames(row: dict[str, Any]) -> tuple[Observation | None, Observation | None]:
        rec = str(row["recording"])
        if rec not in cache:
            if not os.path.exists(rec):
                raise LearningError(
                    f"{rec}: recording of the table row does not exist (run from "
                    "the directory extract-features ran in)"
                )
            cache[rec] = load_episode(rec, profile=profile, sync=sync)
        ep = cache[rec]
        match = [
            a
            for a in ep.actions
            if int(a.step) == int(row["step"]) and int(a.episode) == int(row.get("episode") or 0)
        ]
        if not match:
            match = [a for a in ep.actions if int(a.stamp_ns) == int(row.get("stamp_ns") or -1)]
        if not match:
            raise LearningError(f"{rec}: no action with episode {row.get('episode')} step {row['step']}")
        return ep.observation_before(match[0]), ep.observation_after(match[0])

    return frames


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "rec"


def _target_pixel(row: dict[str, Any], obs: Observation) -> tuple[int, int] | None:
    """Pixel (u, v) of the row's target point (base frame) in ``obs``, or None if not visible."""
    from interseg_cli.io.geometry import project_points, transform_points

    try:
        p = np.array([[float(row[c]) for c in ("target_x", "target_y", "target_z")]])
    except (KeyError, TypeError, ValueError):
        return None
    cam = transform_points(np.linalg.inv(np.asarray(obs.base_T_camera)), p)
    if not np.isfinite(cam).all() or cam[0, 2] <= 0:
        return None
    u, v = project_points(cam.astype(np.float64), np.asarray(obs.camera_info.K))[0]
    h, w = np.asarray(obs.rgb).shape[:2]
    return (int(round(u)), int(round(v))) if 0 <= u < w and 0 <= v < h else None


def pair_image(row: dict[str, Any], before: Observation, after: Observation) -> np.ndarray:
    """(H, 2W, 3) uint8 RGB: before | after, the target marked on both, the primitive written."""
    import cv2

    imgs = []
    for obs, tag in ((before, "before"), (after, "after")):
        img: np.ndarray = np.ascontiguousarray(np.asarray(obs.rgb, dtype=np.uint8).copy())
        px = _target_pixel(row, obs)
        if px is not None:
            cv2.circle(img, px, max(4, img.shape[0] // 40), (255, 0, 0), 2)
        cv2.putText(
            img,
            f"{tag}: {row.get('primitive', '')}",
            (8, 20),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            (255, 255, 0),
            1,
            cv2.LINE_AA,
        )
        imgs.append(img)
    if imgs[0].shape != imgs[1].shape:
        imgs[1] = cv2.resize(imgs[1], (imgs[0].shape[1], imgs[0].shape[0]))
    return np.hstack(imgs)


def write_review(
    row: dict[str, Any],
    before: Observation | None,
    after: Observation | None,
    review_dir: Path,
    *,
    rrd: bool = True,
) -> list[Path]:
    """Write ``<stem>_before.png``/``_after.png``, ``<stem>_pair.png`` (side by side, target
    circled) and ``<stem>.rrd`` for one row; returns the paths."""
    import cv2

    review_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{_safe(Path(str(row['recording'])).stem)}_ep{row.get('episode', 0)}_step{row['step']}"
    images: list[tuple[str, np.ndarray]] = [
        (tag, np.asarray(obs.rgb)) for tag, obs in (("before", before), ("after", after)) if obs is not None
    ]
    if before is not None and after is not None:
        images.insert(0, ("pair", pair_image(row, before, after)))
    out: list[Path] = []
    for tag, rgb in images:
        p = review_dir / f"{stem}_{tag}.png"
        with atomic_path(p, suffix=".png") as tmp:
            if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
                raise LearningError(f"{p}: cannot write PNG")
        out.append(p)
    if rrd and (before is not None or after is not None):
        try:
            from interseg_cli.viz.rerun_log import RerunLog
        except ImportError:
            return out
        p = review_dir / f"{stem}.rrd"
        with RerunLog(p, recording_id=stem) as log:
            for frame, obs in enumerate((before, after)):
                if obs is not None:
                    log.log_observation(obs, frame=frame)
        out.append(p)
    return out


def _prompt_text(k: int, n: int, row: dict[str, Any], files: list[Path]) -> str:
    tgt = ", ".join(f"{float(row.get(c) or 0.0):.3f}" for c in ("target_x", "target_y", "target_z"))
    shown = " ".join(str(f) for f in files) or "(no images)"
    return (
        f"[{k}/{n}] {row['recording']} episode {row.get('episode', 0)} step {row['step']}: "
        f"{row['primitive']} at ({tgt})\n  review: {shown}\n  good/bad/skip/quit? "
    )


def interactive_label(
    table: pa.Table,
    out_path: str | Path,
    *,
    ask: Callable[[str], str | None],
    frames: FrameSource,
    review_dir: str | Path,
    overwrite: bool = False,
    rrd: bool = True,
    echo: Callable[[str], None] = print,
) -> tuple[pa.Table, InteractiveSummary]:
    """Ask about every pending row, saving ``out_path`` after each answer.

    ``ask(prompt)`` returns the answer or None at end of input (treated as quit)."""
    from interseg_cli.learning.labels import note_history

    table = note_history(with_labels(table), {"source": "human", "overwrite": overwrite})
    review_dir = Path(review_dir)
    todo = pending_rows(table, overwrite=overwrite)
    labels = np.array(column(table, "label", -1), dtype=np.int8)
    sources = [str(s) for s in column(table, "label_source", "")]
    counts = {"good": 0, "bad": 0, "skip": 0}
    quit_ = False
    done = 0
    for k, i in enumerate(todo, start=1):
        row = {
            name: table.column(name)[i].as_py()
            for name in table.column_names
            if name not in ("features", "target_features")
        }
        try:
            before, after = frames(row)
        except LearningError:
            raise
        except InterSegError as err:
            raise LearningError(f"{row['recording']}: cannot reload the action's frames: {err}") from err
        files = write_review(row, before, after, review_dir, rrd=rrd)
        answer = None
        while answer is None:
            text = ask(_prompt_text(k, len(todo), row, files))
            if text is None:
                answer = "quit"
                break
            answer = ANSWERS.get(text.strip().lower())
            if answer is None:
                echo(f"  please answer good, bad, skip or quit (got {text.strip()!r})")
        if answer == "quit":
            quit_ = True
            break
        if answer == "skip":
            labels[i], sources[i] = -1, "skipped"
        else:
            labels[i], sources[i] = (1 if answer == "good" else 0), "human"
        counts[answer] += 1
        done += 1
        table = set_labels(table, labels, sources)
        write_table(table, out_path)
    if not done:
        write_table(table, out_path)
    summary = InteractiveSummary(
        good=counts["good"], bad=counts["bad"], skipped=counts["skip"], quit=quit_, pending=len(todo) - done
    )
    return table, summary
