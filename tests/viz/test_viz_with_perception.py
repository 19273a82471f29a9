"""The viz layer on real perception output (synthetic RGB-D boxes -> perceive -> log / plot)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from interseg_cli.viz.plots import TITLE_PX, save_graph_overlay
from interseg_cli.viz.rerun_log import RerunLog
from interseg_cli.viz.rrd import rrd_column, verify_rrd

pipeline = pytest.importorskip("interseg_cli.perception.pipeline")
synthetic = pytest.importorskip("interseg_cli.perception.synthetic")


def test_perceived_scene_round_trips_through_the_log(tmp_path: Path) -> None:
    obs = synthetic.observation(synthetic.demo_boxes(), np.random.default_rng(0), width=320, height=240)
    scene = pipeline.perceive(obs)
    n_vertices = sum(len(g.vertices) for g in scene.graphs)
    n_edges = sum(len(g.edges) for g in scene.graphs)
    assert n_vertices > 0
    path = tmp_path / "scene.rrd"
    with RerunLog(path) as log:
        log.log_observation(obs)
        log.log_scene(scene, dynamic_edges=[np.ones(len(g.edges), dtype=bool) for g in scene.graphs])
    verify_rrd(path)
    nodes = rrd_column(path, "world/graph/nodes", "Points3D:positions")[0]
    assert len(nodes) == n_vertices
    edges = rrd_column(path, "world/camera/xtion/image/graph/edges", "LineStrips2D:strips")[0]
    assert len(edges) == n_edges
    png = tmp_path / "graph.png"
    save_graph_overlay(png, scene)
    assert cv2.imread(str(png)).shape == (240 + TITLE_PX, 320, 3)
