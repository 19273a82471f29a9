"""Camera intrinsics are checked where they are read: a CameraInfo whose fx/fy is not a finite
number > 0 (or whose principal point is not finite) makes load_episode fail naming the file."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from io_fakes import observation

from interseg_cli.io.episode import load_episode
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.geometry import intrinsics_problem
from interseg_cli.io.writer import RecordingWriter


@pytest.mark.parametrize(
    "index, value, problem",
    [
        ((0, 0), -500.0, "fx = -500.0 must be a finite number > 0"),
        ((1, 1), 0.0, "fy = 0.0 must be a finite number > 0"),
        ((0, 0), math.nan, "fx = nan must be a finite number > 0"),
        ((1, 2), math.inf, "cy = inf must be a finite number"),
    ],
)
def test_intrinsics_problem(index: tuple[int, int], value: float, problem: str) -> None:
    K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    assert intrinsics_problem(K) is None
    K[index] = value
    assert intrinsics_problem(K) == problem


def test_a_recording_with_zero_focal_length_is_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    path = tmp_path / "zero_fx.mcap"
    with RecordingWriter(path) as w:
        for i in range(2):
            o = observation(rng, (i + 1) * 100_000_000)
            K = o.camera_info.K.copy()
            K[0, 0] = 0.0
            w.write_observation(dataclasses.replace(o, camera_info=dataclasses.replace(o.camera_info, K=K)))
    with pytest.raises(
        RecordingError,
        match=rf"^{path}: camera intrinsics at t=100000000 ns: "
        r"fx = 0\.0 must be a finite number > 0$",
    ):
        load_episode(path)
