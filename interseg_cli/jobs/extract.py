"""The job of ``interseg extract-features``: the action features of recordings into one table.

Resumable: rows of recordings already in ``out`` are kept when the table was written under the
same feature config and texton codebook and the recording's content fingerprint (size + SHA-256 of
its first and last MiB) is the one they were computed on; a recording written again at the same
path is extracted again. The table is written atomically.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from interseg_cli.atomic import atomic_path
from interseg_cli.executor import Executor, TaskReport
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.job import (
    JobSettings,
    RecordingResult,
    extract_all,
    fit_codebook_from_recordings,
    job_meta,
)
from interseg_cli.features.table import read_meta, read_rows, rows_to_table, write_table
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.io.errors import RecordingError
from interseg_cli.io.fingerprint import recording_fingerprint
from interseg_cli.jobs.pipeline import PipelineConfig


@dataclass
class ExtractResult:
    """What :func:`extract_features` did (the command prints it)."""

    out: Path
    rows: int = 0
    new_rows: int = 0
    processed: int = 0
    resumed: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # one line per recording with feature-less actions
    codebook: str | None = None  # a codebook fitted here: "<id> (<fitted on>) written to <path>"
    changed: list[str] = field(default_factory=list)  # in ``out`` but with other content: redone
    warnings: list[str] = field(default_factory=list)  # the readers' warnings (e.g. truncation)


def extract_features(
    paths: Sequence[str | Path],
    out: Path,
    pipeline: PipelineConfig,
    *,
    executor: Executor,
    textons: Path | None = None,
    fit_textons: Path | None = None,
    force: bool = False,
    strict: bool = False,
    recover: bool = False,
    verify: bool = True,
    on_todo: Callable[[int], None] | None = None,
    on_done: Callable[[RecordingResult], None] | None = None,
) -> ExtractResult:
    """Compute the features of every ActionEvent of ``paths`` into ``out`` (Parquet).

    One task per recording on ``executor``; ``on_todo(n)`` is told how many recordings will be
    processed, ``on_done(result)`` after each. Recordings whose task failed are named in a
    FeatureError raised after the table of the others is written (a rerun resumes with them).
    """
    fcfg, pcfg = pipeline.features, pipeline.perception
    book = TextonCodebook.load(textons) if textons is not None else TextonCodebook.default()
    names: list[str] = []
    for p in paths:
        if not Path(p).exists():
            raise RecordingError(f"{p}: recording does not exist")
        if str(p) not in names:
            names.append(str(p))
    result = ExtractResult(out=out)
    settings = JobSettings(
        features=fcfg,
        codebook=book,
        perception=pcfg,
        recover=recover,
        verify=verify,
        profile=pipeline.profile,
        sync=pipeline.sync,
    )
    if fit_textons is not None:
        book = fit_codebook_from_recordings(names, settings, seed=0)
        with atomic_path(fit_textons, suffix=".json") as tmp:
            book.save(tmp)
        result.codebook = f"{book.id} ({book.fitted_on}) written to {fit_textons}"
        settings = dataclasses.replace(settings, codebook=book)
    if book.k != fcfg.texton_k:
        raise FeatureError(
            f"texton codebook {book.id} has k={book.k} but features.texton_k is {fcfg.texton_k}"
        )
    meta = job_meta(settings, {"pipeline": pipeline.to_dict(), "pipeline_hash": pipeline.hash()})
    existing: list[dict[str, Any]] = []
    if out.exists() and not force:
        old, _ = read_meta(out)
        meta.layout.check(old.layout, what=f"{out} (use --force to recompute)")
        if old.config_hash != meta.config_hash or old.textons.get("id") != book.id:
            raise FeatureError(
                f"{out}: was written with config {old.config_hash} / textons {old.textons.get('id')}, "
                f"now {meta.config_hash} / {book.id}; use --force to recompute"
            )
        existing = read_rows(out)
        old_prints = old.recordings
    else:
        old_prints = {}
    prints = {n: recording_fingerprint(n) for n in names}
    in_table = {r["recording"] for r in existing}
    # a recording is done when its rows are there and its content is what they were computed on
    done = {n for n in in_table if n in prints and old_prints.get(n) == prints[n]}
    result.changed = sorted(n for n in in_table & set(prints) if n not in done)
    existing = [r for r in existing if r["recording"] not in result.changed]
    todo = [n for n in names if n not in done]
    result.resumed = len(done)
    if on_todo is not None:
        on_todo(len(todo))
    new_rows: list[dict[str, Any]] = []
    results, failures = extract_all(todo, settings, executor, on_done)
    for res in results:
        result.warnings.extend(res.warnings)
        if res.skipped is not None:
            result.skipped.append((res.recording, res.skipped))
            continue
        if res.notes:
            result.notes.append(
                f"{res.recording}: {len(res.notes)} action(s) without features (first: {res.notes[0]})"
            )
        new_rows.extend(res.rows)
    if strict and result.skipped:
        first = result.skipped[0]
        raise FeatureError(f"{first[0]}: {first[1]} (--strict; {len(result.skipped)} skipped)")
    if failures and not new_rows:
        raise FeatureError(TaskReport(failures=failures).failure_summary("recording"))
    kept = {r["recording"] for r in existing + new_rows}
    meta = dataclasses.replace(
        meta, recordings={n: prints.get(n, old_prints.get(n, "")) for n in sorted(kept)}
    )
    table = rows_to_table(existing + new_rows, meta)
    with atomic_path(out, suffix=".parquet") as tmp:
        write_table(table, tmp)
    result.rows, result.new_rows = table.num_rows, len(new_rows)
    result.processed = len(results) - len(result.skipped)
    if failures:
        raise FeatureError(
            TaskReport(failures=failures).failure_summary("recording")
            + f"; {out} holds the others, rerun to retry them"
        )
    return result
