"""interseg_cli.online: the online loop of the paper (Sections V, VI-A).

``loop.OnlineLoop`` (one class for the live robot and for replay) over ``queue.GraphQueue`` (the
priority queue of per-cluster graphs), ``reward`` (spectral-norm rewards, both readings),
``feature_gradient`` (ridge finite-difference gradient of the executed primitive's weights) and
``choosers`` (Gibbs max-ent, push-away heuristic, random); ``backend`` wires in perception,
``sources`` the robot or the recording; ``report`` builds the JSON report of a run. The jobs
``interseg_cli.jobs.drive`` and ``interseg_cli.jobs.replay`` run it live and over recordings.

Names are loaded on first use (perception and rerun are heavy).
"""

from __future__ import annotations

from interseg_cli._lazy import lazy_exports

_EXPORTS = {
    "OnlineLoop": "interseg_cli.online.loop",
    "Association": "interseg_cli.online.loop",
    "Decision": "interseg_cli.online.loop",
    "Outcome": "interseg_cli.online.loop",
    "LoopResult": "interseg_cli.online.loop",
    "OnlineConfig": "interseg_cli.online.config",
    "GraphQueue": "interseg_cli.online.queue",
    "observed_reward": "interseg_cli.online.reward",
    "expected_reward": "interseg_cli.online.reward",
    "FeatureGradient": "interseg_cli.online.feature_gradient",
    "regression_gradient": "interseg_cli.online.feature_gradient",
    "MaxEntChooser": "interseg_cli.online.choosers",
    "HeuristicChooser": "interseg_cli.online.choosers",
    "PerceptionBackend": "interseg_cli.online.backend",
    "RobotSource": "interseg_cli.online.sources",
    "RecordingSource": "interseg_cli.online.sources",
    "RerunObserver": "interseg_cli.online.rerun_observer",
}

__getattr__, __all__ = lazy_exports("interseg_cli.online", _EXPORTS)
