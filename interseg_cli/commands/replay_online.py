"""``interseg replay-online RECORDING --weights W.json [--rrd OUT.rrd] [--report OUT.json]
[--no-adapt] [--seed S]``: the online loop over a recorded episode (actions from the recording),
reporting what the policy would have chosen next to what was executed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from interseg_cli.commands._common import (
    AllowMismatchOption,
    ConfigOption,
    SetOption,
    pipeline_config,
    print_warnings,
    user_errors,
)
from interseg_cli.outputs import check_outputs
from interseg_cli.seeds import check_seed


def summary_lines(report: dict[str, Any]) -> list[str]:
    """One line per step plus a parity and a segmentation line, for the terminal."""
    lines = []
    for s in report["steps"]:
        r = s["reward"]
        obs = "-" if r["observed"] is None else f"{r['observed']:+.3f}"
        lines.append(
            f"step {s['step']}: graph {s['graph']} vertex {s['vertex']} chose {s['chosen']} "
            f"(p={max(s['probabilities']):.2f}) executed {s['executed']} "
            f"| norm {r['norm_before']:.3f} -> {r['norm_after']:.3f} reward {obs} "
            f"| dw {s['weight_change']:.2e} | popped {s['popped']}"
        )
    par = report.get("parity", {})
    lines.append(
        f"{par.get('same_action', 0)}/{par.get('steps', 0)} decisions equal the recorded "
        f"ones; stopped: {report['stopped_because']}"
    )
    seg = report.get("segmentation")
    if seg and seg.get("before") and seg.get("after"):
        b, a = seg["before"], seg["after"]
        lines.append(
            "segmentation overlap F {:.3f} -> {:.3f}, boundary F {:.3f} -> {:.3f}".format(
                b.get("overlap_f") or 0.0,
                a.get("overlap_f") or 0.0,
                b.get("boundary_f") or 0.0,
                a.get("boundary_f") or 0.0,
            )
        )
    return lines


@user_errors
def replay_cmd(
    recording: Annotated[
        Path, typer.Argument(help="Recording (.bag, ROS2 bag dir, .mcap) with ActionEvents.")
    ],
    weights: Annotated[Path, typer.Option("--weights", help="Weights JSON (interseg train-maxent).")],
    rrd: Annotated[Optional[Path], typer.Option("--rrd", help="Write a Rerun log here (.rrd).")] = None,
    report: Annotated[Optional[Path], typer.Option("--report", help="Write the JSON report here.")] = None,
    no_adapt: Annotated[
        bool, typer.Option("--no-adapt", help="Keep the weights fixed (no feature-gradient update).")
    ] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the policy's sampling and exploration.")] = 0,
    config: ConfigOption = None,
    sets: SetOption = None,
    allow_config_mismatch: AllowMismatchOption = False,
    recover: Annotated[
        bool, typer.Option("--recover", help="Read what is readable of a truncated recording.")
    ] = False,
    no_verify: Annotated[
        bool, typer.Option("--no-verify", help="Do not check the recording's CRCs (MCAP chunks and summary).")
    ] = False,
) -> None:
    """Replay a recorded episode through the online loop and report its decisions."""
    from interseg_cli.io.errors import RecordingError
    from interseg_cli.jobs.replay import replay_online
    from interseg_cli.online.report import write_report

    if not recording.exists():
        raise RecordingError(f"{recording}: recording does not exist")
    if rrd is not None and rrd.suffix != ".rrd":
        raise RecordingError(f"--rrd {rrd}: the Rerun log's name must end in .rrd")
    check_seed(seed)
    check_outputs(
        inputs={"RECORDING": recording, "--weights": weights, "--config": config},
        files={"--report": report, "--rrd": rrd},
    )
    out = replay_online(
        recording,
        weights=weights,
        adapt=not no_adapt,
        seed=seed,
        rrd=rrd,
        pipeline=pipeline_config(config, sets),
        allow_config_mismatch=allow_config_mismatch,
        recover=recover,
        verify=not no_verify,
    )
    print_warnings(out.get("warnings"))
    if report is not None:
        write_report(out, report)
    for line in summary_lines(out):
        typer.echo(line)


def register(app: typer.Typer) -> None:
    app.command("replay-online", help="Run the online loop over a recorded episode.")(replay_cmd)
