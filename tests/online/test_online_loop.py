"""The online loop on a toy world: termination, rigid popping, adaptation, record/replay parity."""

from __future__ import annotations

import numpy as np
import pytest
from online_fakes import FakeBackend, FakeGibbs, FakeRobot, FakeWeights, RecordingFake, make_world

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.online.choosers import HeuristicChooser
from interseg_cli.online.config import Estimator, OnlineConfig
from interseg_cli.online.loop import OnlineLoop
from interseg_cli.online.sources import RecordingSource, RobotSource

D = 6


def weights() -> FakeWeights:
    rng = np.random.default_rng(1)
    return FakeWeights(rng.normal(scale=0.3, size=(len(PRIMITIVES), D)))


def run_live(cfg: OnlineConfig, *, adapt: bool, seed: int = 5, chooser=None, piles=([1, 2, 3], [4, 5])):
    robot = FakeRobot(make_world([list(p) for p in piles]))
    backend = FakeBackend(robot.states, D)
    w = weights()
    loop = OnlineLoop(backend, chooser or FakeGibbs(cfg.temperature), w, cfg, adapt=adapt, seed=seed)
    source = RobotSource(robot, policy="maxent")
    return loop.run(source), robot, source, w


def test_loop_terminates_with_empty_queue_and_pops_rigid_graphs() -> None:
    cfg = OnlineConfig(max_actions=40, patience=40)
    res, robot, _, _ = run_live(cfg, adapt=True)
    assert res.stopped_because == "queue_empty"
    assert res.steps and len(res.steps) < 40
    popped = [k for s in res.steps for k in s["popped"]]
    assert popped, "rigid graphs leave the queue"
    # one hypothesis per pile left on the table (a pile that resisted stays one hypothesis)
    remaining = [o for p in robot.world.piles for o in p]
    assert res.hypotheses == len(robot.world.piles)
    assert len(remaining) + len(robot.world.removed) == 5
    for s in res.steps:
        assert abs(sum(s["probabilities"]) - 1) < 1e-9
        assert s["chosen"] == s["executed"]


def test_loop_stops_at_max_actions() -> None:
    res, *_ = run_live(OnlineConfig(max_actions=1, patience=10), adapt=True)
    assert res.stopped_because == "max_actions" and len(res.steps) == 1


@pytest.mark.parametrize("estimator", ["paper", "natural", "pgpe"])
def test_no_adapt_keeps_weights_and_adapt_changes_them(estimator: str) -> None:
    cfg = OnlineConfig(
        max_actions=6, patience=10, alpha=0.2, estimator=Estimator(estimator), return_reading="norm_drop"
    )
    piles = ([1, 2, 3, 4], [5, 6, 7])
    fixed, *_ = run_live(cfg, adapt=False, seed=3, piles=piles)
    np.testing.assert_array_equal(fixed.weights.W, fixed.initial_weights.W)
    assert all(s["weight_change"] == 0.0 for s in fixed.steps)
    adapted, *_ = run_live(cfg, adapt=True, seed=3, piles=piles)
    assert not np.allclose(adapted.weights.W, adapted.initial_weights.W)
    assert any(s["weight_change"] > 0 for s in adapted.steps)
    assert all(s["update"]["estimator"] == estimator for s in adapted.steps if s["success"])
    if estimator == "paper":  # the paper moves only the executed primitives' rows, not b
        moved = {
            i
            for i in range(len(PRIMITIVES))
            if not np.allclose(adapted.weights.W[i], adapted.initial_weights.W[i])
        }
        assert moved <= {PRIMITIVES.index(s["executed"]) for s in adapted.steps}
        np.testing.assert_array_equal(adapted.weights.b, adapted.initial_weights.b)


def test_converged_stop_when_norm_and_weights_stay_put() -> None:
    # an ineffective-only policy (always pull_backward) on a pile: nothing changes, no adaptation
    class Pull:
        name = "pull"
        needs_features = False

        def choose(self, features, rng, *, weights, graph, vertex):
            p = np.zeros(5)
            p[2] = 1
            return 2, p

    cfg = OnlineConfig(max_actions=20, patience=2, max_actions_per_graph=10)
    res, *_ = run_live(cfg, adapt=False, chooser=Pull(), piles=([1, 2, 3], [4, 5], [6, 7]))
    assert res.stopped_because == "converged" and len(res.steps) == 2


def test_heuristic_policy_runs_without_weights() -> None:
    robot = FakeRobot(make_world([[1, 2, 3]]))
    loop = OnlineLoop(
        FakeBackend(robot.states, D),
        HeuristicChooser(),
        None,
        OnlineConfig(max_actions=20, patience=20),
        adapt=True,
        seed=0,
    )
    res = loop.run(RobotSource(robot, policy="heuristic"))
    assert res.stopped_because == "queue_empty"
    assert all(s["executed"] != "grasp" for s in res.steps)


@pytest.mark.parametrize("estimator", ["paper", "natural", "pgpe"])
def test_record_replay_parity_on_toy_world(estimator: str) -> None:
    cfg = OnlineConfig(
        max_actions=8, patience=10, alpha=0.3, estimator=Estimator(estimator), return_reading="norm_drop"
    )
    robot = FakeRobot(make_world([[1, 2, 3], [4, 5]]))
    recorder = RecordingFake(robot)
    live_source = RobotSource(recorder, policy="maxent", recorder=recorder)
    live = OnlineLoop(FakeBackend(robot.states, D), FakeGibbs(), weights(), cfg, adapt=True, seed=11).run(
        live_source
    )
    assert len(live.steps) >= 3
    episode = recorder.episode()
    replay = OnlineLoop(FakeBackend(robot.states, D), FakeGibbs(), weights(), cfg, adapt=True, seed=11).run(
        RecordingSource(episode)
    )
    assert len(replay.steps) == len(live.steps)
    for r, ev in zip(replay.steps, episode.actions):
        assert r["chosen"] == ev.primitive == r["executed"]
        np.testing.assert_allclose(r["probabilities"], ev.probabilities, atol=1e-12)
        np.testing.assert_allclose(r["recorded_probabilities"], ev.probabilities)
    np.testing.assert_allclose(replay.weights.W, live.weights.W)
    # another seed on the same recording: same executed actions; paper and pgpe draw other
    # perturbations -> other weights and probabilities (so the parity above is not trivial);
    # the natural update is a function of the executed actions alone -> the same weights
    other = OnlineLoop(FakeBackend(robot.states, D), FakeGibbs(), weights(), cfg, adapt=True, seed=12).run(
        RecordingSource(episode)
    )
    assert [s["executed"] for s in other.steps] == [s["executed"] for s in replay.steps]
    assert not np.allclose(live.weights.W, live.initial_weights.W)
    if estimator == "natural":
        np.testing.assert_allclose(other.weights.W, replay.weights.W)
    else:
        assert not np.allclose(other.weights.W, replay.weights.W)


def test_stop_rule_watches_the_scene_not_the_weights() -> None:
    # the paper estimator changes the weights after every action even when nothing moved
    # (dJ = 0 - J_exp); the episode still stops after `patience` actions that changed no graph
    class Pull:
        name = "pull"
        needs_features = True

        def choose(self, features, rng, *, weights, graph, vertex):
            p = np.zeros(5)
            p[2] = 1
            return 2, p

    cfg = OnlineConfig(
        max_actions=20, patience=2, max_actions_per_graph=10, estimator=Estimator.PAPER, alpha=0.5
    )
    res, *_ = run_live(cfg, adapt=True, chooser=Pull(), piles=([1, 2, 3], [4, 5], [6, 7]))
    assert all(s["weight_change"] > 0 for s in res.steps)
    assert res.stopped_because == "converged" and len(res.steps) == 2
