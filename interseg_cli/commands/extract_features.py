"""`interseg extract-features PATH... --out FEATURES.parquet`: the 112-d features of every action
(the job is :func:`interseg_cli.jobs.extract.extract_features`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

if TYPE_CHECKING:
    from interseg_cli.features.job import RecordingResult

from interseg_cli.commands._common import (
    ConfigOption,
    SetOption,
    make_executor,
    pipeline_config,
    print_warnings,
    task_progress,
    user_errors,
)
from interseg_cli.outputs import check_outputs


def register(app: typer.Typer) -> None:
    app.command("extract-features")(extract_features)


@user_errors
def extract_features(
    paths: Annotated[list[Path], typer.Argument(help="Recordings (.bag, ROS2 bag folders, .mcap).")],
    out: Annotated[Path, typer.Option("--out", help="Output features table (Parquet).")],
    config: ConfigOption = None,
    sets: SetOption = None,
    textons: Annotated[
        Optional[Path], typer.Option("--textons", help="Texton codebook JSON (default: the shipped one).")
    ] = None,
    fit_textons: Annotated[
        Optional[Path],
        typer.Option("--fit-textons", help="Fit a codebook on these recordings, save it here and use it."),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            "--jobs",
            min=1,
            help="Workers (process pool size, or CPUs of a local Ray runtime); one recording per task.",
        ),
    ] = 1,
    executor: Annotated[
        str, typer.Option("--executor", help="Where tasks run: process (local pool) or ray.")
    ] = "process",
    ray_address: Annotated[
        Optional[str],
        typer.Option(
            "--ray-address",
            help="Ray cluster to join (auto, ray://HOST:10001); default: a local runtime. Recordings are read on the workers.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Recompute every recording even if OUT has it.")
    ] = False,
    strict: Annotated[bool, typer.Option("--strict", help="Fail when a recording is skipped.")] = False,
    recover: Annotated[
        bool, typer.Option("--recover", help="Read what is readable of truncated recordings.")
    ] = False,
    no_verify: Annotated[
        bool, typer.Option("--no-verify", help="Do not check the recordings' CRCs (MCAP chunks and summary).")
    ] = False,
) -> None:
    """Compute the action features at the max-degree and target vertices of every ActionEvent."""
    from interseg_cli.jobs.extract import extract_features as run

    check_outputs(
        inputs={"PATHS": paths, "--textons": textons, "--config": config},
        files={"--out": out, "--fit-textons": fit_textons},
    )
    runner = make_executor(executor, jobs, ray_address)
    pipe = pipeline_config(config, sets)
    with task_progress("extract-features", len(paths)) as bar:
        task = bar.add_task("", total=None)

        def on_todo(n: int) -> None:
            bar.update(task, total=n, visible=n > 0)

        def on_done(res: RecordingResult) -> None:
            bar.advance(task)
            bar.update(task, description=Path(res.recording).name)

        result = run(
            [str(p) for p in paths],
            out,
            pipe,
            textons=textons,
            fit_textons=fit_textons,
            executor=runner,
            force=force,
            strict=strict,
            recover=recover,
            verify=not no_verify,
            on_todo=on_todo,
            on_done=on_done,
        )
    print_warnings(result.warnings)
    for rec in result.changed:
        typer.echo(f"{rec}: content differs from when {out} was written: extracted it again", err=True)
    if result.codebook:
        typer.echo(f"texton codebook {result.codebook}", err=True)
    if result.resumed:
        typer.echo(f"resuming: {result.resumed} recording(s) already in {out}", err=True)
    for rec, why in result.skipped:
        typer.echo(f"skipped {rec}: {why}", err=True)
    for note in result.notes:
        typer.echo(note, err=True)
    typer.echo(
        f"wrote {result.rows} row(s) ({result.new_rows} new, {result.processed} "
        f"recording(s) processed, {len(result.skipped)} skipped) to {out}"
    )
