"""Reward readings, feature-gradient regression, queue and heuristic on hand-built inputs."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.errors import ConfigError
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jobs.pipeline import load_pipeline
from interseg_cli.online.choosers import HeuristicChooser, push_away
from interseg_cli.online.config import OnlineConfig, Priority
from interseg_cli.online.feature_gradient import FeatureGradient, regression_gradient
from interseg_cli.online.queue import GraphQueue
from interseg_cli.online.reward import expected_reward, observed_reward, spectral_norm
from interseg_cli.perception.types import SceneGraph, Vertex


def path_adjacency(n: int, removed: tuple[int, ...] = ()) -> np.ndarray:
    A = np.zeros((n, n))
    for i in range(n - 1):
        if i not in removed:
            A[i, i + 1] = A[i + 1, i] = 1
    return A


def test_spectral_norm_of_path_graphs() -> None:
    # path P_n has spectral norm 2 cos(pi / (n + 1))
    assert spectral_norm(path_adjacency(4)) == pytest.approx(2 * np.cos(np.pi / 5))
    assert spectral_norm(path_adjacency(4, removed=(1,))) == pytest.approx(1.0)
    assert spectral_norm(np.zeros((3, 3))) == 0.0


def test_reward_readings_on_removed_edge() -> None:
    before = spectral_norm(path_adjacency(4))  # 1.618
    after = spectral_norm(path_adjacency(4, removed=(1,)))  # two edges apart: 1.0
    g = observed_reward(2.0, before, after, reading="guarded", beta=0.5)
    assert g.observed == pytest.approx(0.5 * 2.0 / abs(after - before))
    assert g.observed > 0  # removing edges is rewarded, not punished
    assert g.return_difference == pytest.approx(g.observed - 2.0)
    b = observed_reward(2.0, before, after, reading="bounded", beta=0.5)
    assert b.observed == pytest.approx(0.5 * 2.0 * (before - after) / before)
    assert 0 < b.observed < 0.5 * 2.0  # bounded by |beta * J_exp|
    # removing every edge gives the largest bounded reward, beta * J_exp
    full = observed_reward(2.0, before, 0.0, reading="bounded", beta=0.5)
    assert full.observed == pytest.approx(1.0)
    # the return difference subtracts the baseline (expected reward of the unperturbed weights)
    with_base = observed_reward(2.0, before, 0.0, reading="bounded", beta=0.5, baseline=1.5)
    assert with_base.return_difference == pytest.approx(1.0 - 1.5)


def test_expected_reward_readings() -> None:
    assert expected_reward(0.0) == 0.5
    assert 0 < expected_reward(-30.0) < expected_reward(3.0) < 1
    assert expected_reward(-2.5, "score") == -2.5


def test_reward_readings_when_nothing_changed() -> None:
    n = spectral_norm(path_adjacency(5))
    assert observed_reward(1.0, n, n, reading="guarded").observed is None
    assert observed_reward(1.0, n, n, reading="guarded").return_difference is None
    assert observed_reward(1.0, n, n, reading="bounded").observed == 0.0
    assert observed_reward(1.0, 0.0, 0.0, reading="bounded").observed == 0.0


def test_feature_gradient_recovers_quadratic_gradient_direction() -> None:
    rng = np.random.default_rng(3)
    d = 12
    w_star = rng.normal(size=d)
    w0 = rng.normal(size=d)
    J = lambda w: -float((w - w_star) @ (w - w_star))  # noqa: E731
    true_grad = -2 * (w0 - w_star)
    fg = FeatureGradient(1, d, alpha=0.1, ridge=1e-3, sigma=0.05, buffer_size=100)
    for _ in range(60):
        dw = fg.perturbation(rng)
        fg.record(0, dw, J(w0 + dw) - J(w0))
    g = fg.gradient(0)
    cos = g @ true_grad / np.linalg.norm(g) / np.linalg.norm(true_grad)
    assert cos > 0.99
    # a step along it increases the return
    assert J(fg.step(0, w0)) > J(w0)


def test_feature_gradient_with_fewer_rows_than_dimensions_is_ridge_and_ascends() -> None:
    rng = np.random.default_rng(0)
    dW = rng.normal(size=(3, 20))
    dJ = rng.normal(size=3)
    g_dual = regression_gradient(dW, dJ, ridge=0.7)
    g_primal = np.linalg.solve(dW.T @ dW + 0.7 * np.eye(20), dW.T @ dJ)
    np.testing.assert_allclose(g_dual, g_primal, atol=1e-10)
    assert np.all(regression_gradient(np.zeros((0, 4)), np.zeros(0), 1.0) == 0)


def vertex(i: int, xyz: tuple[float, float, float], size: int = 10) -> Vertex:
    return Vertex(i, np.arange(size), (0, 0, 1, 1), np.array(xyz), np.full(3, 0.01), np.full(4, 0.25))


def star(cluster: int, n: int, origin: float) -> SceneGraph:
    verts = [vertex(10 * cluster + i, (origin + 0.01 * i, 0.0, 0.0)) for i in range(n)]
    edges = np.array([(0, i) for i in range(1, n)], dtype=np.int64).reshape(-1, 2)
    return SceneGraph(cluster, verts, edges)


def test_queue_priority_rigid_pop_and_single_vertex_graphs() -> None:
    q = GraphQueue(Priority.MAX_DEGREE)
    small = q.push(star(0, 3, 0.0))
    big = q.push(star(1, 5, 1.0))
    lone = q.push(SceneGraph(2, [vertex(99, (2.0, 0, 0))]))
    assert len(q) == 2 and lone.key in q.hypotheses
    assert q.top().key == big.key
    q.pop_rigid(big.key)
    assert q.top().key == small.key and big.key in q.hypotheses
    assert [e["key"] for e in q.snapshot()] == [small.key]


def test_queue_plausible_graphs_by_3d_location() -> None:
    q = GraphQueue()
    a = q.push(star(0, 3, 0.0))
    b = q.push(star(1, 3, 1.0))
    assert q.plausible(np.array([[0.015, 0.0, 0.0]]), gate_m=0.05) == [a.key]
    assert q.plausible(np.array([[1.0, 0.04, 0.0]]), gate_m=0.05) == [b.key]
    assert q.plausible(np.array([[0.5, 0.0, 0.0]]), gate_m=0.05) == []
    # a vertex without depth (NaN centroid), observed or known, matches nothing and breaks nothing
    nan = np.array([[np.nan, np.nan, np.nan], [0.015, 0.0, 0.0]])
    assert q.plausible(nan, gate_m=0.05) == [a.key]
    assert q.plausible(nan[:1], gate_m=0.05) == []
    q.push(SceneGraph(2, [vertex(7, (np.nan, np.nan, np.nan)), vertex(8, (3.0, 0, 0))], np.array([[0, 1]])))
    assert q.plausible(np.array([[3.0, 0.01, 0.0]]), gate_m=0.05) == [2]


def test_heuristic_pushes_away_from_cluster_centroid() -> None:
    verts = [
        vertex(0, (0.0, 0.0, 0.0)),
        vertex(1, (0.1, 0.02, 0.0)),
        vertex(2, (-0.1, -0.02, 0)),
        vertex(3, (0.0, 0.1, 0.0)),
    ]
    g = SceneGraph(0, verts, np.array([(0, 1), (0, 2), (0, 3)]))
    assert PRIMITIVES[push_away(g, 1)] == "push_forward"
    assert PRIMITIVES[push_away(g, 2)] == "pull_backward"
    assert PRIMITIVES[push_away(g, 3)] == "push_left"
    idx, probs = HeuristicChooser().choose(None, np.random.default_rng(0), weights=None, graph=g, vertex=2)
    assert probs[idx] == 1.0 and probs.sum() == 1.0


def test_config_validation_names_the_key(tmp_path) -> None:
    assert load_pipeline().online.reward.value == "bounded"
    with pytest.raises(ConfigError, match="online.temperature"):
        OnlineConfig(temperature=0.0)
    bad = tmp_path / "p.toml"
    bad.write_text('[online]\nreward = "wild"\n')
    with pytest.raises(ConfigError, match="online.reward"):
        load_pipeline(bad).online
    bad.write_text("[online]\nalphaa = 1.0\n")
    with pytest.raises(ConfigError, match="alphaa"):
        load_pipeline(bad).online


def test_subsample_tracking_frames_keeps_last_and_order() -> None:
    from interseg_cli.online.loop import subsample

    frames = list(range(13))
    out = subsample(frames, 6)  # type: ignore[arg-type]
    assert len(out) == 6 and out[-1] == 12 and out == sorted(out)
    assert subsample(frames[:3], 6) == [0, 1, 2]  # type: ignore[arg-type]
    assert subsample(frames, 0) == []  # type: ignore[arg-type]


def test_recorded_view_reads_poses_back_through_tf() -> None:
    from interseg_cli.io.geometry import matrix_to_quat
    from interseg_cli.io.tf import TfBuffer
    from interseg_cli.io.types import CameraInfo, Observation, Transform
    from interseg_cli.jobs.drive import RecordedView

    R = np.array([[0.0, -1, 0], [0.6, 0, -0.8], [0.8, 0, 0.6]])  # not exactly representable
    statics = [
        Transform(0, "base_link", "head", np.array([0.1, 0.2, 1.3]), matrix_to_quat(R), True),
        Transform(0, "head", "cam", np.array([0.0, 0.05, 0.0]), matrix_to_quat(R.T), True),
    ]

    class Bot:
        def transforms(self, static: bool):
            return statics if static else []

    info = CameraInfo(5, "cam", 2, 2, "plumb_bob", np.eye(3), np.zeros(5), np.eye(3), np.zeros((3, 4)))
    raw = Observation(
        5,
        np.zeros((2, 2, 3), np.uint8),
        np.array([[0.5004, np.nan], [0.0, 1.23456]], np.float32),
        info,
        np.eye(4),
    )
    out = RecordedView(Bot())(raw)
    expected = TfBuffer(statics).lookup("base_link", "cam", 5)
    np.testing.assert_array_equal(out.base_T_camera, expected)
    assert out.depth[0, 0] == np.float32(500) * np.float32(0.001)  # mm grid, as read back
    assert np.isnan(out.depth[0, 1]) and np.isnan(out.depth[1, 0])
    # a robot without TF keeps its pose (the recording then has none either)
    assert np.array_equal(RecordedView(object())(raw).base_T_camera, np.eye(4))


def test_random_chooser_is_uniform_and_seeded() -> None:
    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.online.choosers import RandomChooser

    chooser = RandomChooser()

    def draws(seed: int) -> list[int]:
        rng = np.random.default_rng(seed)
        return [chooser.choose(None, rng, weights=None, graph=None, vertex=0)[0] for _ in range(500)]

    a = draws(7)
    assert a == draws(7)
    counts = np.bincount(a, minlength=len(PRIMITIVES))
    assert counts.min() > 60  # 100 expected per primitive
    _, probs = chooser.choose(None, np.random.default_rng(0), weights=None, graph=None, vertex=0)
    assert np.allclose(probs, 1.0 / len(PRIMITIVES))
