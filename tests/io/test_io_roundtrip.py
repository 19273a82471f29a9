"""Write with RecordingWriter, read back with our reader, rosbags' AnyReader and mcap's own reader
(mcap-ros2-support), and compare arrays exactly."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from io_fakes import camera_info, camera_tf
from rosbags.highlevel import AnyReader

from interseg_cli.io.encode import mosaic
from interseg_cli.io.images import depth_to_metres
from interseg_cli.io.reader import open_recording
from interseg_cli.io.types import PRIMITIVES, ActionEvent, Image, ObjectContacts, PointCloud
from interseg_cli.io.writer import RecordingWriter

RNG_SEED = 7
H, W = 6, 10


def _images(rng: np.random.Generator) -> dict[str, np.ndarray]:
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    f = rng.uniform(0.3, 4.0, (H, W)).astype(np.float32)
    f[0, 0] = np.nan
    return {
        "rgb8": rgb,
        "bgr8": rgb,
        "rgba8": rgb,
        "bgra8": rgb,
        "mono8": rng.integers(0, 256, (H, W), dtype=np.uint8),
        "mono16": rng.integers(0, 65536, (H, W), dtype=np.uint16),
        "16UC1": rng.integers(0, 8000, (H, W), dtype=np.uint16),
        "32FC1": f,
    }


def _independent_pixels(enc: str, h: int, w: int, step: int, data: bytes, big: bool) -> np.ndarray:
    """A decoder written from the sensor_msgs/Image spec alone, for the cross-checks."""
    buf = np.frombuffer(bytes(data), np.uint8).reshape(h, step)
    o = ">" if big else "<"
    if enc in ("rgb8", "bgr8"):
        px = buf[:, : w * 3].reshape(h, w, 3)
        return px if enc == "rgb8" else px[..., ::-1]
    if enc in ("rgba8", "bgra8"):
        px = buf[:, : w * 4].reshape(h, w, 4)
        return px[..., :3] if enc == "rgba8" else px[..., [2, 1, 0]]
    if enc == "mono8":
        return buf[:, :w]
    if enc in ("mono16", "16UC1"):
        return buf[:, : w * 2].copy().view(o + "u2").astype(np.uint16)
    return buf[:, : w * 4].copy().view(o + "f4").astype(np.float32)


@pytest.mark.parametrize("ext", ["mcap", "bag"])
def test_every_image_encoding_round_trips_exactly(tmp_path: Path, ext: str) -> None:
    imgs = _images(np.random.default_rng(RNG_SEED))
    path = tmp_path / f"images.{ext}"
    with RecordingWriter(path) as w:
        for k, (enc, a) in enumerate(imgs.items()):
            w.write_image(f"/img/{enc}", Image(1000 + k, "cam", enc, a))
    rec = open_recording(path)
    assert rec.format == ("mcap" if ext == "mcap" else "ros1")
    got = {m.topic.split("/")[-1]: m.data for m in rec.messages()}
    assert set(got) == set(imgs)
    for enc, a in imgs.items():
        img = got[enc]
        assert img.encoding == enc and img.frame_id == "cam"
        assert img.array.dtype == a.dtype and img.array.shape == a.shape
        np.testing.assert_array_equal(img.array, a)
        assert img.array.flags.writeable
    # rosbags decodes the very same pixels
    with AnyReader([path]) as r:
        for c, _, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            enc = m.encoding
            np.testing.assert_array_equal(
                _independent_pixels(enc, m.height, m.width, m.step, m.data, bool(m.is_bigendian)), imgs[enc]
            )


def test_mcap_own_reader_decodes_our_images(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    imgs = _images(np.random.default_rng(RNG_SEED + 1))
    path = tmp_path / "images.mcap"
    with RecordingWriter(path) as w:
        for enc, a in imgs.items():
            w.write_image(f"/img/{enc}", Image(5, "cam", enc, a))
    seen = 0
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, _, _, m in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and schema.name == "sensor_msgs/msg/Image"
            np.testing.assert_array_equal(
                _independent_pixels(m.encoding, m.height, m.width, m.step, m.data, bool(m.is_bigendian)),
                imgs[m.encoding],
            )
            seen += 1
    assert seen == len(imgs)


@pytest.mark.parametrize("enc", ["mono16", "16UC1", "32FC1"])
def test_big_endian_and_padded_rows_written_by_hand(tmp_path: Path, enc: str) -> None:
    rng = np.random.default_rng(3)
    a = (
        rng.integers(0, 65536, (H, W)).astype(np.uint16)
        if enc != "32FC1"
        else rng.normal(size=(H, W)).astype(np.float32)
    )
    pad = 6  # bytes of padding at the end of every row
    be = a.astype(a.dtype.newbyteorder(">"))
    rows = np.zeros((H, W * a.itemsize + pad), np.uint8)
    rows[:, : W * a.itemsize] = be.view(np.uint8).reshape(H, -1)
    path = tmp_path / "be.mcap"
    with RecordingWriter(path) as w:
        ts = w.typestore
        from interseg_cli.io.encode import header

        msg = ts.types["sensor_msgs/msg/Image"](
            header=header(ts, 9, "cam"),
            height=H,
            width=W,
            encoding=enc,
            is_bigendian=1,
            step=rows.shape[1],
            data=rows.reshape(-1),
        )
        w.write_message("/be", "sensor_msgs/msg/Image", 9, msg)
    (m,) = list(open_recording(path).messages())
    assert m.data.array.dtype == (np.float32 if enc == "32FC1" else np.uint16)
    np.testing.assert_array_equal(m.data.array, a)


@pytest.mark.parametrize(
    "enc,pattern",
    [("bayer_rggb8", "RGGB"), ("bayer_bggr8", "BGGR"), ("bayer_gbrg8", "GBRG"), ("bayer_grbg8", "GRBG")],
)
def test_bayer_is_debayered_to_rgb(tmp_path: Path, enc: str, pattern: str) -> None:
    # a flat colour survives demosaicing exactly away from the border: checks the pattern mapping
    rgb = np.zeros((16, 16, 3), np.uint8)
    rgb[...] = (200, 90, 30)
    path = tmp_path / "bayer.bag"
    with RecordingWriter(path) as w:
        w.write_image("/bayer", Image(1, "cam", enc, rgb))
    (m,) = list(open_recording(path).messages())
    assert m.data.array.shape == (16, 16, 3)
    np.testing.assert_array_equal(m.data.array[2:-2, 2:-2], rgb[2:-2, 2:-2])
    with AnyReader([path]) as r:  # the mosaic on the wire is the one we meant to write
        ((c, _, raw),) = list(r.messages())
        np.testing.assert_array_equal(
            np.asarray(r.deserialize(raw, c.msgtype).data).reshape(16, 16), mosaic(rgb, pattern)
        )


@pytest.mark.parametrize("ext", ["mcap", "bag"])
def test_compressed_images_png_jpeg_and_compressed_depth(tmp_path: Path, ext: str) -> None:
    rng = np.random.default_rng(11)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    smooth = cv2.GaussianBlur(rgb, (5, 5), 3)
    mm = rng.integers(0, 6000, (H, W)).astype(np.uint16)
    metres = rng.uniform(0.5, 3.0, (H, W)).astype(np.float32)
    metres[1, 2] = np.nan
    path = tmp_path / f"compressed.{ext}"
    with RecordingWriter(path) as w:
        w.write_compressed_image("/png", Image(1, "cam", "rgb8", rgb), "png")
        w.write_compressed_image("/jpeg", Image(2, "cam", "rgb8", smooth), "jpeg")
        w.write_compressed_image("/mono", Image(3, "cam", "mono8", rgb[..., 0].copy()), "png")
        w.write_compressed_image("/depth16", Image(4, "cam", "16UC1", mm), "compressedDepth")
        w.write_compressed_image("/depth32", Image(5, "cam", "32FC1", metres), "compressedDepth")
    got = {m.topic: m.data for m in open_recording(path).messages()}
    np.testing.assert_array_equal(got["/png"].array, rgb)
    assert got["/png"].encoding == "rgb8"
    assert np.abs(got["/jpeg"].array.astype(int) - smooth).mean() < 8.0  # lossy, but close
    with AnyReader([path]) as r:  # exactly what OpenCV makes of the bytes on the wire
        ((c, _, raw),) = list(r.messages([x for x in r.connections if x.topic == "/jpeg"]))
        m = r.deserialize(raw, c.msgtype)
        assert m.format == "rgb8; jpeg compressed bgr8"
        bgr = cv2.imdecode(np.asarray(m.data), cv2.IMREAD_COLOR)
        np.testing.assert_array_equal(got["/jpeg"].array, bgr[..., ::-1])
    np.testing.assert_array_equal(got["/mono"].array, rgb[..., 0])
    assert got["/depth16"].encoding == "16UC1"
    np.testing.assert_array_equal(got["/depth16"].array, mm)
    d32 = got["/depth32"].array
    assert np.isnan(d32[1, 2]) and np.isfinite(np.delete(d32.ravel(), 1 * W + 2)).all()
    # inverse-depth quantisation of compressed_depth_image_transport: error grows with depth^2
    err = np.abs(d32 - metres)[np.isfinite(metres)]
    assert err.max() < 3.0**2 / 10100 + 1e-4
    np.testing.assert_array_equal(
        depth_to_metres(got["/depth16"]),
        np.where(mm == 0, np.nan, mm.astype(np.float32) / np.float32(1000.0)),
    )


@pytest.mark.parametrize("ext", ["mcap", "bag"])
@pytest.mark.parametrize("organised", [True, False])
def test_clouds_with_nans_and_colour_round_trip(tmp_path: Path, ext: str, organised: bool) -> None:
    rng = np.random.default_rng(5)
    xyz = rng.normal(size=(4, 5, 3)).astype(np.float32)
    xyz[1, 2] = np.nan
    xyz[3, 0, 2] = np.nan
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    if not organised:
        xyz, rgb = xyz.reshape(-1, 3), rgb.reshape(-1, 3)
    path = tmp_path / f"cloud.{ext}"
    with RecordingWriter(path) as w:
        w.write_cloud("/c", PointCloud(77, "cam", xyz, rgb))
        w.write_cloud("/bare", PointCloud(78, "cam", xyz, None))
    got = {m.topic: m.data for m in open_recording(path).messages()}
    c = got["/c"]
    assert c.organized == organised and c.stamp_ns == 77 and c.frame_id == "cam"
    np.testing.assert_array_equal(c.xyz, xyz)  # NaN == NaN for assert_array_equal
    np.testing.assert_array_equal(c.rgb, rgb)
    assert got["/bare"].rgb is None
    with AnyReader([path]) as r:
        for conn, _, raw in r.messages():
            m = r.deserialize(raw, conn.msgtype)
            rec = np.frombuffer(bytes(np.asarray(m.data)), np.float32).reshape(-1, m.point_step // 4)
            np.testing.assert_array_equal(rec[:, :3], xyz.reshape(-1, 3))
            assert m.is_dense is False


def _cloud_msg(ts, fields, point_step, rows, h, w, big=False):
    from interseg_cli.io.encode import header

    pf = [ts.types["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=1) for n, o, d in fields]
    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=header(ts, 3, "cam"),
        height=h,
        width=w,
        fields=pf,
        is_bigendian=big,
        point_step=point_step,
        row_step=rows.shape[1],
        data=rows.reshape(-1),
        is_dense=False,
    )


@pytest.mark.parametrize("big", [False, True])
def test_cloud_any_field_order_padding_and_uint32_rgba(tmp_path: Path, big: bool) -> None:
    rng = np.random.default_rng(9)
    h, w, step = 3, 4, 32
    xyz = rng.normal(size=(h * w, 3)).astype(np.float32)
    xyz[5] = np.nan
    col = rng.integers(0, 256, (h * w, 3), dtype=np.uint8)
    o = ">" if big else "<"
    dt = np.dtype(
        {
            "names": ["rgba", "z", "intensity", "y", "x"],
            "formats": [o + "u4", o + "f4", o + "f4", o + "f4", o + "f4"],
            "offsets": [0, 8, 12, 20, 24],
            "itemsize": step,
        }
    )
    rec = np.zeros(h * w, dt)
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["rgba"] = (
        (255 << 24) | (col[:, 0].astype(np.uint32) << 16) | (col[:, 1].astype(np.uint32) << 8) | col[:, 2]
    )
    rows = np.zeros((h, w * step + 8), np.uint8)  # row padding too
    rows[:, : w * step] = rec.view(np.uint8).reshape(h, -1)
    path = tmp_path / "fields.mcap"
    with RecordingWriter(path) as wr:
        fields = [("rgba", 0, 6), ("z", 8, 7), ("intensity", 12, 7), ("y", 20, 7), ("x", 24, 7)]
        wr.write_message(
            "/c", "sensor_msgs/msg/PointCloud2", 3, _cloud_msg(wr.typestore, fields, step, rows, h, w, big)
        )
    (m,) = list(open_recording(path).messages())
    np.testing.assert_array_equal(m.data.xyz.reshape(-1, 3), xyz)
    np.testing.assert_array_equal(m.data.rgb.reshape(-1, 3), col)
    assert m.data.xyz.shape == (h, w, 3)


@pytest.mark.parametrize("ext", ["mcap", "bag"])
def test_camera_info_tf_actions_contacts_round_trip(tmp_path: Path, ext: str) -> None:
    info = camera_info(42)
    probs = np.array([0.1, 0.2, 0.3, 0.15, 0.25])
    ev = ActionEvent(
        100,
        900,
        "base_link",
        "push_left",
        np.array([0.4, -0.1, 0.8]),
        0.12,
        "maxent",
        3,
        7,
        probs,
        1,
        True,
        5,
        "ok",
    )
    ev_noprob = ActionEvent(1000, 1500, "base_link", "grasp", np.zeros(3), 0.0, "random", 3, 8)
    con = ObjectContacts(
        50,
        "base_link",
        np.array([1, 2, 5]),
        np.array([[1, 2], [2, 5]]),
        np.array([7]),
        np.arange(21, dtype=float).reshape(3, 7),
    )
    tfs = [camera_tf(10), camera_tf(20, x=0.7)]
    path = tmp_path / f"misc.{ext}"
    with RecordingWriter(path) as w:
        w.write_camera_info("/info", info)
        w.write_tf(tfs[:1])
        w.write_tf(tfs[1:])
        w.write_tf([camera_tf(5, static=True, child="hand")], static=True)
        w.write_action(ev)
        w.write_action(ev_noprob)
        w.write_contacts(con)
    rec = open_recording(path)
    assert rec.topics["/tf"] == ("tf2_msgs/msg/TFMessage", 2)
    assert rec.topics["/interseg/action"] == ("interseg_msgs/msg/ActionEvent", 2)
    got: dict[str, list] = {}
    for m in rec.messages():
        got.setdefault(m.topic, []).append(m.data)
    i = got["/info"][0]
    for name in ("K", "D", "R", "P"):
        np.testing.assert_array_equal(getattr(i, name), getattr(info, name))
    assert (i.width, i.height, i.distortion_model, i.frame_id, i.stamp_ns) == (
        info.width,
        info.height,
        "plumb_bob",
        info.frame_id,
        42,
    )
    t0 = got["/tf"][0][0]
    assert (t0.parent, t0.child, t0.stamp_ns, t0.static) == (
        "base_link",
        "xtion_rgb_optical_frame",
        10,
        False,
    )
    np.testing.assert_array_equal(t0.rotation_xyzw, tfs[0].rotation_xyzw)
    assert got["/tf_static"][0][0].static is True
    a, b = got["/interseg/action"]
    assert (
        a.primitive,
        a.policy,
        a.episode,
        a.step,
        a.label,
        a.success,
        a.target_object,
        a.message,
        a.end_stamp_ns,
        a.frame_id,
    ) == ("push_left", "maxent", 3, 7, 1, True, 5, "ok", 900, "base_link")
    np.testing.assert_array_equal(a.probabilities, probs)
    np.testing.assert_array_equal(a.target, ev.target)
    assert a.push_distance == pytest.approx(0.12, abs=0) and b.probabilities.size == 0 and b.label == -1
    c = got["/sim/ground_truth/contacts"][0]
    np.testing.assert_array_equal(c.pairs, con.pairs)
    np.testing.assert_array_equal(c.poses, con.poses)
    np.testing.assert_array_equal(c.removed, [7])
    # rosbags sees our own types through the definitions embedded in the file
    with AnyReader([path]) as r:
        msgs = [
            r.deserialize(raw, c.msgtype)
            for c, _, raw in r.messages()
            if c.msgtype == "interseg_msgs/msg/ActionEvent"
        ]
        assert [m.primitive for m in msgs] == ["push_left", "grasp"]
        assert list(msgs[0].primitives) == list(PRIMITIVES)


def test_ros1_camera_info_spelling_and_probability_reordering(tmp_path: Path) -> None:
    # In a .bag the CameraInfo fields are D/K/R/P; the reader accepts both spellings.
    path = tmp_path / "k.bag"
    with RecordingWriter(path) as w:
        assert "K" in w.typestore.types["sensor_msgs/msg/CameraInfo"].__dataclass_fields__
        w.write_camera_info("/info", camera_info(1))
        from interseg_cli.io.encode import action_msg

        ev = ActionEvent(1, 2, "base_link", "grasp", np.zeros(3), 0.0, "x", 0, 0, np.arange(5.0))
        msg = action_msg(w.typestore, ev)
        msg.primitives = list(reversed(PRIMITIVES))  # someone else's order
        w.write_message("/interseg/action", "interseg_msgs/msg/ActionEvent", 1, msg)
    got = {m.topic: m.data for m in open_recording(path).messages()}
    np.testing.assert_array_equal(got["/info"].K, camera_info().K)
    np.testing.assert_array_equal(got["/interseg/action"].probabilities, np.arange(5.0)[::-1])


def test_writer_is_atomic_and_removes_its_temp_file_on_error(tmp_path: Path) -> None:
    path = tmp_path / "atomic.mcap"
    with pytest.raises(RuntimeError):
        with RecordingWriter(path) as w:
            w.write_image("/a", Image(1, "cam", "mono8", np.zeros((2, 2), np.uint8)))
            assert not path.exists()
            raise RuntimeError("robot fell over")
    assert list(tmp_path.iterdir()) == []


def test_ros2_bag_directories_sqlite3_and_mcap(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from interseg_cli.io.encode import image_msg
    from interseg_cli.io.typestore import ros2_store

    ts = ros2_store()
    img = Image(123, "cam", "bgr8", np.random.default_rng(1).integers(0, 256, (H, W, 3), dtype=np.uint8))
    for plugin, fmt in ((StoragePlugin.SQLITE3, "ros2-sqlite3"), (StoragePlugin.MCAP, "ros2-mcap")):
        d = tmp_path / fmt
        with Writer(d, version=9, storage_plugin=plugin) as w:
            conn = w.add_connection("/camera/rgb/image_raw", "sensor_msgs/msg/Image", typestore=ts)
            w.write(conn, 123, ts.serialize_cdr(image_msg(ts, img), "sensor_msgs/msg/Image"))
        rec = open_recording(d)
        assert rec.format == fmt
        assert rec.topics == {"/camera/rgb/image_raw": ("sensor_msgs/msg/Image", 1)}
        (m,) = list(rec.messages())
        np.testing.assert_array_equal(m.data.array, img.array)


def test_yuv422_uyvy_grey_decodes_to_grey(tmp_path: Path) -> None:
    grey = np.random.default_rng(2).integers(16, 235, (H, W), dtype=np.uint8)
    uyvy = np.empty((H, W, 2), np.uint8)
    uyvy[..., 0] = 128  # U and V alternate in the first byte of each pixel pair
    uyvy[..., 1] = grey
    path = tmp_path / "yuv.mcap"
    with RecordingWriter(path) as w:
        from interseg_cli.io.encode import header

        ts = w.typestore
        w.write_message(
            "/yuv",
            "sensor_msgs/msg/Image",
            1,
            ts.types["sensor_msgs/msg/Image"](
                header=header(ts, 1, "cam"),
                height=H,
                width=W,
                encoding="yuv422",
                is_bigendian=0,
                step=W * 2,
                data=uyvy.reshape(-1),
            ),
        )
    (m,) = list(open_recording(path).messages())
    # BT.601 video range, as OpenCV (and ROS's cv_bridge) convert it: R = G = B = (Y - 16) * 255 / 219
    want = np.clip((grey.astype(float) - 16) * 255 / 219, 0, 255)
    out = m.data.array.astype(float)
    assert out.shape == (H, W, 3) and (out[..., 0] == out[..., 2]).all()
    assert np.abs(out - want[..., None]).max() <= 1.0


def test_our_types_through_a_ros1_mcap(tmp_path: Path) -> None:
    from io_fakes import bag_to_ros1_mcap

    ev = ActionEvent(
        100,
        900,
        "base_link",
        "pull_backward",
        np.array([0.1, 0.2, 0.3]),
        0.05,
        "human",
        1,
        2,
        np.full(5, 0.2),
        0,
        False,
        0,
        "unreachable",
    )
    bag = tmp_path / "a.bag"
    with RecordingWriter(bag) as w:
        w.write_action(ev)
        w.write_camera_info("/info", camera_info(3))
    out = tmp_path / "a_ros1.mcap"
    assert bag_to_ros1_mcap(bag, out) == 2
    got = {m.topic: m.data for m in open_recording(out).messages()}
    a = got["/interseg/action"]
    assert (a.primitive, a.policy, a.label, a.success, a.message, a.end_stamp_ns) == (
        "pull_backward",
        "human",
        0,
        False,
        "unreachable",
        900,
    )
    np.testing.assert_array_equal(got["/info"].K, camera_info().K)


def test_corrupt_payload_is_a_decode_error(tmp_path: Path) -> None:
    from mcap.writer import Writer

    from interseg_cli.io.errors import DecodeError
    from interseg_cli.io.typestore import ros2_store

    path = tmp_path / "corrupt.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        text, _ = ros2_store().generate_msgdef("sensor_msgs/msg/Image", ros_version=2)
        sid = w.register_schema("sensor_msgs/msg/Image", "ros2msg", text.encode())
        cid = w.register_channel("/img", "cdr", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00\x07")
        w.finish()
    with pytest.raises(DecodeError, match=r"corrupt\.mcap: a message does not deserialise"):
        list(open_recording(path).messages())
