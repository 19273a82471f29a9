"""Reading speed of recordings: our decoded messages against raw iteration with mcap's own reader.

An image-heavy ROS2 .mcap (640x480 rgb8 + 16UC1 depth + camera_info per frame, zstd chunks, as
the simulator records) is written to a temp dir, then read in the same process by
(a) ``mcap.reader`` iterating raw messages (decompression only: the floor any reader pays),
(b) ``open_recording(...).messages()`` giving numpy images (decompress + CDR + pixel decode), and
(c) rosbags' AnyReader + deserialize on the same file, for reference.
Best CPU time of several interleaved rounds; the ratio is (b) time / (a) time (goal: < 1.25).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from interseg_cli.io.reader import open_recording
from interseg_cli.io.types import CameraInfo, Observation
from interseg_cli.io.writer import RecordingWriter


def _scene(rng: np.random.Generator, h: int = 480, w: int = 640) -> tuple[np.ndarray, np.ndarray]:
    """A rendered-looking frame: smooth shading, a few flat objects, sensor noise."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    rgb = np.stack([xx / w * 120 + 60, yy / h * 100 + 80, np.full_like(xx, 140)], -1)
    depth = 1.2 + yy / h * 0.4
    for _ in range(6):
        cy, cx, r = rng.integers(60, h - 60), rng.integers(60, w - 60), rng.integers(20, 60)
        m = (yy - cy) ** 2 + (xx - cx) ** 2 < r * r
        rgb[m] = rng.integers(0, 256, 3)
        depth[m] -= rng.uniform(0.03, 0.15)
    rgb = np.clip(rgb + rng.normal(0, 3, rgb.shape), 0, 255).astype(np.uint8)
    depth = depth + rng.normal(0, 0.002, depth.shape)
    depth[rng.random((h, w)) < 0.02] = np.nan
    return rgb, depth.astype(np.float32)


def write_image_heavy(path: Path, frames: int, seed: int = 0) -> int:
    """Write ``frames`` rgb+depth frames; returns the payload bytes written."""
    rng = np.random.default_rng(seed)
    K = np.array([[570.3, 0, 319.5], [0, 570.3, 239.5], [0, 0, 1.0]])
    info = CameraInfo(
        0,
        "xtion_rgb_optical_frame",
        640,
        480,
        "plumb_bob",
        K,
        np.zeros(5),
        np.eye(3),
        np.hstack([K, np.zeros((3, 1))]),
    )
    with RecordingWriter(path) as w:
        for i in range(frames):
            rgb, depth = _scene(rng)
            w.write_observation(Observation((i + 1) * 33_333_333, rgb, depth, info, np.eye(4)))
    return frames * 640 * 480 * 5


def _mcap_raw(path: Path) -> int:
    from mcap.reader import make_reader

    n = 0
    with path.open("rb") as fh:
        for _, _, msg in make_reader(fh).iter_messages(log_time_order=True):
            n += len(msg.data)
    return n


def _ours(path: Path) -> int:
    n = 0
    for m in open_recording(path).messages():
        a = getattr(m.data, "array", None)
        n += a.nbytes if a is not None else 0
    return n


def _rosbags(path: Path) -> int:
    from rosbags.highlevel import AnyReader

    n = 0
    with AnyReader([path]) as r:
        for c, _, raw in r.messages():
            r.deserialize(raw, c.msgtype)
            n += len(raw)
    return n


def _best(fns: dict, path: Path, rounds: int) -> dict[str, float]:
    """Best-of-``rounds`` CPU time of each reader, rounds interleaved. CPU time (not wall time)
    because the benchmark machines are shared: other jobs' load inflates wall time at random."""
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.process_time()
            fn(path)
            best[k] = min(best[k], time.process_time() - t0)
    return best


def run(quick: bool = False) -> dict:
    frames, rounds = (20, 5) if quick else (100, 7)
    with tempfile.TemporaryDirectory(prefix="interseg-bench-io-") as d:
        path = Path(d) / "image_heavy.mcap"
        write_image_heavy(path, frames)
        size_mb = path.stat().st_size / 1e6
        payload_mb = _mcap_raw(path) / 1e6
        decoded_mb = _ours(path) / 1e6
        t = _best({"mcap": _mcap_raw, "ours": _ours, "rosbags": _rosbags}, path, rounds)
    ratio = t["ours"] / t["mcap"]
    return {
        "title": "io: reading an image-heavy .mcap (640x480 rgb8 + 16UC1, zstd)",
        "frames": frames,
        "file_mb": round(size_mb, 2),
        "rows": [
            {
                "metric": "mcap raw iteration",
                "value": payload_mb / t["mcap"],
                "unit": "MB/s",
                "baseline": None,
                "ratio": None,
                "note": f"{frames} frames, {size_mb:.1f} MB file",
            },
            {
                "metric": "open_recording().messages() decoded",
                "value": payload_mb / t["ours"],
                "unit": "MB/s",
                "baseline": payload_mb / t["mcap"],
                "ratio": ratio,
                "note": f"time ratio to mcap raw (goal < 1.25); {decoded_mb:.0f} MB of numpy arrays",
            },
            {
                "metric": "overhead vs mcap raw",
                "value": (ratio - 1) * 100,
                "unit": "%",
                "baseline": 25.0,
                "ratio": (ratio - 1) * 100 / 25.0,
                "note": "goal < 25 %",
            },
            {
                "metric": "rosbags AnyReader + deserialize",
                "value": payload_mb / t["rosbags"],
                "unit": "MB/s",
                "baseline": payload_mb / t["mcap"],
                "ratio": t["rosbags"] / t["mcap"],
                "note": "reference: no pixel decoding",
            },
        ],
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
