"""The job of ``interseg train-maxent``: weights from a labelled features table."""

from __future__ import annotations

from pathlib import Path

from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.table import reachable_rows, read_table
from interseg_cli.learning.train import train
from interseg_cli.learning.weights import LEARNERS, Weights


def train_weights_file(
    labeled: Path,
    out: Path,
    pipeline: PipelineConfig,
    *,
    lam: float | None = None,
    cv: int | None = None,
    learner: str = "maxent",
    seed: int | None = None,
) -> Weights:
    """Fit one weight vector per primitive on the labelled table ``labeled`` under the
    ``[learning]`` table of ``pipeline``, write them to ``out`` (JSON, with the pipeline hash)
    and return them."""
    if learner not in LEARNERS:
        raise LearningError(f"--learner {learner!r} is not one of {', '.join(LEARNERS)}")
    table = read_table(labeled)
    if "label" not in table.column_names:
        raise LearningError(f"{labeled}: no 'label' column; run `interseg label` first")
    groups = "episode" if cv is not None and "episode" in table.column_names else None
    table = reachable_rows(table)  # counterfactual rows: the policy chooses reachable ones only
    weights = train(
        table,
        lam=lam,
        cv=cv,
        learner=learner,
        seed=seed,
        config=pipeline.learning,
        provenance={"pipeline_hash": pipeline.hash()},
        groups=groups,
    )
    weights.save(out)
    return weights
