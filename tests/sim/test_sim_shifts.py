"""Named scene shifts: what each changes, and the error for an unknown one."""

from __future__ import annotations

import pytest

from interseg_cli.errors import ConfigError
from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.shifts import SHIFTS, apply_shift


def test_shifts_change_what_they_name() -> None:
    c = SimConfig()
    assert apply_shift("none", c) == c
    assert apply_shift("friction3x", c).friction == pytest.approx(3.0 * c.friction)
    assert apply_shift("heavy", c).density == pytest.approx(4.0 * c.density)
    assert apply_shift("weak_gripper", c).payload_kg == pytest.approx(0.025)
    assert c.payload_kg > 1.0  # the default gripper lifts every object
    hi = apply_shift("camera_high", c)
    assert hi.head_position[2] == pytest.approx(c.head_position[2] + 0.30)
    assert hi.look_at == c.look_at
    fam = apply_shift("held_out_family", c).families
    assert set(fam) == {"compound", "mesh"}
    assert not set(fam) & set(SHIFTS["held_out_family"].train_families or ())


def test_unknown_shift_is_a_user_error() -> None:
    with pytest.raises(ConfigError, match="--shift 'ice': choose from none, friction3x"):
        apply_shift("ice", SimConfig())


def test_friction_and_density_reach_the_model() -> None:
    from interseg_cli.sim.scene import build_scene

    base = build_scene(0, SimConfig(objects=(3, 3)))
    shifted = build_scene(0, apply_shift("heavy", apply_shift("friction3x", SimConfig(objects=(3, 3)))))
    body = base.body_ids[1]
    assert shifted.model.body_mass[body] == pytest.approx(4 * base.model.body_mass[body])
    g = int(base.model.body_geomadr[body])
    assert shifted.model.geom_friction[g][0] == pytest.approx(3 * base.model.geom_friction[g][0])
