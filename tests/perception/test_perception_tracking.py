"""Tracking (Farneback) and matching (Bhattacharyya + Hungarian) on a synthetic push."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.eval.metrics import edge_accuracy
from interseg_cli.eval.retention import vertex_instance
from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.matching import (
    EDGE_DYNAMIC,
    bhattacharyya,
    match,
    update_scene,
)
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.tracking import group_median, track

PUSHED = 3  # the yellow box, touching the blue one (index 2)


def majority(scene, inst, key):
    return vertex_instance(scene, key, inst)


@pytest.fixture(scope="module")
def push():
    obs0, frames = sy.push_sequence(8, index=PUSHED)  # 8 cm to +x in 1 cm steps
    s0 = perceive(obs0)
    pred = track(s0, [f.rgb for f in frames], last_depth=frames[-1].depth)
    s1 = perceive(frames[-1])
    return obs0, frames, s0, pred, s1, match(pred, s1)


def test_tracking_moves_the_pushed_vertices_only(push):
    obs0, frames, s0, pred, _, _ = push
    for i, key in enumerate(pred.keys):
        d = np.linalg.norm(pred.displacement[i])
        if majority(s0, obs0.instances, key) == PUSHED + 1:
            assert d > 20  # 8 cm at ~0.7 m is ~60 px
        else:
            assert d < 3
    assert len(pred.timings_ms) == len(frames)


def test_pushed_object_vertices_stay_matched_to_it(push):
    obs0, frames, s0, pred, s1, m = push
    mapping = m.mapping_all
    mine = [k for k in pred.keys if majority(s0, obs0.instances, k) == PUSHED + 1]
    assert mine
    same = [k for k in mine if k in mapping and majority(s1, frames[-1].instances, mapping[k]) == PUSHED + 1]
    assert len(same) / len(mine) >= 0.9


def test_all_matches_are_one_to_one_and_mostly_right(push):
    obs0, frames, s0, pred, s1, m = push
    news = [b for _, b in m.matches]
    assert len(set(news)) == len(news)
    right = [majority(s0, obs0.instances, a) == majority(s1, frames[-1].instances, b) for a, b in m.matches]
    assert np.mean(right) >= 0.9
    n_old = len(pred.keys)
    assert len(m.matches) + len(m.merged) + len(m.disappeared) == n_old
    merged_right = [
        majority(s0, obs0.instances, a) == majority(s1, frames[-1].instances, b) for a, b in m.merged
    ]
    assert all(merged_right)


def test_edges_to_the_pushed_box_become_dynamic(push):
    obs0, _, s0, _, _, m = push
    dyn = m.dynamic
    acc = edge_accuracy(s0, obs0.instances, dynamic=dyn)
    assert acc["dynamic_precision"] == 1.0  # never cuts an object
    between = 0
    for gi, g in enumerate(s0.graphs):
        for ei, (a, b) in enumerate(g.edges):
            ia = majority(s0, obs0.instances, (gi, a))
            ib = majority(s0, obs0.instances, (gi, b))
            if {ia, ib} == {PUSHED, PUSHED + 1}:
                between += 1
                assert m.edge_state[gi][ei] == EDGE_DYNAMIC
            if ia == ib:
                assert m.edge_state[gi][ei] != EDGE_DYNAMIC
    assert between >= 1
    # only the graph holding the pushed box changed
    assert sum(m.changed) == 1


def test_update_splits_the_separated_graph(push):
    _, frames, s0, _, s1, m = push
    updated = update_scene(s0, m, s1)
    assert len(updated.graphs) > len(s0.graphs)
    lab = object_hypotheses(updated)
    gt = frames[-1].instances
    yellow = lab[gt == PUSHED + 1]
    blue = lab[gt == PUSHED]
    yl = np.bincount(yellow[yellow > 0]).argmax()
    bl = np.bincount(blue[blue > 0]).argmax()
    assert yl != bl


def test_bhattacharyya_and_group_median():
    p = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    d = bhattacharyya(p, p)
    assert d[0, 0] == pytest.approx(0.0, abs=1e-12) and d[1, 1] == pytest.approx(0.0, abs=1e-12)
    assert d[0, 1] > 10  # disjoint histograms: -log(0) clipped
    assert bhattacharyya(p[:1], np.array([[1.0, 0, 0]]))[0, 0] == pytest.approx(-np.log(np.sqrt(0.5)))
    vals = np.array([5.0, 1.0, 3.0, 10.0, 20.0])
    grp = np.array([0, 0, 0, 2, 2])
    med = group_median(vals, grp, 3)
    assert med[0] == 3.0 and np.isnan(med[1]) and med[2] == 15.0


def test_flow_on_the_vertices_box_moves_vertices_like_the_whole_image(push):
    from dataclasses import replace

    from interseg_cli.perception.config import PerceptionConfig

    _, frames, s0, pred, _, _ = push
    whole = track(
        s0, [f.rgb for f in frames], replace(PerceptionConfig(), flow_roi_pad=0), last_depth=frames[-1].depth
    )
    assert PerceptionConfig().flow_roi_pad > 0  # `pred` used the box
    assert np.abs(pred.displacement - whole.displacement).max() < 1.0  # pixels


def test_roi_box_is_padded_clipped_and_never_tiny():
    from interseg_cli.perception.tracking import _roi

    rs, cs = _roi(np.array([100.0, 200.0]), np.array([50.0, 60.0]), 20, 0.5, (240, 320))
    assert (cs.start, cs.stop) == (40, 111)  # (100 - 20) / 2 .. (200 + 20) / 2 + 1
    assert (rs.start, rs.stop) == (15, 47)  # 15 .. 41 is under 32 rows: grown downwards
    rs, cs = _roi(np.array([630.0]), np.array([470.0]), 0, 0.5, (240, 320))
    assert cs.stop <= 320 and cs.stop - cs.start >= 32 and rs.stop <= 240 and rs.stop - rs.start >= 32
    assert cs.start <= 315 < cs.stop and rs.start <= 235 < rs.stop  # the point itself is inside
