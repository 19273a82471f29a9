"""What a cold `interseg segment` of one RGB-D frame folder loads: numpy, OpenCV and typer, and
none of the libraries only other commands or options need (each costs start-up time)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from interseg_cli.perception import synthetic as sy

ROOT = Path(__file__).resolve().parents[2]

# heavy libraries of other commands and options (open3d: geometry_backend = "open3d"; rerun:
# --rrd; matplotlib: --png; scikit-image: the benchmark's baseline; pydantic: typer's adapters,
# which the options' values do not need, cli._plain_coercion), and numpy.random (the
# perception's randomness is hashed_integers)
NOT_LOADED = (
    "open3d",
    "sklearn",
    "scipy",
    "skimage",
    "rerun",
    "pyarrow",
    "matplotlib",
    "rosbags",
    "mcap",
    "mujoco",
    "rich",
    "pydantic",
    "numpy.random",
)

_RUN = """
import atexit, json, sys
out = sys.argv.pop(1)
def dump():
    loaded = sorted(sys.modules)
    from threadpoolctl import threadpool_info  # after the listing: the check loads it

    blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    with open(out, "w") as f:
        json.dump({"modules": loaded, "blas_threads": blas}, f)
atexit.register(dump)
from interseg_cli.cli import main
sys.argv[0] = "interseg"
main()
"""


def _frame_folder(path: Path) -> Path:
    """A synthetic view written as an RGB-D frame folder (rgb.png, 16-bit mm depth.png, camera.json)."""
    obs = sy.observation(sy.demo_boxes(), np.random.default_rng(0))
    path.mkdir()
    cv2.imwrite(str(path / "rgb.png"), np.ascontiguousarray(obs.rgb[:, :, ::-1]))
    depth = np.nan_to_num(obs.depth * 1000.0, nan=0.0).round().astype(np.uint16)
    cv2.imwrite(str(path / "depth.png"), depth)
    K = obs.camera_info.K
    cam = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "depth_unit_m": 0.001}
    (path / "camera.json").write_text(json.dumps({k: float(v) for k, v in cam.items()}))
    return path


def test_segment_of_a_frame_loads_no_heavy_library(tmp_path):
    frame = _frame_folder(tmp_path / "frame")
    modules = tmp_path / "modules.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("OPENBLAS_NUM_THREADS", None)  # the command chooses
    res = subprocess.run(
        [sys.executable, "-c", _RUN, str(modules), "segment", str(frame), "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["objects"] >= 1  # the frame was perceived
    seen = json.loads(modules.read_text())
    loaded = set(seen["modules"])
    assert {"numpy", "cv2", "interseg_cli.perception.pipeline"} <= loaded
    heavy = sorted(m for m in loaded if m in NOT_LOADED or m.split(".")[0] in NOT_LOADED[:-1])
    assert heavy == []
    # BLAS ran on one thread all along; with numpy on OpenBLAS (which read OPENBLAS_NUM_THREADS
    # when it loaded) no threadpoolctl was needed to make it so
    assert seen["blas_threads"] and set(seen["blas_threads"]) == {1}
    if "openblas" in str(np.__config__.CONFIG["Build Dependencies"]["blas"]["name"]).lower():
        assert "threadpoolctl" not in loaded
