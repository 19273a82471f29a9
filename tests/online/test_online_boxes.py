"""The online loop with real perception (plane, graphs, Farneback tracking, matching) on
ray-cast box scenes."""

from __future__ import annotations

import numpy as np
import pytest
from online_boxes import BoxRobot, box_weights

from interseg_cli.io.types import Episode
from interseg_cli.jobs.drive import as_recorded, drive_online
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.jobs.replay import replay_episode
from interseg_cli.online.backend import PerceptionBackend, adjacency_without
from interseg_cli.online.config import OnlineConfig
from interseg_cli.perception.types import SceneGraph


class MemoryRecorder:
    """Wraps a robot, keeping every view (quantised like a recording) and ActionEvent."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.observations = []
        self.actions = []

    def observe(self):
        o = self.robot.observe()
        self.observations.append(as_recorded(o))
        return o

    def execute(self, primitive, target, *, on_frame=None):
        r = self.robot.execute(primitive, target)
        self.observations.extend(as_recorded(f) for f in r.frames)
        return r

    def write_action(self, event) -> None:
        self.actions.append(event)

    def episode(self) -> Episode:
        return Episode("memory", sorted(self.observations, key=lambda o: o.stamp_ns), self.actions)


@pytest.fixture(scope="module")
def backend() -> PerceptionBackend:
    return PerceptionBackend()


@pytest.fixture()
def weights_path(tmp_path):
    return box_weights(0).save(tmp_path / "w.json")


def test_adjacency_without_drops_flagged_edges() -> None:
    g = SceneGraph(0, [None] * 3, np.array([[0, 1], [1, 2]]))  # type: ignore[list-item]
    A = adjacency_without(g, np.array([False, True]))
    assert A[0, 1] == 1 and A[1, 2] == 0 and A.sum() == 2


def test_drive_on_boxes_pops_graphs_and_adapts(backend, weights_path) -> None:
    cfg = OnlineConfig(max_actions=3, patience=6, alpha=0.5)
    rep = drive_online(
        BoxRobot(seed=1),
        policy="maxent",
        weights=weights_path,
        adapt=True,
        max_actions=3,
        seed=3,
        episode=0,
        pipeline=PipelineConfig(online=cfg),
        backend=backend,
    )
    assert rep["steps"] and rep["stopped_because"] in ("queue_empty", "max_actions", "converged")
    assert rep["policy"] == "maxent-fg" and rep["reward_reading"] == "bounded"
    s0 = rep["steps"][0]
    assert s0["association"]["matched"] > 0 and s0["association"]["tracking_frames"] >= 1
    assert rep["weights"]["total_change"] > 0
    fixed = drive_online(
        BoxRobot(seed=1),
        policy="maxent",
        weights=weights_path,
        adapt=False,
        max_actions=2,
        seed=3,
        episode=0,
        pipeline=PipelineConfig(online=cfg),
        backend=backend,
    )
    assert fixed["weights"]["total_change"] == 0.0
    assert fixed["weights"]["initial_row_norms"] == fixed["weights"]["final_row_norms"]


def test_heuristic_on_boxes_separates_and_pops(backend) -> None:
    robot = BoxRobot(seed=2)
    rep = drive_online(
        robot,
        policy="heuristic",
        weights=None,
        adapt=True,
        max_actions=8,
        seed=0,
        episode=0,
        pipeline=PipelineConfig(online=OnlineConfig(max_actions=8, patience=8)),
        backend=backend,
    )
    assert all(s["executed"] != "grasp" for s in rep["steps"])
    assert any(s["popped"] for s in rep["steps"]), "a pushed single box is rigid and pops"
    assert any(s["association"]["dynamic_edges"] > 0 for s in rep["steps"])


def test_record_replay_parity_with_real_perception(backend, weights_path) -> None:
    cfg = OnlineConfig(max_actions=3, patience=5, alpha=0.5)
    rec = MemoryRecorder(BoxRobot(seed=4))
    live = drive_online(
        rec.robot,
        policy="maxent",
        weights=weights_path,
        adapt=True,
        max_actions=3,
        seed=8,
        episode=0,
        recorder=rec,
        pipeline=PipelineConfig(online=cfg),
        backend=backend,
    )
    ep = rec.episode()
    assert len(ep.actions) == len(live["steps"]) >= 2
    np.testing.assert_allclose(ep.actions[0].probabilities, live["steps"][0]["probabilities"])
    rep = replay_episode(
        ep, weights=weights_path, adapt=True, seed=8, pipeline=PipelineConfig(online=cfg), backend=backend
    )
    assert rep["parity"]["equal"], rep["parity"]
    assert [s["chosen"] for s in rep["steps"]] == [a.primitive for a in ep.actions]
    assert rep["weights"]["final_row_norms"] == pytest.approx(live["weights"]["final_row_norms"])


def test_rerun_log_of_an_online_run_verifies(backend, weights_path, tmp_path) -> None:
    from interseg_cli.viz.rrd import rrd_column, rrd_entity_paths, rrd_entity_timelines, verify_rrd

    out = tmp_path / "run.rrd"
    rep = drive_online(
        BoxRobot(seed=5),
        policy="maxent",
        weights=weights_path,
        adapt=True,
        max_actions=2,
        seed=1,
        episode=0,
        rrd=out,
        pipeline=PipelineConfig(online=OnlineConfig(max_actions=2, patience=3)),
        backend=backend,
    )
    assert out.is_file() and rep["rrd"] == str(out)
    verify_rrd(out)
    paths = rrd_entity_paths(out)
    expected = {
        "/world/camera/xtion/image/rgb",
        "/world/camera/xtion/image/depth",
        "/world/points",
        "/world/camera/xtion/image/clusters",
        "/world/camera/xtion/image/superpixels",
        "/world/camera/xtion/image/hypotheses",
        "/world/graph/nodes",
        "/world/graph/edges",
        "/world/action",
        "/plots/probabilities/grasp",
        "/plots/reward/norm_before",
        "/plots/weights/norm_push_forward",
        "/plots/queue/graphs",
    }
    norm = {p if p.startswith("/") else "/" + p for p in paths}
    assert expected <= norm, sorted(expected - norm)
    timelines = set().union(*rrd_entity_timelines(out).values())
    assert {"frame", "step"} <= timelines
    # the edges an action broke are drawn as dynamic on the view it was decided on
    logged = [
        float(np.ravel(v)[0])
        for v in rrd_column(out, "plots/scene/dynamic_edges", "Scalars:scalars")
        if v is not None
    ]
    broke = sum(s["association"]["dynamic_edges"] for s in rep["steps"])
    assert broke > 0, "seed 5 breaks edges in its first two pushes"
    assert max(logged) == pytest.approx(max(s["association"]["dynamic_edges"] for s in rep["steps"]))
