"""Test helper: small recordings described by a JSON file, rendered with the perception
engineer's ray-caster, loaded into an Episode (stands in for io.episode.load_episode)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from interseg_cli.io.errors import MissingTopicError, RecordingError
from interseg_cli.io.types import ActionEvent, Episode, ObjectContacts
from interseg_cli.perception.synthetic import Box, observation

PRIMS = ("push_left", "grasp", "push_forward")


def boxes_for(seed: int) -> list[Box]:
    """Three boxes: a touching pair and one alone, jittered by seed."""
    rng = np.random.default_rng(seed)
    j = rng.uniform(-0.02, 0.02, 2)
    return [
        Box((-0.08 + j[0], 0.0 + j[1]), (0.08, 0.06, 0.10), 0.0, (200, 40, 40)),
        Box((-0.08 + j[0] + 0.075, 0.0 + j[1]), (0.07, 0.07, 0.06), 0.0, (40, 170, 60), 0.02),
        Box((0.12, 0.10), (0.06, 0.06, 0.05), 0.0, (40, 70, 200)),
    ]


def touching(boxes: list[Box], removed: set[int]) -> np.ndarray:
    pairs = []
    for i in range(len(boxes)):
        for k in range(i + 1, len(boxes)):
            if i + 1 in removed or k + 1 in removed:
                continue
            a, b = boxes[i], boxes[k]
            gx = abs(a.center[0] - b.center[0]) - (a.size[0] + b.size[0]) / 2
            gy = abs(a.center[1] - b.center[1]) - (a.size[1] + b.size[1]) / 2
            if max(gx, gy) < 0.01:
                pairs.append((i + 1, k + 1))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def write_spec(path: Path, **spec: object) -> Path:
    path.write_text(json.dumps(spec))
    return path


def load_fake(path: str, recover: bool = False) -> Episode:
    """Episode of the JSON spec at ``path``: {seed, actions, kind: ok|empty|missing|corrupt}."""
    spec = json.loads(Path(path).read_text())
    kind = spec.get("kind", "ok")
    if kind == "missing":
        raise MissingTopicError(f"{path}: no topic for role 'depth' (profile xtion_openni2)")
    if kind == "corrupt":
        raise RecordingError(f"{path}: not a ROS1 bag, ROS2 bag or MCAP file (bad magic)")
    seed, n = int(spec.get("seed", 0)), int(spec.get("actions", 2))
    rng = np.random.default_rng(seed)
    boxes = boxes_for(seed)
    removed: set[int] = set()
    obs_list, actions = [], []

    def snap(k: int) -> None:
        o = observation(
            [b if i + 1 not in removed else b.moved(5.0, 5.0) for i, b in enumerate(boxes)],
            rng,
            width=320,
            height=240,
        )
        o.stamp_ns, o.index = k * 1_000_000_000, k
        o.contacts = ObjectContacts(
            o.stamp_ns,
            "base_link",
            np.arange(1, len(boxes) + 1),
            touching(boxes, removed),
            np.array(sorted(removed), np.int64),
            np.zeros((len(boxes), 7)),
        )
        obs_list.append(o)

    snap(0)
    for k in range(n if kind == "ok" else 0):
        i = k % len(boxes)
        b = boxes[i]
        prim = PRIMS[k % len(PRIMS)]
        t0 = k * 1_000_000_000 + 100_000_000
        actions.append(
            ActionEvent(
                stamp_ns=t0,
                end_stamp_ns=t0 + 400_000_000,
                frame_id="base_link",
                primitive=prim,
                target=np.array([b.center[0], b.center[1], b.size[2]]),
                push_distance=0.05,
                policy="expert",
                episode=seed,
                step=k,
                label=-1,
                target_object=i + 1,
            )
        )
        if prim == "grasp":
            removed.add(i + 1)
        else:
            boxes[i] = b.moved(-0.06, 0.0) if prim == "push_left" else b.moved(0.0, 0.06)
        snap(k + 1)
    return Episode(path=str(path), observations=obs_list, actions=actions)
