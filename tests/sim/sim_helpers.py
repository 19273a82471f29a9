"""Small shared builders for the simulator tests (tiny scenes keep them fast)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from interseg_cli.robot.sim_robot import SimRobot  # noqa: E402
from interseg_cli.sim.config import SimConfig  # noqa: E402

CFG = SimConfig()


def robot(seed: int = 1, n: tuple[int, int] = (4, 4), *, noise: bool = False, **kw) -> SimRobot:
    """A SimRobot with ``n`` objects and (by default) ideal depth."""
    return SimRobot(seed, objects=n, config=CFG, noise=noise, **kw)
