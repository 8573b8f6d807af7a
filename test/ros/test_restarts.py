"""Restarts and long runs, real processes (docs/reliability.md, "Recording" and "Dead or slow
peers"; issue 7).

- a recorder killed with SIGKILL at three moments leaves a bag that ``tde bag reindex``
  rebuilds with everything published until ``max_chunk_interval`` (+0.1 s) before the kill;
  ``rosbags`` (independent reader, types from the embedded schemas) reads it;
- a lock-step plant survives a controller restart (it re-sends its unanswered state);
- a controller survives a plant restart (timeout, then a new run from the new plant's states);
- a 30 s lock-step and a 10 s real-time soak lose no command and the controller's RSS grows
  by less than 10 MB.

Isolation: ROS_DOMAIN_ID in 40-57 (derived from the pid, one per test), localhost discovery,
bounded waits, and only the processes started here are ended, by their PID.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from peers import Peer, ask, in_process_states, joint_state
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.bags import read_joint_states
from tde_control.bags.reindex import reindex_bag
from tde_control.experiments.sim import simulate
from tde_control.nodes.common import EVENT_QOS
from tde_control.nodes.demo import loop_env, start_node, stop_process

pytestmark = pytest.mark.ros

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
JOINTS = ["joint1", "joint2", "joint3"]
LOOP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)
_BASE = 40 + (os.getpid() % 3) * 6  # 6 consecutive ids per run, all in 40-57


def domain(i: int) -> int:
    assert 0 <= i < 6
    return _BASE + i


def summary(log: str) -> dict[str, int]:
    lines = [ln for ln in log.splitlines() if "summary:" in ln]
    assert lines, log[-3000:]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", lines[-1])}


def wait_until(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timeout ({timeout_s} s) waiting for {what}")
        time.sleep(0.02)


@contextmanager
def ros_context(domain_id: int) -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@contextmanager
def processes() -> Iterator[list[subprocess.Popen]]:
    """Processes started by a test; any still running at the end are stopped, by PID."""
    procs: list[subprocess.Popen] = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                stop_process(p, timeout=5.0)


def numbered_state(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = list(JOINTS)
    m.position = [0.001 * k, 0.1, -0.2]
    m.velocity = [0.0, float(k), 0.0]
    m.effort = [1.0, 2.0, 3.0]
    return m


# --------------------------------------------------------------------------------------------
# SIGKILL of the recorder


MAX_CHUNK_INTERVAL = 0.5  # s, the recorder's default


@pytest.mark.parametrize("kill_after", [1.3, 2.7, 4.4])
def test_sigkilled_recorder_loses_at_most_the_chunk_interval(
    tmp_path: Path, monkeypatch, kill_after: float
) -> None:
    """Plain JointStates at 1 kHz (about 200 bytes: 3,000 of them fill less than one 768 KiB
    chunk), the recorder SIGKILLed ``kill_after`` s into the stream: after ``tde bag reindex``
    the bag holds every message published up to ``kill - max_chunk_interval - 0.1 s``, in
    order, values equal, read with ``rosbags``; nothing that was not published."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = tmp_path / "killed"
    env = loop_env(domain(0))
    sent: list[float] = []  # monotonic time of each publish
    with processes() as procs, ros_context(domain(0)) as ctx:
        node = rclpy.create_node("tde_test_publisher", context=ctx)
        pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        rec = start_node("recorder", [f"output:={out}"], env, tmp_path / "recorder.log")
        procs.append(rec)
        wait_until(lambda: pub.get_subscription_count() > 0, 30.0, "the recorder to subscribe")
        time.sleep(0.5)  # the recorder adds the topic when it sees the publisher
        t0 = next_t = time.monotonic()
        k = 0
        while time.monotonic() - t0 < kill_after:
            pub.publish(numbered_state(k))
            sent.append(time.monotonic())
            k += 1
            next_t += 1e-3
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        killed = time.monotonic()
        os.kill(rec.pid, signal.SIGKILL)  # our own child, by its PID
        rec.wait(10)
        node.destroy_node()
    assert rec.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()  # what a kill leaves

    result = reindex_bag(out)
    assert result.original.is_file()
    with Reader(out) as reader:
        store = get_typestore(Stores.EMPTY)
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        states = [
            store.deserialize_cdr(raw, conn.msgtype)
            for conn, _, raw in reader.messages()
            if conn.topic == "/joint_states"
        ]
    must_have = sum(t <= killed - MAX_CHUNK_INTERVAL - 0.1 for t in sent)
    assert must_have >= 0.5 * kill_after * 1000  # the bound is not empty
    assert must_have <= len(states) <= len(sent), (must_have, len(states), len(sent))
    assert len(states) == result.message_counts["/joint_states"]
    for k, msg in enumerate(states):  # a prefix of what was published, in order, equal
        ref = numbered_state(k)
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == k * 1_000_000
        assert msg.name == JOINTS
        assert list(msg.position) == list(ref.position)
        assert list(msg.velocity) == list(ref.velocity)
        assert list(msg.effort) == list(ref.effort)


# --------------------------------------------------------------------------------------------
# Restarts


class StampWatch:
    """The newest ``/joint_states`` stamp (ns), from a subscription spun in a thread."""

    def __init__(self, ctx: Context) -> None:
        self.last_ns = -1
        self.node = rclpy.create_node("tde_test_watch", context=ctx)
        self.node.create_subscription(JointState, "/joint_states", self._on_state, LOOP_QOS)
        self._executor = SingleThreadedExecutor(context=ctx)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_state(self, msg: JointState) -> None:
        self.last_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._executor.shutdown(timeout_sec=1)
        self.node.destroy_node()


def commands_publisher_count(node) -> int:
    return node.count_publishers("/effort_controller/commands")


def test_lockstep_plant_survives_a_controller_restart(tmp_path: Path) -> None:
    env = loop_env(domain(1))
    ctl_params = ["controller:=fotsmc_pid", "state_timeout:=0.0"]
    with processes() as procs, ros_context(domain(1)) as ctx:
        watch = StampWatch(ctx)
        try:
            ctl = start_node("controller", ctl_params, env, tmp_path / "controller1.log")
            procs.append(ctl)
            wait_until(lambda: commands_publisher_count(watch.node) > 0, 30.0, "controller")
            plant = start_node(
                "plant",
                ["mode:=lockstep", "friction:=stribeck", "duration:=6.0",
                 "resend_timeout:=0.2", "wait_for_subscribers:=2"],
                env, tmp_path / "plant.log",
            )  # fmt: skip
            procs.append(plant)
            wait_until(lambda: watch.last_ns >= 1_000_000_000, 60.0, "1 s of simulated time")
            ctl.send_signal(signal.SIGTERM)  # by its PID
            ctl.wait(15)
            time.sleep(1.0)
            assert plant.poll() is None  # the plant waits for an answer
            stalled_at = watch.last_ns
            assert stalled_at < 6_000_000_000
            ctl2 = start_node("controller", ctl_params, env, tmp_path / "controller2.log")
            procs.append(ctl2)
            plant.wait(120)
        finally:
            watch.close()
    log = (tmp_path / "plant.log").read_text()
    assert plant.returncode == 0, log[-3000:]
    s = summary(log)
    assert s["steps"] == 6000 and s["resends"] >= 1, s
    assert stop_process(ctl2) == 0


def test_controller_survives_a_plant_restart(tmp_path: Path) -> None:
    env = loop_env(domain(2))
    ctl_log = tmp_path / "controller.log"
    plant_params = ["mode:=lockstep", "friction:=stribeck", "wait_for_subscribers:=2"]
    with processes() as procs, ros_context(domain(2)) as ctx:
        watch = StampWatch(ctx)
        try:
            # 1.0 s, not 0.3 s: a lock-step plant may legitimately stall (on a loaded machine
            # the new plant's first steps took > 0.3 s wall), and a timeout within its run
            # would be a second fault, not the restart tested here.
            ctl = start_node(
                "controller", ["controller:=fotsmc_pid", "state_timeout:=1.0"], env, ctl_log
            )
            procs.append(ctl)
            wait_until(lambda: commands_publisher_count(watch.node) > 0, 30.0, "controller")
            plant1 = start_node(
                "plant", [*plant_params, "duration:=60.0"], env,
                tmp_path / "plant1.log",
            )  # fmt: skip
            procs.append(plant1)
            wait_until(lambda: watch.last_ns >= 500_000_000, 60.0, "0.5 s of simulated time")
            os.kill(plant1.pid, signal.SIGKILL)  # the plant dies; by its PID
            plant1.wait(10)
            wait_until(
                lambda: "no valid state" in ctl_log.read_text(errors="replace"), 10.0,
                "the controller to report the state timeout",
            )  # fmt: skip
            plant2 = start_node(
                "plant", [*plant_params, "duration:=2.0"], env, tmp_path / "plant2.log"
            )
            procs.append(plant2)
            plant2.wait(120)
        finally:
            watch.close()
        assert stop_process(ctl) == 0
    log2 = (tmp_path / "plant2.log").read_text()
    assert plant2.returncode == 0, log2[-3000:]
    assert summary(log2)["steps"] == 2000, log2[-3000:] + ctl_log.read_text()[-3000:]
    text = ctl_log.read_text()
    assert "re-initialised" in text and "plant restarted" in text, text[-3000:]
    s = summary(text)
    assert s["time_backwards"] == 0, s  # the new plant's states were answered, not rejected
    assert s["state_timeout"] >= 1  # the kill (and maybe the end of the new plant)


# --------------------------------------------------------------------------------------------
# Long run


@pytest.mark.parametrize(
    ("mode", "duration", "index"), [("lockstep", 30.0, 3), ("realtime", 10.0, 4)]
)
def test_soak_loses_nothing_and_rss_stays_flat(mode: str, duration: float, index: int,
                                               tmp_path: Path) -> None:  # fmt: skip
    """Shortened soaks (the 600 s runs are benchmarks/bench_soak.py): 30 s lock-step, 10 s at
    1 kHz on the wall clock (recommended real-time configuration)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        from bench_soak import soak_run
    finally:
        sys.path.remove(str(BENCHMARKS))
    r = soak_run(mode, duration, domain_id=domain(index), log_dir=tmp_path)
    assert r.returncodes == {"controller": 0, "plant": 0}, r
    assert r.plant["steps"] == round(duration * 1000), r  # every period stepped and answered
    assert r.controller["rejected_messages"] == 0, r
    if mode == "lockstep":
        # commands_sent - commands_received: 0, except that a state re-sent under load (the
        # plant waited resend_timeout) is answered twice, and a surplus answer may arrive after
        # the plant has stopped listening (seen once in a full-suite run).
        assert 0 <= r.lost_commands <= r.plant["resends"], r
    else:
        assert r.lost_commands == 0, r  # every command answering a state was received
        assert r.controller["fault_commands"] <= 1, r  # at most the state timeout after the end
    assert r.rss_start_kb > 0
    assert r.rss_end_kb - r.rss_start_kb < 10 * 1024, r


def test_a_plant_that_finished_its_duration_is_not_a_fault(tmp_path):
    """After the plant reached its ``duration`` it says so (``plant/status``: finished); the
    controller logs "plant finished" once and no state-timeout warning and counts no fault
    (docs/reliability.md). (A plant started again after it is the restart case above.)"""
    env = loop_env(206 + (os.getpid() % 2) * 10)  # beside test_trajectories.py's 200-219 ids
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["state_timeout:=0.2"], env, log)
    try:
        plant = start_node("plant", ["duration:=0.3"], env, tmp_path / "plant.log")
        assert plant.wait(60) == 0
        time.sleep(0.8)  # four state timeouts
    finally:
        assert stop_process(ctrl) == 0
    text = log.read_text()
    assert text.count("plant finished: duration reached: 300 steps (0.3 s simulated)") == 1
    assert "no valid state" not in text
    assert summary(text)["state_timeout"] == 0 and summary(text)["fault_commands"] == 0


def test_a_state_answered_twice_after_a_resend_does_not_shift_the_commands(tmp_path):
    """A slow answer: the lock-step plant re-sends its state, and the controller answers the
    repeated stamp again with the same command (as ours does). The plant takes the first and
    drops the repeat (``duplicate_answers``); the next state is answered by the next command,
    not by the repeat (which would apply every command one state late)."""
    domain_id = 208 + (os.getpid() % 2) * 10  # beside test_trajectories.py's 200-219 ids
    env = loop_env(domain_id)
    peer = Peer(domain_id, (Float64MultiArray, "/effort_controller/commands"),
                (JointState, "/joint_states"), name="slow_controller")  # fmt: skip
    plant = start_node("plant", ["duration:=0.003", "resend_timeout:=0.2"], env,
                       tmp_path / "plant.log")  # fmt: skip
    sent = []

    def answer(value: float) -> None:
        msg = Float64MultiArray()
        msg.data = [value, 0.0, 0.0]
        peer.pub.publish(msg)
        sent.append(value)

    try:
        peer.wait_matched(both=True)
        assert peer.spin_until(lambda: len(peer.received) >= 1, 30)  # state 0
        # too slow: the plant re-sends state 0 after resend_timeout (or the first-state
        # handshake); the same stamp arrives again
        assert peer.spin_until(lambda: len(peer.received) >= 2, 10)
        assert peer.received[1].header.stamp == peer.received[0].header.stamp
        answer(1.0)  # the answer to state 0 ...
        answer(1.0)  # ... and the repeat for the re-sent state 0
        assert peer.spin_until(lambda: any(m.header.stamp.nanosec == 1_000_000
                                           for m in peer.received), 10)  # fmt: skip
        answer(2.0)  # state 1
        assert peer.spin_until(lambda: any(m.header.stamp.nanosec == 2_000_000
                                           for m in peer.received), 10)  # fmt: skip
        answer(3.0)  # state 2
        assert peer.spin_until(lambda: any(m.header.stamp.nanosec == 3_000_000
                                           for m in peer.received), 10)  # fmt: skip
        assert plant.wait(30) == 0
    finally:
        stop_process(plant)
        peer.close()
    states = {m.header.stamp.nanosec: m for m in peer.received}
    # The effort of state k is the torque applied over step k-1: 1, 2, 3 in order (no shift).
    assert [states[k * 1_000_000].effort[0] for k in (1, 2, 3)] == [1.0, 2.0, 3.0]
    s = summary((tmp_path / "plant.log").read_text())
    assert s["duplicate_answers"] == 1 and s["steps"] == 3, s


# --------------------------------------------------------------------------------------------
# A restarted lock-step plant, message by message


class PlantPeer:
    """Plays a lock-step plant to a real controller: its states, its ``plant/status`` (running
    with the first stamp and the mode, finished), and every command it receives."""

    def __init__(self, domain_id: int) -> None:
        commands = (Float64MultiArray, "/effort_controller/commands")
        self.peer = Peer(domain_id, (JointState, "/joint_states"), commands, name="plant")
        self.status_pub = self.peer.node.create_publisher(
            DiagnosticStatus, "/plant/status", EVENT_QOS
        )

    def status(self, message: str, first_stamp_ns: int = 0, mode: str = "lockstep") -> None:
        values = {"detail": message, "first_stamp_ns": str(first_stamp_ns),
                  "period_ns": "1000000", "mode": mode}  # fmt: skip
        self.status_pub.publish(DiagnosticStatus(
            message=message, values=[KeyValue(key=k, value=v) for k, v in values.items()]
        ))  # fmt: skip

    def run(self, states, start: int = 0) -> list[list[float]]:
        """States ``start``, ``start + 1``, ... each answered by exactly one command (a second
        one within 2 ms of the first would fail); returns the commands."""
        out = []
        for k, st in enumerate(states, start):
            n = len(self.peer.received)
            out.append(ask(self.peer, joint_state(k, *st)))
            self.quiet(0.002)
            assert len(self.peer.received) == n + 1, f"state {k} answered more than once"
        return out

    def quiet(self, seconds: float) -> int:
        """Spin ``seconds``; the number of commands received meanwhile."""
        n = len(self.peer.received)
        self.peer.spin_until(lambda: False, seconds)
        return len(self.peer.received) - n

    def close(self) -> None:
        self.peer.close()


@pytest.mark.parametrize(
    "case", ["finished", "finished_realtime", "finished_at_once", "killed", "stalled"]
)
def test_a_restarted_lockstep_plant_gets_a_cold_law_and_no_unsolicited_command(tmp_path, case):
    """What the plant and the controller sent when a restarted lock-step plant diverged
    (issue 29: q ~ 1e120 rad, 2.4e6 N m at t = 0.045 s), replayed message by message by a peer.

    The cause: a plant that finished its run made the controller stale, the next plant's
    ``running`` status cleared "finished", and the controller's watchdog then published its
    fault command before that plant's first state was answered. A lock-step plant takes any
    command as the answer to its current state, so the controller's real answer to state 0 was
    applied to state 1, and every later one a state late: a one-sample delay the TDE loop does
    not survive. Now a lock-step plant (its status says so) is never sent a command that answers
    no state, and a new run starts cold at its first state whether the plant said it finished,
    announced a new run (a killed plant restarted within ``state_timeout``) or stalled.

    - ``finished``: run, finished, > state_timeout, running, 0.15 s of silence, run again: no
      command in the silence (two defences: fails with both the watchdog's
      ``plant_mode != "lockstep"`` test and its ``_zero_sent = True`` after a finished run
      removed), the second run's commands equal the first's bit for bit (a cold law);
    - ``finished_realtime``: the same with a real-time plant, which the watchdog may command:
      nothing is sent after a run that ended on purpose (fails with ``_zero_sent = True``
      removed);
    - ``finished_at_once``: the new run's states at once after the finish, its ``running``
      status after its first state (topics are not ordered with each other; fails with the
      ``plant_finished`` clause of ``_new_run`` removed: time_backwards rejections);
    - ``killed``: no finished, the new run announced at once (fails with the announced-stamp
      clause removed);
    - ``stalled``: a lock-step plant silent for > state_timeout mid-run is sent nothing (the
      same fault command would shift the loop), and its next state is answered once by the law
      that ran on, bit for bit the in-process command (fails with ``_reinit = not lockstep``
      made ``True``: a warm re-initialisation is not the same law).
    """
    domain_id = domain(5)
    env = loop_env(domain_id)
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["state_timeout:=0.2"], env, log)
    plant = PlantPeer(domain_id)

    states, taus = in_process_states(31)
    try:
        plant.peer.wait_matched(both=True)
        plant.status("running")
        first = plant.run(states[:30])
        np.testing.assert_array_equal(first, taus[:30])  # the controller is the in-process law
        if case == "stalled":
            assert plant.quiet(0.5) == 0  # state_timeout passed: nothing sent to a lock-step plant
            # the state it stalled on, at last: answered once, by the law that ran on (a
            # stalled lock-step plant did not move: no re-initialisation)
            np.testing.assert_array_equal(plant.run(states[30:31], start=30), taus[30:31])
        else:
            mode = "realtime" if case == "finished_realtime" else "lockstep"
            if case.startswith("finished"):
                plant.status("finished", mode=mode)
            if case == "finished_at_once":
                second = plant.run(states[:1])
                plant.status("running", 0)
                second += plant.run(states[1:30], start=1)
            else:
                if case != "killed":
                    assert plant.quiet(0.35) == 0
                plant.status("running", 0, mode=mode)
                assert plant.quiet(0.15) == 0, "a command that answers no state"
                second = plant.run(states[:30])
            np.testing.assert_array_equal(second, first)
    finally:
        plant.close()
        code = stop_process(ctrl)
    assert code == 0
    text = log.read_text()
    s = summary(text)
    assert s["rejected_messages"] == 0 and s["fault_commands"] == 0, s
    if case == "stalled":
        assert s["state_timeout"] == 1, s
    else:
        assert "a new run from stamp 0 ns" in text, text[-3000:]


RESTARTS = 20
RUN_S = 0.2


def test_twenty_restarted_lockstep_plants_beside_a_busy_process_each_equal_the_in_process_run(
    tmp_path,
):
    """The restart campaign (issue 29): one controller with its defaults and one recorder;
    20 lock-step plants of 0.2 s each started one after the other while a busy process takes
    a core. Every plant finishes its run (no divergence: before the fix, one in 8 such runs
    diverged), and each run, cut from the one bag where its stamps start again at 0, equals the
    in-process run of the same settings to 1e-9 rad: a cold law from each run's first state."""
    env = loop_env(230 + os.getpid() % 2)
    bag = tmp_path / "bag"
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    with processes() as procs:
        procs.append(hog)
        ctl = start_node("controller", [], env, tmp_path / "controller.log")
        rec = start_node("recorder", [f"output:={bag}"], env, tmp_path / "recorder.log")
        procs += [ctl, rec]
        for i in range(RESTARTS):
            log = tmp_path / f"plant{i}.log"
            plant = start_node(
                "plant", ["friction:=stribeck", f"duration:={RUN_S}", "wait_for_subscribers:=2"],
                env, log,
            )  # fmt: skip
            procs.append(plant)
            assert plant.wait(120) == 0, log.read_text()[-3000:]
            assert summary(log.read_text())["steps"] == round(RUN_S * 1000), i
        assert stop_process(rec) == 0
        assert stop_process(ctl) == 0
    recorded = read_joint_states(bag)
    starts = [0, *(np.flatnonzero(np.diff(recorded.stamp_ns) < 0) + 1)]
    assert len(starts) == RESTARTS
    sim = simulate("fotsmc_pid", "stribeck", RUN_S)
    steps = round(RUN_S * 1000)
    for i, (a, b) in enumerate(zip(starts, [*starts[1:], len(recorded.stamp_ns)], strict=True)):
        stamps, first = np.unique(recorded.stamp_ns[a:b], return_index=True)  # re-sent once
        np.testing.assert_array_equal(stamps, np.arange(steps + 1) * 1_000_000)
        q = recorded.position[a:b][first][:steps]
        assert np.max(np.abs(q - sim.q)) <= 1e-9, f"run {i}: {np.max(np.abs(q - sim.q))} rad"
    text = (tmp_path / "controller.log").read_text()
    assert text.count("a new run from stamp 0 ns") == RESTARTS - 1, text[-3000:]
    assert summary(text)["rejected_messages"] == 0
