"""``interseg label FEATURES.parquet --out LABELED.parquet (--from-ground-truth | --from-reward |
--from-csv FILE | --interactive)``: add good/bad labels to a features table."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, table_console, user_errors
from interseg_cli.learning.errors import LearningError
from interseg_cli.outputs import check_outputs

if TYPE_CHECKING:
    from interseg_cli.jobs.pipeline import PipelineConfig


def _ask(prompt: str) -> str | None:
    """Plain stdin prompt (so piped answers work); None at end of input."""
    typer.echo(prompt, nl=False)
    line = sys.stdin.readline()
    if line == "":
        typer.echo("")
        return None
    if not sys.stdin.isatty():
        typer.echo(line.strip())  # piped answers: show them so the transcript reads well
    return line


def _interactive(
    features: Path, out: Path, pipe: PipelineConfig, *, review_dir: Path | None, rrd: bool, overwrite: bool
) -> tuple[Any, Any]:
    """--interactive: ask good/bad/skip/quit per row (resuming an earlier ``out``), saving the
    table after every answer; returns the tables before and after."""
    from interseg_cli.io.profile import load_profile
    from interseg_cli.learning.interactive import episode_frames, interactive_label
    from interseg_cli.learning.table import read_table, with_labels

    table = read_table(features)
    if out.exists() and out.resolve() != features.resolve():
        resumed = read_table(out)
        if (
            resumed.num_rows != table.num_rows
            or "label" not in resumed.column_names
            or resumed.column("step").to_pylist() != table.column("step").to_pylist()
        ):
            raise LearningError(
                f"{out}: exists but is not a labelling of {features}; remove it or choose another --out"
            )
        typer.echo(f"resuming from {out}")
        table = resumed
    before = with_labels(table)
    rdir = review_dir or out.with_name(out.stem + ".review")
    after, s = interactive_label(
        before,
        out,
        ask=_ask,
        frames=episode_frames(load_profile(pipe.profile), pipe.sync),
        review_dir=rdir,
        overwrite=overwrite,
        rrd=rrd,
        echo=typer.echo,
    )
    typer.echo(
        f"answered good {s.good}, bad {s.bad}, skip {s.skipped}; {s.pending} pending"
        + (" (quit: rerun the same command to resume)" if s.quit else "")
    )
    return before, after


@user_errors
def label_cmd(
    features: Annotated[Path, typer.Argument(help="Features (or labelled) Parquet table.")],
    out: Annotated[Path, typer.Option("--out", help="Labelled Parquet table to write.")],
    from_ground_truth: Annotated[
        bool,
        typer.Option(
            "--from-ground-truth",
            help="Good when the action reduced touching pairs / singulated or "
            "removed an object (simulator recordings).",
        ),
    ] = False,
    from_reward: Annotated[
        bool,
        typer.Option(
            "--from-reward",
            help="Good when the scene graph's spectral norm fell / the pile split "
            "(thresholds: \\[labels] of the pipeline TOML).",
        ),
    ] = False,
    from_csv: Annotated[
        Optional[Path],
        typer.Option("--from-csv", help="CSV with recording,step,label[,episode] written by a person."),
    ] = None,
    interactive: Annotated[
        bool, typer.Option("--interactive", help="Show before/after images and ask good/bad/skip/quit.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace existing labels (default: keep them).")
    ] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    review_dir: Annotated[
        Optional[Path],
        typer.Option(
            "--review-dir", help="Where --interactive writes images (default OUT's name + .review/)."
        ),
    ] = None,
    no_rrd: Annotated[bool, typer.Option("--no-rrd", help="--interactive: PNGs only.")] = False,
) -> None:
    """Label every action of a features table good (1) or bad (0), one mode per call."""
    from rich.table import Table

    from interseg_cli.jobs.label import label_table
    from interseg_cli.learning import labels as lab

    modes = [
        m
        for m, on in (
            ("--from-ground-truth", from_ground_truth),
            ("--from-reward", from_reward),
            ("--from-csv", from_csv is not None),
            ("--interactive", interactive),
        )
        if on
    ]
    if len(modes) != 1:
        raise LearningError(
            "give exactly one of --from-ground-truth, --from-reward, --from-csv "
            f"FILE, --interactive (got {', '.join(modes) or 'none'})"
        )
    check_outputs(
        inputs={"FEATURES": features, "--from-csv": from_csv, "--config": config},
        files={"--out": out},
        dirs={"--review-dir": (review_dir or out.with_name(out.stem + ".review")) if interactive else None},
    )
    pipe = pipeline_config(config, sets)
    console = table_console()
    unmatched: list[dict[str, Any]] = []
    if interactive:
        before, after = _interactive(
            features, out, pipe, review_dir=review_dir, rrd=not no_rrd, overwrite=overwrite
        )
    else:
        mode = "ground-truth" if from_ground_truth else "reward" if from_reward else "csv"
        res = label_table(features, out, pipe, mode=mode, csv=from_csv, overwrite=overwrite)
        before, after, unmatched = res.before, res.after, res.unmatched
    summ = lab.summarize(before, after)
    typer.echo(
        f"labelled {summ.labelled} rows ({summ.kept} existing labels kept, "
        f"{summ.unlabelled} unlabelled); good {summ.good}, bad {summ.bad} -> {out}"
    )
    if unmatched:
        typer.echo(f"{len(unmatched)} CSV row(s) matched no table row:")
        for row in unmatched:
            typer.echo(f"  line {row['line']}: {row.get('recording')} step {row.get('step')}")
    if from_reward:
        agr = lab.agreement(lab.reward_labels(after, pipe.labels), lab.ground_truth_labels(after))
        if agr["rows"]:
            t = Table(title="reward labels vs ground truth")
            for c in ("rows", "agreement", "kappa", "good_good", "good_bad", "bad_good", "bad_bad"):
                t.add_column(c, justify="right")
            t.add_row(
                *(
                    f"{agr[c]:.3f}" if isinstance(agr[c], float) else str(agr[c])
                    for c in ("rows", "agreement", "kappa", "good_good", "good_bad", "bad_good", "bad_bad")
                )
            )
            console.print(t)
        else:
            typer.echo("no ground truth in the table: agreement not reported")


def register(app: typer.Typer) -> None:
    """Add ``label`` to the interseg app."""
    app.command("label")(label_cmd)
