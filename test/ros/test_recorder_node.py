"""Integration tests of the ``recorder`` node (tde_control.nodes.recorder), real processes.

The recorder runs as ``python -m tde_control.nodes.recorder``; this process publishes at about
1 kHz from its own rclpy context (and plays a fake ``controller`` node with parameters), then
ends the recorder with SIGINT or SIGTERM. The bag is read back with ``rosbags`` (independent
reader; types from the schemas embedded in the bag): every message published after the
recorder's subscription matched must be in it, in order, with its values.

Isolation: each test has its own ROS_DOMAIN_ID in 150-199 (derived from the pid, distinct per
test), discovery is limited to localhost, every wait has a timeout, and only the processes
started here are ended, by their PID.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tde_control import __version__

pytestmark = pytest.mark.ros

JOINTS = ["joint1", "joint2", "joint3"]
N_MESSAGES = 1200  # 1.2 s at 1 kHz
PERIOD_S = 1e-3
MATCH_TIMEOUT_S = 20.0  # recorder start (interpreter re-exec, imports) + discovery
EXIT_TIMEOUT_S = 20.0
LOOP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)  # the control loop's QoS (DESIGN.md section 4)
_DOMAIN_BASE = 150 + (os.getpid() % 10) * 5  # 5 consecutive ids per run, all in 150-199


def domain_id(test_index: int) -> int:
    assert 0 <= test_index < 5
    return _DOMAIN_BASE + test_index


def ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)  # ament_index for the wheels' share/
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_recorder(domain: int, output: Path, *params: str) -> subprocess.Popen[str]:
    args = ["-p", f"output:={output}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(
        [sys.executable, "-m", "tde_control.nodes.recorder", "--ros-args", *args],
        env=ros_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


@contextmanager
def recorder_process(domain: int, output: Path, *params: str) -> Iterator[subprocess.Popen]:
    proc = start_recorder(domain, output, *params)
    try:
        yield proc
    finally:
        if proc.poll() is None:  # only on failure: end our own process, by its PID
            proc.kill()
        proc.communicate(timeout=10)


@contextmanager
def ros_context(domain: int, monkeypatch: pytest.MonkeyPatch) -> Iterator[Context]:
    """An rclpy context of this test only (no signal handlers: pytest keeps Ctrl-C)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@contextmanager
def spinning(node: Node, ctx: Context) -> Iterator[None]:
    """Spin ``node`` in a background thread (the fake controller's parameter services)."""
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    stop = threading.Event()

    def run() -> None:
        while not stop.is_set() and ctx.ok():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=5)
        executor.shutdown(timeout_sec=1)


def wait_for(condition, timeout_s: float, what: str, proc: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc is not None and proc.poll() is not None:
            out = proc.communicate(timeout=10)[0]
            pytest.fail(f"recorder exited ({proc.returncode}) while waiting for {what}:\n{out}")
        if time.monotonic() > deadline:
            pytest.fail(f"timeout ({timeout_s} s) waiting for {what}")
        time.sleep(0.01)


def joint_state(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = list(JOINTS)
    m.position = [0.001 * k, 0.1, -0.2]
    m.velocity = [0.0, float(k), 0.0]
    m.effort = [1.0, 2.0, 3.0]
    return m


def publish_at_1khz(publishers: list, n: int) -> None:
    """Publish message k on every publisher, at about 1 kHz (deadline-paced)."""
    next_t = time.perf_counter()
    for k in range(n):
        state = joint_state(k)
        for pub in publishers:
            if pub.msg_type is JointState:
                pub.publish(state)
            else:
                pub.publish(Clock(clock=state.header.stamp))
        next_t += PERIOD_S
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)


def stop_recorder(proc: subprocess.Popen, sig: int) -> str:
    proc.send_signal(sig)  # our own child, by its PID
    out = proc.communicate(timeout=EXIT_TIMEOUT_S)[0]
    assert proc.returncode == 0, out
    return out


def read_bag(path: Path) -> tuple[dict, dict[str, list], dict[str, list[int]]]:
    """metadata.yaml, decoded messages and log times per topic (rosbags, embedded schemas)."""
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    msgs: dict[str, list] = {}
    times: dict[str, list[int]] = {}
    with Reader(path) as reader:
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
            times.setdefault(conn.topic, []).append(t)
    return meta, msgs, times


def check_joint_states(msgs: list, times: list[int], n: int, t_first: int, t_last: int) -> None:
    assert len(msgs) == n  # not one lost, none duplicated
    assert all(m.name == JOINTS for m in msgs)
    assert [m.header.stamp.nanosec + 1_000_000_000 * m.header.stamp.sec for m in msgs] == [
        k * 1_000_000 for k in range(n)
    ]
    assert [m.position[0] for m in msgs] == [0.001 * k for k in range(n)]
    assert [m.velocity[1] for m in msgs] == [float(k) for k in range(n)]
    assert all(list(m.effort) == [1.0, 2.0, 3.0] for m in msgs)
    assert all(a <= b for a, b in itertools.pairwise(times))  # receive times, monotonic
    assert t_first <= times[0] and times[-1] <= t_last  # node clock = system time here


# --------------------------------------------------------------------------------------------


def test_sigint_records_every_message_and_the_controller_gains(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    domain = domain_id(0)
    out = tmp_path / "bag_sigint"
    with ros_context(domain, monkeypatch) as ctx, recorder_process(domain, out) as proc:
        controller = Node("controller", context=ctx)
        controller.declare_parameter("controller", "fotsmc_pid")
        controller.declare_parameter("fotsmc_pid.K", [30.0, 30.0, 30.0])
        controller.declare_parameter("fotsmc_pid.lam", 1.9)
        controller.declare_parameter("fotsmc_pid.second_tde", True)
        controller.declare_parameter("fotsmc_pid.phi", 1.0)
        controller.declare_parameter("fotsmc.K", [200.0, 200.0, 200.0])  # another law: not kept
        node = Node("test_publisher", context=ctx)
        pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        with spinning(controller, ctx):
            # The publisher appears after the recorder started: its discovery timer finds it.
            wait_for(lambda: pub.get_subscription_count() >= 1, MATCH_TIMEOUT_S, "match", proc)
            t_first = time.time_ns()
            publish_at_1khz([pub], N_MESSAGES)
            # Changed after the first reading: the refresh before closing must see it.
            controller.set_parameters([Parameter("fotsmc_pid.phi", value=2.0)])
            log = stop_recorder(proc, signal.SIGINT)  # at once: queued messages must be drained
            t_last = time.time_ns()
        node.destroy_node()
        controller.destroy_node()

    meta, msgs, times = read_bag(out)
    check_joint_states(msgs["/joint_states"], times["/joint_states"], N_MESSAGES, t_first, t_last)
    assert meta["version"] == 9 and meta["message_count"] == N_MESSAGES
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert list(topics) == ["/joint_states"]  # nothing else was published
    tm = topics["/joint_states"]["topic_metadata"]
    assert tm["type"] == "sensor_msgs/msg/JointState"
    assert tm["type_description_hash"].startswith("RIHS01_")
    assert [q["reliability"] for q in tm["offered_qos_profiles"]] == ["reliable"]
    assert meta["custom_data"] == {
        "controller": "fotsmc_pid",
        "fotsmc_pid.K": "[30.0, 30.0, 30.0]",
        "fotsmc_pid.lam": "1.9",
        "fotsmc_pid.phi": "2.0",
        "fotsmc_pid.second_tde": "true",
        "tde_control_version": __version__,
    }
    assert "bag closed" in log and "Traceback" not in log


def test_sigterm_finalises_and_follows_best_effort_publishers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    domain = domain_id(1)
    out = tmp_path / "bag_sigterm"
    with ros_context(domain, monkeypatch) as ctx:
        node = Node("test_publisher", context=ctx)
        pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        clock_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        clock_pub = node.create_publisher(Clock, "/clock", clock_qos)
        # Publishers first this time: found by the recorder's first discovery.
        with recorder_process(domain, out, "topics:=['/joint_states', '/clock']") as proc:
            wait_for(
                lambda: pub.get_subscription_count() >= 1 and clock_pub.get_subscription_count(),
                MATCH_TIMEOUT_S, "match", proc,
            )  # fmt: skip
            t_first = time.time_ns()
            publish_at_1khz([pub, clock_pub], N_MESSAGES)
            log = stop_recorder(proc, signal.SIGTERM)
            t_last = time.time_ns()
        node.destroy_node()

    meta, msgs, times = read_bag(out)
    check_joint_states(msgs["/joint_states"], times["/joint_states"], N_MESSAGES, t_first, t_last)
    # Best effort may drop (rarely on localhost), but never reorders or invents messages.
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in msgs["/clock"]]
    assert 0 < len(clocks) <= N_MESSAGES
    assert all(a < b for a, b in itertools.pairwise(clocks))
    assert set(clocks) <= {k * 1_000_000 for k in range(N_MESSAGES)}
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/clock"]["message_count"] == len(clocks)
    clock_qos_rec = topics["/clock"]["topic_metadata"]["offered_qos_profiles"]
    assert [q["reliability"] for q in clock_qos_rec] == ["best_effort"]
    assert meta["custom_data"] == {"controller": "unknown", "tde_control_version": __version__}
    assert "Traceback" not in log


def _config_error(proc: subprocess.Popen) -> list[str]:
    out = proc.communicate(timeout=EXIT_TIMEOUT_S)[0]
    assert proc.returncode == 2, out
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1, out  # one clear line, no traceback
    return lines


def test_existing_output_exits_2_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "exists"
    out.mkdir()
    with recorder_process(domain_id(2), out) as proc:
        (line,) = _config_error(proc)
    assert "configuration error" in line and "already exists" in line and str(out) in line
    assert list(out.iterdir()) == []  # untouched


def test_unwritable_output_exits_2_with_one_line(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("not a directory")  # unwritable even for root
    with recorder_process(domain_id(3), tmp_path / "afile" / "bag") as proc:
        (line,) = _config_error(proc)
    assert "configuration error" in line and "Failed to create bag directory" in line


def test_bad_topics_parameter_exits_2_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "never"
    with recorder_process(domain_id(4), out, "topics:=['~/private']") as proc:
        (line,) = _config_error(proc)
    assert "is not a topic name" in line and "'~/private'" in line
    assert not out.exists()  # parameters are checked before anything is created


def test_a_recorder_started_after_the_plant_is_reported_as_incomplete(tmp_path):
    """The README's by-hand recipe without ``wait_for_subscribers:=2`` (issue 23, item 1): the
    plant starts with the controller alone and the recorder misses the first states. The plant's
    ``plant/status`` (transient local: a late recorder still gets it) carries its first stamp,
    so ``tde analyze`` counts the states missing at the start, in the table and metrics.json."""
    from tde_control.analysis import analyze_bags
    from tde_control.nodes.demo import loop_env, start_node, stop_process

    env = loop_env(207 + (os.getpid() % 2) * 10)  # beside test_trajectories.py's 200-219 ids
    bag = tmp_path / "late"
    plant_log = tmp_path / "plant.log"
    procs = {"controller": start_node("controller", ["state_timeout:=0.0"], env)}
    procs["plant"] = start_node("plant", ["duration:=8.0"], env, plant_log)
    try:
        wait_for(lambda: plant_log.exists() and "PUMA 560 plant" in plant_log.read_text(),
                 60.0, "the plant's start")  # fmt: skip
        time.sleep(1.0)  # the loop runs meanwhile (lock-step, ~1,000 steps/s)
        procs["recorder"] = start_node("recorder", [f"output:={bag}"], env)
        assert procs["plant"].wait(60) == 0
    finally:
        codes = {name: stop_process(p) for name, p in procs.items()}
    assert codes["recorder"] == 0, codes
    result = analyze_bags([bag], figures=False)
    missing = result.runs[0].missing_at_start
    assert missing is not None and 100 < missing < 8000, missing
    assert result.table.startswith(f"**Incomplete recording** (fotsmc_pid: {missing} states "
                                   "missing at the start")  # fmt: skip
