"""Fault behaviour of the real nodes (docs/reliability.md): bad states, missing peers, limits.

The test process plays the peer with its own rclpy context: a fake plant that sends crafted
JointStates to the controller, or a fake controller answering the plant. Each test has its own
ROS_DOMAIN_ID in 20-39, localhost discovery, bounded waits; only processes started here are
ended, by PID.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from peers import JOINTS, Peer, ask, in_process_states, joint_state, summary
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.nodes.demo import loop_env, start_node, stop_process

pytestmark = pytest.mark.ros

_BASE = 20 + (os.getpid() % 2) * 10


def domain(i: int) -> int:
    assert 0 <= i < 10
    return _BASE + i


@pytest.fixture
def controller(tmp_path, request):
    """Start the controller with the test's parameters; yields (peer, log path)."""
    index, params = request.param
    env = loop_env(domain(index))
    log = tmp_path / "controller.log"
    proc = start_node("controller", params, env, log)
    peer = Peer(domain(index), (JointState, "/joint_states"),
                (Float64MultiArray, "/effort_controller/commands"))  # fmt: skip
    try:
        peer.wait_matched(both=True)  # the controller's states in, its commands out
        yield peer, log, proc
    finally:
        stop_process(proc)
        peer.close()


@pytest.mark.parametrize(
    "controller", [(0, ["state_timeout:=0.0", "fault_hold_time:=10.0"])], indirect=True
)
def test_invalid_states_rejected_valid_ones_answered_law_not_corrupted(controller):
    peer, log, proc = controller
    states, taus = in_process_states(10)
    for k in range(4):
        np.testing.assert_allclose(ask(peer, joint_state(k, *states[k])), taus[k], atol=1e-9)
    q, qd, eff = states[4]
    bad = [
        joint_state(4, [math.nan, q[1], q[2]], qd, eff),  # non-finite
        joint_state(4, q[:2], qd, eff, JOINTS),  # wrong length
        joint_state(4, q, [], eff),  # missing velocity
        joint_state(4, q, qd, eff, ["joint1", "joint2", "elbow"]),  # unknown name
        joint_state(4, q, qd, eff, ["joint1", "joint1", "joint3"]),  # duplicated name
        joint_state(4, q[:2], qd[:2], eff[:2], ["joint1", "joint2"]),  # missing name
        joint_state(2, q, qd, eff),  # time going backwards
        joint_state(4, q + np.array([0.5, 0.0, 0.0]), qd, eff),  # 0.5 rad in 1 ms
        serialize_message(joint_state(4, q, qd, eff))[:-9],  # truncated bytes: not a JointState
        b"\x00\x01\x00\x00\xff\xff\xff\x7f",  # a frame_id longer than the message
    ]
    for msg in bad:  # each answered by the policy: the last valid command is held
        np.testing.assert_allclose(ask(peer, msg), taus[3], atol=1e-9)
    order = [2, 0, 1]  # a valid state with permuted names maps by name
    permuted = joint_state(4, q[order], qd[order], eff[order], [JOINTS[i] for i in order])
    np.testing.assert_allclose(ask(peer, permuted), taus[4], atol=1e-9)
    for k in range(5, 10):  # the law was not corrupted by the rejected states
        np.testing.assert_allclose(ask(peer, joint_state(k, *states[k])), taus[k], atol=1e-9)
    stop_process(proc)
    s = summary(log.read_text())
    assert (s["nonfinite"], s["lengths"], s["names"]) == (1, 2, 3)
    assert (s["time_backwards"], s["position_jump"], s["malformed"]) == (1, 1, 2)
    assert s["rejected_messages"] == 10 and s["fault_commands"] == 10


@pytest.mark.parametrize(
    "controller",
    [(1, ["state_timeout:=0.0", "on_fault:=hold", "fault_hold_time:=0.3"])],
    indirect=True,
)
def test_on_fault_holds_for_a_bounded_time_then_zero(controller):
    peer, _, _ = controller
    states, taus = in_process_states(1)
    ask(peer, joint_state(0, *states[0]))
    _, qd, eff = states[0]
    t0 = time.monotonic()
    held, zero = [], []
    while time.monotonic() - t0 < 0.8:
        cmd = ask(peer, joint_state(1, [math.inf, 0.0, 0.0], qd, eff))
        (held if any(cmd) else zero).append(time.monotonic() - t0)
        if any(cmd):
            np.testing.assert_allclose(cmd, taus[0], atol=1e-9)
    assert held and zero
    assert max(held) < 0.35 and min(zero) > 0.25  # the switch happens at fault_hold_time


@pytest.mark.parametrize(
    "controller",
    [(2, ["state_timeout:=0.5", "fault_hold_time:=0.05"])],
    indirect=True,
)
def test_state_timeout_stops_commanding_and_resumes_without_jump(controller):
    """(A timeout of 0.5 s, not 0.1: a test process stalled for 0.1 s between two states on a
    loaded machine made the controller time out mid-sequence once, in a clean-clone run.)"""
    peer, log, proc = controller
    states, _ = in_process_states(300)
    for k in range(200):
        last = ask(peer, joint_state(k, *states[k]))
    n = len(peer.received)
    peer.spin_until(lambda: False, 1.5)  # silence: the controller times out
    during = [list(m.data) for m in peer.received[n:]]
    assert during, "the controller did not report the timeout with a command"
    assert during[-1] == [0.0, 0.0, 0.0]  # hold, then zero
    assert all(d == during[-1] for d in during[-3:])
    assert len(during) < 50  # it stops commanding once zero was sent
    resumed = ask(peer, joint_state(200, *states[200]))
    # Re-initialised from the new state (warm TDE, seeded memories): no jump.
    assert np.abs(np.array(resumed) - np.array(last)).max() < 0.05 * np.abs(last).max() + 1.0
    stop_process(proc)
    assert summary(log.read_text())["state_timeout"] == 1


@pytest.mark.parametrize(
    "controller", [(8, ["state_timeout:=0.0", "fault_hold_time:=0.0"])], indirect=True
)
def test_a_persistent_position_jump_latches_the_fault(controller):
    """States that stay far from the last accepted one (the arm moved faster than
    max_joint_speed, or its encoders were re-zeroed) are all rejected: the fault latches and
    the policy (here zero at once) is applied until the controller is restarted."""
    peer, log, proc = controller
    states, _ = in_process_states(60)
    for k in range(50):
        ask(peer, joint_state(k, *states[k]))
    offset = np.array([1.0, 0.0, 0.0])  # 1 rad in 1 ms: 1000 rad/s
    answers = [ask(peer, joint_state(k, np.asarray(states[k][0]) + offset, *states[k][1:]))
               for k in range(50, 60)]  # fmt: skip
    stop_process(proc)
    assert all(a == [0.0, 0.0, 0.0] for a in answers), answers
    assert summary(log.read_text())["position_jump"] == 10


@pytest.mark.parametrize("controller", [(7, ["state_timeout:=0.1"])], indirect=True)
def test_arm_moved_during_a_timeout_is_not_a_position_jump(controller):
    """After a state timeout continuity is not assumed: the arm may have fallen meanwhile (or
    a stalled plant resumes with a stamp close to its last one), so the first state may be far
    from the last one. It is accepted and the law re-initialised from it; the jump check is
    armed again for the states after it."""
    peer, log, proc = controller
    states, _ = in_process_states(120)
    for k in range(100):
        ask(peer, joint_state(k, *states[k]))
    peer.spin_until(lambda: False, 0.4)  # silence: the controller times out
    q, qd, effort = states[100]
    moved = np.asarray(q) + np.array([0.0, 0.6, -0.4])  # 0.6 rad in 1 ms of stamps
    resumed = ask(peer, joint_state(100, moved, qd, effort))
    assert all(math.isfinite(v) for v in resumed)
    assert resumed != [0.0, 0.0, 0.0]  # a law command, not the fault policy
    jumped = np.asarray(moved) + 0.5  # 0.5 rad in 1 ms again, now outside a timeout
    ask(peer, joint_state(101, jumped, qd, effort))  # answered by the policy
    stop_process(proc)
    s = summary(log.read_text())
    assert s["state_timeout"] == 1
    assert s["position_jump"] == 1  # the second one only
    assert "re-initialised from the current state" in log.read_text()


@pytest.mark.parametrize(
    "controller", [(3, ["state_timeout:=0.0", "effort_limits:=[5.0, 6.0, 7.0]"])], indirect=True
)
def test_effort_limits_saturate_commands(controller):
    peer, log, proc = controller
    states, _ = in_process_states(20)
    for k in range(20):
        cmd = np.array(ask(peer, joint_state(k, *states[k])))
        assert np.all(np.abs(cmd) <= np.array([5.0, 6.0, 7.0]))
    stop_process(proc)
    assert summary(log.read_text())["saturated_commands"] > 0


@pytest.mark.parametrize(
    "controller",
    [(4, ["state_timeout:=0.0", "on_fault:=zero", "fotsmc_pid.K1:=[1e308, 1e308, 1e308]"])],
    indirect=True,
)
def test_non_finite_command_is_never_published(controller):
    peer, log, proc = controller
    states, _ = in_process_states(5)
    for k in range(5):
        cmd = ask(peer, joint_state(k, *states[k]))
        assert all(math.isfinite(v) for v in cmd)
    stop_process(proc)
    assert summary(log.read_text())["nonfinite_command"] >= 1


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root (CI and here: root)")
@pytest.mark.parametrize(
    "controller", [(9, ["state_timeout:=0.0", "cpu_affinity:=[1]", "realtime_priority:=5"])],
    indirect=True,
)  # fmt: skip
def test_cpu_affinity_and_realtime_priority_apply_to_every_thread(controller):
    peer, log, proc = controller
    states, taus = in_process_states(2)
    np.testing.assert_allclose(ask(peer, joint_state(0, *states[0])), taus[0], atol=1e-9)
    threads = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task")]
    assert len(threads) > 1  # the middleware's threads too
    for tid in threads:
        assert os.sched_getaffinity(tid) == {1}
        assert os.sched_getscheduler(tid) == os.SCHED_FIFO
        assert os.sched_getparam(tid).sched_priority == 5
    # Logged when applied, at start; a thread made later (the kernels' background compile,
    # the executor's) inherits both, which the loop above checked.
    logged = re.search(r"SCHED_FIFO priority 5 \((\d+) threads\)", log.read_text())
    assert logged is not None and 1 < int(logged.group(1)) <= len(threads), log.read_text()


def test_realtime_plant_applies_zero_torque_without_commands(tmp_path):
    env = loop_env(domain(5))
    log = tmp_path / "plant.log"
    plant = start_node("plant", ["mode:=realtime", "command_timeout:=0.05", "duration:=3.0"],
                       env, log)  # fmt: skip
    peer = Peer(domain(5), (Float64MultiArray, "/effort_controller/commands"),
                (JointState, "/joint_states"))  # fmt: skip
    try:
        assert peer.spin_until(lambda: peer.node.count_publishers("/joint_states") > 0, 30)
        assert peer.spin_until(lambda: peer.pub.get_subscription_count() > 0, 30)
        cmd = Float64MultiArray(data=[1.0, -37.0, 0.3])

        def answer(seconds):
            end = time.monotonic() + seconds
            n = len(peer.received)
            while time.monotonic() < end:
                if len(peer.received) > n:
                    n = len(peer.received)
                    peer.pub.publish(cmd)
                peer.executor.spin_once(timeout_sec=0.001)

        peer.pub.publish(cmd)  # answer the handshake
        answer(0.2)
        peer.pub.publish(Float64MultiArray(data=[1.0, 2.0]))  # wrong size: never applied
        peer.pub.publish(Float64MultiArray(data=[math.nan, 0.0, 0.0]))  # non-finite
        peer.pub.publish(b"\x00\x01\x00\x00\x05")  # bytes that are no Float64MultiArray
        answer(0.2)
        mark = len(peer.received)
        peer.spin_until(lambda: False, 0.4)  # stop answering
        silent = [list(m.effort) for m in peer.received[mark:]]
        answer(0.3)
        resumed = [list(m.effort) for m in peer.received[-20:]]
    finally:
        stop_process(plant)
        peer.close()
    assert silent[-1] == [0.0, 0.0, 0.0]  # zero torque once command_timeout passed
    assert resumed[-1] == [1.0, -37.0, 0.3]  # commands applied again
    assert "applying zero torque" in log.read_text()
    assert summary(log.read_text())["rejected_commands"] == 3
    assert "not a Float64MultiArray's CDR" in log.read_text()
    assert all(e in ([1.0, -37.0, 0.3], [0.0, 0.0, 0.0]) for e in silent + resumed)


UR5E = "package://tde_control/models/ur5e.xml"


def refused(args: list[str]) -> subprocess.CompletedProcess:
    """Run a node that must refuse its parameters at start-up: it exits within 20 s (a node
    that accepted them would spin on: failed here at once, with what it printed, not through
    a long timeout)."""
    proc = subprocess.Popen(args, env=loop_env(domain(6)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        out, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"the node accepted its parameters and ran on:\n{err[-2000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


@pytest.mark.parametrize(
    ("node", "param", "match"),
    [
        ("controller", "on_fault:=panic", "on_fault = 'panic': allowed values are hold, zero"),
        ("controller", "effort_limits:=[1.0, -1.0, 1.0]", "effort_limits"),
        ("controller", "state_timeout:=-1.0", "state_timeout"),
        ("controller", "max_joint_speed:=0.0", "max_joint_speed"),
        ("controller", "switch_history:=0.0", "switch_history"),
        ("controller", "executor:=multi", "executor = 'multi': allowed values are single"),
        ("controller", "trajectory:=spline", "trajectory = 'spline'"),
        ("plant", "mode:=fast", "mode = 'fast': allowed values are lockstep, realtime"),
        ("plant", "friction:=coulomb", "friction = 'coulomb': unknown; valid: none, stribeck"),
        ("plant", "friction:=stribeck|friction_b0:=-1.0", "friction.b0"),
        ("controller", "fotsmc_pid.K:=[1.0,", "invalid ROS arguments"),  # malformed override
        ("plant", "disturbance:=wind", "disturbance = 'wind'"),
        ("plant", "effort_limits:=[1.0, 2.0]", "effort_limits"),
        ("plant", "initial_position:=[0.0, 0.0]", "initial_position"),
        ("plant", "model:=/nonexistent/arm.xml", "no such file"),
        ("plant", "model:=arm.stl", "expected an MJCF (.xml) or URDF (.urdf) file"),
        ("plant", "joints:=[a, b]", "the built-in PUMA 560 has 3 joints"),
        ("plant", "integrator:=leapfrog", "integrator = 'leapfrog'"),
        ("plant", f"model:={UR5E}|joints:=[elbow_joint, nope]", "'nope' is not a joint of"),
        ("plant", f"model:={UR5E}|joints:=[elbow_joint, elbow_joint]", "duplicated name(s)"),
        ("plant", f"model:={UR5E}|effort_limits:=[1.0, 2.0]", "6 numbers >= 0 (one per joint)"),
        ("plant", f"model:={UR5E}|payload:=2.5", "takes its payload in the file"),
        ("controller", "fotsmc_pid.alpha:=[0.0, 1.0, 1.0]", "fotsmc_pid.alpha"),
        ("controller", "joints:=[a, a]", "joints = ['a', 'a']: allowed values are one or more"),
        ("controller", "joints:=[a, b]", "trajectory = 'paper': the paper's reference has 3"),
        ("controller", "joints:=[a, b]|trajectory:=hold", "K (2 values, one per joint)"),
        ("controller", "trajectory:=sinusoid|sinusoid.omega:=[1.0]", "sinusoid.omega"),
        ("plant", "duration:=-1.0", "duration"),
        ("plant", "payload:=-1.0", "payload"),
        ("plant", "friction_scale:=-1.0", "friction_scale"),
        ("plant", "friction:=none|friction_scale:=2.0", "stribeck only"),
        ("plant", "noise_sd:=[0.1]", "noise_sd"),
        ("plant", "noise_sd:=[-0.1, 0.0]", "noise_sd"),
        # the sensor model (issue 32)
        ("plant", "sensor:=encoder_1e4", "did you mean 'encoder_1e-4'?"),
        ("plant", "encoder_resolution:=[1.0e-4, 1.0e-4]", "one number or one per joint (3)"),
        ("plant", "encoder_resolution:=-1.0e-4", "encoder_resolution = -0.0001: must be > 0"),
        ("plant", "velocity_source:=differenced", "did you mean 'difference'?"),
        ("plant", "velocity_source:=filtered|velocity_cutoff_hz:=600.0", "below the Nyquist"),
        ("plant", "velocity_cutoff_hz:=30.0", "only with velocity_source filtered"),
        ("plant", "sensor_delay_steps:=-1", "sensor_delay_steps = -1: must be an integer >= 0"),
        ("controller", "exclusive_inputs:=maybe", "exclusive_inputs"),
        ("recorder", "max_chunk_interval:=-1.0", "max_chunk_interval"),
        ("plant", "wait_for_subscribers:=0", "wait_for_subscribers"),
        ("plant", "period:=0.5", "period"),
        ("recorder", "min_free_space_mb:=-1.0", "min_free_space_mb"),
        ("recorder", "topics:=['/a', '~/b']", "topics: '~/b' is not a topic name"),
        ("recorder", "topics:=['/a', '1b']", "topics: '1b' is not a valid topic name"),
        ("recorder", "controller_node:=''", "controller_node"),
        ("plant", "cpu_affinity:=[4096]", "cpu_affinity = [4096]: allowed values are CPUs of"),
        ("controller", "realtime_priority:=100", "realtime_priority = 100: allowed values"),
        ("recorder", "realtime_priority:=-1", "realtime_priority = -1"),
        # A parameter no node declares is refused with the closest name (issue 23, item 2).
        (
            "controller",
            "fotsmc_pid.lamda:=1.5",
            "'fotsmc_pid.lamda' (-p fotsmc_pid.lamda:=1.5) "
            "is not a parameter of controller; did you mean 'fotsmc_pid.lam'?",
        ),
        ("plant", "duraton:=1.0", "did you mean 'duration'?"),
        ("recorder", "outptu:=/tmp/x", "did you mean 'output'?"),
        ("controller", "controller:plant_only:=1.0", "'plant_only' (-p controller:plant_only"),
        (
            "controller",
            "autostart:=false|constraints.joint1.trajectory:=0.1|constraints.joint9.goal:=0.1",
            "'constraints.joint9.goal'",
        ),
    ],
)
def test_bad_startup_parameters_exit_2_with_one_line(node, param, match):
    """Table-driven: every bad value is one line naming the parameter, and exit status 2."""
    module = {"controller": "tde_control.nodes.controller", "plant": "sim_plant.nodes.plant",
              "recorder": "tde_control.nodes.recorder"}  # fmt: skip
    args = [a for p in param.split("|") for a in ("-p", p)]
    proc = refused([sys.executable, "-m", module[node], "--ros-args", *args])
    lines = [ln for ln in proc.stderr.splitlines() if "configuration error" in ln]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and match in lines[0], proc.stderr


def test_a_misspelled_entry_of_a_params_file_is_refused_and_others_nodes_ignored(tmp_path):
    """``--params-file`` entries count too; a section for another node is not this node's."""
    path = tmp_path / "params.yaml"
    path.write_text(
        "/**/controller:\n  ros__parameters:\n    fotsmc_pid:\n      Kp: [1.0, 1.0, 1.0]\n"
        "      kd: [1.0, 1.0, 1.0]\nplant:\n  ros__parameters:\n    not_ours: 1\n"
    )
    proc = refused([sys.executable, "-m", "tde_control.nodes.controller", "--ros-args",
                    "--params-file", str(path), "-p", "autostart:=false"])  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert f"'fotsmc_pid.kd' (--params-file {path}) is not a parameter of controller; did you " \
           "mean 'fotsmc_pid.Kd'?" in proc.stderr  # fmt: skip


def test_the_nodes_log_throttle_costs_a_lookup_not_rclpys_caller_inspection():
    """rclpy's ``throttle_duration_sec`` costs ~1.4 ms a call even when it logs nothing (it
    inspects its caller): a 1 kHz stream of bad states or commands would pay that on every
    message. The nodes decide with :class:`LogThrottle` first (one line a second per kind:
    the fault tests above count those lines)."""
    from tde_control.nodes.common import LogThrottle

    throttle = LogThrottle(1.0)
    assert throttle("a") and not throttle("a") and throttle("b")
    t0 = time.perf_counter()
    for _ in range(100_000):
        throttle("a")
    assert (time.perf_counter() - t0) / 100_000 < 5e-6  # a dictionary lookup, not 1.4 ms
