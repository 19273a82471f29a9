"""Sensors: intrinsics, TF, instance ids against geometry, depth on the table plane, noise model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sim_helpers import robot

from interseg_cli.io.geometry import project_points, transform_points, unproject_depth
from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.sensors import depth_noise

CFG = SimConfig()


@pytest.fixture(scope="module")
def scene():
    r = robot(seed=4, n=(8, 8))
    obs = r.observe()
    yield r, obs
    r.close()


def _tf_chain(r, child: str) -> np.ndarray:
    tfs = {t.child: t for t in r.transforms(True)}
    return tfs["head_link"].matrix() @ tfs[child].matrix()


def test_observation_shapes_and_frames(scene) -> None:
    r, obs = scene
    assert obs.rgb.shape == (480, 640, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (480, 640) and obs.depth.dtype == np.float32
    assert obs.instances.shape == (480, 640) and obs.instances.dtype == np.uint16
    assert obs.camera_info.frame_id == "camera_rgb_optical_frame"
    assert obs.camera_info.K[0, 0] == pytest.approx(570.3) and obs.camera_info.K[0, 2] == 320
    assert obs.bumblebee.array.shape == (768, 1024, 3)
    assert obs.bumblebee_info.width == 1024 and obs.bumblebee_info.distortion_model == "plumb_bob"
    assert obs.bumblebee_info.P[0, 0] == pytest.approx(709.141296)
    # TF chain base -> head -> optical equals the published base_T_camera
    np.testing.assert_allclose(_tf_chain(r, "camera_rgb_optical_frame"), obs.base_T_camera, atol=1e-9)
    np.testing.assert_allclose(_tf_chain(r, "bumblebee_left_optical_frame"), obs.base_T_bumblebee, atol=1e-9)
    # head looks down 45-60 degrees from about 1 m
    z_axis = obs.base_T_camera[:3, 2]
    pitch = np.degrees(np.arcsin(-z_axis[2]))
    assert 45 <= pitch <= 60
    dist = np.linalg.norm(obs.base_T_camera[:3, 3] - np.array(CFG.look_at))
    assert 0.8 <= dist <= 1.2


def test_instance_ids_agree_with_geometry(scene) -> None:
    r, obs = scene
    c = obs.contacts
    ids = set(np.unique(obs.instances).tolist()) - {0}
    assert ids <= set(c.object_ids.tolist())
    assert len(ids) >= len(c.object_ids) - 1  # in a pile of 8 at most one is hidden entirely
    base = transform_points(obs.base_T_camera, unproject_depth(obs.depth, obs.camera_info.K))
    for k, pose in zip(c.object_ids, c.poses):
        mask = obs.instances == k
        if not mask.any():
            continue
        centre = np.nanmean(base[mask], axis=0)
        extent = r.scene.objects[int(k) - 1].extent
        # the visible surface of object k lies around its body position
        assert np.linalg.norm(centre - pose[:3]) < extent, (k, centre, pose[:3])


@pytest.mark.parametrize("camera", ["bumblebee", "xtion"])
def test_published_intrinsics_match_rendering(scene, camera: str) -> None:
    """Centres of symmetric objects projected with the published calibration and TF land on
    the centroid of their rendered silhouette (checks fx != fy and the off-centre principal
    point of the rectified Bumblebee2 P)."""
    r, obs = scene
    m, d = r.scene.model, r.scene.data
    if camera == "bumblebee":
        T, P, (h, w) = obs.base_T_bumblebee, obs.bumblebee_info.P[:, :3], (768, 1024)
    else:
        T, P, (h, w) = obs.base_T_camera, obs.camera_info.K, (480, 640)
    with mujoco.Renderer(m, h, w) as ren:
        ren.enable_segmentation_rendering()
        ren.update_scene(d, camera)
        seg = ren.render()
    errors = []
    for k, spec in enumerate(r.scene.objects, start=1):
        if len(spec.geoms) != 1 or spec.family not in ("box", "cylinder", "capsule", "ellipsoid"):
            continue
        g = int(np.flatnonzero(r.scene.geom_object == k)[0])
        vs, us = np.nonzero((seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] == g))
        if len(us) < 200:  # mostly occluded
            continue
        p = transform_points(np.linalg.inv(T), d.geom_xpos[g][None])
        u, v = project_points(p.astype(np.float64), P)[0]
        errors.append(np.hypot(u - us.mean(), v - vs.mean()))
    assert errors, "no unoccluded symmetric object in the test scene"
    assert np.median(errors) < 3.0, errors


def test_depth_unprojected_with_tf_lands_on_table_plane() -> None:
    for noise in (False, True):
        r = robot(seed=2, n=(3, 3), noise=noise)
        obs = r.observe(bumblebee=False)
        r.close()
        pts = transform_points(obs.base_T_camera, unproject_depth(obs.depth, obs.camera_info.K))
        table = (obs.instances == 0) & np.isfinite(obs.depth)
        xy = pts[..., :2] - np.array(CFG.table_center[:2])
        on_table = table & (np.abs(xy[..., 0]) < 0.5) & (np.abs(xy[..., 1]) < 0.5)
        z = pts[..., 2][on_table] - CFG.table_center[2]
        assert on_table.sum() > 50_000
        tol = 0.012 if noise else 0.002
        assert np.median(np.abs(z)) < tol / 3, np.median(np.abs(z))
        assert np.mean(np.abs(z) < tol) > 0.97


def test_noise_model_sigma_quantisation_and_dropouts() -> None:
    rng = np.random.default_rng(0)
    K = np.array([[570.3, 0, 320], [0, 570.3, 240], [0, 0, 1.0]])
    flat = np.full((480, 640), 1.5, np.float32)
    noisy = depth_noise(flat, K, CFG, rng)
    fb = CFG.disparity_focal * CFG.disparity_baseline
    disp = fb / noisy[np.isfinite(noisy)]
    # disparities are on the 1/8 px grid
    np.testing.assert_allclose(disp / CFG.disparity_step, np.round(disp / CFG.disparity_step), atol=1e-3)
    sigma = 0.0012 + 0.0019 * (1.5 - 0.4) ** 2
    step = 1.5**2 / fb * CFG.disparity_step
    assert np.std(noisy[np.isfinite(noisy)]) == pytest.approx(np.sqrt(sigma**2 + step**2 / 12), rel=0.25)
    # a step edge loses readings, a grazing plane loses almost all of them
    edge = flat.copy()
    edge[:, 320:] = 2.0
    e = depth_noise(edge, K, CFG, np.random.default_rng(1))
    assert np.isnan(e[:, 318:322]).mean() > 0.2 and np.isnan(e[:, :300]).mean() < 0.01
    v = np.arange(480, dtype=np.float32)[:, None]
    graze = np.broadcast_to(1.0 + 0.5 * v, (480, 640)).astype(np.float32)  # plane nearly along the ray
    assert np.isnan(depth_noise(graze, K, CFG, np.random.default_rng(2))[5:-5]).mean() > 0.9
    far = np.full((4, 4), 5.0, np.float32)
    assert np.isnan(depth_noise(far, K, CFG, rng)).all()  # out of range


def test_noise_is_seeded() -> None:
    a = robot(seed=3, n=(3, 3), noise=True).observe(bumblebee=False).depth
    b = robot(seed=3, n=(3, 3), noise=True).observe(bumblebee=False).depth
    np.testing.assert_array_equal(a, b)


def test_gl_backend_choice(monkeypatch) -> None:
    import ctypes.util

    from interseg_cli.sim.sensors import ensure_gl_backend

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert ensure_gl_backend() == "osmesa"  # an explicit choice is kept
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    assert ensure_gl_backend() == "osmesa"  # no libEGL: fall back
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: "libEGL.so.1")
    assert ensure_gl_backend() == "egl"


def test_noise_drawn_ahead_equals_noise_drawn_inline() -> None:
    from interseg_cli.sim.sensors import draw_noise

    K = np.array([[570.3, 0, 320], [0, 570.3, 240], [0, 0, 1.0]])
    z = np.full((480, 640), 1.2, np.float32)
    z[:, 300:] = 1.6  # an edge: dropouts use the uniform draw, the rest the normal one
    inline_rng = np.random.default_rng(5)
    inline = depth_noise(z, K, CFG, inline_rng)
    ahead_rng = np.random.default_rng(5)
    ahead = depth_noise(z, K, CFG, None, draw_noise(z.shape, ahead_rng))
    np.testing.assert_array_equal(inline, ahead)
    assert inline_rng.random() == ahead_rng.random()  # the stream is left at the same place


def test_cameras_on_the_shared_context_render_what_a_fresh_robot_renders() -> None:
    a = robot(seed=6, n=(3, 3))
    first = a.observe()
    other = robot(seed=7, n=(4, 4))  # another model's MjrContext on the same GL context ...
    other.observe()
    other.close()  # ... freed while ``a`` keeps rendering
    again = a.observe()
    fresh = robot(seed=6, n=(3, 3))
    new = fresh.observe()
    for obs in (again, new):
        np.testing.assert_array_equal(obs.rgb, first.rgb)
        np.testing.assert_array_equal(obs.depth, first.depth)
        np.testing.assert_array_equal(obs.instances, first.instances)
        np.testing.assert_array_equal(obs.bumblebee.array, first.bumblebee.array)
    bb = a.cameras().render_bumblebee_instances(a.scene.data, visible=a.present)
    np.testing.assert_array_equal(bb, fresh.cameras().render_bumblebee_instances(fresh.scene.data))
    a.close()
    fresh.close()
