"""Tests of tde_control.bags.reindex (``tde bag reindex``; docs/reliability.md, "Recording").

A kill is simulated by cutting the MCAP file of a bag written by ``BagWriter`` at several byte
offsets and deleting ``metadata.yaml``. Oracles, none of them our code:
- the ``mcap`` package's stream reader says how many messages of each topic lie in complete
  chunks of the cut file (it stops at the first incomplete record);
- ``rosbags`` reads the rebuilt bag (counts, QoS, hashes) and decodes the messages with a type
  store built only from the schemas embedded in it; the values compared are those put into the
  rclpy messages.
"""

from __future__ import annotations

import io
import shutil
import struct
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.bags import BagWriter, NotABagError, QosProfile
from tde_control.bags.reindex import NothingToRecoverError, ReindexError, reindex_bag
from tde_control.cli import main
from tde_control.errors import TdeControlError

T0 = 1_700_000_000_000_000_000
N = 400
JOINTS = ["joint1", "joint2", "joint3"]
QOS = QosProfile(history="unknown", depth=0, reliability="reliable")


def joint_state(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = list(JOINTS)
    m.position = [0.001 * k, -0.5 + 0.002 * k, 1.0]
    m.velocity = [0.1, 0.2, float(k)]
    m.effort = [10.0, -20.0, 0.5 * k]
    return m


def command(k: int) -> Float64MultiArray:
    return Float64MultiArray(data=[float(k), -float(k), 0.25 * k])


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, bytes]:
    """(the file as a SIGKILL leaves it, the finished file) of one recording."""
    path = tmp_path_factory.mktemp("src") / "run"
    bag = BagWriter(path, chunk_size=4096, custom_data={"controller": "fotsmc_pid"})
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", offered_qos_profiles=[QOS])
    bag.add_topic(
        "/effort_controller/commands", "std_msgs/msg/Float64MultiArray",
        offered_qos_profiles=[QOS, QosProfile(reliability="best_effort")],
    )  # fmt: skip
    bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")  # no messages
    for k in range(N):
        bag.write("/joint_states", serialize_message(joint_state(k)), T0 + 2 * k * 1000)
        bag.write(
            "/effort_controller/commands", serialize_message(command(k)), T0 + (2 * k + 1) * 1000
        )
    killed = bag.mcap_path.read_bytes()
    bag.close()
    return killed, bag.mcap_path.read_bytes()


def killed_bag(tmp_path: Path, data: bytes, name: str = "run") -> Path:
    """A bag directory as a killed recorder leaves it: the MCAP bytes, no metadata.yaml."""
    root = tmp_path / name
    root.mkdir()
    (root / f"{name}_0.mcap").write_bytes(data)
    return root


def complete_counts(data: bytes) -> dict[str, int]:
    """Messages per topic in the complete records of ``data`` (the mcap package's reader)."""
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False).records:
            kind = type(record).__name__
            if kind == "Channel":
                topics[record.id] = record.topic
                counts.setdefault(record.topic, 0)
            elif kind == "Message":
                counts[topics[record.channel_id]] += 1
    except (EndOfFile, struct.error):  # cut inside a record: stop there
        pass
    return counts


def read_back(root: Path) -> tuple[dict, dict[str, list], dict[str, list[int]]]:
    """(connections by topic, message_count, start_time), messages and log times by topic."""
    with Reader(root) as reader:
        head = {
            "conns": {c.topic: c for c in reader.connections},
            "count": reader.message_count,
            "start": reader.start_time,
        }
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        msgs: dict[str, list] = {}
        times: dict[str, list[int]] = {}
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
            times.setdefault(conn.topic, []).append(t)
    return head, msgs, times


@pytest.mark.parametrize("fraction", [0.12, 0.37, 0.5, 0.81, 0.999, None])
def test_cut_file_is_rebuilt_with_the_messages_of_its_complete_chunks(
    tmp_path: Path, written: tuple[bytes, bytes], fraction: float | None
) -> None:
    killed, finished = written
    data = killed if fraction is None else finished[: int(len(finished) * fraction)]
    expected = complete_counts(data)
    root = killed_bag(tmp_path, data)
    result = reindex_bag(root)

    assert sorted(p.name for p in root.iterdir()) == [
        "metadata.yaml", "run_0.mcap", "run_0.mcap.orig",
    ]  # fmt: skip
    assert (root / "run_0.mcap.orig").read_bytes() == data  # the original is never lost
    assert result.message_counts == expected
    assert 0 < expected["/joint_states"] <= N

    head, msgs, times = read_back(root)
    conns = head["conns"]
    assert {t: c.msgcount for t, c in conns.items()} == expected
    assert head["count"] == sum(expected.values())
    assert head["start"] == T0
    qos = conns["/effort_controller/commands"].ext.offered_qos_profiles
    assert [q.reliability.name for q in qos] == ["RELIABLE", "BEST_EFFORT"]
    assert conns["/joint_states"].digest.startswith("RIHS01_")
    for k, msg in enumerate(msgs.get("/joint_states", [])):
        ref = joint_state(k)
        assert msg.name == JOINTS
        assert list(msg.position) == list(ref.position)
        assert list(msg.velocity) == list(ref.velocity)
        assert list(msg.effort) == list(ref.effort)
        assert times["/joint_states"][k] == T0 + 2 * k * 1000
    for k, msg in enumerate(msgs.get("/effort_controller/commands", [])):
        assert list(msg.data) == list(command(k).data)

    meta = yaml.safe_load((root / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["message_count"] == sum(expected.values())
    assert meta["custom_data"] == {"controller": "fotsmc_pid"}
    with open(root / "run_0.mcap", "rb") as f:  # a finished file: summary with statistics
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == sum(expected.values())


def test_channel_metadata_is_preserved_exactly(tmp_path: Path, written) -> None:
    killed, finished = written
    root = killed_bag(tmp_path, killed)
    reindex_bag(root / "run_0.mcap")  # the .mcap file names its directory too

    def channels(data: bytes) -> dict[str, dict[str, str]]:
        return {
            r.topic: dict(r.metadata)
            for r in make_reader(io.BytesIO(data)).get_summary().channels.values()
        }

    def schemas(data: bytes) -> set[tuple[str, str, bytes]]:
        summary = make_reader(io.BytesIO(data)).get_summary()
        return {(s.name, s.encoding, s.data) for s in summary.schemas.values()}

    rebuilt = (root / "run_0.mcap").read_bytes()
    assert channels(rebuilt) == channels(finished)
    assert schemas(rebuilt) == schemas(finished)


def test_stale_metadata_is_kept_aside(tmp_path: Path, written) -> None:
    killed, _ = written
    root = killed_bag(tmp_path, killed)
    (root / "metadata.yaml").write_text("stale: true\n")
    reindex_bag(root)
    assert (root / "metadata.yaml.orig").read_text() == "stale: true\n"
    assert yaml.safe_load((root / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_second_reindex_is_refused_and_touches_nothing(tmp_path: Path, written) -> None:
    root = killed_bag(tmp_path, written[0])
    reindex_bag(root)
    before = {p.name: p.read_bytes() for p in root.iterdir()}
    with pytest.raises(ReindexError, match=r"run_0\.mcap\.orig exists already"):
        reindex_bag(root)
    assert {p.name: p.read_bytes() for p in root.iterdir()} == before


def test_nothing_to_recover(tmp_path: Path, written) -> None:
    root = killed_bag(tmp_path, written[1][:40])  # magic and header only
    with pytest.raises(NothingToRecoverError, match="nothing to recover"):
        reindex_bag(root)
    assert sorted(p.name for p in root.iterdir()) == ["run_0.mcap"]


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda d: d / "missing", ReindexError, "no such file or directory"),
        (lambda d: d, ReindexError, r"no \.mcap file"),
        (lambda d: (d / "x.mcap").write_text("hello") and d, NotABagError, "no MCAP magic"),
        (lambda d: (d / "notes.txt").write_text("hello") and d / "notes.txt", ReindexError,
         "not a bag"),
    ],
)  # fmt: skip
def test_not_a_bag(tmp_path: Path, make, error, match) -> None:
    with pytest.raises(error, match=match):
        reindex_bag(make(tmp_path))


def test_several_mcap_files_refused(tmp_path: Path, written) -> None:
    root = killed_bag(tmp_path, written[0])
    shutil.copy(root / "run_0.mcap", root / "run_1.mcap")
    with pytest.raises(ReindexError, match="2 MCAP files"):
        reindex_bag(root)


def test_cli_reindex_and_its_errors(tmp_path: Path, written, capsys) -> None:
    root = killed_bag(tmp_path, written[0])
    assert main(["bag", "reindex", str(root)]) == 0
    out = capsys.readouterr().out
    assert "reindexed" in out and "run_0.mcap.orig" in out
    assert main(["bag", "reindex", str(root)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tde bag reindex: ") and err.count("\n") == 1
    assert main(["bag", "reindex", str(tmp_path / "nope")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert issubclass(ReindexError, TdeControlError) and issubclass(ReindexError, ValueError)
