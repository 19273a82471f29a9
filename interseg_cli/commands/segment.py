"""`interseg segment PATH...`: static perception of RGB-D views (plane, clusters, superpixels,
graphs, object hypotheses); the work is ``interseg_cli.jobs.segment``.

PATH: a recording, an RGB-D frame folder (rgb.png, depth.png, camera.json: the layout of
../shared/real-rgbd/scene_NN), a folder of such folders, or a glob pattern of these.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, user_errors
from interseg_cli.errors import InterSegError
from interseg_cli.outputs import check_outputs


def _print_text(info: dict[str, Any]) -> None:
    p = info["plane"]
    typer.echo(f"{info['source']} frame {info['frame']}: {info['image']['width']}x{info['image']['height']}")
    typer.echo(
        f"plane: normal ({p['normal'][0]:.3f}, {p['normal'][1]:.3f}, {p['normal'][2]:.3f}) offset {p['offset']:.3f} m"
    )
    typer.echo(
        f"clusters: {info['clusters']}  superpixels: {info['superpixels']}  edges: {info['edges']}  objects: {info['objects']}"
    )
    for g in info["graphs"]:
        typer.echo(
            f"  cluster {g['cluster']}: {g['vertices']} vertices, {g['edges']} edges, "
            f"||A|| {g['spectral_norm']:.2f}, max-degree vertex {g['max_degree_vertex']}, {g['components']} component(s)"
        )
    for o in info["object_list"]:
        c = o["centroid"]
        where = f"centroid ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m" if c else "no depth"
        typer.echo(
            f"  object {o['id']}: cluster {o['cluster']}, {o['pixels']} px, {where}, bbox {o['bbox_px']}"
        )
    typer.echo("timings (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in info["timings_ms"].items()))
    for value in info.get("outputs", {}).values():
        for path in value if isinstance(value, list) else [value]:
            typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    @app.command("segment")
    @user_errors
    def segment(
        paths: Annotated[
            list[str],
            typer.Argument(
                help="Recordings (.bag, .mcap, ROS2 bag dir), RGB-D folders, folders of them, or glob patterns."
            ),
        ],
        frame: Annotated[int, typer.Option("--frame", help="Observation index in each recording.")] = 0,
        all_frames: Annotated[
            bool, typer.Option("--all-frames", help="Every observation of each recording.")
        ] = False,
        as_json: Annotated[
            bool, typer.Option("--json", help="Print one JSON object per frame (one per line).")
        ] = False,
        png: Annotated[
            Path | None,
            typer.Option(
                "--png",
                help="Overlay PNG: clusters, superpixel edges, graph "
                "(several frames: OUT_<source>_<frame>.png).",
            ),
        ] = None,
        masks: Annotated[
            Path | None,
            typer.Option(
                "--masks",
                help="Folder for 16-bit label PNGs per frame (<source>_<frame>_objects.png, _clusters.png).",
            ),
        ] = None,
        rrd: Annotated[
            Path | None, typer.Option("--rrd", help="Also write a Rerun .rrd log (one frame).")
        ] = None,
        config: ConfigOption = None,
        sets: SetOption = None,
        recover: Annotated[
            bool, typer.Option("--recover", help="Read what is readable of a truncated recording.")
        ] = False,
        no_verify: Annotated[
            bool,
            typer.Option("--no-verify", help="Do not check the recording's CRCs (MCAP chunks and summary)."),
        ] = False,
    ) -> None:
        """Static perception of views: plane, clusters, superpixels, scene graphs, objects."""
        from interseg_cli.jobs import segment as job

        pipe = pipeline_config(config, sets)
        cfg = pipe.perception
        if rrd is not None and rrd.suffix != ".rrd":
            raise InterSegError(f"--rrd {rrd}: the file name must end in .rrd")
        check_outputs(
            inputs={"PATH": paths, "--config": config},
            files={"--rrd": rrd, "--png": png},
            dirs={"--masks": masks},
        )
        source = job.FrameSource(
            job.expand_inputs(paths),
            frame=frame,
            all_frames=all_frames,
            pipeline=pipe,
            recover=recover,
            verify=not no_verify,
        )
        if rrd is not None and len(source.refs) != 1:
            raise InterSegError(f"--rrd {rrd}: logs one frame, got {len(source.refs)}")
        frames = job.segment_frames(source, cfg, png=png, masks=masks)
        if len(source.refs) == 1:
            results = list(frames)
        else:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            results = []
            with Progress(
                TextColumn("segment"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.description}"),
                console=Console(stderr=True),
                transient=True,
            ) as bar:
                task = bar.add_task("", total=len(source.refs))
                for item in frames:
                    results.append(item)
                    bar.update(task, advance=1, description=item[0].name)
        if rrd is not None:
            try:
                from interseg_cli.viz import RerunLog
            except (ImportError, AttributeError) as err:
                raise InterSegError(f"--rrd: Rerun logging (interseg_cli.viz) is unavailable: {err}") from err
            ref, scene, _ = results[0]
            obs = source.observation(ref)
            with RerunLog(rrd) as log:
                log.set_frame(ref.frame, obs.stamp_ns)
                log.log_observation(obs, frame=ref.frame)
                log.log_scene(scene)
        for _, _, info in results:
            if as_json:
                typer.echo(json.dumps(info))
            else:
                _print_text(info)
        if rrd is not None and not as_json:
            typer.echo(f"wrote {rrd}")
