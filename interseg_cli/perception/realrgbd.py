"""Read a real RGB-D frame folder (``rgb.png``, ``depth.png`` 16-bit mm, ``camera.json``).

The depth PNG must be single-channel 16-bit unsigned (value times ``depth_unit_m``, default
0.001, is metres; 0 = no reading): an 8-bit PNG cannot hold millimetre depth and is refused.
``fx``/``fy`` must be finite and > 0, ``cx``/``cy`` finite.

The layout of ../shared/real-rgbd/scene_NN. There is no TF, so the base frame is the camera
optical frame (``base_T_camera`` = identity); the support plane normal then points to the camera.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from interseg_cli.io.errors import RecordingError
from interseg_cli.io.geometry import intrinsics_problem
from interseg_cli.io.types import CameraInfo, Observation


def is_rgbd_folder(path: str | Path) -> bool:
    """True when ``path`` is a folder holding rgb.png, depth.png and camera.json."""
    p = Path(path)
    return p.is_dir() and all((p / n).is_file() for n in ("rgb.png", "depth.png", "camera.json"))


def load_rgbd_folder(path: str | Path) -> Observation:
    """One Observation from a real-rgbd folder: rgb (H, W, 3) uint8, depth (H, W) float32 metres
    (NaN where the sensor gave 0), K from camera.json's fx fy cx cy."""
    import cv2

    p = Path(path)
    if not p.is_dir():
        raise RecordingError(f"{p}: not a folder (expected rgb.png, depth.png, camera.json)")
    for name in ("rgb.png", "depth.png", "camera.json"):
        if not (p / name).is_file():
            raise RecordingError(f"{p}: missing {name} (expected rgb.png, depth.png, camera.json)")
    cam_path = p / "camera.json"
    try:
        cam = json.loads(cam_path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RecordingError(f"{cam_path}: not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise RecordingError(f"{cam_path}: not valid JSON: {err}") from err
    if not isinstance(cam, dict):
        raise RecordingError(f"{cam_path}: expected a JSON object with fx, fy, cx, cy")
    missing = [
        k
        for k in ("fx", "fy", "cx", "cy")
        if isinstance(cam.get(k), bool) or not isinstance(cam.get(k), (int, float))
    ]
    if missing:
        raise RecordingError(f"{cam_path}: missing or non-numeric key(s) {', '.join(missing)}")
    K = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=np.float64)
    problem = intrinsics_problem(K)
    if problem is not None:
        raise RecordingError(f"{cam_path}: {problem}")
    unit = cam.get("depth_unit_m", 0.001)
    if isinstance(unit, bool) or not isinstance(unit, (int, float)) or not (math.isfinite(unit) and unit > 0):
        raise RecordingError(f"{cam_path}: depth_unit_m = {unit!r} must be a finite number > 0")
    bgr = cv2.imread(str(p / "rgb.png"), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RecordingError(f"{p / 'rgb.png'}: cannot be decoded as an image")
    raw = cv2.imread(str(p / "depth.png"), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise RecordingError(f"{p / 'depth.png'}: cannot be decoded as an image")
    if raw.ndim != 2:
        raise RecordingError(
            f"{p / 'depth.png'}: {raw.shape[2]} channels; a depth PNG must be single-channel 16-bit"
        )
    if raw.dtype != np.uint16:
        bits = 8 * raw.dtype.itemsize
        raise RecordingError(
            f"{p / 'depth.png'}: {bits}-bit image; a depth PNG must be 16-bit "
            "unsigned (millimetres times depth_unit_m)"
        )
    if raw.shape != bgr.shape[:2]:
        raise RecordingError(f"{p / 'depth.png'}: size {raw.shape} differs from rgb.png {bgr.shape[:2]}")
    depth = raw.astype(np.float32) * np.float32(unit)
    depth[raw == 0] = np.nan
    h, w = raw.shape
    P = np.hstack((K, np.zeros((3, 1))))
    info = CameraInfo(0, "camera", w, h, "plumb_bob", K, np.zeros(5), np.eye(3), P)
    return Observation(
        stamp_ns=0,
        rgb=np.ascontiguousarray(bgr[:, :, ::-1]),
        depth=depth,
        camera_info=info,
        base_T_camera=np.eye(4),
        base_frame="camera",
    )
