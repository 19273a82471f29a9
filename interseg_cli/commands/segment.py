"""`interseg segment PATH`: static perception of one view (plane, clusters, superpixels, graphs).

PATH is a recording (frame K of its synchronised observations) or a folder holding rgb.png,
depth.png and camera.json (the layout of ../shared/real-rgbd/scene_NN).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from interseg_cli.commands._common import ConfigOption, SetOption, pipeline_config, user_errors
from interseg_cli.errors import InterSegError
from interseg_cli.io.errors import RecordingError
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.outputs import check_outputs


def _load_observation(path: Path, frame: int, pipeline: PipelineConfig, recover: bool = False,
                      verify: bool = True) -> Any:
    from interseg_cli.perception.realrgbd import load_rgbd_folder

    if not path.exists():
        raise RecordingError(f"{path}: no such file or folder")
    if path.is_dir() and (path / "rgb.png").exists():
        if frame != 0:
            raise InterSegError(f"--frame {frame}: {path} is a single RGB-D frame (use --frame 0)")
        return load_rgbd_folder(path)
    from interseg_cli.io.episode import load_episode
    from interseg_cli.io.profile import load_profile

    episode = load_episode(path, profile=load_profile(pipeline.profile), sync=pipeline.sync,
                           recover=recover, verify=verify)
    n = len(episode.observations)
    if n == 0:
        raise RecordingError(f"{path}: the recording holds no synchronised RGB-D observation")
    if not -n <= frame < n:
        raise InterSegError(f"--frame {frame}: {path} has {n} observation(s) (0..{n - 1})")
    return episode.observations[frame]


def summary(scene: Any, source: str, frame: int) -> dict[str, Any]:
    """The JSON object `segment --json` prints for one perceived scene."""
    from interseg_cli.perception.graph import graph_stats, object_hypotheses

    labels = object_hypotheses(scene)
    graphs = [graph_stats(g) for g in scene.graphs]
    return {
        "source": source,
        "frame": frame,
        "image": {"width": int(scene.rgb.shape[1]), "height": int(scene.rgb.shape[0])},
        "plane": {"normal": [float(x) for x in scene.plane.normal], "offset": float(scene.plane.offset)},
        "clusters": len(scene.graphs),
        "superpixels": int(scene.superpixels.max()) + 1 if (scene.superpixels >= 0).any() else 0,
        "edges": int(sum(g["edges"] for g in graphs)),
        "objects": int(labels.max()) if (labels > 0).any() else 0,
        "graphs": graphs,
        "timings_ms": {k: round(float(v), 2) for k, v in scene.timings_ms.items()},
    }


def register(app: typer.Typer) -> None:
    @app.command("segment")
    @user_errors
    def segment(
        path: Annotated[Path, typer.Argument(help="Recording (.bag, .mcap, ROS2 bag dir) or RGB-D folder.")],
        frame: Annotated[int, typer.Option("--frame", help="Observation index in the recording.")] = 0,
        as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
        rrd: Annotated[Optional[Path], typer.Option("--rrd", help="Also write a Rerun .rrd log.")] = None,
        config: ConfigOption = None,
        sets: SetOption = None,
        recover: Annotated[bool, typer.Option("--recover", help="Read what is readable of a truncated recording.")] = False,
        no_verify: Annotated[bool, typer.Option("--no-verify", help="Do not check the recording's CRCs (MCAP chunks and summary).")] = False,
    ) -> None:
        """Static perception of one view: plane, clusters, superpixels, scene graphs, objects."""
        from interseg_cli.perception.pipeline import perceive

        pipe = pipeline_config(config, sets)
        cfg = pipe.perception
        if rrd is not None and rrd.suffix != ".rrd":
            raise InterSegError(f"--rrd {rrd}: the file name must end in .rrd")
        check_outputs(inputs={"PATH": path, "--config": config}, files={"--rrd": rrd})
        obs = _load_observation(path, frame, pipe, recover=recover, verify=not no_verify)
        scene = perceive(obs, cfg)
        info = summary(scene, str(path), frame)
        if rrd is not None:
            try:
                from interseg_cli.viz import RerunLog
            except (ImportError, AttributeError) as err:
                raise InterSegError(f"--rrd: Rerun logging (interseg_cli.viz) is unavailable: {err}") from err
            with RerunLog(rrd) as log:
                log.set_frame(frame, obs.stamp_ns)
                log.log_observation(obs, frame=frame)
                log.log_scene(scene)
        if as_json:
            typer.echo(json.dumps(info))
            return
        p = info["plane"]
        typer.echo(f"{path} frame {frame}: {info['image']['width']}x{info['image']['height']}")
        typer.echo(f"plane: normal ({p['normal'][0]:.3f}, {p['normal'][1]:.3f}, {p['normal'][2]:.3f}) offset {p['offset']:.3f} m")
        typer.echo(f"clusters: {info['clusters']}  superpixels: {info['superpixels']}  edges: {info['edges']}  objects: {info['objects']}")
        for g in info["graphs"]:
            typer.echo(
                f"  cluster {g['cluster']}: {g['vertices']} vertices, {g['edges']} edges, "
                f"||A|| {g['spectral_norm']:.2f}, max-degree vertex {g['max_degree_vertex']}, {g['components']} component(s)"
            )
        typer.echo("timings (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in info["timings_ms"].items()))
        if rrd is not None:
            typer.echo(f"wrote {rrd}")
