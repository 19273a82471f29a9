"""The committed fixtures: present, small, readable, labelled with both classes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from interseg_cli.io.episode import load_episode


def test_fixture_set_is_complete_and_small(fixture_bags: Path) -> None:
    files = sorted(fixture_bags.glob("sim_*"))
    names = {f.name for f in files}
    assert {
        "sim_3obj_full.mcap",
        "sim_6obj_motion.mcap",
        "sim_labels_expert.mcap",
        "sim_labels_random.mcap",
        "sim_ros1.bag",
    } <= names
    assert sum(f.stat().st_size for f in fixture_bags.iterdir()) < 25e6


def test_fixtures_read_back_with_labels_of_both_classes(fixture_bags: Path) -> None:
    labels, actions = [], 0
    for f in sorted(fixture_bags.glob("sim_*.mcap")) + sorted(fixture_bags.glob("sim_*.bag")):
        ep = load_episode(f)
        assert ep.actions, f
        for a in ep.actions:
            assert ep.observation_before(a) is not None and ep.observation_after(a) is not None, (f, a.step)
            labels.append(a.label)
        actions += len(ep.actions)
        obs = ep.observations[0]
        assert obs.instances is not None and obs.contacts is not None
        assert np.isfinite(obs.depth).mean() > 0.8
    assert actions >= 40
    assert labels.count(1) >= 10 and labels.count(0) >= 10


def test_motion_fixture_has_frames_at_10_hz(fixture_bags: Path) -> None:
    ep = load_episode(fixture_bags / "sim_6obj_motion.mcap")
    for a in ep.actions:
        during = ep.frames_during(a)
        dt = np.diff([a.stamp_ns] + [o.stamp_ns for o in during]) / 1e9
        assert len(during) >= 5 and dt.max() <= 0.101
