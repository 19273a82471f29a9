"""Approximate-time synchronisation of streams by nearest stamp, and the ``[sync]`` config.

Like ROS ``message_filters`` ApproximateTime for two streams: every anchor (rgb) message takes the
nearest unused message of the other stream within a tolerance, so a depth frame serves at most one
observation and a dropped frame leaves its partner unmatched instead of pairing it twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.errors import ConfigError


@dataclass(frozen=True)
class SyncConfig:
    """``[sync]`` of the pipeline TOML.

    tolerance_ms: largest stamp difference of rgb and depth (and of the optional streams) that
      still makes one observation (the Xtion runs at 30 Hz: half a frame is ~16 ms).
    tf_tolerance_ms: how far a TF lookup may reach beyond the first/last sample of an edge.
    stamp: "header" (sensor time, falls back to log time when zero) or "log" (recorder time).
    """

    tolerance_ms: float = 20.0
    tf_tolerance_ms: float = 50.0
    stamp: str = "header"

    def __post_init__(self) -> None:
        if not self.tolerance_ms >= 0:
            raise ConfigError(f"config key 'sync.tolerance_ms': must be >= 0, got {self.tolerance_ms}")
        if not self.tf_tolerance_ms >= 0:
            raise ConfigError(f"config key 'sync.tf_tolerance_ms': must be >= 0, got {self.tf_tolerance_ms}")
        if self.stamp not in ("header", "log"):
            raise ConfigError(f"config key 'sync.stamp': must be 'header' or 'log', got {self.stamp!r}")

    @property
    def tolerance_ns(self) -> int:
        return int(round(self.tolerance_ms * 1e6))

    @property
    def tf_tolerance_ns(self) -> int:
        return int(round(self.tf_tolerance_ms * 1e6))


def match_nearest(
    anchor: np.ndarray, other: np.ndarray, tolerance_ns: int, *, exclusive: bool = True
) -> np.ndarray:
    """For each anchor stamp (N,) int64 the index into ``other`` (M,) of its nearest stamp within
    ``tolerance_ns``, or -1. ``exclusive``: each ``other`` message is used at most once (closest
    pairs first), as approximate-time sync does; otherwise nearest with reuse (slow streams)."""
    anchor = np.asarray(anchor, np.int64)
    other = np.asarray(other, np.int64)
    out = np.full(anchor.shape[0], -1, np.int64)
    if anchor.size == 0 or other.size == 0:
        return out
    order = np.argsort(other, kind="stable")
    srt = other[order]
    pos = np.searchsorted(srt, anchor)
    cand = []  # (|dt|, anchor i, other j) of the nearest neighbour on each side
    for side in (pos - 1, pos):
        ok = (side >= 0) & (side < srt.size)
        i = np.nonzero(ok)[0]
        j = side[ok]
        dt = np.abs(srt[j] - anchor[i])
        keep = dt <= tolerance_ns
        cand.append((dt[keep], i[keep], order[j[keep]]))
    dts = np.concatenate([c[0] for c in cand])
    ii = np.concatenate([c[1] for c in cand])
    jj = np.concatenate([c[2] for c in cand])
    if not exclusive:
        for k in np.argsort(dts, kind="stable")[::-1]:  # best last, so it wins
            out[ii[k]] = jj[k]
        return out
    used = np.zeros(other.size, bool)
    for k in np.lexsort((ii, dts)):
        if out[ii[k]] < 0 and not used[jj[k]]:
            out[ii[k]] = jj[k]
            used[jj[k]] = True
    return out


def intrinsics_from_organised_cloud(xyz: np.ndarray) -> np.ndarray | None:
    """(3, 3) pinhole K fitted to an organised (H, W, 3) cloud: u = fx x/z + cx, v = fy y/z + cy
    over its finite points (least squares). None when fewer than 10 points are finite."""
    h, w, _ = xyz.shape
    z = xyz[..., 2]
    ok = np.isfinite(xyz).all(axis=-1) & (z > 0)
    if ok.sum() < 10:
        return None
    v, u = np.nonzero(ok)
    xn, yn = xyz[..., 0][ok] / z[ok], xyz[..., 1][ok] / z[ok]
    fx, cx = np.linalg.lstsq(np.stack([xn, np.ones_like(xn)], 1), u.astype(np.float64), rcond=None)[0]
    fy, cy = np.linalg.lstsq(np.stack([yn, np.ones_like(yn)], 1), v.astype(np.float64), rcond=None)[0]
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
