"""``interseg inspect PATH [--json] [--profile NAME] [--recover]``: what a recording holds, which
topic serves each role of the topic profile, and what would stop the pipeline on it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, table_console, user_errors


@user_errors
def inspect_cmd(
    path: Annotated[Path, typer.Argument(help="A ROS1 .bag, a ROS2 bag directory or a .mcap file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")] = False,
    profile: Annotated[
        Optional[str],
        typer.Option(
            "--profile",
            help="Topic profile: a name under pipelines/profiles/ or a .toml path "
            "(default: `profile` of the pipeline TOML, xtion_openni2).",
        ),
    ] = None,
    recover: Annotated[
        bool, typer.Option("--recover", help="Read the complete messages of a truncated recording.")
    ] = False,
    config: ConfigOption = None,
    sets: SetOption = None,
    check: Annotated[
        bool,
        typer.Option(
            "--check",
            help="Read every byte (checking every CRC) and decode every message; the first "
            "damaged place or undecodable message is an error.",
        ),
    ] = False,
    no_verify: Annotated[
        bool, typer.Option("--no-verify", help="Do not check CRCs (MCAP chunks, summary, data section).")
    ] = False,
) -> None:
    """Format, duration, topics (type, count), roles of the profile, and problems found."""
    import warnings

    from interseg_cli.io.profile import load_profile
    from interseg_cli.io.reader import open_recording
    from interseg_cli.io.summary import summarize
    from interseg_cli.io.truncation import TruncationWarning

    pipe = pipeline_config(config, sets)
    prof = load_profile(profile or pipe.profile)
    sync = pipe.sync
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncationWarning)
        rec = open_recording(path, recover=recover, verify=not no_verify)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    if check:
        if not no_verify:
            rec.verify()
        for _ in rec.messages():
            pass
    report = summarize(rec, prof, sync)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        _print_tables(str(path), report)


def _print_tables(path: str, report: dict[str, Any]) -> None:
    from rich.table import Table

    console = table_console()
    console.print(
        f"[bold]{path}[/bold]  format [cyan]{report['format']}[/cyan]  duration {report['duration_s']:.3f} s"
    )
    role_of = {t: r for r, t in report["roles"].items() if t}
    topics = Table(title="topics", show_lines=False)
    for col, just in (("topic", "left"), ("type", "left"), ("count", "right"), ("role", "left")):
        topics.add_column(col, justify=just, overflow="fold")  # type: ignore[arg-type]
    for t in report["topics"]:
        topics.add_row(t["name"], t["type"], str(t["count"]), role_of.get(t["name"], ""))
    console.print(topics)
    roles = Table(title="roles")
    roles.add_column("role")
    roles.add_column("topic")
    for r, t in report["roles"].items():
        roles.add_row(r, t or "[dim]-[/dim]")
    console.print(roles)
    if report["problems"]:
        console.print("[bold yellow]problems[/bold yellow]")
        for p in report["problems"]:
            console.print(f"  - {p}", markup=False, highlight=False)
    else:
        console.print("[green]no problems found[/green]")


def register(app: typer.Typer) -> None:
    app.command("inspect")(inspect_cmd)
