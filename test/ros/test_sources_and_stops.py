"""One source per input, and clean stops (docs/reliability.md, issue 14).

- A second source on ``/joint_states`` is a fault for the controller (``exclusive_inputs``):
  one ERROR line naming both publishers' nodes, the ``on_fault`` command for every state, an
  ERROR diagnostic, and the law resumes by itself when the second source is gone. The same for
  the plant and a second source on ``/effort_controller/commands`` (zero torque in real time,
  as its command timeout does). A publisher that sends nothing (as the ghost a SIGKILLed node
  leaves in the graph for ~20 s) is not a second source.
- No node prints an error or warning line when it is stopped by SIGINT or SIGTERM.
- Nodes started with ``start_node`` stop when the process that started them is SIGKILLed.

The test process plays the peers with their own rclpy contexts (test/ros/peers.py). Isolation:
ROS_DOMAIN_ID in 58-69 (one per test), localhost discovery, bounded waits; only the processes
started here are ended, by PID.
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from peers import Peer, ask, joint_state, summary  # test/ros/peers.py
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.control.trajectory import PaperTrajectory
from tde_control.nodes.demo import loop_env, start_node, stop_process

pytestmark = pytest.mark.ros

_BASE = 58 + (os.getpid() % 2) * 6  # 6 consecutive ids per run, all in 58-69
BAD_LINE = re.compile(r"\[(WARN|ERROR|FATAL)\]|Failed|Traceback|rosout", re.IGNORECASE)


def domain(i: int) -> int:
    assert 0 <= i < 6
    return _BASE + i


def wait_for(log: Path, text: str, timeout: float, peer: Peer | None = None) -> bool:
    """Poll ``log`` (spinning ``peer`` meanwhile) until it contains ``text``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log.read_text():
            return True
        if peer is not None:
            peer.spin_until(lambda: False, 0.05)
        else:
            time.sleep(0.05)
    return text in log.read_text()


def _state(k: int) -> JointState:
    ref = PaperTrajectory().evaluate(k * 1e-3)
    return joint_state(k, ref.q + 0.01, ref.qd, [0.0, 0.0, 0.0])


def test_controller_treats_a_second_state_source_as_a_fault(tmp_path: Path) -> None:
    env = loop_env(domain(0))
    log = tmp_path / "controller.log"
    proc = start_node("controller", ["on_fault:=zero"], env, log)
    plant = Peer(
        domain(0), (JointState, "/joint_states"),
        (Float64MultiArray, "/effort_controller/commands"), name="first_plant",
    )  # fmt: skip
    diagnostics: list[DiagnosticArray] = []
    plant.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    second = None
    try:
        plant.wait_matched(both=True)  # states out, commands in: both matched
        before = [ask(plant, _state(k)) for k in range(5)]
        assert all(any(v != 0.0 for v in cmd) for cmd in before)  # the law answers
        second = Peer(domain(0), (JointState, "/joint_states"),
                      (Float64MultiArray, "/unused"), name="second_plant")  # fmt: skip
        second.wait_matched()
        k = 5
        deadline = time.monotonic() + 10.0
        while "2 publishers on /joint_states" not in log.read_text():
            assert time.monotonic() < deadline, log.read_text()
            second.pub.publish(_state(1000 + k))  # a second stream, interleaved
            ask(plant, _state(k))
            k += 1
        during = []
        for j in range(k, k + 5):
            second.pub.publish(_state(1000 + j))
            during.append(ask(plant, _state(j)))
        assert all(cmd == [0.0, 0.0, 0.0] for cmd in during)  # on_fault=zero, law not stepped
        assert plant.spin_until(
            lambda: any(
                s.level == DiagnosticStatus.ERROR and "second_plant" in s.message
                for d in diagnostics
                for s in d.status
            ),
            5.0,
        ), f"no ERROR diagnostic naming the second publisher: {diagnostics}"
        second.close()
        second = None
        assert wait_for(log, "one source on /joint_states again", 10.0, plant)
        after = [ask(plant, _state(j)) for j in range(k + 5, k + 10)]
        assert all(any(v != 0.0 for v in cmd) for cmd in after)  # resumed by itself
    finally:
        if second is not None:
            second.close()
        stop_process(proc)
        plant.close()
    text = log.read_text()
    errors = [ln for ln in text.splitlines() if "[ERROR]" in ln]
    assert len(errors) == 1, errors  # one line for the whole episode...
    assert "/first_plant" in errors[0] and "/second_plant" in errors[0]  # ...naming both
    assert summary(text)["multiple_sources"] == 1


@pytest.mark.parametrize(
    ("params", "second_sends"),
    [(["exclusive_inputs:=false"], True), ([], False)],
    ids=["exclusive_inputs_off", "silent_second_publisher"],
)
def test_controller_accepts_two_publishers_when_it_may(
    tmp_path: Path, params: list[str], second_sends: bool
) -> None:
    """``exclusive_inputs:=false`` takes both streams; a second publisher that sends nothing
    (the ghost of a killed plant) is no fault at all."""
    env = loop_env(domain(1))
    log = tmp_path / "controller.log"
    proc = start_node("controller", params, env, log)
    plant = Peer(
        domain(1), (JointState, "/joint_states"),
        (Float64MultiArray, "/effort_controller/commands"), name="first_plant",
    )  # fmt: skip
    second = Peer(domain(1), (JointState, "/joint_states"),
                  (Float64MultiArray, "/unused"), name="second_plant")  # fmt: skip
    try:
        plant.wait_matched(both=True)  # states out, commands in: both matched
        second.wait_matched()
        cmds = []
        for k in range(20):
            if second_sends:
                second.pub.publish(_state(1000 + k))
            cmds.append(ask(plant, _state(k)))
            plant.spin_until(lambda: False, 0.05)  # source checks run (every 0.1 s)
    finally:
        second.close()
        stop_process(proc)
        plant.close()
    if not second_sends:
        assert all(any(v != 0.0 for v in cmd) for cmd in cmds)  # every state stepped the law
    assert "publishers on /joint_states" not in log.read_text()
    assert summary(log.read_text())["multiple_sources"] == 0


def test_plant_treats_a_second_commander_as_a_fault(tmp_path: Path) -> None:
    env = loop_env(domain(2))
    log = tmp_path / "plant.log"
    plant = start_node("plant", ["mode:=realtime", "duration:=20.0"], env, log)
    ctrl = Peer(domain(2), (Float64MultiArray, "/effort_controller/commands"),
                (JointState, "/joint_states"), name="first_controller")  # fmt: skip
    cmd = Float64MultiArray(data=[1.0, -37.0, 0.3])
    other = Float64MultiArray(data=[5.0, 5.0, 5.0])
    second = None

    def answer(seconds: float, until=None) -> list[list[float]]:
        """Answer every state with ``cmd`` for ``seconds``, or until ``until`` (a text of the
        log, or a callable) holds; the efforts of those states."""
        end = time.monotonic() + seconds
        n = len(ctrl.received)
        mark = n
        done = until if callable(until) else lambda: until is not None and until in log.read_text()
        while time.monotonic() < end and not done():
            if len(ctrl.received) > n:
                n = len(ctrl.received)
                ctrl.pub.publish(cmd)
                if second is not None:
                    second.pub.publish(other)  # a second commander, interleaved
            ctrl.executor.spin_once(timeout_sec=0.001)
        return [list(m.effort) for m in ctrl.received[mark:]]

    try:
        assert ctrl.spin_until(lambda: ctrl.node.count_publishers("/joint_states") > 0, 30)
        assert ctrl.spin_until(lambda: ctrl.pub.get_subscription_count() > 0, 30)
        ctrl.pub.publish(cmd)  # the handshake
        # (the plant starts when it has matched our subscription, which it may see after we
        # saw its publisher: wait for its first state, then answer 0.3 s of them)
        assert ctrl.spin_until(lambda: len(ctrl.received) > 0, 10), "no state"
        before = answer(0.3)
        second = Peer(domain(2), (Float64MultiArray, "/effort_controller/commands"),
                      (JointState, "/unused"), name="second_controller")  # fmt: skip
        answer(30.0, until=lambda: second.pub.get_subscription_count() > 0)
        answer(10.0, until="2 publishers on /effort_controller/commands")
        during = answer(0.3)
        second.close()
        second = None
        answer(10.0, until="one source on /effort_controller/commands again")
        # resumed by itself: a state shows our command applied again (within 5 s: on a loaded
        # machine the real-time plant misses periods, seen once in a full clean-clone run)
        mark = len(ctrl.received)
        after = answer(5.0, until=lambda: len(ctrl.received) > mark
                       and list(ctrl.received[-1].effort) == list(cmd.data))  # fmt: skip
    finally:
        if second is not None:
            second.close()
        stop_process(plant)
        ctrl.close()
    assert before[-1] == [1.0, -37.0, 0.3]
    assert during[-1] == [0.0, 0.0, 0.0]  # commands ignored: zero torque
    assert after[-1] == [1.0, -37.0, 0.3]  # resumed by itself
    text = log.read_text()
    errors = [ln for ln in text.splitlines() if "[ERROR]" in ln]
    assert (
        len(errors) == 1 and "/first_controller" in errors[0] and "/second_controller" in errors[0]
    )
    assert "[WARN]" not in text  # no command-timeout warning around the episode
    s = summary(text)
    assert s["multiple_sources"] == 1 and s["conflicting_commands"] > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_stop_without_error_or_warning_lines(tmp_path: Path, sig: signal.Signals) -> None:
    """A real-time loop (plant, controller, recorder) runs 3 s; then every node gets ``sig``
    at once. What each prints from then on has no WARN, ERROR or FATAL line and no rcl error
    (the "Failed to publish log message to rosout" of an invalidated context); all exit 0."""
    env = loop_env(domain(3 + (sig == signal.SIGTERM)))
    specs = {
        # The real-time configuration of docs/deployment.md (plain TDE, S(0) = 0, drive limits).
        "plant": [
            "mode:=realtime",
            "duration:=0.0",
            "wait_for_subscribers:=2",
            "effort_limits:=[97.6, 186.4, 89.4]",
        ],
        "controller": ["fotsmc_pid.second_tde:=false", "fotsmc_pid.integral_init:=surface"],
        "recorder": [f"output:={tmp_path / 'bag'}"],
    }
    logs = {name: tmp_path / f"{name}.log" for name in specs}
    procs = {name: start_node(name, params, env, logs[name]) for name, params in specs.items()}
    try:
        assert wait_for(logs["recorder"], "recording", 30.0), logs["recorder"].read_text()
        # The plant steps once its peers match, which on a loaded machine can be seconds after
        # its start line (CI once saw 0 steps in the 3 s after it): wait for the match.
        assert wait_for(logs["plant"], "peers matched", 60.0), logs["plant"].read_text()
        time.sleep(3.0)  # then 3 s of the loop
        offsets = {name: logs[name].stat().st_size for name in specs}
        for proc in procs.values():
            proc.send_signal(sig)
        codes = {name: proc.wait(20) for name, proc in procs.items()}
    finally:
        for proc in procs.values():
            stop_process(proc)
    assert codes == dict.fromkeys(specs, 0), {n: logs[n].read_text()[-2000:] for n in specs}
    for name in specs:
        tail = logs[name].read_bytes()[offsets[name] :].decode()
        bad = [ln for ln in tail.splitlines() if BAD_LINE.search(ln)]
        assert bad == [], f"{name} after {sig.name}: {bad}"
        assert "summary:" in tail or name == "recorder"  # the last line made it out
    assert summary(logs["plant"].read_text())["steps"] > 1000, logs["plant"].read_text()  # it ran


PARENT = """
import sys, time
from pathlib import Path
from tde_control.nodes.demo import loop_env, start_node
env, out = loop_env(int(sys.argv[1])), Path(sys.argv[2])
procs = [start_node("recorder", [f"output:={out / 'bag'}"], env, out / "recorder.log"),
         start_node("controller", [], env, out / "controller.log")]
print(" ".join(str(p.pid) for p in procs), flush=True)
time.sleep(600)
"""


def _running(pid: int) -> bool:
    """Whether ``pid`` is a live process (not gone, not a zombie nobody reaped)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return False
    return fields[0] != "Z"


def test_nodes_end_when_the_process_that_started_them_is_killed(tmp_path: Path) -> None:
    """A process starts a recorder and a controller with ``start_node`` (as ``tde demo`` and the
    tests do) and is SIGKILLed: both nodes get SIGTERM from Linux (PR_SET_PDEATHSIG) and stop
    as on Ctrl-C within seconds, the recorder closing a bag that reads back, instead of running
    on as orphans. A node whose starting process ended before it asked exits 0 at once."""
    import subprocess
    import sys

    from tde_control.bags import bag_info
    from tde_control.nodes.common import PARENT_PID_ENV

    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(domain(5)), str(tmp_path)],
        env=loop_env(domain(5)), stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    pids: list[int] = []
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 2
        assert wait_for(tmp_path / "recorder.log", "recording", 30.0)
        assert wait_for(tmp_path / "controller.log", "active", 30.0)
        parent.kill()
        parent.wait(10)
        deadline = time.monotonic() + 20.0
        while any(_running(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        still = [p for p in pids if _running(p)]
    finally:
        for pid in pids:
            if _running(pid):  # only the nodes this test started
                os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
    assert still == [], f"nodes still running after their parent was killed: {still}"
    recorder_log = (tmp_path / "recorder.log").read_text()
    assert "Traceback" not in recorder_log, recorder_log
    assert (tmp_path / "bag" / "metadata.yaml").exists(), recorder_log  # closed, not cut off
    bag_info(tmp_path / "bag")

    orphan = subprocess.run(
        [sys.executable, "-m", "tde_control.nodes.controller"],
        env={**loop_env(domain(5)), PARENT_PID_ENV: "1"},  # not its parent: already gone
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert orphan.returncode == 0, orphan.stderr
    assert "the process that started it has ended: not starting" in orphan.stderr
