"""Tests of tde_control.bags: bag information and reading without ROS (issue 5).

Oracles, none of them the code under test:
- the bags rosbag2 itself wrote (test/fixtures/rosbag2_jazzy, see test/fixtures/README.md):
  counts, types, QoS and times as their ``metadata.yaml`` states them;
- ``rosbags`` (ternaris): its ``Reader`` + ``deserialize_cdr`` with the schemas embedded in the
  bag decode the same messages independently of our fast path; its ``Writer`` writes bags with
  another MCAP writer (and sqlite3, compressed variants);
- ``rclpy.serialization`` produces the CDR bytes a real node sends (Fast-CDR: uninitialised
  padding, extra trailing bytes), ``rosbags`` the bytes of a second, independent serializer;
- hand-built CDR bytes (big endian) with values chosen here.
"""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.bags import (
    INFINITE_NS,
    BagReadError,
    BagWriter,
    JointSeries,
    MessageDecodeError,
    NotABagError,
    QosProfile,
    RawTopic,
    TopicNotFoundError,
    TruncatedBagError,
    UnknownSchemaError,
    align_by_stamp,
    bag_info,
    decode_float64_arrays,
    decode_joint_states,
    decode_messages,
    format_bag_info,
    message_definition,
    read_custom_data,
    read_float64_arrays,
    read_joint_states,
    read_raw_topics,
    write_loop_bag,
)
from tde_control.cli import main
from tde_control.errors import TdeControlError

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "rosbag2_jazzy"
JOINTS = ("joint1", "joint2", "joint3")
STORE = get_typestore(Stores.ROS2_JAZZY)
JS = "sensor_msgs/msg/JointState"
FMA = "std_msgs/msg/Float64MultiArray"


def rosbags_decode(bag: Path, topic: str) -> list:
    """Every message of ``topic`` decoded by rosbags with the bag's embedded definitions."""
    with Reader(bag) as reader:
        store = get_typestore(Stores.EMPTY)
        conns = [c for c in reader.connections if c.topic == topic]
        for c in conns:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        return [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


def loop_arrays(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {k: rng.standard_normal((n, 3)) for k in ("q", "qd", "eff", "rq", "rqd", "tau")}


@pytest.fixture(scope="module")
def loop_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """300 states, references and commands, serialized by rosbags, written by BagWriter."""
    a = loop_arrays(300)
    path = tmp_path_factory.mktemp("loop") / "loop"
    stamps = np.arange(300, dtype=np.int64) * 1_000_000
    write_loop_bag(
        path, stamps, JOINTS, a["q"], a["qd"], a["eff"], a["rq"], a["rqd"], a["tau"],
        custom_data={"controller": "fotsmc_pid", "fotsmc_pid.K1": "[100.0, 100.0, 100.0]"},
        t0_ns=1_700_000_000_000_000_000,
    )  # fmt: skip
    return path


def rclpy_state(k: int, names=JOINTS, effort: bool = True) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000 + 7, 1_000_000_000)
    m.header.frame_id = "base" if k % 2 else "b"  # two frame_id lengths: two layouts
    m.name = list(names)
    m.position = [0.1 * k + i for i in range(len(names))]
    m.velocity = [-0.2 * k - i for i in range(len(names))]
    m.effort = [1.5 * k + 10 * i for i in range(len(names))] if effort else []
    return m


@pytest.fixture(scope="module")
def rclpy_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """States serialized by rclpy (Fast-CDR padding), names permuted every third message,
    every fifth message without effort; Float64MultiArray of varying lengths."""
    path = tmp_path_factory.mktemp("rclpy") / "rclpy"
    with BagWriter(path) as bag:
        bag.add_topic("/joint_states", JS, offered_qos_profiles=[QosProfile()])
        bag.add_topic("/cmd", FMA, offered_qos_profiles=[QosProfile()])
        for k in range(200):
            names = ("joint3", "joint1", "joint2") if k % 3 == 0 else JOINTS
            msg = rclpy_state(k, names, effort=k % 5 != 0)
            bag.write("/joint_states", serialize_message(msg), 1000 + k)
            cmd = Float64MultiArray(data=[float(k)] * (3 if k % 4 else 2))
            bag.write("/cmd", serialize_message(cmd), 1000 + k)
    return path


# --------------------------------------------------------------------------------------------
# bag info: fixtures written by rosbag2


def test_info_of_rosbag2_v4_bag_with_a_topic_without_messages() -> None:
    info = bag_info(FIXTURES / "talker")
    assert info.metadata_version == 4
    assert info.source == "metadata.yaml"
    assert info.files == ("talker.mcap",)
    assert info.message_count == 20
    assert info.duration_ns == 4_531_096_768
    assert info.start_ns == 1_585_866_235_112_411_371
    assert info.end_ns == info.start_ns + info.duration_ns
    counts = {t.name: (t.type, t.message_count, t.serialization_format) for t in info.topics}
    assert counts == {
        "/topic": ("std_msgs/msg/String", 10, "cdr"),
        "/rosout": ("rcl_interfaces/msg/Log", 10, "cdr"),
        "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", 0, "cdr"),
    }
    # Version 4 stores the rmw enums as integers: 1 = reliable, 1/2 = transient_local/volatile.
    rosout = info.topic("/rosout").offered_qos_profiles[0]
    assert rosout["reliability"] == "reliable"
    assert rosout["durability"] == "transient_local"
    assert rosout["history"] == "unknown"
    assert rosout["lifespan_ns"] == 10_000_000_000
    assert info.topic("/topic").offered_qos_profiles[0]["durability"] == "volatile"


def test_info_of_rosbag2_v7_bag_with_types_not_installed() -> None:
    info = bag_info(FIXTURES / "cdr_test")
    assert info.metadata_version == 7
    assert {t.name: (t.type, t.message_count) for t in info.topics} == {
        "/array_topic": ("test_msgs/msg/Arrays", 4),
        "/test_topic": ("test_msgs/msg/BasicTypes", 3),
    }
    assert info.topic("/array_topic").offered_qos_profiles[0]["depth"] == 4
    assert info.duration_ns == 151_137_181


@pytest.mark.parametrize(
    ("directory", "file"), [("talker", "talker.mcap"), ("cdr_test", "cdr_test_0.mcap")]
)
def test_info_of_the_mcap_file_alone_agrees_with_metadata_yaml(directory: str, file: str) -> None:
    from_dir = bag_info(FIXTURES / directory)
    from_file = bag_info(FIXTURES / directory / file)
    assert from_file.source == "mcap summary"
    assert from_file.message_count == from_dir.message_count
    assert from_file.start_ns == from_dir.start_ns
    assert from_file.end_ns == from_dir.end_ns
    by_name = {t.name: t for t in from_dir.topics}
    assert {t.name for t in from_file.topics} == set(by_name)
    for t in from_file.topics:
        d = by_name[t.name]
        assert (t.type, t.message_count, t.serialization_format) == (
            d.type, d.message_count, d.serialization_format,
        )  # fmt: skip
        # The policies agree; the durations may not: rosbag2 of that time wrote 0 (default)
        # into metadata.yaml and rmw's infinite into the channel metadata of talker.mcap.
        policies = ("history", "depth", "reliability", "durability", "liveliness")
        assert [{k: p[k] for k in policies} for p in t.offered_qos_profiles] == [
            {k: p[k] for k in policies} for p in d.offered_qos_profiles
        ]


def test_info_text_has_the_fields_of_ros2_bag_info() -> None:
    text = format_bag_info(bag_info(FIXTURES / "talker"))
    for line in (
        "Files:             talker.mcap",
        "Storage id:        mcap",
        "Duration:          4.531096768s",
        "Start:             Apr  2 2020 22:23:55.112411371 UTC (1585866235.112411371)",
        "Messages:          20",
        "Topic information: Topic: /topic | Type: std_msgs/msg/String | Count: 10 | "
        "Serialization Format: cdr",
        "Topic: /parameter_events | Type: rcl_interfaces/msg/ParameterEvent | Count: 0 |",
        "QoS: reliable, transient_local, history unknown, lifespan 10 s",
    ):
        assert line in text


def test_info_of_our_bag_directory_and_file(loop_bag: Path) -> None:
    info = bag_info(loop_bag)
    assert info.metadata_version == 9
    assert info.message_count == 900
    assert info.custom_data["controller"] == "fotsmc_pid"
    assert info.ros_distro
    qos = info.topic("/joint_states").offered_qos_profiles[0]
    assert qos["reliability"] == "reliable"
    assert qos["deadline_ns"] == INFINITE_NS
    alone = bag_info(loop_bag / "loop_0.mcap")
    assert alone.message_count == 900
    assert alone.custom_data == info.custom_data  # from the in-file rosbag2 record
    assert alone.metadata_version == 9
    assert [t.message_count for t in alone.topics] == [300, 300, 300]
    assert alone.topic("/joint_states").type_description_hash.startswith("RIHS01_")


def test_info_json_on_the_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "info", str(FIXTURES / "talker"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["message_count"] == 20
    assert doc["metadata_version"] == 4
    assert [t["message_count"] for t in doc["topics"]] == [10, 10, 0]
    assert doc["topics"][1]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert main(["bag", "info", str(FIXTURES / "cdr_test" / "cdr_test_0.mcap")]) == 0
    assert "test_msgs/msg/Arrays | Count: 4" in capsys.readouterr().out


def test_info_of_an_empty_bag(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "empty") as bag:
        bag.add_topic("/joint_states", JS)
    for path in (tmp_path / "empty", tmp_path / "empty" / "empty_0.mcap"):
        info = bag_info(path)
        assert info.message_count == 0
        assert info.start_ns is None
        assert info.duration_ns == 0
        assert info.topics[0].message_count == 0
        assert "n/a (no messages)" in format_bag_info(info)


# --------------------------------------------------------------------------------------------
# Error paths: one clear line, never a traceback


def _truncated(src: Path, dst: Path, size: int) -> Path:
    dst.write_bytes(src.read_bytes()[:size])
    return dst


def test_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "empty_dir").mkdir()
    (tmp_path / "badmeta").mkdir()
    (tmp_path / "badmeta" / "metadata.yaml").write_text("just: [a, list")
    (tmp_path / "othermeta").mkdir()
    (tmp_path / "othermeta" / "metadata.yaml").write_text("something: else\n")
    cases = {
        tmp_path / "missing": "no such file or directory",
        tmp_path / "notes.txt": "neither a bag directory nor an MCAP file",
        tmp_path / "empty_dir": "no metadata.yaml and no .mcap file",
        tmp_path / "badmeta": "invalid YAML",
        tmp_path / "othermeta": "no rosbag2_bagfile_information",
    }
    for path, why in cases.items():
        with pytest.raises(NotABagError, match=why):
            bag_info(path)
        with pytest.raises(NotABagError, match=why):
            read_joint_states(path)


def test_truncated_file_is_an_error_unless_allowed(tmp_path: Path) -> None:
    """A recording killed with SIGKILL: the file stops inside a chunk, no summary, no footer."""
    a = loop_arrays(6000, seed=3)
    bag = tmp_path / "long"
    stamps = np.arange(6000, dtype=np.int64) * 1_000_000
    write_loop_bag(bag, stamps, JOINTS, a["q"], a["qd"], a["eff"], a["rq"], a["rqd"], a["tau"])
    full = bag / "long_0.mcap"
    cut = _truncated(full, tmp_path / "cut.mcap", full.stat().st_size * 2 // 3)
    with pytest.raises(TruncatedBagError, match=r"truncated MCAP file .* no footer"):
        bag_info(cut)
    with pytest.raises(TruncatedBagError, match="truncated"):
        read_joint_states(cut)
    # The complete chunks are readable on request, and they hold the first messages.
    part = read_joint_states(cut, allow_truncated=True)
    whole = read_joint_states(bag)
    assert 0 < len(part) < len(whole)
    np.testing.assert_array_equal(part.position, whole.position[: len(part)])
    info = bag_info(cut, allow_truncated=True)
    assert info.topic("/joint_states").message_count == len(part)
    assert info.source.startswith("mcap data section")
    # A file cut inside its header.
    with pytest.raises(TruncatedBagError):
        bag_info(_truncated(full, tmp_path / "tiny.mcap", 12))


def test_unknown_schema_and_wrong_types(tmp_path: Path) -> None:
    # A channel whose schema is not in the file.
    path = tmp_path / "noschema.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        cid = w.register_channel("/x", "cdr", schema_id=7)
        w.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00", publish_time=1)
        w.finish()
    with pytest.raises(UnknownSchemaError, match="schema id 7"):
        bag_info(path)
    with pytest.raises(UnknownSchemaError, match="schema id 7"):
        read_raw_topics(path, ["/x"])
    # A topic of another type read as JointState.
    with pytest.raises(UnknownSchemaError, match="test_msgs/msg/Arrays, not sensor_msgs"):
        read_joint_states(FIXTURES / "cdr_test", "/array_topic")
    # An embedded definition that does not parse.
    raw = read_raw_topics(FIXTURES / "cdr_test", ["/test_topic"])["/test_topic"]
    broken = RawTopic(raw.topic, raw.type, "cdr", raw.log_time_ns, raw.data, "ros2msg",
                      "int32 {{ not a definition", "broken")  # fmt: skip
    with pytest.raises(UnknownSchemaError, match="cannot be parsed"):
        decode_messages(broken)


def test_missing_topic_lists_the_topics(loop_bag: Path) -> None:
    with pytest.raises(TopicNotFoundError, match=r"no topic '/nope'; topics: .*/joint_states"):
        read_joint_states(loop_bag, "/nope")
    with pytest.raises(LookupError):
        read_raw_topics(loop_bag, ["/nope"])


def test_corrupted_chunk_fails_its_crc(tmp_path: Path, loop_bag: Path) -> None:
    data = bytearray((loop_bag / "loop_0.mcap").read_bytes())
    data[2000] ^= 0xFF  # inside the first chunk's records
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagReadError, match="CRC"):
        read_joint_states(bad)


def test_error_classes_are_project_errors_and_value_errors() -> None:
    for cls in (NotABagError, TruncatedBagError, UnknownSchemaError, MessageDecodeError,
                TopicNotFoundError):  # fmt: skip
        assert issubclass(cls, BagReadError)
        assert issubclass(cls, TdeControlError)
        assert issubclass(cls, ValueError)


@pytest.mark.parametrize("kind", ["missing", "text", "truncated", "schema"])
def test_cli_errors_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], loop_bag: Path, kind: str
) -> None:
    paths = {
        "missing": tmp_path / "nope",
        "text": Path(__file__),
        "truncated": _truncated(loop_bag / "loop_0.mcap", tmp_path / "t.mcap", 5000),
        "schema": tmp_path / "s.mcap",
    }
    if kind == "schema":
        with open(paths["schema"], "wb") as f:
            w = Writer(f)
            w.start(profile="ros2", library="test")
            w.register_channel("/x", "cdr", schema_id=3)
            w.finish()
    assert main(["bag", "info", str(paths[kind])]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("tde bag info: ")
    assert "Traceback" not in captured.err
    assert captured.out == ""


# --------------------------------------------------------------------------------------------
# Decoding: fast path against rosbags


def _assert_joint_states_equal(ours, theirs, joints=JOINTS) -> None:
    assert len(ours) == len(theirs)
    for k, msg in enumerate(theirs):
        names = list(msg.name)
        idx = [names.index(j) for j in joints]
        assert ours.stamp_ns[k] == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for field in ("position", "velocity", "effort"):
            values = np.asarray(getattr(msg, field))
            got = getattr(ours, field)[k]
            if len(values) == len(names):
                np.testing.assert_array_equal(got, values[idx])
            else:
                assert np.all(np.isnan(got))


def test_fast_path_equals_rosbags_on_rosbags_serialized_bag(loop_bag: Path) -> None:
    for topic in ("/joint_states", "/controller/reference"):
        ours = read_joint_states(loop_bag, topic)
        assert ours.joints == JOINTS
        _assert_joint_states_equal(ours, rosbags_decode(loop_bag, topic))
    cmd = read_float64_arrays(loop_bag)
    theirs = rosbags_decode(loop_bag, "/effort_controller/commands")
    np.testing.assert_array_equal(cmd.data, np.array([m.data for m in theirs]))
    assert np.all(cmd.size == 3)


def test_fast_path_equals_rosbags_on_rclpy_bytes_with_permuted_names(rclpy_bag: Path) -> None:
    """rclpy's Fast-CDR leaves padding uninitialised and appends bytes after an empty effort;
    names are permuted in every third message: joints must still land in their columns.

    rosbags rejects the messages with an empty effort ("CDR message size mismatch", see
    docs/recording.md), so those are checked against the values put into the rclpy messages.
    """
    ours = read_joint_states(rclpy_bag)
    by_name = read_joint_states(rclpy_bag, joints=JOINTS)
    assert ours.joints == ("joint3", "joint1", "joint2")  # the first message's order
    expected = [rclpy_state(k, ("joint3", "joint1", "joint2") if k % 3 == 0 else JOINTS,
                            effort=k % 5 != 0) for k in range(200)]  # fmt: skip
    _assert_joint_states_equal(ours, expected, ours.joints)
    _assert_joint_states_equal(by_name, expected, JOINTS)
    with Reader(rclpy_bag) as reader:
        store = get_typestore(Stores.EMPTY)
        conn = next(c for c in reader.connections if c.topic == "/joint_states")
        store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        raws = [raw for _, _, raw in reader.messages([conn])]
    checked = 0
    for k, raw in enumerate(raws):
        if k % 5 == 0:
            continue
        msg = store.deserialize_cdr(raw, JS)
        names = list(msg.name)
        np.testing.assert_array_equal(
            by_name.position[k], np.asarray(msg.position)[[names.index(j) for j in JOINTS]]
        )
        checked += 1
    assert checked == 160
    k = 3  # a permuted message: position of joint1 is 0.1 k + 0 whatever the order
    assert by_name.joint("joint1").position[k] == pytest.approx(0.1 * k + 1)
    assert np.isnan(by_name.effort[5]).all() and np.isfinite(by_name.effort[6]).all()
    cmd = read_float64_arrays(rclpy_bag, "/cmd")
    assert list(cmd.size[:5]) == [2, 3, 3, 3, 2]
    np.testing.assert_array_equal(cmd.data[1], [1.0, 1.0, 1.0])
    assert cmd.data[0, 0] == 0.0 and np.isnan(cmd.data[0, 2])


def test_rosbags_writer_bags_every_storage(tmp_path: Path) -> None:
    """Bags written by rosbags' own Writer: MCAP (plain, zstd chunks, per-message zstd) and
    sqlite3 (through the generic rosbags path)."""
    a = loop_arrays(40, seed=5)
    variants = {
        "mcap": (StoragePlugin.MCAP, CompressionMode.NONE),
        "mcap_zstd_chunks": (StoragePlugin.MCAP, CompressionMode.STORAGE),
        "mcap_zstd_messages": (StoragePlugin.MCAP, CompressionMode.MESSAGE),
        "sqlite3": (StoragePlugin.SQLITE3, CompressionMode.NONE),
    }
    types = STORE.types
    for name, (plugin, mode) in variants.items():
        path = tmp_path / name
        w = RosbagsWriter(path, version=9, storage_plugin=plugin)
        w.set_compression(mode, CompressionFormat.ZSTD)
        w.set_custom_data("controller", "fotsmc")
        w.open()
        conn = w.add_connection("/joint_states", JS, typestore=STORE)
        for k in range(40):
            stamp = types["builtin_interfaces/msg/Time"](sec=k, nanosec=5)
            msg = types[JS](
                header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="w"),
                name=list(JOINTS), position=a["q"][k], velocity=a["qd"][k], effort=a["eff"][k],
            )  # fmt: skip
            w.write(conn, 10 + k, STORE.serialize_cdr(msg, JS))
        w.close()
        states = read_joint_states(path)
        np.testing.assert_array_equal(states.position, a["q"])
        np.testing.assert_array_equal(states.effort, a["eff"])
        np.testing.assert_array_equal(states.stamp_ns, np.arange(40) * 1_000_000_000 + 5)
        assert read_custom_data(path) == {"controller": "fotsmc"}
        info = bag_info(path)
        assert info.message_count == 40
        assert info.topic("/joint_states").message_count == 40


def test_lz4_and_zstd_chunks_written_by_mcap(tmp_path: Path) -> None:
    schema_enc, schema_text = message_definition(JS)
    a = loop_arrays(30, seed=9)
    for compression in (CompressionType.LZ4, CompressionType.ZSTD):
        path = tmp_path / f"{compression.name.lower()}.mcap"
        with open(path, "wb") as f:
            w = Writer(f, compression=compression, chunk_size=2000)
            w.start(profile="ros2", library="test")
            sid = w.register_schema(JS, schema_enc, schema_text.encode())
            cid = w.register_channel("/joint_states", "cdr", sid)
            for k in range(30):
                msg = rclpy_state(k)
                msg.position = list(a["q"][k])
                w.add_message(cid, log_time=k, data=serialize_message(msg), publish_time=k)
            w.finish()
        states = read_joint_states(path)
        np.testing.assert_array_equal(states.position, a["q"])
        assert bag_info(path).message_count == 30


def _big_endian_joint_state(stamp: tuple[int, int], names, pos, vel, eff) -> bytes:
    out = bytearray(b"\x00\x00\x00\x00")  # CDR big endian

    def align(n: int) -> None:
        while (len(out) - 4) % n:
            out.append(0)

    def u32(v: int) -> None:
        align(4)
        out.extend(struct.pack(">I", v))

    def string(s: str) -> None:
        u32(len(s) + 1)
        out.extend(s.encode() + b"\x00")

    out.extend(struct.pack(">iI", *stamp))
    string("frame")
    u32(len(names))
    for n in names:
        string(n)
    for arr in (pos, vel, eff):
        u32(len(arr))
        if arr:
            align(8)
        out.extend(struct.pack(f">{len(arr)}d", *arr))
    return bytes(out)


def test_big_endian_cdr_and_the_rosbags_fallback() -> None:
    data = [
        _big_endian_joint_state((1, 2), JOINTS, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]),
        _big_endian_joint_state((3, 4), ("joint2", "joint1", "joint3"), [2.0, 1.0, 3.0], [], []),
    ]
    raw = RawTopic("/js", JS, "cdr", np.array([1, 2]), data, "", "", "handmade")
    states = decode_joint_states(raw)
    assert list(states.stamp_ns) == [1_000_000_002, 3_000_000_004]
    np.testing.assert_array_equal(states.position, [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    assert np.isnan(states.velocity[1]).all()
    theirs = [STORE.deserialize_cdr(d, JS) for d in data]  # rosbags agrees
    _assert_joint_states_equal(states, theirs)
    # A message cut short: the fast parser fails, rosbags (without a schema in the bag: its
    # built-in Jazzy types) fails too -> one clear error.
    cut = RawTopic("/js", JS, "cdr", np.array([1]), [data[0][:30]], "", "", "handmade")
    with pytest.raises(MessageDecodeError, match=r"message 0 of /js .* cannot be decoded"):
        decode_joint_states(cut)
    # A message the fast parser cannot read but rosbags can (XCDR2 is rejected by both), and
    # an encapsulation that is not CDR at all.
    junk = RawTopic("/js", JS, "cdr", np.array([1]), [b"\x07\x00" + data[0][2:]], "", "", "x")
    with pytest.raises(MessageDecodeError):
        decode_joint_states(junk)


def test_duplicate_or_missing_joint_names_are_errors(tmp_path: Path) -> None:
    data = [serialize_message(rclpy_state(0, ("joint1", "joint1", "joint3")))]
    raw = RawTopic("/js", JS, "cdr", np.array([1]), data, "", "", "dup")
    with pytest.raises(BagReadError, match="names a joint twice"):
        decode_joint_states(raw)
    data = [serialize_message(rclpy_state(0, ("joint1", "joint2")))]
    raw = RawTopic("/js", JS, "cdr", np.array([1]), data, "", "", "short")
    with pytest.raises(BagReadError, match="has no joint 'joint3'"):
        decode_joint_states(raw, JOINTS)


def test_messages_of_types_not_installed_decode_with_the_embedded_schema() -> None:
    raw = read_raw_topics(FIXTURES / "cdr_test", ["/test_topic", "/array_topic"])
    ours = decode_messages(raw["/test_topic"])
    theirs = rosbags_decode(FIXTURES / "cdr_test", "/test_topic")
    assert len(ours) == 3
    assert [m.int32_value for m in ours] == [m.int32_value for m in theirs]
    arrays = decode_messages(raw["/array_topic"])
    assert len(arrays) == 4
    assert arrays[0].string_values == ["Complex Hello1", "Complex Hello2", "Complex Hello3"]
    talker = read_raw_topics(FIXTURES / "talker", ["/topic", "/parameter_events"])
    assert len(talker["/parameter_events"]) == 0
    assert [m.data for m in decode_messages(talker["/topic"])][:2] == [
        "Hello, world! 0", "Hello, world! 1",
    ]  # fmt: skip


def test_read_custom_data_from_directory_file_and_unclosed_file(
    tmp_path: Path, loop_bag: Path
) -> None:
    expected = {"controller": "fotsmc_pid", "fotsmc_pid.K1": "[100.0, 100.0, 100.0]"}
    assert read_custom_data(loop_bag) == expected
    assert read_custom_data(loop_bag / "loop_0.mcap") == expected
    assert read_custom_data(FIXTURES / "talker") == {}
    # Without metadata.yaml (a killed recording): the record written at open.
    copy = tmp_path / "copy"
    shutil.copytree(loop_bag, copy)
    (copy / "metadata.yaml").unlink()
    assert read_custom_data(copy) == expected


def test_align_by_stamp_pairs_equal_stamps(loop_bag: Path) -> None:
    states = read_joint_states(loop_bag)
    refs = read_joint_states(loop_bag, "/controller/reference", states.joints)
    ia, ib = align_by_stamp(states, refs)
    assert len(ia) == 300
    np.testing.assert_array_equal(states.stamp_ns[ia], refs.stamp_ns[ib])
    assert states.log_time_ns is not None and states.log_time_ns[0] == 1_700_000_000_000_000_000


def test_decode_float64_rejects_other_types(loop_bag: Path) -> None:
    raw = read_raw_topics(loop_bag, ["/joint_states"])["/joint_states"]
    with pytest.raises(UnknownSchemaError, match="not std_msgs/msg/Float64MultiArray"):
        decode_float64_arrays(raw)


def test_padding_bytes_do_not_matter_and_the_fast_path_decodes_everything(
    loop_bag: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """rclpy leaves CDR padding uninitialised: messages that differ only in padding share one
    layout. With the rosbags fallback disabled, every message still decodes."""
    raw = read_raw_topics(loop_bag, ["/joint_states"])["/joint_states"]
    # rosbags' JointState with frame_id "" and names joint1..3: padding after the frame_id
    # (bytes 17-19 of the message), after "joint1\0", "joint2\0", "joint3\0" (35, 47, 59),
    # and between the position count and the position values (64-67).
    padding = [17, 18, 19, 35, 47, 59, 64, 65, 66, 67]
    assert all(raw.data[0][i] == 0 for i in padding)
    noisy = []
    for k, d in enumerate(raw.data):
        b = bytearray(d)
        for i in padding:
            b[i] = (k * 37 + i) % 256
        noisy.append(bytes(b))
    dirty = RawTopic(raw.topic, raw.type, "cdr", raw.log_time_ns, noisy, "", "", "noisy")

    def no_fallback(_raw: RawTopic) -> None:
        raise AssertionError("the fast path should have decoded every message")

    monkeypatch.setattr("tde_control.bags.cdr._generic_decoder", no_fallback)
    clean, noisy_states = decode_joint_states(raw), decode_joint_states(dirty)
    np.testing.assert_array_equal(noisy_states.position, clean.position)
    np.testing.assert_array_equal(noisy_states.effort, clean.effort)
    np.testing.assert_array_equal(noisy_states.stamp_ns, clean.stamp_ns)


def test_once_per_stamp_keeps_the_first_copy_of_a_resent_state() -> None:
    """A lock-step plant re-sends an unanswered state; the recorder keeps both copies. The
    series of distinct states has each stamp once, the first copy's values, in stamp order."""
    stamps = np.array([0, 0, 1_000_000, 3_000_000, 2_000_000, 3_000_000], dtype=np.int64)
    rows = np.arange(6.0)[:, None] * np.ones((1, 2))  # row i holds i: which copy was kept
    series = JointSeries(("a", "b"), stamps, rows, -rows, 2 * rows, stamps + 7)
    once = series.once_per_stamp()
    np.testing.assert_array_equal(once.stamp_ns, [0, 1_000_000, 2_000_000, 3_000_000])
    np.testing.assert_array_equal(once.position[:, 0], [0.0, 2.0, 4.0, 3.0])
    np.testing.assert_array_equal(once.velocity[:, 1], [-0.0, -2.0, -4.0, -3.0])
    np.testing.assert_array_equal(once.effort[:, 0], [0.0, 4.0, 8.0, 6.0])
    assert once.log_time_ns is not None and list(once.log_time_ns) == list(once.stamp_ns + 7)
    assert once.joints == ("a", "b") and len(series) == 6
