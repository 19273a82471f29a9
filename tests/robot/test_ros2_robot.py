"""Ros2Robot and SimNode over a real Zenoh router on 127.0.0.1 (in this process, threads):
what goes on the wire (liveliness tokens, key expressions, attachments), what comes back (the
same views the simulator renders), and the clean errors of the bad conditions."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zenoh")

from interseg_cli.io.profile import load_profile
from interseg_cli.jobs.pipeline import PipelineConfig
from interseg_cli.robot import zenoh_keys as zk
from interseg_cli.robot.config import Ros2Config
from interseg_cli.robot.errors import RobotError
from interseg_cli.robot.ros2_node import ZenohNode, open_router

SEED, OBJECTS = 11, (3, 4)


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Served:
    """A router and a SimNode serving on a thread."""

    def __init__(self, *, answer: bool = True) -> None:
        from interseg_cli.robot.sim_node import SimNode
        from interseg_cli.robot.sim_robot import SimRobot

        self.endpoint = free_endpoint()
        self.router = open_router(self.endpoint)
        self.config = Ros2Config(connect=self.endpoint, observe_timeout_s=5.0, result_timeout_s=30.0)
        self.profile = load_profile()
        self.node = SimNode(
            SimRobot(SEED, objects=OBJECTS),
            ZenohNode("interseg_sim", connect=self.endpoint),
            self.profile,
            self.config,
        )
        if not answer:  # an executor that takes requests and never answers
            self.node._result = lambda *a, **k: None  # type: ignore[method-assign]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.node.serve, args=(self.stop,), daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=60)
        self.node.close()
        self.router.close()


@pytest.fixture(scope="module")
def served():
    s = Served()
    yield s
    s.close()


def robot_of(served: Served, **kw):
    from dataclasses import replace

    from interseg_cli.robot.ros2_zenoh import Ros2Robot

    return Ros2Robot(replace(served.config, **kw), served.profile)


@pytest.mark.parametrize("via", ["--config", "--set"])
def test_no_router_is_one_error_line_naming_the_endpoint(tmp_path: Path, via: str) -> None:
    from typer.testing import CliRunner

    from interseg_cli.cli import app

    ep = free_endpoint()
    if via == "--config":
        cfg = tmp_path / "p.toml"
        cfg.write_text("[ros2]\nconnect_timeout_s = 0.5\n")
        options = ["--config", str(cfg)]
    else:
        options = ["--set", "ros2.connect_timeout_s=0.5"]
    res = CliRunner().invoke(
        app, ["drive-robot", "--robot", "ros2", "--policy", "heuristic", "--zenoh-connect", ep, *options]
    )
    assert res.exit_code == 2
    assert res.output.startswith(f"error: no Zenoh router reachable at {ep} ")
    assert "Traceback" not in res.output


def test_a_bad_ros2_key_is_one_error_line_naming_it() -> None:
    from typer.testing import CliRunner

    from interseg_cli.cli import app

    res = CliRunner().invoke(
        app, ["drive-robot", "--robot", "ros2", "--policy", "heuristic", "--set", "ros2.domain=300"]
    )
    assert res.exit_code == 2
    assert res.output == "error: config key 'ros2.domain': ROS_DOMAIN_ID must be in 0..232, got 300\n"


def test_a_silent_topic_is_an_error_naming_it_and_its_key_expression() -> None:
    from interseg_cli.robot.ros2_zenoh import Ros2Robot

    ep = free_endpoint()
    router = open_router(ep)
    try:
        with pytest.raises(RobotError) as err:
            Ros2Robot(Ros2Config(connect=ep, observe_timeout_s=0.5), load_profile())
    finally:
        router.close()
    key = "0/camera/rgb/image_raw/sensor_msgs::msg::dds_::Image_/" + zk.type_hash("sensor_msgs/msg/Image")
    assert str(err.value).startswith(
        f"no message on /camera/rgb/image_raw for 0.5 s (listening on key expression {key};"
    )


def test_the_graph_shows_both_nodes_with_rmw_zenoh_tokens(served: Served) -> None:
    robot = robot_of(served)
    try:
        mine_known = robot.node.wait_graph(
            lambda g: sum(e.zid == robot.node.zid for e in g) >= 1 + len(robot.subscriptions) + 2, 5.0
        )
        assert mine_known, "our tokens did not come back through the router"
        ents = robot.node.graph()
        zids = {robot.node.zid, served.node.node.zid}
        nodes = {(e.node, e.zid) for e in ents if e.kind == "NN"}
        assert ("interseg", robot.node.zid) in nodes and ("interseg_sim", served.node.node.zid) in nodes
        mine = {
            str(t)
            for t in [robot.node.node_token_keyexpr] + [s.token_keyexpr for s in robot.subscriptions.values()]
        }
        seen = {
            zk.node_token(e.domain, e.zid, int(e.node_id), e.node)
            if e.kind == "NN"
            else zk.entity_token(
                e.domain,
                e.zid,
                int(e.node_id),
                int(e.entity_id),
                e.kind,
                e.node,
                e.topic,
                f"{e.dds_type.split('::')[0]}/msg/{e.dds_type.split('::')[-1][:-1]}",
                zk.SENSOR_DATA
                if e.qos == zk.SENSOR_DATA.keyexpr()
                else zk.TF_STATIC
                if e.qos == zk.TF_STATIC.keyexpr()
                else zk.Qos(depth=int(e.qos.split(":")[2].split(",")[1] or 42)),
            )
            for e in ents
            if e.zid in zids
        }
        assert mine <= seen  # every token we declared is seen by a liveliness query, re-derivable
        pubs = {(e.topic, e.qos) for e in ents if e.kind == "MP" and e.node == "interseg_sim"}
        assert ("/camera/rgb/image_raw", "::,5:,:,:,,") in pubs  # the simulator's: reliable, keep last 5
        subs = {(e.topic, e.qos) for e in ents if e.kind == "MS" and e.node == "interseg"}
        assert ("/camera/rgb/image_raw", "2::,5:,:,:,,") in subs  # ours: sensor data, best effort
        assert ("/tf", "::,100:,:,:,,") in subs
        assert ("/tf_static", ":1:,1:,:,:,,") in pubs
        assert ("/interseg/primitive_request", "::,10:,:,:,,") in {
            (e.topic, e.qos) for e in ents if e.kind == "MP" and e.node == "interseg"
        }
    finally:
        robot.close()


def test_samples_carry_the_rmw_zenoh_attachment(served: Served) -> None:
    import zenoh

    pub = served.node.pubs["xtion_rgb"]
    got: list[tuple[bytes, bytes]] = []
    sess = zenoh.open(
        __import__("interseg_cli.robot.ros2_node", fromlist=["x"]).session_config(
            "peer", connect=served.endpoint, listen="tcp/127.0.0.1:0"
        )
    )
    try:
        sub = sess.declare_subscriber(
            pub.keyexpr, lambda s: got.append((s.payload.to_bytes(), s.attachment.to_bytes()))
        )
        deadline = time.monotonic() + 5
        while len(got) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        sub.undeclare()
    finally:
        sess.close()
    assert len(got) >= 2
    a, b = (zk.Attachment.decode(att) for _, att in got[:2])
    assert b.sequence == a.sequence + 1 and a.sequence >= 1
    assert a.gid == zk.gid(pub.token_keyexpr)
    assert abs(a.source_timestamp_ns - time.time_ns()) < 60e9
    payload = got[0][0]
    assert payload[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation
    msg = zk.wire_store().deserialize_cdr(payload, "sensor_msgs/msg/Image")
    assert (msg.width, msg.height, msg.encoding) == (640, 480, "rgb8")


def test_views_over_zenoh_are_the_simulators_views(served: Served) -> None:
    from interseg_cli.jobs.drive import as_recorded
    from interseg_cli.robot.sim_robot import SimRobot

    robot = robot_of(served)
    sim = SimRobot(SEED, objects=OBJECTS)
    try:
        got = robot.observe()
        want = as_recorded(sim.observe())  # the simulator's first view, depth in recorded millimetres
        assert got.stamp_ns == want.stamp_ns  # no primitive has run on the served scene yet
        assert np.array_equal(got.rgb, want.rgb)
        assert np.array_equal(np.nan_to_num(got.depth, nan=-1), np.nan_to_num(want.depth, nan=-1))
        assert np.array_equal(got.instances, want.instances)
        assert np.array_equal(got.contacts.pairs, want.contacts.pairs)
        assert np.allclose(got.camera_info.K, want.camera_info.K)
        assert np.allclose(got.base_T_camera, sim.base_T_camera(), atol=1e-12)
        assert got.base_frame == "base_link" and got.bumblebee is not None
        assert {t.child for t in robot.transforms(True)} == {t.child for t in sim.transforms(True)}
        # one primitive: frames come in stamp order and end with the settled view
        obj = int(got.contacts.object_ids[0])
        target = got.contacts.poses[list(got.contacts.object_ids).index(obj), :3]
        seen = []
        res = robot.execute("push_left", target, on_frame=seen.append)
        stamps = [f.stamp_ns for f in res.frames]
        assert stamps == sorted(set(stamps)) and stamps[-1] == res.end_stamp_ns
        assert all(s > got.stamp_ns for s in stamps) and res.start_stamp_ns == got.stamp_ns
        assert [f.stamp_ns for f in seen] == stamps
        if res.success:
            assert len(res.frames) > 2  # 10 Hz frames during the motion
        assert robot.transforms(False)[0].child == "hand"
        assert robot.transforms(False)[0].stamp_ns == stamps[-1]
    finally:
        sim.close()
        robot.close()


def test_a_result_that_never_comes_ends_the_episode_with_a_valid_recording(tmp_path: Path) -> None:
    from interseg_cli.io.episode import load_episode
    from interseg_cli.jobs.drive_ros2 import drive_ros2

    s = Served(answer=False)
    try:
        pipeline = PipelineConfig(ros2=Ros2Config(connect=s.endpoint, result_timeout_s=1.0))
        rec = tmp_path / "run.mcap"
        report = drive_ros2(policy="heuristic", seed=0, max_actions=3, record=rec, pipeline=pipeline)
    finally:
        s.close()
    ep = report["episodes"][0]
    assert ep["stopped_because"] == "robot_timeout"
    assert ep["actions"] == []
    episode = load_episode(rec)
    assert len(episode.observations) >= 1 and episode.actions == []
    # the recording carries the run's effective configuration, [ros2] included
    from mcap.reader import make_reader

    from interseg_cli.jobs.pipeline import load_pipeline

    with rec.open("rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    recorded = tmp_path / "recorded.toml"
    recorded.write_text(meta["interseg"]["pipeline"])
    assert load_pipeline(recorded) == pipeline
    assert meta["interseg"]["pipeline_hash"] == report["pipeline_hash"] == pipeline.hash()


def test_compression_is_for_a_bag_record_only(tmp_path: Path) -> None:
    from interseg_cli.errors import ConfigError
    from interseg_cli.jobs.drive_ros2 import drive_ros2

    with pytest.raises(ConfigError, match=r"^--compression applies to a .bag --record"):
        drive_ros2(policy="heuristic", seed=0, max_actions=1, record=tmp_path / "r.mcap", compression="lz4")
    with pytest.raises(ConfigError, match=r"^--compression 'gzip' is not one of none, bz2, lz4$"):
        drive_ros2(policy="heuristic", seed=0, max_actions=1, record=tmp_path / "r.bag", compression="gzip")


def test_ctrl_c_stops_after_the_current_primitive(served: Served, tmp_path: Path) -> None:
    import os
    import signal

    from interseg_cli.commands.drive_robot import _drive_ros2
    from interseg_cli.io.episode import load_episode

    pipeline = PipelineConfig(ros2=Ros2Config(connect=served.endpoint))
    rec = tmp_path / "run.mcap"
    done = served.node.served

    def interrupt_after_first_primitive() -> None:
        deadline = time.monotonic() + 60
        while served.node.served == done and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=interrupt_after_first_primitive, daemon=True)
    t.start()
    report = _drive_ros2(
        policy="heuristic",
        episodes=1,
        seed=0,
        max_actions=10,
        record_dir=None,
        record=rec,
        rrd=None,
        weights=None,
        adapt=True,
        cloud=False,
        bumblebee=True,
        pipeline=pipeline,
        connect=None,
        domain=None,
    )
    t.join()
    ep = report["episodes"][0]
    assert ep["stopped_because"] == "interrupted", ep["stopped_because"]
    assert 1 <= len(ep["actions"]) < 10
    episode = load_episode(rec)
    assert len(episode.actions) == len(ep["actions"])
