"""Build a MuJoCo scene from a seed: table, bin, head cameras, floating hand and a settled pile.

The MJCF is generated as text with textures passed as in-memory PNG assets, so a scene is a pure
function of (seed, SimConfig). Object ``k`` (ids 1..N, the ground-truth instance ids) is body
``obj{k}`` with a free joint; the hand is a mocap body with two position-controlled fingers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.errors import SimError
from interseg_cli.sim.groundtruth import touching_pairs
from interseg_cli.sim.objects import ObjectSpec, generate_object
from interseg_cli.sim.textures import make_texture, table_texture

FINGER_HALF = (0.010, 0.007, 0.065)  # finger box half sizes (x, y, z): 13 cm, taller than the objects
PALM_HALF = (0.018, 0.08, 0.012)
PALM_Z = 2 * FINGER_HALF[2] + PALM_HALF[2]  # palm centre above the fingertips (hand origin)


@dataclass
class Scene:
    """A compiled scene: model, data, the object specs and the id lookups."""

    model: mujoco.MjModel
    data: mujoco.MjData
    objects: list[ObjectSpec]
    textures: list[str]
    geom_object: np.ndarray  # (ngeom,) int: object id of each geom, 0 for non-objects
    body_ids: np.ndarray  # (N + 1,) body id of object k at index k (index 0 unused)
    qpos_adr: np.ndarray  # (N + 1,) address of each free joint in qpos
    hand_mocap: int
    table_top: float

    @property
    def n_objects(self) -> int:
        return len(self.objects)


def _fmt(v: np.ndarray | Sequence[float]) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def camera_axes(pos: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) unit vectors of a camera at ``pos`` looking at ``target`` (z up world)."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return right, up, f


def _object_xml(k: int, spec: ObjectSpec, pos: np.ndarray, quat: np.ndarray) -> tuple[str, str]:
    """(asset xml, body xml) of object ``k``."""
    assets = [
        f'<texture name="tex{k}" type="cube" file="tex{k}.png"/>',
        f'<material name="mat{k}" texture="tex{k}" specular="0.15" shininess="0.2"/>',
    ]
    geoms = []
    for j, g in enumerate(spec.geoms):
        common = f'name="obj{k}_g{j}" material="mat{k}" pos="{_fmt(g.pos)}" quat="{_fmt(g.quat)}"'
        if g.type == "mesh":
            assert g.vertices is not None
            assets.append(f'<mesh name="mesh{k}_{j}" vertex="{_fmt(g.vertices.ravel())}"/>')
            geoms.append(f'<geom type="mesh" mesh="mesh{k}_{j}" {common}/>')
        else:
            geoms.append(f'<geom type="{g.type}" size="{_fmt(g.size)}" {common}/>')
    body = (
        f'<body name="obj{k}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">'
        f'<freejoint name="obj{k}_joint"/>{"".join(geoms)}</body>'
    )
    return "".join(assets), body


def _hand_xml(cfg: SimConfig, park: np.ndarray) -> str:
    fx, fy, fz = FINGER_HALF
    px, py, pz = PALM_HALF
    return f"""
    <body name="hand" mocap="true" pos="{_fmt(park)}">
      <geom name="palm" type="box" size="{px} {py} {pz}" pos="0 0 {PALM_Z}" material="hand_mat" mass="0.3"/>
      <geom name="wrist" type="cylinder" size="0.02 0.05" pos="0 0 {PALM_Z + 0.06}" material="hand_mat" mass="0.1"/>
      <body name="finger_l" pos="0 0 {fz}">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 {cfg.gripper_opening / 2}" damping="5"/>
        <geom name="finger_l" type="box" size="{fx} {fy} {fz}" pos="0 {fy} 0" material="hand_mat" mass="0.05" friction="1.5"/>
      </body>
      <body name="finger_r" pos="0 0 {fz}">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 {cfg.gripper_opening / 2}" damping="5"/>
        <geom name="finger_r" type="box" size="{fx} {fy} {fz}" pos="0 {-fy} 0" material="hand_mat" mass="0.05" friction="1.5"/>
      </body>
    </body>"""


def _camera_xml(
    name: str,
    pos: np.ndarray,
    target: np.ndarray,
    size: tuple[int, int],
    fx: float,
    fy: float,
    cx: float,
    cy: float,
) -> str:
    right, up, _ = camera_axes(pos, target)
    w, h = size
    # MuJoCo intrinsics: sensor size in arbitrary units, focal and principal point in pixels;
    # principalpixel is the offset of (cx, cy) from the image centre (+y up in MuJoCo's image).
    return (
        f'<camera name="{name}" pos="{_fmt(pos)}" xyaxes="{_fmt(right)} {_fmt(up)}" '
        f'resolution="{w} {h}" sensorsize="{w * 1e-5:.6g} {h * 1e-5:.6g}" '
        f'focalpixel="{fx:.6g} {fy:.6g}" principalpixel="{cx - w / 2:.6g} {h / 2 - cy:.6g}"/>'
    )


def hand_park(cfg: SimConfig) -> tuple[float, float, float]:
    """Where the hand waits between primitives: above the pile, just outside the head cameras'
    view (the hand hangs up from its fingertips), so primitives start close to the target."""
    lx, ly, lz = cfg.look_at
    return (lx, ly, lz + 0.5)


def bumblebee_position(cfg: SimConfig) -> np.ndarray:
    """Bumblebee2 left camera centre in the base frame (head position + offset in the head frame)."""
    right, up, f = camera_axes(np.array(cfg.head_position), np.array(cfg.look_at))
    fwd = np.array([f[0], f[1], 0.0]) / max(np.linalg.norm(f[:2]), 1e-9)
    left = -right
    ox, oy, oz = cfg.bumblebee_offset
    return np.array(cfg.head_position) + ox * fwd + oy * left + oz * np.array([0.0, 0.0, 1.0])


def _scene_xml(cfg: SimConfig, specs: list[ObjectSpec], poses: list[tuple[np.ndarray, np.ndarray]]) -> str:
    tx, ty, tz = cfg.table_center
    sx, sy = cfg.table_size
    bx, by, bz = cfg.bin_center
    head = np.array(cfg.head_position)
    look = np.array(cfg.look_at)
    w, h = cfg.xtion_size
    f = cfg.xtion_focal
    bw, bh = cfg.bumblebee_size
    P = cfg.bumblebee_P
    obj_assets, obj_bodies = zip(*(_object_xml(k + 1, s, *poses[k]) for k, s in enumerate(specs)))
    park = np.array(hand_park(cfg))
    return f"""
<mujoco model="interseg_pile">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{cfg.timestep}" integrator="implicitfast" cone="elliptic" impratio="5"/>
  <statistic extent="2" center="{tx} {ty} {tz}"/>
  <visual>
    <global offwidth="{max(bw, w)}" offheight="{max(bh, h)}"/>
    <quality shadowsize="0" offsamples="0"/>
    <map znear="0.01" zfar="20"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
  </visual>
  <default>
    <geom friction="{cfg.friction} 0.01 0.003" condim="6" density="{cfg.density}" solref="0.004 1"/>
  </default>
  <asset>
    <texture name="table_tex" type="2d" file="table.png"/>
    <material name="table_mat" texture="table_tex" texrepeat="1 1" specular="0"/>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.32 0.33 0.35" rgb2="0.27 0.28 0.3" width="64" height="64"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="8 8"/>
    <material name="hand_mat" rgba="0.25 0.27 0.3 1"/>
    <material name="bin_mat" rgba="0.15 0.35 0.6 1"/>
    {"".join(obj_assets)}
  </asset>
  <worldbody>
    <light name="key" pos="{tx - 0.3} 0.4 2.4" dir="0.2 -0.15 -1" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <geom name="floor" type="plane" size="4 4 0.1" material="floor_mat"/>
    <geom name="table" type="box" size="{sx / 2} {sy / 2} 0.02" pos="{tx} {ty} {tz - 0.02}" material="table_mat"/>
    <geom name="table_leg" type="box" size="0.05 0.05 {(tz - 0.04) / 2}" pos="{tx} {ty} {(tz - 0.04) / 2}" rgba="0.3 0.25 0.2 1"/>
    <geom name="bin_floor" type="box" size="0.15 0.15 0.01" pos="{bx} {by} {bz}" material="bin_mat"/>
    <geom name="bin_w1" type="box" size="0.15 0.01 0.06" pos="{bx} {by + 0.15} {bz + 0.06}" material="bin_mat"/>
    <geom name="bin_w2" type="box" size="0.15 0.01 0.06" pos="{bx} {by - 0.15} {bz + 0.06}" material="bin_mat"/>
    <geom name="bin_w3" type="box" size="0.01 0.15 0.06" pos="{bx + 0.15} {by} {bz + 0.06}" material="bin_mat"/>
    <geom name="bin_w4" type="box" size="0.01 0.15 0.06" pos="{bx - 0.15} {by} {bz + 0.06}" material="bin_mat"/>
    {_camera_xml("xtion", head, look, (w, h), f, f, w / 2, h / 2)}
    {_camera_xml("bumblebee", bumblebee_position(cfg), look, (bw, bh), P[0], P[5], P[2], P[6])}
    {_hand_xml(cfg, park)}
    {"".join(obj_bodies)}
  </worldbody>
  <actuator>
    <position name="finger_l" joint="finger_l" kp="300" kv="10" ctrlrange="0 {cfg.gripper_opening / 2}"/>
    <position name="finger_r" joint="finger_r" kp="300" kv="10" ctrlrange="0 {cfg.gripper_opening / 2}"/>
  </actuator>
</mujoco>"""


def _staging_poses(specs: list[ObjectSpec]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Poses on the floor behind the robot (out of view) where objects wait for their drop."""
    return [
        (np.array([-2.0 - 0.3 * k, 0.0, s.extent]), np.array([1.0, 0, 0, 0])) for k, s in enumerate(specs)
    ]


def _drop_one(scene: Scene, rng: np.random.Generator, cfg: SimConfig, k: int, others: list[int]) -> None:
    """Release object ``k`` just above the pile, its footprint overlapping a random one of
    ``others`` (or near the area centre when there are none), and let it settle briefly."""
    m, d = scene.model, scene.data
    cx, cy, tz = cfg.table_center
    half = np.array(cfg.drop_area) / 2
    s = scene.objects[k - 1]
    top = max([tz] + [float(d.xpos[scene.body_ids[j]][2]) + scene.objects[j - 1].extent / 2 for j in others])
    xy = rng.normal(0.0, 0.15, size=2).clip(-0.5, 0.5) * half * 2
    if others:
        j = others[int(rng.integers(len(others)))]
        ang = rng.uniform(0, 2 * np.pi)
        r = 0.5 * (s.extent + scene.objects[j - 1].extent) * rng.uniform(0.5, 0.85)
        xy = np.clip(
            d.xpos[scene.body_ids[j]][:2] - (cx, cy) + r * np.array([np.cos(ang), np.sin(ang)]), -half, half
        )
    yaw = rng.uniform(0, 2 * np.pi)
    tilt = rng.normal(0, 0.25, size=2)
    a = scene.qpos_adr[k]
    d.qpos[a : a + 3] = [cx + xy[0], cy + xy[1], top + s.extent * 0.55 + cfg.drop_height * 0.3]
    d.qpos[a + 3 : a + 7] = _euler_quat_wxyz(tilt[0], tilt[1], yaw)
    dof = m.jnt_dofadr[m.body_jntadr[scene.body_ids[k]]]
    d.qvel[dof : dof + 6] = 0.0
    mujoco.mj_step(m, d, nstep=int(0.35 / m.opt.timestep))


def _drop_pile(scene: Scene, rng: np.random.Generator, cfg: SimConfig, passes: int = 2) -> None:
    """Drop the objects one by one onto the growing pile, then re-drop isolated ones (up to
    ``passes`` times) so that most objects touch another: a pile, not a spread."""
    n = scene.n_objects
    for k in range(1, n + 1):
        _drop_one(scene, rng, cfg, k, list(range(1, k)))
    present = np.ones(n + 1, bool)
    for _ in range(passes):
        touched = set(touching_pairs(scene, present).ravel().tolist())
        lonely = [k for k in range(1, n + 1) if k not in touched]
        if not lonely or n < 2:
            break
        for k in lonely:
            _drop_one(scene, rng, cfg, k, [j for j in range(1, n + 1) if j != k])


def _euler_quat_wxyz(roll: float, pitch: float, yaw: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, zq, w = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()
    return np.array([w, x, y, zq])


def build_scene(seed: int, cfg: SimConfig) -> Scene:
    """Generate, compile and settle the scene of ``seed`` (same seed -> same scene)."""
    rng = np.random.default_rng(seed)
    lo, hi = cfg.objects
    n = int(rng.integers(lo, hi + 1))
    specs = [generate_object(rng, cfg.families, cfg.object_size) for _ in range(n)]
    assets: dict[str, bytes] = {"table.png": table_texture(np.random.default_rng(0))}
    kinds = []
    for k in range(1, n + 1):
        kind, png = make_texture(rng)
        kinds.append(kind)
        assets[f"tex{k}.png"] = png
    poses = _staging_poses(specs)
    xml = _scene_xml(cfg, specs, poses)
    try:
        model = mujoco.MjModel.from_xml_string(xml, assets)
    except ValueError as err:
        raise SimError(f"scene of seed {seed}: MuJoCo rejected the generated model: {err}") from err
    data = mujoco.MjData(model)
    geom_object = np.zeros(model.ngeom, np.int32)
    body_ids = np.zeros(n + 1, np.int32)
    qpos_adr = np.zeros(n + 1, np.int32)
    for k in range(1, n + 1):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj{k}")
        body_ids[k] = b
        geom_object[model.geom_bodyid == b] = k
        qpos_adr[k] = model.jnt_qposadr[model.body_jntadr[b]]
    scene = Scene(
        model,
        data,
        specs,
        kinds,
        geom_object,
        body_ids,
        qpos_adr,
        int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")]),
        cfg.table_center[2],
    )
    data.ctrl[:] = cfg.gripper_opening / 2
    mujoco.mj_forward(model, data)
    _drop_pile(scene, rng, cfg)
    settle(scene, cfg.settle_time)
    data.time = 0.0  # episodes start at simulated time zero once the pile is at rest
    return scene


def settle(scene: Scene, duration: float, *, max_extra: float = 2.0, vel_tol: float = 0.01) -> None:
    """Step ``duration`` simulated seconds, then on until objects are at rest (or ``max_extra``)."""
    m, d = scene.model, scene.data
    mujoco.mj_step(m, d, nstep=max(1, int(duration / m.opt.timestep)))
    extra = 0.0
    chunk = 0.1
    while extra < max_extra:
        if np.abs(d.qvel).max(initial=0.0) < vel_tol:
            break
        mujoco.mj_step(m, d, nstep=int(chunk / m.opt.timestep))
        extra += chunk
