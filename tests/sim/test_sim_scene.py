"""Scene generation: determinism, registry, piles, config validation."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.config import from_dict
from interseg_cli.errors import ConfigError
from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.groundtruth import touching_pairs
from interseg_cli.sim.objects import FAMILIES, generate_object, register
from interseg_cli.sim.scene import build_scene

CFG = SimConfig()


def test_same_seed_same_scene_and_different_seed_differs() -> None:
    a, b, c = build_scene(7, CFG), build_scene(7, CFG), build_scene(8, CFG)
    assert a.n_objects == b.n_objects
    assert [o.family for o in a.objects] == [o.family for o in b.objects]
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    assert a.data.qpos.shape != c.data.qpos.shape or not np.allclose(a.data.qpos, c.data.qpos)


def test_object_count_within_range_and_on_the_table() -> None:
    cfg = SimConfig(objects=(3, 5))
    for seed in range(3):
        s = build_scene(seed, cfg)
        assert 3 <= s.n_objects <= 5
        z = s.data.xpos[s.body_ids[1:]][:, 2]
        assert np.all(z > cfg.table_center[2] - 0.01), z
        xy = s.data.xpos[s.body_ids[1:]][:, :2] - np.array(cfg.table_center[:2])
        assert np.all(np.abs(xy) < 0.3), xy  # dropped into ~25 cm, a pile not a spread


def test_most_objects_touch_another() -> None:
    touched, total = 0, 0
    for seed in range(6):
        s = build_scene(seed, SimConfig(objects=(5, 7)))
        present = np.ones(s.n_objects + 1, bool)
        pairs = touching_pairs(s, present)
        touched += len(set(pairs.ravel().tolist()))
        total += s.n_objects
    assert touched / total > 0.6, (touched, total)


def test_every_family_generates_sizes_in_range() -> None:
    rng = np.random.default_rng(0)
    assert {"box", "cylinder", "capsule", "ellipsoid", "compound", "mesh"} <= set(FAMILIES)
    for name in FAMILIES:
        for _ in range(5):
            spec = generate_object(rng, (name,), (0.03, 0.12))
            assert spec.family == name and spec.geoms
            assert 0.03 <= spec.extent <= 0.12 or name == "compound"


def test_registry_accepts_a_new_family() -> None:
    from interseg_cli.sim.objects import GeomSpec, ObjectSpec

    @register("test_sphere")
    def _sphere(rng: np.random.Generator, extent: float) -> ObjectSpec:
        return ObjectSpec("test_sphere", (GeomSpec("sphere", (extent / 2,)),), extent / 2, extent)

    try:
        s = build_scene(3, SimConfig(objects=(2, 2), families=("test_sphere",)))
        assert [o.family for o in s.objects] == ["test_sphere", "test_sphere"]
    finally:
        FAMILIES.pop("test_sphere")


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"objects": [5, 2]}, "sim.objects"),
        ({"families": ["teapot"]}, "sim.families"),
        ({"record_rate": 5.0}, "sim.record_rate"),
        ({"push_distance": -1.0}, "sim.push_distance"),
        ({"no_such_key": 1}, "unknown key"),
    ],
)
def test_bad_config_names_the_key(table: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        from_dict(SimConfig, table, prefix="sim")


def test_default_toml_sim_table_loads() -> None:
    from interseg_cli.sim.config import SimConfig

    cfg = SimConfig()
    assert cfg.push_distance == pytest.approx(0.08)
    assert cfg.record_rate >= 10
