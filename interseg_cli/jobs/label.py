"""The job of ``interseg label`` in its batch modes: labels from ground truth, from the observed
reward or from a person's CSV (the interactive mode asks through the command's prompt)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.learning import labels as lab
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.table import read_table, with_labels, write_table

MODES = ("ground-truth", "reward", "csv")


@dataclass
class LabelResult:
    """The table before and after labelling, and the CSV rows that matched no table row."""

    before: pa.Table
    after: pa.Table
    unmatched: list[dict[str, Any]] = field(default_factory=list)


def label_table(
    features: Path,
    out: Path,
    pipeline: PipelineConfig,
    *,
    mode: str,
    csv: Path | None = None,
    overwrite: bool = False,
) -> LabelResult:
    """Label every row of the table ``features`` by ``mode`` (one of :data:`MODES`; reward
    thresholds from ``pipeline.labels``) and write the labelled table to ``out``."""
    before = with_labels(read_table(features))
    unmatched: list[dict[str, Any]] = []
    if mode == "ground-truth":
        after = lab.label_from_ground_truth(before, overwrite=overwrite)
    elif mode == "reward":
        after = lab.label_from_reward(before, pipeline.labels, overwrite=overwrite)
    elif mode == "csv" and csv is not None:
        after, unmatched = lab.label_from_csv(before, csv, overwrite=overwrite)
    else:
        raise LearningError(f"label mode {mode!r}: one of {', '.join(MODES)} (csv with a file)")
    write_table(after, out)
    return LabelResult(before, after, unmatched)
