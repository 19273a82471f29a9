"""Named distribution shifts of the simulated scenes: where offline weights are miscalibrated.

A shift maps the ``[sim]`` configuration the weights were trained on (the default distribution)
to the one the test scenes are drawn from. ``evaluate --shift NAME`` trains on the default
distribution and tests on ``apply_shift(NAME, config)``; ``none`` is the default distribution.
A shift with ``train_families`` also restricts the training scenes (a held-out family is never
seen in training).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from interseg_cli.errors import ConfigError
from interseg_cli.sim.config import SimConfig


@dataclass(frozen=True)
class Shift:
    """A named change of the scene distribution: ``apply(config) -> config``."""

    name: str
    description: str
    apply: Callable[[SimConfig], SimConfig]
    train_families: tuple[str, ...] | None = None  # None: train on the default families


def _camera_high(cfg: SimConfig) -> SimConfig:
    x, y, z = cfg.head_position
    return replace(cfg, head_position=(x, y, z + 0.30))


SHIFTS: dict[str, Shift] = {
    s.name: s
    for s in (
        Shift("none", "the default distribution (no shift)", lambda c: c),
        Shift(
            "friction3x",
            "3x the sliding friction of every object and the table",
            lambda c: replace(c, friction=3.0 * c.friction),
        ),
        Shift("heavy", "objects 4x denser (heavier)", lambda c: replace(c, density=4.0 * c.density)),
        Shift(
            "weak_gripper",
            "the gripper lifts at most 25 g (about half the objects); heavier ones slip out",
            lambda c: replace(c, payload_kg=0.025),
        ),
        Shift(
            "camera_high", "the head (both cameras) 0.30 m higher, still looking at the pile", _camera_high
        ),
        Shift(
            "held_out_family",
            "test scenes of compound (L/T/U) and convex-mesh objects only, "
            "training scenes without them (boxes, cylinders, capsules, ellipsoids)",
            lambda c: replace(c, families=("compound", "mesh")),
            train_families=("box", "cylinder", "capsule", "ellipsoid"),
        ),
    )
}


def get_shift(name: str) -> Shift:
    """The shift called ``name``; ConfigError naming the known ones otherwise."""
    if name not in SHIFTS:
        raise ConfigError(f"--shift {name!r}: choose from {', '.join(SHIFTS)}")
    return SHIFTS[name]


def apply_shift(name: str, config: SimConfig) -> SimConfig:
    """``config`` under the shift ``name``."""
    return get_shift(name).apply(config)
