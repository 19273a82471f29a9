"""Counterfactual labelling: trying candidates leaves the simulator exactly as it was, and the
labels follow the good-action rule."""

from __future__ import annotations

import numpy as np
from sim_helpers import robot

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.robot.counterfactual import CounterfactualLabeller


def _actions(r) -> list[tuple[str, np.ndarray, int]]:
    c = r.contacts()
    return [(p, c.poses[i, :3], int(k)) for i, k in enumerate(c.object_ids) for p in PRIMITIVES]


def test_trying_candidates_restores_the_state_exactly_and_the_future_is_unchanged() -> None:
    tried, fresh = robot(5), robot(5)
    try:
        c0 = tried.contacts()
        d = tried.scene.data
        qpos, qvel, t = d.qpos.copy(), d.qvel.copy(), d.time
        effects = CounterfactualLabeller(tried).try_actions(_actions(tried))
        assert len(effects) == 5 * len(c0.object_ids)
        assert any(e.success for e in effects) and any(e.moved_m > 0.01 for e in effects)
        c1 = tried.contacts()
        np.testing.assert_array_equal(c1.poses, c0.poses)  # same ground-truth poses, bit for bit
        np.testing.assert_array_equal(c1.pairs, c0.pairs)
        np.testing.assert_array_equal(d.qpos, qpos)
        np.testing.assert_array_equal(d.qvel, qvel)
        assert d.time == t and tried.present.tolist() == fresh.present.tolist()
        # the counterfactuals leave no trace: the same action then gives the same world
        target = c0.poses[0, :3]
        a = tried.execute("push_left", target)
        b = fresh.execute("push_left", target)
        assert a.success == b.success
        np.testing.assert_array_equal(tried.scene.data.qpos, fresh.scene.data.qpos)
        np.testing.assert_array_equal(a.frames[-1].rgb, b.frames[-1].rgb)
    finally:
        tried.close()
        fresh.close()


def test_counterfactual_labels_follow_the_rule() -> None:
    r = robot(11, (5, 5))
    try:
        effects = CounterfactualLabeller(r).try_actions(_actions(r))
    finally:
        r.close()
    assert {e.label for e in effects} == {0, 1}
    for e in effects:
        if not e.success or e.fallen:
            assert e.label == 0, e
        elif e.removed and e.removed == e.target_object:
            assert e.label == int(e.target_degree_before > 0 or e.pairs_before == 0), e
        elif not e.removed:
            singled = e.target_degree_before > 0 and e.target_degree_after == 0
            fewer = e.pairs_after < e.pairs_before
            assert e.label == int(fewer or (singled and e.pairs_after <= e.pairs_before)), e
