"""`interseg extract-features PATH... --out FEATURES.parquet`: the 112-d features of every action."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from interseg_cli.atomic import atomic_path
from interseg_cli.commands._common import (
    ConfigOption,
    SetOption,
    make_executor,
    pipeline_config,
    print_warnings,
    task_progress,
    user_errors,
)


def register(app: typer.Typer) -> None:
    app.command("extract-features")(extract_features)


@user_errors
def extract_features(
    paths: Annotated[list[Path], typer.Argument(help="Recordings (.bag, ROS2 bag folders, .mcap).")],
    out: Annotated[Path, typer.Option("--out", help="Output features table (Parquet).")],
    config: ConfigOption = None,
    sets: SetOption = None,
    textons: Annotated[Optional[Path], typer.Option("--textons", help="Texton codebook JSON (default: the shipped one).")] = None,
    fit_textons: Annotated[Optional[Path], typer.Option("--fit-textons", help="Fit a codebook on these recordings, save it here and use it.")] = None,
    jobs: Annotated[int, typer.Option("--jobs", min=1, help="Workers (process pool size, or CPUs of a local Ray runtime); one recording per task.")] = 1,
    executor: Annotated[str, typer.Option("--executor", help="Where tasks run: process (local pool) or ray.")] = "process",
    ray_address: Annotated[Optional[str], typer.Option("--ray-address", help="Ray cluster to join (auto, ray://HOST:10001); default: a local runtime. Recordings are read on the workers.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Recompute every recording even if OUT has it.")] = False,
    strict: Annotated[bool, typer.Option("--strict", help="Fail when a recording is skipped.")] = False,
    recover: Annotated[bool, typer.Option("--recover", help="Read what is readable of truncated recordings.")] = False,
    no_verify: Annotated[bool, typer.Option("--no-verify", help="Do not check the recordings' CRCs (MCAP chunks and summary).")] = False,
) -> None:
    """Compute the action features at the max-degree and target vertices of every ActionEvent."""
    import dataclasses

    from interseg_cli.executor import TaskReport
    from interseg_cli.features.errors import FeatureError
    from interseg_cli.features.job import (
        JobSettings,
        extract_all,
        fit_codebook_from_recordings,
        job_meta,
    )
    from interseg_cli.features.table import (
        read_meta,
        read_rows,
        rows_to_table,
        write_table,
    )
    from interseg_cli.features.textons import TextonCodebook
    from interseg_cli.io.errors import RecordingError

    runner = make_executor(executor, jobs, ray_address)
    pipe = pipeline_config(config, sets)
    fcfg, pcfg = pipe.features, pipe.perception
    book = TextonCodebook.load(textons) if textons is not None else TextonCodebook.default()
    names: list[str] = []
    for p in paths:
        if not p.exists():
            raise RecordingError(f"{p}: recording does not exist")
        if str(p) not in names:
            names.append(str(p))
    settings = JobSettings(features=fcfg, codebook=book, perception=pcfg, recover=recover,
                           verify=not no_verify, profile=pipe.profile, sync=pipe.sync)
    if fit_textons is not None:
        book = fit_codebook_from_recordings(names, settings, seed=0)
        with atomic_path(fit_textons, suffix=".json") as tmp:
            book.save(tmp)
        typer.echo(f"texton codebook {book.id} ({book.fitted_on}) written to {fit_textons}", err=True)
        settings = dataclasses.replace(settings, codebook=book)
    if book.k != fcfg.texton_k:
        raise FeatureError(f"texton codebook {book.id} has k={book.k} but features.texton_k is {fcfg.texton_k}")
    meta = job_meta(settings, {"pipeline": pipe.to_dict(), "pipeline_hash": pipe.hash()})
    existing: list[dict] = []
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
    from interseg_cli.io.fingerprint import recording_fingerprint

    prints = {n: recording_fingerprint(n) for n in names}
    in_table = {r["recording"] for r in existing}
    # a recording is done when its rows are there and its content is what they were computed on
    done = {n for n in in_table if n in prints and old_prints.get(n) == prints[n]}
    changed = sorted(n for n in in_table & set(prints) if n not in done)
    for n in changed:
        typer.echo(f"{n}: content differs from when {out} was written: extracting it again", err=True)
    existing = [r for r in existing if r["recording"] not in changed]
    todo = [n for n in names if n not in done]
    if done:
        typer.echo(f"resuming: {len(done)} recording(s) already in {out}", err=True)
    skipped: list[tuple[str, str]] = []
    new_rows: list[dict] = []
    with task_progress("extract-features", len(todo)) as bar:
        task = bar.add_task("", total=len(todo))

        def on_done(res) -> None:  # noqa: ANN001
            bar.advance(task)
            bar.update(task, description=Path(res.recording).name)

        results, failures = extract_all(todo, settings, runner, on_done)
    for res in results:
        print_warnings(res.warnings)
        if res.skipped is not None:
            skipped.append((res.recording, res.skipped))
            typer.echo(f"skipped {res.recording}: {res.skipped}", err=True)
            continue
        if res.notes:
            typer.echo(f"{res.recording}: {len(res.notes)} action(s) without features "
                       f"(first: {res.notes[0]})", err=True)
        new_rows.extend(res.rows)
    if strict and skipped:
        raise FeatureError(f"{skipped[0][0]}: {skipped[0][1]} (--strict; {len(skipped)} skipped)")
    if failures and not new_rows:
        raise FeatureError(TaskReport(failures=failures).failure_summary("recording"))
    kept = {r["recording"] for r in existing + new_rows}
    meta = dataclasses.replace(meta, recordings={
        n: prints.get(n, old_prints.get(n, "")) for n in sorted(kept)})
    table = rows_to_table(existing + new_rows, meta)
    with atomic_path(out, suffix=".parquet") as tmp:
        write_table(table, tmp)
    typer.echo(f"wrote {table.num_rows} row(s) ({len(new_rows)} new, {len(results) - len(skipped)} "
               f"recording(s) processed, {len(skipped)} skipped) to {out}")
    if failures:
        # the table holds the recordings that succeeded: a rerun resumes with the failed ones
        raise FeatureError(TaskReport(failures=failures).failure_summary("recording")
                           + "; rerun to retry them")
