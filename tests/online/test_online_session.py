"""Sessions: adapted weights and the estimator carried from one episode to the next."""

from __future__ import annotations

import json

import numpy as np
import pytest
from online_fakes import FakeBackend, FakeRobot, make_world

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jobs.drive import drive_online
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning.weights import Weights, load_weights
from interseg_cli.online.config import Estimator, OnlineConfig
from interseg_cli.online.session import Session

D = 6


def toy_weights() -> Weights:
    rng = np.random.default_rng(1)
    return Weights(
        PRIMITIVES,
        rng.normal(scale=0.3, size=(len(PRIMITIVES), D)),
        np.zeros(5),
        np.zeros(D),
        np.ones(D),
        0.0,
        "maxent",
        [{"name": "toy", "offset": 0, "size": D}],
    )


def run_session(cfg: OnlineConfig, *, carry: bool, episodes: int = 3) -> tuple[Session, list]:
    session = Session.start(toy_weights(), cfg, carry=carry)
    reports = []
    for k in range(episodes):
        robot = FakeRobot(make_world([[1, 2, 3, 4], [5, 6, 7]]))
        reports.append(
            drive_online(
                robot,
                policy="maxent",
                weights=None,
                adapt=True,
                max_actions=6,
                seed=3 + k,
                episode=k,
                pipeline=PipelineConfig(online=cfg),
                backend=FakeBackend(robot.states, D),
                session=session,
            )
        )
    return session, reports


CFG = OnlineConfig(
    max_actions=6,
    patience=10,
    alpha=0.3,
    estimator=Estimator.NATURAL,
    buffer_size=64,
    return_reading="norm_drop",
    baseline_rate=0.5,
)


def test_carried_weights_persist_across_episodes(tmp_path) -> None:
    session, reports = run_session(CFG, carry=True)
    assert session.episodes == [0, 1, 2]
    # each episode starts where the previous one ended: its initial row norms are the
    # previous episode's final ones
    for prev, nxt in zip(reports, reports[1:]):
        np.testing.assert_allclose(nxt["weights"]["initial_row_norms"], prev["weights"]["final_row_norms"])
    assert not np.allclose(session.weights.W, session.offline.W)
    # the estimator's buffer and baseline carry too (rows from every episode)
    assert session.estimator.rows() == sum(sum(1 for s in r["steps"] if s["success"]) for r in reports)
    n_updates = sum(len(r["steps"]) for r in reports)
    assert len(session.trajectory) == n_updates
    assert {t["episode"] for t in session.trajectory} == {0, 1, 2}
    path = session.save(tmp_path / "W.json")
    w = load_weights(path)  # an ordinary weights file
    np.testing.assert_allclose(w.W, session.weights.W)
    doc = json.loads(path.read_text())["session"]
    assert doc["episodes"] == [0, 1, 2] and len(doc["trajectory"]) == n_updates
    assert doc["change_from_offline"]["W"] == pytest.approx(
        float(np.linalg.norm(session.weights.W - session.offline.W))
    )
    # resuming gives the same state: same weights, offline weights, buffer and baseline
    back = Session.resume(path, CFG)
    np.testing.assert_allclose(back.offline.W, session.offline.W)
    np.testing.assert_allclose(back.estimator.gradient(), session.estimator.gradient())
    assert back.estimator.baseline.value == session.estimator.baseline.value


def test_without_carry_every_episode_starts_from_the_offline_weights() -> None:
    session, reports = run_session(CFG, carry=False)
    w0 = np.linalg.norm(session.offline.W, axis=1)
    for r in reports:
        np.testing.assert_allclose(r["weights"]["initial_row_norms"], w0)
    # the estimator restarts too: its buffer holds the last episode's rows only
    assert session.estimator.rows() == sum(1 for s in reports[-1]["steps"] if s["success"])


def test_carried_session_matches_one_resumed_in_between(tmp_path) -> None:
    whole, _ = run_session(CFG, carry=True, episodes=2)
    first, _ = run_session(CFG, carry=True, episodes=1)
    first.save(tmp_path / "s.json")
    resumed = Session.resume(tmp_path / "s.json", CFG)
    robot = FakeRobot(make_world([[1, 2, 3, 4], [5, 6, 7]]))
    drive_online(
        robot,
        policy="maxent",
        weights=None,
        adapt=True,
        max_actions=6,
        seed=4,
        episode=1,
        pipeline=PipelineConfig(online=CFG),
        backend=FakeBackend(robot.states, D),
        session=resumed,
    )
    np.testing.assert_allclose(resumed.weights.W, whole.weights.W)
    np.testing.assert_allclose(resumed.weights.b, whole.weights.b)
