"""load_episode: approximate-time sync, TF poses, optional streams, profiles, [sync] config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from io_fakes import K, camera_info, camera_tf, observation

from interseg_cli.errors import ConfigError
from interseg_cli.io.episode import load_episode
from interseg_cli.io.errors import MissingTopicError
from interseg_cli.io.geometry import unproject_depth
from interseg_cli.io.profile import load_profile, profile_from_dict
from interseg_cli.io.reader import open_recording
from interseg_cli.io.sync import SyncConfig, intrinsics_from_organised_cloud, match_nearest
from interseg_cli.io.types import ActionEvent, Image, PointCloud
from interseg_cli.io.writer import RecordingWriter
from interseg_cli.jobs.pipeline import load_pipeline

MS = 1_000_000


def _action(step: int, t0: int, t1: int) -> ActionEvent:
    return ActionEvent(t0, t1, "base_link", "push_forward", np.array([0.6, 0.0, 0.8]), 0.1, "expert", 0, step)


def _write_episode(
    path: Path, n: int = 5, *, tf: bool = True, jitter_ms: int = 0, drop_depth: int | None = None
):
    rng = np.random.default_rng(4)
    obs = [observation(rng, (i + 1) * 100 * MS) for i in range(n)]
    bb = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    with RecordingWriter(path) as w:
        if tf:
            w.write_tf([camera_tf(0, child="bumblebee_left")], static=True)
        for i, o in enumerate(obs):
            if tf:
                w.write_tf([camera_tf(o.stamp_ns, x=0.5 + 0.01 * i)])
            o.bumblebee = Image(o.stamp_ns, "bumblebee_left", "rgb8", bb)
            o.bumblebee_info = camera_info(o.stamp_ns, "bumblebee_left", 12, 16)
            if jitter_ms or drop_depth is not None:
                w.write_image(
                    "/camera/rgb/image_raw", Image(o.stamp_ns, "xtion_rgb_optical_frame", "rgb8", o.rgb)
                )
                w.write_camera_info("/camera/rgb/camera_info", o.camera_info)
                if i != drop_depth:
                    from interseg_cli.io.writer import depth_to_mm

                    t = o.stamp_ns + (jitter_ms if i % 2 else -jitter_ms) * MS
                    w.write_image(
                        "/camera/depth_registered/image_raw",
                        Image(t, "xtion_rgb_optical_frame", "16UC1", depth_to_mm(o.depth)),
                    )
            else:
                w.write_observation(o, cloud=True)
            if i < n - 1:
                w.write_action(_action(i, o.stamp_ns + 10 * MS, o.stamp_ns + 90 * MS))
    return obs


def test_episode_streams_poses_and_actions(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    obs = _write_episode(path)
    ep = load_episode(path)
    assert len(ep.observations) == 5 and len(ep.actions) == 4 and len(ep.contacts) == 5
    for k, (got, want) in enumerate(zip(ep.observations, obs)):
        assert got.index == k and got.stamp_ns == want.stamp_ns and got.base_frame == "base_link"
        np.testing.assert_array_equal(got.rgb, want.rgb)
        np.testing.assert_array_equal(got.depth, want.depth)  # whole mm: exact, NaN kept
        assert got.depth.dtype == np.float32
        np.testing.assert_array_equal(got.instances, want.instances)
        np.testing.assert_allclose(got.base_T_camera, camera_tf(0, x=0.5 + 0.01 * k).matrix(), atol=1e-12)
        np.testing.assert_array_equal(got.camera_info.K, K)
        assert got.bumblebee is not None and got.bumblebee_info.width == 16
        np.testing.assert_allclose(got.base_T_bumblebee, camera_tf(0).matrix(), atol=1e-12)
        np.testing.assert_array_equal(got.contacts.pairs, want.contacts.pairs)
        # the cloud written from depth is the unprojected depth in the camera frame
        np.testing.assert_allclose(got.cloud.xyz, unproject_depth(want.depth, K), rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(got.cloud.rgb, want.rgb)
    a = ep.actions[1]
    assert ep.observation_before(a) is ep.observations[1]
    assert ep.observation_after(a) is ep.observations[2]
    assert ep.tf.has_frame("bumblebee_left")


def test_approximate_time_sync_with_jitter_and_a_dropped_frame(tmp_path: Path) -> None:
    path = tmp_path / "jitter.bag"
    obs = _write_episode(path, n=6, jitter_ms=7, drop_depth=3)
    ep = load_episode(path)
    assert [o.stamp_ns for o in ep.observations] == [o.stamp_ns for i, o in enumerate(obs) if i != 3]
    for got in ep.observations:
        want = obs[[o.stamp_ns for o in obs].index(got.stamp_ns)]
        np.testing.assert_array_equal(got.depth, want.depth)
    assert load_episode(path, tolerance_ns=5 * MS).observations == []
    assert len(load_episode(path, sync=SyncConfig(tolerance_ms=8)).observations) == 5


def test_no_tf_means_identity_in_the_camera_frame(tmp_path: Path) -> None:
    path = tmp_path / "notf.mcap"
    _write_episode(path, n=2, tf=False)
    ep = load_episode(path)
    assert len(ep.observations) == 2
    for o in ep.observations:
        np.testing.assert_array_equal(o.base_T_camera, np.eye(4))
        assert o.base_frame == "xtion_rgb_optical_frame" and o.base_T_bumblebee is None


def test_organised_cloud_alone_gives_observations_with_fitted_intrinsics(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    o = observation(rng, 100 * MS)
    xyz = unproject_depth(o.depth, K)
    path = tmp_path / "cloud_only.bag"
    with RecordingWriter(path) as w:
        w.write_cloud("/kinect/points", PointCloud(o.stamp_ns, "kinect_rgb_optical_frame", xyz, o.rgb))
    (got,) = load_episode(path).observations
    np.testing.assert_array_equal(got.rgb, o.rgb)
    np.testing.assert_allclose(got.depth, o.depth, rtol=1e-6)
    np.testing.assert_allclose(got.camera_info.K, K, rtol=1e-4, atol=1e-3)
    assert (
        got.camera_info.frame_id == "kinect_rgb_optical_frame"
        and got.base_frame == "kinect_rgb_optical_frame"
    )


def test_unorganised_cloud_alone_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "flat.mcap"
    with RecordingWriter(path) as w:
        w.write_cloud("/pts", PointCloud(1, "cam", np.ones((5, 3), np.float32)))
    with pytest.raises(
        MissingTopicError,
        match=r"no depth image \(role xtion_depth\) and the cloud on /pts "
        r"is unorganised \(5 points, height 1\)",
    ):
        load_episode(path)


def test_match_nearest_is_exclusive_and_respects_the_tolerance() -> None:
    a = np.array([0, 100, 200, 300])
    b = np.array([5, 98, 101, 260, 1000])
    np.testing.assert_array_equal(match_nearest(a, b, 10), [0, 2, -1, -1])
    np.testing.assert_array_equal(match_nearest(a, b, 50), [0, 2, -1, 3])
    # closest pairs first; a message already taken makes the anchor use its other neighbour
    np.testing.assert_array_equal(match_nearest(np.array([100, 103]), np.array([101, 110]), 10), [0, 1])
    np.testing.assert_array_equal(match_nearest(np.array([100, 104]), np.array([102]), 10), [0, -1])
    np.testing.assert_array_equal(match_nearest(a, np.array([100]), 1000), [-1, 0, -1, -1])
    np.testing.assert_array_equal(match_nearest(a, np.array([100]), 1000, exclusive=False), [0, 0, 0, 0])
    assert match_nearest(a, np.array([], np.int64), 10).tolist() == [-1] * 4


def test_intrinsics_fit_is_exact_on_a_pinhole_cloud() -> None:
    z = np.full((20, 30), 2.0, np.float32)
    z[3, 4] = np.nan
    np.testing.assert_allclose(intrinsics_from_organised_cloud(unproject_depth(z, K)), K, atol=1e-4)
    assert intrinsics_from_organised_cloud(np.full((3, 3, 3), np.nan, np.float32)) is None


def test_profile_falls_back_to_openni2_alternatives_and_by_type(tmp_path: Path) -> None:
    path = tmp_path / "alt.mcap"
    img = Image(1, "cam", "16UC1", np.ones((2, 2), np.uint16))
    with RecordingWriter(path) as w:
        w.write_image("/camera/depth/image_raw", img)
        w.write_image("/camera/rgb/image_color", Image(1, "cam", "rgb8", np.zeros((2, 2, 3), np.uint8)))
        w.write_cloud("/my/own/points", PointCloud(1, "cam", np.ones((2, 3), np.float32)))
    roles = load_profile().resolve(open_recording(path))
    assert roles["xtion_depth"] == "/camera/depth/image_raw"
    assert roles["xtion_rgb"] == "/camera/rgb/image_color"
    assert roles["xtion_cloud"] == "/my/own/points"
    assert roles["tf"] is None and roles["actions"] is None
    custom = profile_from_dict(
        {"name": "mine", "base_frame": "torso", "roles": {"xtion_depth": "/camera/depth/image_raw"}}
    )
    assert custom.resolve(open_recording(path))["xtion_depth"] == "/camera/depth/image_raw"
    assert custom.base_frame == "torso"


def test_writer_uses_a_custom_profile(tmp_path: Path) -> None:
    prof = profile_from_dict({"roles": {"actions": ["/my/actions"], "tf": ["/my/tf"]}})
    path = tmp_path / "custom.mcap"
    with RecordingWriter(path, profile=prof) as w:
        w.write_action(_action(0, 1, 2))
        w.write_tf([camera_tf(1)])
        with pytest.raises(ConfigError, match="no topic for role 'gt_contacts'"):
            w.write_contacts(observation(np.random.default_rng(0), 1).contacts)
    assert set(open_recording(path).topics) == {"/my/actions", "/my/tf"}


def test_sync_config_from_toml(tmp_path: Path) -> None:
    assert load_pipeline().sync == SyncConfig()  # the shipped [sync] table holds the defaults
    p = tmp_path / "p.toml"
    p.write_text("[sync]\ntolerance_ms = 5\nstamp = 'log'\n")
    assert load_pipeline(p).sync == SyncConfig(tolerance_ms=5.0, stamp="log")
    p.write_text("[sync]\ntolerance = 5\n")
    with pytest.raises(ConfigError, match=r"\[sync\] has unknown key\(s\) tolerance"):
        load_pipeline(p).sync
    p.write_text("[sync]\nstamp = 'wall'\n")
    with pytest.raises(ConfigError, match="'sync.stamp': must be 'header' or 'log'"):
        load_pipeline(p).sync
