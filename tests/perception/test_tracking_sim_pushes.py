"""Issue 4's tracking criterion on live simulated pushes: >= 90% of the pushed object's vertices
stay matched to that object (slow: 30 seeded scenes, about 100 s on one core)."""

from __future__ import annotations

import pytest

from interseg_cli.eval.retention import sim_push_retention, summarise

pytest.importorskip("mujoco")


@pytest.mark.slow
def test_pushed_object_vertices_stay_matched_over_30_scenes():
    cases = sim_push_retention(range(30), actions=3)
    s = summarise(cases)
    assert s["actions"] >= 40 and s["total"] >= 80  # enough pushes to judge a share
    # measured 95/100 (0.95) with the shipped pipeline; held-out seeds 30-89 in the closing note
    assert s["share"] >= 0.9
    assert s["share_visible"] >= s["share"]
    assert s["right_share"] >= 0.95  # one-to-one matches join the same object
    # the update does not shatter the pushed object into pieces
    assert s["graphs_per_pushed_object_updated"] <= 1.2
