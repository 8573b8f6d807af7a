"""Tests of tde_control.bags (DESIGN.md section 4, "Bags"; docs/recording.md).

Oracles, none of them our code:
- ``rosbags`` (ternaris, pure Python) reads our bags as rosbag2 bags and decodes the messages
  with a type store built only from the schemas embedded in the file;
- the ``mcap`` package's readers check the MCAP records (header, schemas, channels, chunks,
  statistics, metadata);
- real CDR bytes come from ``rclpy.serialization`` and the values we compare are the ones we put
  into the rclpy messages (decoded fields, not bytes: rclpy leaves CDR padding uninitialised);
- the expected schema texts are assembled here from the ``.msg`` files, following the rules of
  rosbag2's ``local_message_definition_source.cpp`` (jazzy); the schemas rosbag2 itself wrote
  into the fixture ``cdr_test_0.mcap`` (test/fixtures/README.md) are reproduced byte for
  byte from their own per-type texts, and the order of the ``rcl_interfaces/msg/ParameterEvent``
  dependencies is the one rosbag2 wrote in ``rosbag2_cpp/test/rosbag2_cpp/bags/only_topics.mcap``
  (ros2/rosbag2, jazzy branch).
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control import __version__
from tde_control.bags import (
    INFINITE_NS,
    BagClosedError,
    BagExistsError,
    BagNotWritableError,
    BagWriter,
    MessageDefinitionError,
    QosProfile,
    UnknownTopicError,
    dump_metadata_yaml,
    format_custom_data_value,
    message_definition,
    serialize_qos_profiles,
    type_description_hash,
)
from tde_control.errors import ConfigError, TdeControlError

# Bags written by rosbag2 itself (shared with the project, not vendored in the repository).
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "rosbag2_jazzy"  # see its README
SHARE = Path(sys.prefix, "share")
T0 = 1_700_000_000_000_000_000  # an epoch time in ns
N = 50
JOINTS = ["joint1", "joint2", "joint3"]
RELIABLE = QosProfile(history="unknown", depth=0, reliability="reliable")
BEST_EFFORT = QosProfile(reliability="best_effort")
DELIM = "=" * 80


def share_prefixes() -> list[str]:
    """Where the ros-jazzy wheels installed ``share/`` (also via AMENT_PREFIX_PATH, if set)."""
    return [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [
        sys.prefix
    ]


def msg_text(pkg: str, name: str) -> str:
    return (SHARE / pkg / "msg" / f"{name}.msg").read_text()


def joint_state(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.header.frame_id = "base"
    m.name = list(JOINTS)
    m.position = [0.001 * k, -0.5 + 0.002 * k, 1.0]
    m.velocity = [0.1, 0.2, float(k)]
    m.effort = [10.0, -20.0, 0.5 * k]
    return m


def write_sample(path: Path, **kwargs) -> BagWriter:
    """/joint_states and /effort_controller/commands: N each, 1 ms apart, interleaved; /clock
    (best effort): N; /diagnostics: added but empty. Closed on return."""
    bag = BagWriter(path, custom_data={"controller": "fotsmc_pid", "gain": "0.2"}, **kwargs)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", offered_qos_profiles=[RELIABLE])
    bag.add_topic(
        "/effort_controller/commands", "std_msgs/msg/Float64MultiArray",
        offered_qos_profiles=[RELIABLE, RELIABLE],
    )  # fmt: skip
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=[BEST_EFFORT])
    bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    for k in range(N):
        t = T0 + k * 1_000_000
        bag.write("/joint_states", serialize_message(joint_state(k)), t)
        cmd = Float64MultiArray(data=[float(k), 2.0 * k, -1.0])
        bag.write("/effort_controller/commands", serialize_message(cmd), t + 200_000, t + 100)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        bag.write("/clock", serialize_message(clock), t + 500_000)
    bag.close()
    return bag


@pytest.fixture(scope="module")
def sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bags") / "sample"
    write_sample(path)
    return path


def typestore_from_file(reader: Reader):
    """A rosbags type store holding only the types defined by the schemas in the bag."""
    store = get_typestore(Stores.EMPTY)
    for conn in reader.connections:
        store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
    return store


# --------------------------------------------------------------------------------------------
# Layout and metadata.yaml


def test_layout_is_directory_with_metadata_and_first_mcap_file(sample: Path) -> None:
    assert sorted(p.name for p in sample.iterdir()) == ["metadata.yaml", "sample_0.mcap"]


def test_metadata_yaml_has_rosbag2_version_9_fields(sample: Path) -> None:
    doc = yaml.safe_load((sample / "metadata.yaml").read_text())
    info = doc["rosbag2_bagfile_information"]
    # Key order of rosbag2_storage/yaml.hpp, convert<BagMetadata>::encode.
    assert list(info) == [
        "version", "storage_identifier", "duration", "starting_time", "message_count",
        "topics_with_message_count", "compression_format", "compression_mode",
        "relative_file_paths", "files", "custom_data", "ros_distro",
    ]  # fmt: skip
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["starting_time"] == {"nanoseconds_since_epoch": T0}
    last = T0 + (N - 1) * 1_000_000 + 500_000  # the last /clock message
    assert info["duration"] == {"nanoseconds": last - T0}
    assert info["message_count"] == 3 * N
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["sample_0.mcap"]
    assert info["files"] == [
        {
            "path": "sample_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": T0},
            "duration": {"nanoseconds": last - T0},
            "message_count": 3 * N,
        }
    ]
    assert info["custom_data"] == {"controller": "fotsmc_pid", "gain": "0.2"}  # "0.2" a string
    assert info["ros_distro"] == (os.environ.get("ROS_DISTRO") or "jazzy")

    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {n: t["message_count"] for n, t in topics.items()} == {
        "/joint_states": N, "/effort_controller/commands": N, "/clock": N, "/diagnostics": 0,
    }  # fmt: skip
    js = topics["/joint_states"]["topic_metadata"]
    assert list(js) == [
        "name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash",
    ]  # fmt: skip
    assert js["type"] == "sensor_msgs/msg/JointState"
    assert js["serialization_format"] == "cdr"
    # Version 9 writes the profiles as a YAML sequence with rmw policy names (qos.cpp).
    assert js["offered_qos_profiles"] == [
        {
            "history": "unknown", "depth": 0, "reliability": "reliable",
            "durability": "volatile", "deadline": {"sec": 9223372036, "nsec": 854775807},
            "lifespan": {"sec": 9223372036, "nsec": 854775807}, "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False,
        }
    ]  # fmt: skip
    # The hash rosidl generated for the installed type (publishers report the same).
    assert js["type_description_hash"] == (
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    )
    clock = topics["/clock"]["topic_metadata"]
    assert clock["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert len(topics["/effort_controller/commands"]["topic_metadata"]["offered_qos_profiles"]) == 2
    assert topics["/diagnostics"]["topic_metadata"]["offered_qos_profiles"] == []


def test_metadata_yaml_is_laid_out_like_yaml_cpp(sample: Path) -> None:
    text = (sample / "metadata.yaml").read_text()
    assert text.startswith(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
    )
    assert '  compression_format: ""\n' in text  # yaml-cpp writes empty strings as ""
    assert "\n  topics_with_message_count:\n    - topic_metadata:\n        name: " in text
    assert "\n  relative_file_paths:\n    - sample_0.mcap\n" in text


# --------------------------------------------------------------------------------------------
# Read back with rosbags (independent rosbag2 reader)


def test_rosbags_reads_counts_topics_types_and_qos(sample: Path) -> None:
    with Reader(sample) as reader:
        assert reader.message_count == 3 * N
        assert reader.start_time == T0
        assert reader.ros_distro == (os.environ.get("ROS_DISTRO") or "jazzy")
        conns = {c.topic: c for c in reader.connections}
        assert {t: (c.msgtype, c.msgcount) for t, c in conns.items()} == {
            "/joint_states": ("sensor_msgs/msg/JointState", N),
            "/effort_controller/commands": ("std_msgs/msg/Float64MultiArray", N),
            "/clock": ("rosgraph_msgs/msg/Clock", N),
            "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 0),
        }
        assert conns["/joint_states"].digest.startswith("RIHS01_")
        qos = conns["/joint_states"].ext.offered_qos_profiles
        assert [q.reliability.name for q in qos] == ["RELIABLE"]
        assert qos[0].deadline.sec == 9223372036 and qos[0].deadline.nsec == 854775807
        assert conns["/clock"].ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        assert reader.storage.metadata.custom == {"controller": "fotsmc_pid", "gain": "0.2"}


def test_rosbags_decodes_values_with_the_embedded_schemas_only(sample: Path) -> None:
    with Reader(sample) as reader:
        store = typestore_from_file(reader)
        seen: dict[str, list] = {}
        times: dict[str, list[int]] = {}
        for conn, t, raw in reader.messages():
            seen.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
            times.setdefault(conn.topic, []).append(t)
    states = seen["/joint_states"]
    assert len(states) == N
    for k, msg in enumerate(states):
        ref = joint_state(k)
        assert msg.name == JOINTS
        assert msg.header.frame_id == "base"
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (
            ref.header.stamp.sec, ref.header.stamp.nanosec,
        )  # fmt: skip
        assert list(msg.position) == list(ref.position)
        assert list(msg.velocity) == list(ref.velocity)
        assert list(msg.effort) == list(ref.effort)
    assert [list(m.data) for m in seen["/effort_controller/commands"]] == [
        [float(k), 2.0 * k, -1.0] for k in range(N)
    ]
    assert [m.clock.nanosec for m in seen["/clock"]] == [k * 1_000_000 for k in range(N)]
    assert times["/joint_states"] == [T0 + k * 1_000_000 for k in range(N)]
    for series in times.values():
        assert all(a < b for a, b in itertools.pairwise(series))


def test_rosbags_reads_the_mcap_file_without_metadata_yaml(sample: Path) -> None:
    with Reader(sample / "sample_0.mcap") as reader:  # summary + in-file data only
        assert reader.message_count == 3 * N
        assert {c.topic: c.msgcount for c in reader.connections}["/joint_states"] == N


# --------------------------------------------------------------------------------------------
# MCAP records (mcap's own readers)


def test_mcap_header_schemas_channels_and_statistics(sample: Path) -> None:
    with open(sample / "sample_0.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
        f.seek(0)
        kinds = [type(r).__name__ for r in StreamReader(f, validate_crcs=True).records]
    # rosbag2's record order (libmcap): data section, then the summary section.
    assert kinds[:2] == ["Header", "Metadata"] and kinds[-1] == "Footer"
    assert kinds.index("DataEnd") > max(i for i, k in enumerate(kinds) if k == "Message")
    assert kinds[kinds.index("DataEnd") - 1] == "Metadata"  # the final rosbag2 record
    assert "Statistics" in kinds[kinds.index("DataEnd") :]
    assert header.profile == "ros2"
    assert header.library.startswith(f"tde_control {__version__}")
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {
        "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray",
        "rosgraph_msgs/msg/Clock", "diagnostic_msgs/msg/DiagnosticArray",
    }  # fmt: skip
    assert {s.encoding for s in schemas.values()} == {"ros2msg"}
    channels = {c.topic: c for c in summary.channels.values()}
    assert {c.message_encoding for c in channels.values()} == {"cdr"}
    for ch in channels.values():
        assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    qos = yaml.safe_load(channels["/clock"].metadata["offered_qos_profiles"])
    assert qos == [BEST_EFFORT.to_dict()]
    assert channels["/diagnostics"].metadata["offered_qos_profiles"] == "[]"
    stats = summary.statistics
    assert stats.message_count == 3 * N
    assert stats.channel_count == 4 and stats.schema_count == 4
    assert stats.message_start_time == T0
    assert stats.chunk_count >= 1 and len(summary.chunk_indexes) == stats.chunk_count
    assert {c.compression for c in summary.chunk_indexes} == {""}  # rosbag2 default: none
    assert stats.channel_message_counts[channels["/joint_states"].id] == N
    assert len(messages) == 3 * N
    # publish_time: given, or the log time (MCAP's rule when it is unknown).
    cmd_id = channels["/effort_controller/commands"].id
    js_id = channels["/joint_states"].id
    for _schema, ch, msg in messages:
        if ch.id == cmd_id:
            assert msg.publish_time == msg.log_time - 200_000 + 100
        elif ch.id == js_id:
            assert msg.publish_time == msg.log_time


def test_rosbag2_metadata_record_holds_the_final_metadata(sample: Path) -> None:
    with open(sample / "sample_0.mcap", "rb") as f:
        reader = make_reader(f)
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        index = reader.get_summary().metadata_indexes
    assert [i.name for i in index] == ["rosbag2", "rosbag2"]  # at open and at close
    for rec in records:
        assert set(rec.metadata) == {"serialized_metadata", "ROS_DISTRO"}
    first = yaml.safe_load(records[0].metadata["serialized_metadata"])
    assert first["message_count"] == 0 and first["starting_time"] == {
        "nanoseconds_since_epoch": INFINITE_NS
    }
    last = yaml.safe_load(records[-1].metadata["serialized_metadata"])
    on_disk = yaml.safe_load((sample / "metadata.yaml").read_text())
    assert last == on_disk["rosbag2_bagfile_information"]  # no wrapper key inside the file
    assert records[-1].metadata["ROS_DISTRO"] == last["ros_distro"]


def test_schema_is_the_full_concatenated_definition(sample: Path) -> None:
    # JointState -> std_msgs/Header -> builtin_interfaces/Time, each after a delimiter line.
    expected = (
        msg_text("sensor_msgs", "JointState")
        + f"\n{DELIM}\nMSG: std_msgs/Header\n"
        + msg_text("std_msgs", "Header")
        + f"\n{DELIM}\nMSG: builtin_interfaces/Time\n"
        + msg_text("builtin_interfaces", "Time")
    )
    with open(sample / "sample_0.mcap", "rb") as f:
        schemas = {s.name: s for s in make_reader(f).get_summary().schemas.values()}
    assert schemas["sensor_msgs/msg/JointState"].data.decode() == expected
    assert message_definition("sensor_msgs/msg/JointState") == ("ros2msg", expected)


def test_dependencies_are_sorted_and_depth_first_as_in_rosbag2() -> None:
    def headers(type_name: str) -> list[str]:
        text = message_definition(type_name)[1]
        return [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]

    # Written by rosbag2 itself in only_topics.mcap (jazzy branch test resource).
    assert headers("rcl_interfaces/msg/ParameterEvent") == [
        "builtin_interfaces/Time", "rcl_interfaces/Parameter", "rcl_interfaces/ParameterValue",
    ]  # fmt: skip
    # std::set order ("diagnostic_msgs/..." < "std_msgs/..."), each subtree before the next.
    assert headers("diagnostic_msgs/msg/DiagnosticArray") == [
        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue",
        "std_msgs/Header", "builtin_interfaces/Time",
    ]  # fmt: skip
    # Each dependency once, even when reached twice (Header in both).
    assert headers("std_msgs/msg/Float64MultiArray") == [
        "std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension",
    ]  # fmt: skip


def fake_prefix(root: Path, package: str, files: dict[str, str]) -> str:
    """An install prefix holding ``package`` with the given interface files."""
    index = root / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True, exist_ok=True)
    (index / package).write_text("")
    msg_dir = root / "share" / package / "msg"
    msg_dir.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (msg_dir / name).write_text(text)
    return str(root)


@pytest.mark.parametrize("type_name", ["test_msgs/msg/Arrays", "test_msgs/msg/BasicTypes"])
def test_schemas_written_by_rosbag2_are_reproduced_byte_for_byte(
    tmp_path: Path, type_name: str
) -> None:
    fixture = FIXTURES / "cdr_test" / "cdr_test_0.mcap"
    with open(fixture, "rb") as f:
        schemas = {s.name: s for s in make_reader(f).get_summary().schemas.values()}
    ref = schemas[type_name].data.decode()
    # Cut the rosbag2 text into its per-type .msg texts and install them as a fake package.
    root_text, *sections = ref.split(f"\n{DELIM}\nMSG: ")
    files = {type_name.split("/")[-1] + ".msg": root_text}
    for section in sections:
        header, _, body = section.partition("\n")
        files[header.split("/")[-1] + ".msg"] = body
    prefix = fake_prefix(tmp_path, "test_msgs", files)
    assert message_definition(type_name, [prefix]) == (schemas[type_name].encoding, ref)


def test_definitions_resolve_package_context_and_fall_back_to_idl(tmp_path: Path) -> None:
    files = {
        "Outer.msg": "# doc\nInner[] inner\nstring<=5 s\nint32 X=1\n",
        "Inner.msg": "builtin_interfaces/Time t\nfloat64 v\n",
        "OnlyIdl.idl": '#include "builtin_interfaces/msg/Time.idl"\nmodule x {};\n',
    }
    prefixes = [fake_prefix(tmp_path, "fake_msgs", files), *share_prefixes()]
    enc, text = message_definition("fake_msgs/msg/Outer", prefixes)
    assert enc == "ros2msg"
    assert text == (
        "# doc\nInner[] inner\nstring<=5 s\nint32 X=1\n"
        f"\n{DELIM}\nMSG: fake_msgs/Inner\nbuiltin_interfaces/Time t\nfloat64 v\n"
        f"\n{DELIM}\nMSG: builtin_interfaces/Time\n" + msg_text("builtin_interfaces", "Time")
    )
    enc, text = message_definition("fake_msgs/msg/OnlyIdl", prefixes)
    assert enc == "ros2idl"
    assert text.startswith(f"{DELIM}\nIDL: fake_msgs/msg/OnlyIdl\n#include")
    assert f"\n{DELIM}\nIDL: builtin_interfaces/msg/Time\n" in text
    assert type_description_hash("fake_msgs/msg/Outer", prefixes) == ""


# --------------------------------------------------------------------------------------------
# Empty bags, partial files, counters, closing


def test_bag_without_messages_is_valid(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "empty") as bag:
        bag.add_topic(
            "/joint_states", "sensor_msgs/msg/JointState", offered_qos_profiles=[RELIABLE]
        )
    info = yaml.safe_load((tmp_path / "empty" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    # rosbag2 leaves starting_time at nanoseconds::max() when nothing was written.
    assert info["starting_time"] == {"nanoseconds_since_epoch": INFINITE_NS}
    assert info["duration"] == {"nanoseconds": 0} and info["message_count"] == 0
    assert info["custom_data"] is None  # yaml-cpp's "~" for an empty map
    with Reader(tmp_path / "empty") as reader:
        assert reader.message_count == 0
        assert [c.topic for c in reader.connections] == ["/joint_states"]


def test_counters_and_close_twice(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "b")
    bag.add_topic("/a", "std_msgs/msg/Float64MultiArray")
    bag.add_topic("/a", "std_msgs/msg/Float64MultiArray")  # same topic and type: no-op
    bag.add_topic("/b", "std_msgs/msg/Float64MultiArray")  # same type: schema shared
    for k in range(3):
        bag.write("/a", serialize_message(Float64MultiArray(data=[1.0])), 10 + k)
    assert bag.message_counts == {"/a": 3, "/b": 0}
    assert bag.message_count == 3 and bag.topics == ("/a", "/b")
    bag.close()
    text = bag.metadata_path.read_text()
    bag.close()  # idempotent
    assert bag.closed and bag.metadata_path.read_text() == text
    with open(bag.mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.schemas) == 1 and len(summary.channels) == 2


def test_unfinalised_file_is_readable_up_to_its_last_chunk(tmp_path: Path) -> None:
    # A recording killed with SIGKILL: the file is never finished. Every complete chunk is on
    # disk (no user-space buffering) and the data section reads back up to it.
    bag = BagWriter(tmp_path / "killed", chunk_size=4096)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for k in range(200):
        bag.write("/joint_states", serialize_message(joint_state(k)), T0 + k)
    data = bag.mcap_path.read_bytes()  # as a kill would leave it
    count = 0
    with pytest.raises(EndOfFile):  # the reader stops at the truncated end
        for record in StreamReader(io.BytesIO(data), skip_magic=False).records:
            count += type(record).__name__ == "Message"
    assert 150 <= count < 200
    bag.close()


def _messages_on_disk(bag: BagWriter) -> int:
    """Messages of the complete chunks in the file as it is now (what a kill would leave)."""
    count = 0
    with contextlib.suppress(EndOfFile):
        for record in StreamReader(
            io.BytesIO(bag.mcap_path.read_bytes()), skip_magic=False
        ).records:
            count += type(record).__name__ == "Message"
    return count


def test_a_chunk_is_closed_after_max_chunk_interval(tmp_path: Path) -> None:
    """Far below the size limit, a chunk is on disk ``max_chunk_interval_ns`` after its first
    message: at the next write once that is due, or by ``flush_if_due`` on a quiet topic."""
    bag = BagWriter(tmp_path / "b", max_chunk_interval_ns=50_000_000)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    bag.write("/joint_states", serialize_message(joint_state(0)), T0)
    assert not bag.flush_if_due() and _messages_on_disk(bag) == 0  # 768 KiB chunk, not due
    time.sleep(0.06)
    bag.write("/joint_states", serialize_message(joint_state(1)), T0 + 1)  # due: closes it
    assert _messages_on_disk(bag) == 2
    bag.write("/joint_states", serialize_message(joint_state(2)), T0 + 2)
    time.sleep(0.06)
    assert bag.flush_if_due() and _messages_on_disk(bag) == 3  # the quiet-topic timer
    assert not bag.flush_if_due()  # nothing open
    bag.close()
    with Reader(tmp_path / "b") as reader:
        assert reader.message_count == 3


def test_size_only_chunks_keep_messages_in_memory(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "b")  # no max_chunk_interval_ns: what issue 14 reproduced
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for k in range(100):
        bag.write("/joint_states", serialize_message(joint_state(k)), T0 + k)
    time.sleep(0.01)
    assert not bag.flush_if_due() and _messages_on_disk(bag) == 0
    bag.close()


@pytest.mark.parametrize("name", ["max_chunk_interval_ns", "fsync_interval_ns"])
@pytest.mark.parametrize("value", [-1, 0.5, True, "1"])
def test_bad_chunk_interval_or_fsync_interval_is_refused(
    tmp_path: Path, name: str, value: object
) -> None:
    with pytest.raises(ConfigError, match=name):
        BagWriter(tmp_path / "b", **{name: value})
    assert not (tmp_path / "b").exists()


def test_fsync_interval_syncs_closed_chunks(tmp_path: Path, monkeypatch) -> None:
    synced = []
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd))
    bag = BagWriter(tmp_path / "b", max_chunk_interval_ns=1, fsync_interval_ns=1)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for k in range(3):
        bag.write("/joint_states", serialize_message(joint_state(k)), T0 + k)
        time.sleep(0.002)
    assert len(synced) >= 1  # after a chunk, not only at close
    bag.close()


def test_context_manager_closes(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "cm") as bag:
        bag.add_topic("/a", "std_msgs/msg/Float64MultiArray")
    assert bag.closed and bag.metadata_path.is_file()


# --------------------------------------------------------------------------------------------
# Errors


def test_existing_directory_is_refused(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagExistsError, match=r"Bag directory already exists \(.*bag\)"):
        BagWriter(tmp_path / "bag")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagExistsError, match="already exists"):
        BagWriter(tmp_path / "file")
    assert issubclass(BagExistsError, FileExistsError)
    assert issubclass(BagExistsError, TdeControlError)


def test_unwritable_location_is_refused_before_any_message(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")  # works as root too: a file cannot hold a directory
    with pytest.raises(BagNotWritableError, match="Failed to create bag directory"):
        BagWriter(tmp_path / "afile" / "bag")
    with pytest.raises(BagNotWritableError, match="Failed to create bag directory"):
        BagWriter("/proc/tde_control_no_bag_here")
    assert issubclass(BagNotWritableError, PermissionError)


def test_write_errors(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "b")
    bag.add_topic("/a", "std_msgs/msg/Float64MultiArray")
    with pytest.raises(UnknownTopicError, match=r"no topic '/nope' in the bag.*topics: /a"):
        bag.write("/nope", b"", 1)
    with pytest.raises(ConfigError, match=r"log_time_ns 1\.5 must be a non-negative integer"):
        bag.write("/a", b"", 1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="log_time_ns -1 must be"):
        bag.write("/a", b"", -1)
    with pytest.raises(ConfigError, match="publish_time_ns"):
        bag.write("/a", b"", 1, -5)
    with pytest.raises(ConfigError, match="already recorded with type std_msgs/msg/Float64Multi"):
        bag.add_topic("/a", "sensor_msgs/msg/JointState")
    with pytest.raises(ConfigError, match="must look like 'pkg/msg/Type'"):
        bag.add_topic("/c", "JointState")
    with pytest.raises(MessageDefinitionError, match="no definition of nonexistent_msgs/msg/X"):
        bag.add_topic("/c", "nonexistent_msgs/msg/X")
    with pytest.raises(ConfigError, match="custom_data must map str to str"):
        bag.update_custom_data({"k": 1.0})  # type: ignore[dict-item]
    with pytest.raises(ConfigError, match="custom_data must map str to str"):
        bag.set_custom_data({"k": None})  # type: ignore[dict-item]
    bag.update_custom_data({"a": "1"})
    bag.set_custom_data({"b": "2"})
    assert bag.custom_data == {"b": "2"}
    bag.close()
    with pytest.raises(BagClosedError, match="is closed"):
        bag.write("/a", b"", 1)
    with pytest.raises(BagClosedError, match="is closed"):
        bag.add_topic("/d", "std_msgs/msg/Float64MultiArray")
    assert bag.message_counts == {"/a": 0}


def test_qos_profile_validation() -> None:
    with pytest.raises(ConfigError, match="QoS reliability 'sometimes' is not one of"):
        QosProfile(reliability="sometimes")
    with pytest.raises(ConfigError, match="QoS depth -1"):
        QosProfile(depth=-1)
    with pytest.raises(ConfigError, match="QoS deadline_ns"):
        QosProfile(deadline_ns=2**63)


# --------------------------------------------------------------------------------------------
# Small pure helpers


def test_qos_string_is_yaml_cpp_dump_without_trailing_newline() -> None:
    text = serialize_qos_profiles([QosProfile(history="keep_last", depth=10, deadline_ns=0)])
    assert text == (
        "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n"
        "  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 9223372036\n"
        "    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n"
        "    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
    )
    assert serialize_qos_profiles([]) == "[]"


def test_custom_data_values_read_back_as_strings() -> None:
    values = {
        "K": format_custom_data_value([30.0, 30.0, 30.0]),
        "lam": format_custom_data_value(1.9),
        "on": format_custom_data_value(True),
        "n": format_custom_data_value(3),
        "name": format_custom_data_value("backdiff"),
        "unset": format_custom_data_value(None),
    }
    assert values == {
        "K": "[30.0, 30.0, 30.0]", "lam": "1.9", "on": "true", "n": "3", "name": "backdiff",
        "unset": "",
    }  # fmt: skip
    assert yaml.safe_load(dump_metadata_yaml(values)) == values  # quoted where YAML would not


def test_type_hash_from_installed_type_description() -> None:
    assert type_description_hash("rosgraph_msgs/msg/Clock").startswith("RIHS01_")
    assert type_description_hash("not a type") == ""
