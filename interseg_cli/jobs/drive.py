"""``drive-robot --policy maxent|ranker|heuristic|...``: the online loop live on a robot.

:func:`drive_online` is what the drive-robot command (and the evaluation) calls: one episode on
one robot through the :class:`~interseg_cli.robot.protocol.Robot` protocol, optionally recorded
(every view plus an ActionEvent per primitive with the policy's probabilities) and logged to
Rerun; returns the report dict.
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli.errors import ConfigError
from interseg_cli.eval.metrics import segmentation_against_truth
from interseg_cli.io.types import Image, Observation
from interseg_cli.jobs.pipeline import PipelineConfig, check_feature_config
from interseg_cli.learning.weights import Weights, load_weights
from interseg_cli.online.backend import PerceptionBackend
from interseg_cli.online.choosers import Chooser, HeuristicChooser, MaxEntChooser, RandomChooser
from interseg_cli.online.config import ActionSpace, OnlineConfig
from interseg_cli.online.estimator import Estimator
from interseg_cli.online.loop import ActionSource, LoopObserver, LoopResult, OnlineLoop, Oracle
from interseg_cli.online.loop import PerceptionBackend as BackendProtocol
from interseg_cli.online.report import build_report
from interseg_cli.online.session import Session
from interseg_cli.online.sources import RobotSource, event_summary
from interseg_cli.robot.protocol import Robot
from interseg_cli.robot.recording import RecordingRobot

POLICIES = ("maxent", "svm", "ranker", "heuristic", "random")
WEIGHTED = ("maxent", "svm")  # policies that score features with a weights file
RANKED = ("ranker",)  # policies that score candidates with a ranker file (candidate action space)


def as_recorded(obs: Observation) -> Observation:
    """``obs`` with its depth quantised to the recording's 16UC1 millimetres (through the same
    functions the writer and the reader use), so a live run sees exactly what its replay will."""
    from interseg_cli.io.images import depth_to_metres
    from interseg_cli.io.writer import depth_to_mm

    mm = depth_to_mm(obs.depth)
    return replace(obs, depth=depth_to_metres(Image(obs.stamp_ns, "", "16UC1", mm)))


class RecordedView:
    """``obs -> obs`` as its recording reads back: depth quantised (:func:`as_recorded`) and, for
    a robot publishing TF (``transforms(static)``, as the recorder writes it), the camera poses
    looked up through a TF buffer like ``io.episode.load_episode`` does; without the Bumblebee2
    when the robot's recorder leaves it out (``records_bumblebee`` False). The robot's own matrices
    differ from those in the last bit (quaternion round trip, ~1e-16); with this, the live loop and
    its replay perceive bit-identical inputs, so parity does not rest on perception being
    insensitive to rounding."""

    def __init__(self, robot: Robot | RecordingRobot) -> None:
        self.keep_bumblebee = bool(getattr(robot, "records_bumblebee", True))
        self._transforms = getattr(robot, "transforms", None)
        self.tf = None
        if callable(self._transforms):
            from interseg_cli.io.tf import TfBuffer

            self.tf = TfBuffer(self._transforms(True))

    def _pose(self, base: str, frame: str, stamp: int) -> np.ndarray | None:
        if self.tf is None or not frame or not self.tf.can_transform(base, frame, stamp):
            return None
        return self.tf.lookup(base, frame, stamp)

    def __call__(self, obs: Observation) -> Observation:
        out = as_recorded(obs)
        if not self.keep_bumblebee and out.bumblebee is not None:
            # the recording leaves the Bumblebee2 out, so its replay computes Xtion colour
            out = replace(out, bumblebee=None, bumblebee_info=None, base_T_bumblebee=None)
            obs = out
        if self.tf is None:
            return out
        self.tf.add(self._transforms(False))  # type: ignore[misc]
        changes: dict[str, Any] = {}
        T = self._pose(obs.base_frame, obs.camera_info.frame_id, obs.stamp_ns)
        if T is not None:
            changes["base_T_camera"] = T
        if obs.bumblebee is not None and obs.base_T_bumblebee is not None:
            Tb = self._pose(obs.base_frame, obs.bumblebee.frame_id, obs.stamp_ns)
            if Tb is not None:
                changes["base_T_bumblebee"] = Tb
        return replace(out, **changes) if changes else out


def outcome(last: Observation, stopped_because: str) -> str:
    """``cleared`` / ``singulated`` by ground truth (as the demonstrations report it), else why
    the loop stopped."""
    c = last.contacts
    if c is not None:
        if len(c.object_ids) == 0:
            return "cleared"
        if len(np.asarray(c.pairs).reshape(-1, 2)) == 0:
            return "singulated"
    return stopped_because


def make_chooser(policy: str, config: OnlineConfig) -> Chooser:
    """The chooser of ``policy`` (one of :data:`POLICIES`, or ``expert``: the counterfactual
    oracle of the candidate action space)."""
    if policy == "expert":
        from interseg_cli.online.choosers import OracleChooser

        if config.action_space is not ActionSpace.CANDIDATES:
            raise ConfigError(
                "--policy expert in the online loop needs online.action_space = "
                '"candidates" (it chooses among simulated candidates)'
            )
        return OracleChooser()
    if policy in WEIGHTED:
        # svm: the same Gibbs policy over the linear SVM's margins (Katz et al. style learner)
        return MaxEntChooser(config.temperature, config.mode.value, name=policy)
    if policy in RANKED:
        raise ConfigError(
            f"--policy {policy}: the ranker policy is built from its ranker file (drive_online)"
        )
    if policy == "heuristic":
        return HeuristicChooser()
    if policy == "random":
        return RandomChooser()
    raise ConfigError(f"--policy {policy!r}: the online loop runs one of {', '.join(POLICIES)}")


def policy_label(policy: str, adapt: bool) -> str:
    """Name written into ActionEvents and reports: maxent-fg (ranker-fg) when the weights (the
    ranker's residual) adapt online."""
    return f"{policy}-fg" if policy in ("maxent", "ranker") and adapt else policy


def drive_online(
    robot: Robot,
    *,
    policy: str,
    weights: Path | None,
    adapt: bool,
    max_actions: int,
    seed: int,
    episode: int,
    recorder: RecordingRobot | None = None,
    rrd: Path | None = None,
    pipeline: PipelineConfig | None = None,
    backend: BackendProtocol | None = None,
    session: Session | None = None,
    allow_config_mismatch: bool = False,
    oracle: Oracle | None = None,
    observers: list[LoopObserver] | None = None,
    action_space: str | None = None,
    driver_space: str | None = None,
    chooser: Chooser | None = None,
) -> dict[str, Any]:
    """Run the online loop on ``robot`` for one episode and return the report dict.

    ``action_space`` overrides ``online.action_space``; ``oracle`` (candidates only) labels every
    candidate by simulation before the choice (the ``expert`` policy needs it); ``observers``
    receive every step (e.g. the counterfactual row collector). ``driver_space``
    ``"max_degree_vertex"`` with the candidate action space: the policy chooses as in the paper's
    mode (top graph's max-degree vertex, vertex features only) while every candidate is still
    scored and labelled (the counterfactual diagnostic of a paper-mode policy).

    ``recorder`` (a RecordingRobot wrapping ``robot``) is driven instead of ``robot`` so every
    view is recorded, and receives one ActionEvent per primitive. ``weights`` is required for
    ``maxent``; weights trained under another perception/features config are refused unless
    ``allow_config_mismatch`` (then the report's ``warnings`` say so). ``pipeline``: the run's
    configuration (its ``[online]`` table, ``max_actions`` overriding it); ``backend``: the
    perception backend (default: :func:`perception_backend` of ``pipeline``).
    ``session`` (:class:`~interseg_cli.online.session.Session`): start from its weights and
    estimator instead of ``weights`` and take the episode's result back into it (the session
    carries them to the next episode when it was started with ``carry``).
    """
    pipeline = pipeline if pipeline is not None else PipelineConfig()
    cfg = replace(pipeline.online, max_actions=int(max_actions))
    if action_space is not None:
        try:
            cfg = replace(cfg, action_space=ActionSpace(action_space))
        except ValueError:
            raise ConfigError(
                f"action space {action_space!r}: choose {' or '.join(a.value for a in ActionSpace)}"
            ) from None
    if policy in RANKED:
        cfg = replace(cfg, action_space=ActionSpace.CANDIDATES)  # the ranker scores candidates only
    candidates = cfg.action_space is ActionSpace.CANDIDATES
    robot_push = getattr(getattr(robot, "config", None), "push_distance", None)
    if isinstance(robot_push, (int, float)) and robot_push > 0:
        cfg = replace(cfg, push_distance=float(robot_push))  # what the robot really pushes
    if policy in RANKED and weights is None:
        raise ConfigError(f"--policy {policy} needs --weights R.json (a ranker from `interseg demonstrate`)")
    if chooser is None and policy not in RANKED:
        chooser = make_chooser(policy, cfg)
    if policy == "expert" and oracle is None:
        raise ConfigError("--policy expert needs the simulator's counterfactual oracle")
    paper_driver = candidates and driver_space == ActionSpace.MAX_DEGREE_VERTEX.value
    if policy in WEIGHTED and weights is None and session is None:
        raise ConfigError(f"--policy {policy} needs --weights W.json (from `interseg train-maxent`)")
    if backend is None:
        backend = perception_backend(
            pipeline,
            with_features=policy in WEIGHTED or policy in RANKED or (candidates and observers is not None),
        )
    w = None
    estimator = reference = None
    warnings: list[str] = []
    layout = getattr(backend, "candidate_layout" if candidates and not paper_driver else "layout", None)
    if session is not None:
        session.begin_episode()
        w, estimator, reference = session.weights, session.estimator, session.offline
    elif policy in WEIGHTED:
        assert weights is not None
        w = load_weights(weights, layout=layout)
        warnings += check_weights_config(w, pipeline, str(weights), allow_config_mismatch)
    if policy in RANKED and chooser is None:
        from interseg_cli.learning.ranker import load_ranker
        from interseg_cli.online.choosers import RankerChooser

        assert weights is not None
        ranker = load_ranker(weights, layout=layout)
        warnings += check_model_config(ranker.config, pipeline, str(weights), allow_config_mismatch, "ranker")
        chooser = RankerChooser(ranker, cfg.temperature, cfg.mode.value, name=policy)
        if adapt and w is None:
            # the online update adapts a linear residual on top of the ranker's score
            w = ranker.residual_weights(str(weights))
    assert chooser is not None
    if paper_driver:
        from interseg_cli.online.choosers import AtMaxDegreeVertex

        base = getattr(backend, "layout", None)
        base = base if base is not None else []
        chooser = AtMaxDegreeVertex(chooser, sum(int(b["size"]) for b in base))
    adapt = bool(adapt and w is not None)
    label = policy_label(policy, adapt)
    actor = recorder if recorder is not None else robot
    # unrecorded runs render only the motion frames tracking uses; a recording keeps them all
    source = RobotSource(
        actor,
        policy=label,
        episode=episode,
        push_distance=cfg.push_distance,
        recorder=recorder,
        prepare=RecordedView(actor),
        max_frames=cfg.max_track_frames if recorder is None else None,
    )
    result = run_online_loop(
        source,
        backend,
        chooser,
        w,
        cfg,
        adapt=adapt,
        seed=seed,
        rrd=rrd,
        recording_id=f"{label}-{seed}-{episode}",
        observers=observers,
        oracle=oracle,
        estimator=estimator,
        reference_weights=reference,
    )
    if session is not None:
        assert result.weights is not None  # the loop started from the session's weights
        session.absorb(episode, result.steps, result.weights)
    actions = [event_summary(e) for e in source.events]
    extra = {
        "episode": int(episode),
        "weights_path": None if weights is None else str(weights),
        "rrd": None if rrd is None else str(rrd),
        "actions": actions,
        "labels": [a["label"] for a in actions],
        "outcome": outcome(result.last_observation, result.stopped_because),
        "warnings": warnings,
    }
    return build_report(
        result, policy=label, adapt=adapt, seed=seed, config=cfg, pipeline_hash=pipeline.hash(), extra=extra
    )


def run_online_loop(
    source: ActionSource,
    backend: BackendProtocol,
    chooser: Chooser,
    weights: Weights | None,
    config: OnlineConfig,
    *,
    adapt: bool,
    seed: int,
    rrd: Path | None,
    recording_id: str,
    observers: list[LoopObserver] | None = None,
    oracle: Oracle | None = None,
    estimator: Estimator | None = None,
    reference_weights: Weights | None = None,
) -> LoopResult:
    """The loop wiring shared by the live run and the replay: :class:`OnlineLoop` over
    ``source``, segmentation against ground truth after every step, and a Rerun log to ``rrd``
    (none left behind by a failed run). ``observers`` receive every step too; ``oracle``,
    ``estimator`` and ``reference_weights`` are passed to :class:`OnlineLoop` (a session's
    carried estimator and its offline weights)."""
    observers = list(observers or [])
    viz = None
    if rrd is not None:
        from interseg_cli.online.rerun_observer import RerunObserver

        viz = RerunObserver(rrd, recording_id=recording_id)
        observers.append(viz)
    loop = OnlineLoop(
        backend,
        chooser,
        weights,
        config,
        adapt=adapt,
        seed=seed,
        observers=observers,
        evaluate=segmentation_against_truth,
        oracle=oracle,
        estimator=estimator,
        reference_weights=reference_weights,
    )
    with viz if viz is not None else contextlib.nullcontext():
        return loop.run(source)


def perception_backend(pipeline: PipelineConfig, *, with_features: bool) -> PerceptionBackend:
    """The perception (+ features when ``with_features``) backend of the online loop."""
    return PerceptionBackend(pipeline.perception, pipeline.features, with_features=with_features)


def check_weights_config(
    weights: Weights, pipeline: PipelineConfig, what: str, allow_mismatch: bool
) -> list[str]:
    """[] when ``weights`` were trained on features of ``pipeline``'s perception/features
    config (or record no sha256 of it); a warning line when they were not and
    ``allow_mismatch``; ConfigError otherwise."""
    return check_model_config(weights.config, pipeline, what, allow_mismatch)


def check_model_config(
    config: dict[str, Any], pipeline: PipelineConfig, what: str, allow_mismatch: bool, kind: str = "weights"
) -> list[str]:
    """:func:`check_weights_config` of a model's recorded ``config``; ``kind`` names the model
    in the message (``weights``, ``ranker``)."""
    recorded = config.get("feature_config_hash")
    if not (isinstance(recorded, str) and len(recorded) == 64):
        return []
    line = check_feature_config(recorded, pipeline, what=f"{kind} {what}", allow_mismatch=allow_mismatch)
    return [line] if line else []
