"""The recorder on a full disk (docs/reliability.md, "Recording under faults"; issue 7).

- too little free space at start-up: one line, exit status 2, nothing created;
- free space falling below ``min_free_space_mb`` while recording: the recording stops, the bag
  is closed and valid (``rosbags`` reads every message written, in order, none missing), exit
  status 1;
- the disk filling up with the check disabled (a real ``ENOSPC``): the failure is logged, exit
  status 1, and ``tde bag reindex`` rebuilds the bag from its complete chunks once it is copied
  to a disk with room.

The full disk is a small tmpfs mounted for the test (root only: CI and the developers' machines
run as root; elsewhere these two tests skip and say why). The publisher is this process, at
about 1 kHz, with a large JointState (16 joints) so that a few MiB fill in a few seconds.
Isolation: ROS_DOMAIN_ID in 220-228, localhost discovery, bounded waits, only our own
processes ended (by PID), every mount unmounted.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState

from tde_control.bags.reindex import reindex_bag

pytestmark = pytest.mark.ros

_BASE = 220 + (os.getpid() % 3) * 3  # 3 consecutive ids per run, all in 220-228
JOINTS = [f"joint_{i:02d}" for i in range(16)]  # ~0.7 KB a message: ~0.7 MB/s
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RCUTILS_COLORIZED_OUTPUT="0", PYTHONUNBUFFERED="1")  # fmt: skip
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    return env


def _recorder(domain: int, output: Path, *params: str) -> subprocess.Popen[str]:
    args = ["-p", f"output:={output}", "-p", "topics:=['/joint_states']"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(
        [sys.executable, "-m", "tde_control.nodes.recorder", "--ros-args", *args],
        env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip


@contextmanager
def tmpfs(size_kib: int) -> Iterator[Path]:
    """A fresh tmpfs of ``size_kib`` KiB, unmounted afterwards."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a full disk is emulated by mounting a small tmpfs, which needs root")
    where = Path(tempfile.mkdtemp(prefix="tde_full_disk_"))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kib}k", "tmpfs", str(where)],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        where.rmdir()
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)
        where.rmdir()


def _state(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = JOINTS
    m.position = [float(k)] * len(JOINTS)
    m.velocity = [0.0] * len(JOINTS)
    m.effort = [0.0] * len(JOINTS)
    return m


def _publish_until_exit(domain: int, proc: subprocess.Popen[str], limit_s: float) -> int:
    """Publish /joint_states at ~1 kHz from the moment the recorder subscribes until it exits
    (or ``limit_s``); returns how many were published."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("tde_disk_publisher", context=ctx)
        pub = node.create_publisher(JointState, "/joint_states", QOS)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0:
            assert proc.poll() is None, proc.communicate(timeout=10)[0]
            assert time.monotonic() < deadline, "the recorder never subscribed"
            time.sleep(0.01)
        time.sleep(0.2)  # the match is complete on both sides
        k = 0
        end = time.monotonic() + limit_s
        next_t = time.perf_counter()
        while proc.poll() is None and time.monotonic() < end:
            pub.publish(_state(k))
            k += 1
            next_t += 1e-3
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        node.destroy_node()
        return k
    finally:
        rclpy.try_shutdown(context=ctx)


def _positions(bag: Path) -> list[float]:
    """position[0] of every /joint_states message, read with rosbags (embedded schemas)."""
    out = []
    with Reader(bag) as reader:
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, _t, raw in reader.messages():
            out.append(store.deserialize_cdr(raw, conn.msgtype).position[0])
    return out


def test_too_little_free_space_at_startup_exits_2_with_one_line(tmp_path: Path) -> None:
    """More than the disk has (10 TiB): refused before anything is created (no root needed)."""
    out = tmp_path / "bag"
    proc = _recorder(_BASE, out, "min_free_space_mb:=10000000.0")
    text = proc.communicate(timeout=30)[0]
    assert proc.returncode == 2, text
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, text
    assert "configuration error" in lines[0] and "MiB free" in lines[0], text
    assert "below min_free_space_mb 1e+07" in lines[0], text
    assert not out.exists()


def _record_until_the_recorder_exits(domain: int, out: Path, min_free_mb: float):
    """Run the recorder into ``out`` while publishing; returns (exit status, log, published)."""
    proc = _recorder(domain, out, f"min_free_space_mb:={min_free_mb}")
    try:
        published = _publish_until_exit(domain, proc, limit_s=30.0)
        text = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
    return proc.returncode, text, published


def test_low_disk_space_while_recording_stops_and_leaves_a_valid_bag() -> None:
    with tmpfs(6 * 1024) as disk:
        out = disk / "bag"
        status, text, published = _record_until_the_recorder_exits(_BASE + 1, out, 2.0)
        assert status == 1, text
        assert "below min_free_space_mb 2: recording stopped" in text, text
        assert "bag closed" in text and "Traceback" not in text, text
        assert (out / "metadata.yaml").is_file()
        positions = _positions(out)
        # A prefix of what was published, in order, none missing in between.
        assert 500 < len(positions) < published, (len(positions), published)
        assert positions == [float(k) for k in range(len(positions))]
        assert shutil.disk_usage(disk).free >= 1 * 2**20  # the closing had room


def test_disk_full_with_the_check_disabled_exits_1_and_reindex_recovers(tmp_path: Path) -> None:
    with tmpfs(3 * 1024) as disk:
        out = disk / "bag"
        status, text, published = _record_until_the_recorder_exits(_BASE + 2, out, 0.0)
        assert status == 1, text
        assert "No space left on device" in text, text
        assert "Traceback" not in text, text
        copy = tmp_path / "bag"
        shutil.copytree(out, copy)  # to a disk with room, as a user would
    (copy / "metadata.yaml").unlink(missing_ok=True)
    result = reindex_bag(copy)
    assert result.message_count > 0
    positions = _positions(copy)
    assert 0 < len(positions) < published
    assert positions == [float(k) for k in range(len(positions))]
