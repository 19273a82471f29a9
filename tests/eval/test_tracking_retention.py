"""eval.tracking: pushed-object vertex retention scored against instance images."""

from __future__ import annotations

from dataclasses import replace

import pytest

from interseg_cli.eval.errors import EvalError
from interseg_cli.eval.retention import (
    action_retention,
    fragments,
    retention,
    vertex_instance,
)
from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.matching import match
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.tracking import track

PUSHED = 4  # instance id of the yellow box of sy.demo_boxes() (index 3)


@pytest.fixture(scope="module")
def push():
    return sy.push_sequence(8, index=PUSHED - 1)


def test_synthetic_push_keeps_every_pushed_vertex(push):
    obs0, frames = push
    case = action_retention(obs0, frames[:-1], frames[-1], PUSHED)
    assert case.total >= 1 and case.kept == case.total and case.lost == []
    assert case.right_share >= 0.9
    # the pushed box was in one cluster with its neighbour before; after the push it is one graph
    assert case.fragments_observed == 1 and case.fragments_updated == 1
    assert case.f_updated >= case.f_observed - 1e-9


def test_lost_vertices_are_reported_with_their_reason(push):
    obs0, frames = push
    s0, s1 = perceive(obs0), perceive(frames[-1])
    pred = track(s0, [f.rgb for f in frames[:-1]])
    m = match(pred, s1)
    mine = [k for k in pred.keys if vertex_instance(s0, k, obs0.instances) == PUSHED]
    other = next(b for a, b in m.matches if vertex_instance(s1, b, frames[-1].instances) not in (0, PUSHED))
    # drop the first pushed vertex's match and send the second (if any) to another object
    forged = [(a, b) for a, b in m.matches if a not in mine]
    if len(mine) > 1:
        forged.append((mine[1], other))
    forged += [(a, b) for a, b in m.matches if a in mine[2:]]
    m2 = replace(m, matches=forged, merged=[])
    case = retention(s0, obs0.instances, s1, frames[-1].instances, pred, m2, PUSHED)
    reasons = dict(case.lost)
    assert reasons[mine[0]] == "unmatched"
    if len(mine) > 1:
        assert reasons[mine[1]] == f"other:{vertex_instance(s1, other, frames[-1].instances)}"
    assert case.kept == case.total - len(case.lost)


def test_fragments_counts_graphs_holding_an_object(push):
    obs0, _ = push
    s0 = perceive(obs0)
    assert fragments(s0, obs0.instances, PUSHED) == 1
    assert fragments(s0, obs0.instances, 99) == 0


def test_retention_needs_instances(push):
    obs0, frames = push
    with pytest.raises(EvalError, match="instance images"):
        action_retention(replace(obs0, instances=None), frames[:-1], frames[-1], PUSHED)
