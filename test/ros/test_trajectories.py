"""Commanded trajectories and the managed controller on a real graph (docs/trajectories.md).

Trajectories come from a plain rclpy publisher in this process; plant, controller and recorder
are separate processes started as ``tde demo`` starts them. Isolation: ROS_DOMAIN_ID in
200-219, localhost discovery, bounded waits, processes ended by PID.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from peers import SETTLE_S, joint_state
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from tde_control.analysis import analyze_bags
from tde_control.analysis.replay import replay
from tde_control.bags import read_joint_states
from tde_control.control.joint_trajectory import make_command
from tde_control.control.trajectory import TRAJECTORY_PARAMETERS
from tde_control.experiments.sim import simulate
from tde_control.nodes.common import EVENT_QOS, LOOP_QOS
from tde_control.nodes.demo import loop_env, start_node, stop_process
from tde_control.nodes.trajectory import TRAJECTORY_QOS, msg_from_command

pytestmark = pytest.mark.ros

_BASE = 200 + (os.getpid() % 2) * 10  # 10 consecutive ids per run, all in 200-219
JOINTS = ["joint1", "joint2", "joint3"]
ROOT = Path(__file__).resolve().parents[2]


class Client:
    """This process's node: trajectories out; statuses, references, commands, diagnostics in."""

    def __init__(self, domain_id: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f"trajectory_client_{os.getpid()}", context=self.context)
        self.pub = self.node.create_publisher(
            JointTrajectory, "/controller/joint_trajectory", TRAJECTORY_QOS
        )
        self.states = self.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        self.statuses: list[DiagnosticStatus] = []
        self.refs: dict[int, JointState] = {}
        self.commands: list[list[float]] = []
        self.diagnostics: list[dict[str, str]] = []
        events = QoSProfile(
            depth=100, reliability=EVENT_QOS.reliability, durability=EVENT_QOS.durability
        )  # every event, not the last only
        self.node.create_subscription(DiagnosticStatus, "/controller/trajectory_status",
                                      self.statuses.append, events)  # fmt: skip
        self.node.create_subscription(
            JointState, "/controller/reference",
            lambda m: self.refs.__setitem__(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                            m), LOOP_QOS,
        )  # fmt: skip
        self.node.create_subscription(
            Float64MultiArray, "/effort_controller/commands",
            lambda m: self.commands.append(list(m.data)), LOOP_QOS,
        )  # fmt: skip
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: self.diagnostics.extend(
                {kv.key: kv.value for kv in s.values} for s in m.status
                if s.name == "tde_control: controller"
            ), 10,
        )  # fmt: skip
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[str, object] = {}

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return cond()

    def events(self) -> list[str]:
        return [s.message for s in self.statuses]

    def send(self, command, stamp_ns: int = 0) -> None:
        self.pub.publish(msg_from_command(command, stamp_ns))

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """A service call. One client per service, kept: ``wait_for_service`` sees only the
        request side matched, and a response sent before the server's reply writer matched
        this client's reader is lost (rclpy cannot tell; seen once on the events executor), so
        a new client first spins SETTLE_S for the other side's matching (as Peer.wait_matched)."""
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(srv_type, name)
            assert client.wait_for_service(timeout_sec=30.0), name
            self.spin_until(lambda: False, SETTLE_S)
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), name
        return future.result()

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request()
        request.transition.id = transition_id
        return self.call(ChangeState, "/controller/change_state", request).success

    def lifecycle_state(self) -> str:
        return self.call(GetState, "/controller/get_state", GetState.Request()).current_state.label

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _cmd(points, names=JOINTS, **kw):
    return make_command(names, points, names, **kw)


A = _cmd([(0.6, [0.25, 0.0, 0.2], [0.1, 0.0, 0.0], []),
          (1.2, [0.0, 0.15, -0.1], [0.0, -0.1, 0.0], []),
          (1.8, [0.1, 0.1, 0.0], [0.0, 0.0, 0.0], [])])  # fmt: skip
B = make_command(["joint3", "joint1"], [(0.5, [0.3, -0.1], [], []), (1.0, [0.2, 0.0], [], [])],
                 JOINTS, allow_partial=True)  # fmt: skip
A_START, B_START = 0.5, 1.5  # s, state time (the plant's states are stamped from 0)


def test_received_trajectories_equal_the_in_process_run_and_replay_bit_for_bit(tmp_path):
    """A future-stamped trajectory received before the run, then a partial one replacing it
    mid-motion: the lock-step run equals ``tde sim`` with the same two files to 1e-9 rad, and
    the bag (which records ~/active_trajectory) replays bit for bit."""
    env = loop_env(_BASE)
    bag = tmp_path / "bag"
    procs = {
        "recorder": start_node("recorder", [f"output:={bag}"], env, tmp_path / "recorder.log"),
        "controller": start_node("controller", ["trajectory:=hold",
                                                "allow_partial_joints_goal:=true"],
                                 env, tmp_path / "controller.log"),
    }  # fmt: skip
    client = Client(_BASE)
    try:
        assert client.spin_until(lambda: client.pub.get_subscription_count() >= 2, 30)  # + rec
        client.send(A, round(A_START * 1e9))
        assert client.spin_until(lambda: "pending" in client.events(), 10), client.events()
        procs["plant"] = start_node(
            "plant", ["duration:=3.0", "friction:=stribeck", "wait_for_subscribers:=2"], env,
            tmp_path / "plant.log",
        )  # fmt: skip
        assert client.spin_until(lambda: max(client.refs, default=0) >= 1.0e9, 60)
        client.send(B, round(B_START * 1e9))  # half a second before it starts
        assert client.spin_until(lambda: procs["plant"].poll() is not None, 90)
        assert procs["plant"].returncode == 0
    finally:
        client.close()
        codes = {name: stop_process(p) for name, p in reversed(procs.items())}
    assert codes["controller"] == 0 and codes["recorder"] == 0, codes
    assert client.events().count("active") == 2, client.events()

    states = read_joint_states(bag).once_per_stamp()
    a = make_command(JOINTS, _points(A), JOINTS, start=A_START)
    b = make_command(["joint3", "joint1"], _points(B), JOINTS, start=B_START, allow_partial=True)
    sim = simulate("fotsmc_pid", "stribeck", 3.0, trajectory="hold", commanded=[a, b])
    assert np.max(np.abs(states.position[:3000] - sim.q)) <= 1e-9
    moved = np.abs(sim.ref_q[2000] - sim.ref_q[1000]).max()
    assert moved > 0.1  # the trajectories moved the reference (not a hold)
    result = replay(bag, trajectory="hold")
    assert result.agree and max(result.max_abs_diff.values()) == 0.0, result.max_abs_diff
    assert result.reference_max_diff == 0.0
    analysis = analyze_bags([bag], out=tmp_path / "analysis", figures=False)  # tde analyze
    assert "fotsmc_pid" in analysis.table


def _points(command):
    return [
        (float(t), command.positions[k].tolist(),
         [] if command.velocities is None else command.velocities[k].tolist(), [])
        for k, t in enumerate(command.times)
    ]  # fmt: skip


BAD = [
    ("no joint names", lambda: _raw([], [(1.0, [0.0] * 3)])),
    ("no points", lambda: _raw(JOINTS, [])),
    ("unknown joints joint9", lambda: _raw(["joint1", "joint2", "joint9"], [(1.0, [0.0] * 3)])),
    ("given twice: joint1", lambda: _raw(["joint1", "joint1", "joint3"], [(1.0, [0.0] * 3)])),
    ("point 0: 2 positions for 3 joint names", lambda: _raw(JOINTS, [(1.0, [0.0] * 2)])),
    ("point 1: time_from_start 1 s is not after", lambda: _raw(JOINTS, [(1.0, [0.0] * 3),
                                                                      (1.0, [0.1] * 3)])),
    ("point 0: NaN or Inf", lambda: _raw(JOINTS, [(1.0, [0.0, math.nan, 0.0])])),
    ("point 0: joint2 position 2 rad outside position_limits [-1, 1]",
     lambda: _raw(JOINTS, [(1.0, [0.0, 2.0, 0.0])])),
    ("point 0: the segment into it moves joint1 at", lambda: _raw(JOINTS, [(0.01, [1.0, 0, 0])])),
    ("before the current state's", lambda: _raw(JOINTS, [(0.001, [0.0] * 3)], stamp_ns=1_000_000)),
]  # fmt: skip


def _raw(names, points, stamp_ns: int = 0) -> JointTrajectory:
    """A JointTrajectory as a client might send it, bad ones included (no validation here)."""
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.joint_names = list(names)
    for t, q in points:
        p = JointTrajectoryPoint()
        p.positions = [float(x) for x in q]
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(round(t * 1e9), 10**9)
        msg.points.append(p)
    return msg


def test_every_bad_trajectory_is_rejected_counted_and_changes_nothing(tmp_path):
    """Each row of the bad-input table: one ERROR line with its reason, counted in
    /diagnostics, the recorded reference unchanged (the first measured position held)."""
    env = loop_env(_BASE + 1)
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["trajectory:=hold", "state_timeout:=0.0",
                                     "position_limits:=[-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]"],
                      env, log)  # fmt: skip
    client = Client(_BASE + 1)
    q0 = [0.1, 0.05, 0.1]
    k = 0

    def step() -> JointState:
        nonlocal k
        n = len(client.refs)
        client.states.publish(joint_state(k, q0, [0.0] * 3, [0.0] * 3))
        k += 1
        assert client.spin_until(lambda: len(client.refs) > n, 10), "no reference"
        return client.refs[max(client.refs)]

    try:
        assert client.spin_until(lambda: client.states.get_subscription_count() > 0, 30)
        assert client.spin_until(lambda: client.pub.get_subscription_count() > 0, 30)
        for _ in range(10):
            step()
        for i, (reason, make) in enumerate(BAD):
            client.pub.publish(make())
            assert client.spin_until(lambda i=i: client.events().count("rejected") > i, 10), reason
            assert reason in client.statuses[-1].values[1].value, client.statuses[-1].values
            ref = step()
            np.testing.assert_array_equal(ref.position, q0)  # still the hold
            assert not any(ref.velocity)
        assert client.spin_until(
            lambda: client.diagnostics and client.diagnostics[-1].get("rejected_trajectories")
            == str(len(BAD)), 5,
        )  # fmt: skip
        assert client.diagnostics[-1]["trajectory_state"] == "none"
    finally:
        client.close()
        stop_process(ctrl)
    text = log.read_text()
    assert len(re.findall(r"ERROR.*trajectory rejected: ", text)) == len(BAD)
    assert f"rejected_trajectories={len(BAD)}" in text


def test_tolerances_and_send_trajectory_exit_statuses(tmp_path):
    """``tde send-trajectory`` against a running real-time loop: a reachable goal exits 0; a
    trajectory replaced mid-motion by a second send exits 3 ("replaced"), the second 0; a
    path tolerance the arm cannot keep (0.5 rad in 0.05 s: 0.48 rad of error in process under
    the drive limits; the goal tolerance 0.01 rad: the real-time loop ends 0.003 rad off here)
    exits 3, the controller holding the measured position from the next state on, with one
    ERROR line. (A goal missed within goal_time: test/test_joint_trajectory.py.)"""
    env = loop_env(_BASE + 2)
    files = {}
    for name, body in {
        "reach": "points:\n  - {time_from_start: 1.0, positions: [0.15, 0.05, 0.1], "
        "velocities: [0, 0, 0]}\n",
        "fast": "points:\n  - {time_from_start: 0.05, positions: [0.6, 0.05, 0.1]}\n",
        "slow": "points:\n  - {time_from_start: 15.0, positions: [0.4, 0.05, 0.1], "
        "velocities: [0, 0, 0]}\n",
        "back": "points:\n  - {time_from_start: 1.0, positions: [0.2, 0.05, 0.1], "
        "velocities: [0, 0, 0]}\n",
    }.items():
        files[name] = tmp_path / f"{name}.yaml"
        files[name].write_text("joint_names: [joint1, joint2, joint3]\n" + body)
    log = tmp_path / "controller.log"
    procs = {"controller": start_node("controller", [
        "trajectory:=hold", "constraints.joint1.trajectory:=0.05",
        # real time: the recommended configuration (test_loop.py, docs/investigations.md)
        "fotsmc_pid.second_tde:=false", "fotsmc_pid.integral_init:=surface",
        "constraints.joint1.goal:=0.01", "constraints.goal_time:=1.0",
    ], env, log)}  # fmt: skip
    plant_params = [
        "duration:=30.0",
        "friction:=stribeck",
        "mode:=realtime",
        "effort_limits:=[97.6, 186.4, 89.4]",
    ]
    procs["plant"] = start_node("plant", plant_params, env, tmp_path / "plant.log")
    outcomes = {}

    def send(name: str) -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-m", "tde_control.cli", "send-trajectory", str(files[name]),
             "--timeout", "20"], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True,
        )  # fmt: skip

    try:
        for name in ("reach", "slow", "fast"):
            first = send(name)
            head = ""
            if name == "slow":  # replaced mid-motion by a second send
                # Once the motion is under way (not after a fixed sleep: under load the first
                # client's start-up alone took seconds); 15 s long, so that the second client
                # has started long before it would end (it is replaced: it costs no time).
                for line in iter(first.stdout.readline, ""):
                    head += line
                    if line.startswith("active"):
                        break
                time.sleep(0.5)  # into the motion
                second = send("back")
                outcomes["back"] = (second.wait(60), second.stdout.read())
            outcomes[name] = (first.wait(60), head + first.stdout.read())
    finally:
        for p in reversed(procs.values()):
            stop_process(p)
    assert outcomes["reach"][0] == 0, outcomes["reach"][1]
    assert "goal_reached" in outcomes["reach"][1]
    assert outcomes["slow"][0] == 3 and "replaced" in outcomes["slow"][1], outcomes["slow"]
    assert outcomes["back"][0] == 0, outcomes["back"][1]
    assert outcomes["fast"][0] == 3, outcomes["fast"][1]
    assert "path_violated" in outcomes["fast"][1]
    text = log.read_text()
    assert len(re.findall(r"ERROR.*path tolerance violated: joint1", text)) == 1


def test_lifecycle_transitions_and_commands_only_while_active(tmp_path):
    """autostart:=false: unconfigured until configured, commands only while active, a zero as
    the last command on deactivation, activation again, cleanup; runtime_changes:=false
    refuses a change while active and accepts it while inactive."""
    env = loop_env(_BASE + 3)
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["autostart:=false", "runtime_changes:=false",
                                     "state_timeout:=0.0"], env, log)  # fmt: skip
    client = Client(_BASE + 3)
    k = 0

    def send_states(n: int) -> None:
        nonlocal k
        for _ in range(n):
            client.states.publish(joint_state(k, [0.1, 0.05, 0.1], [0.0] * 3, [0.0] * 3))
            k += 1
            client.spin_until(lambda: False, 0.01)

    try:
        assert client.spin_until(lambda: client.node.count_subscribers("/joint_states") == 0
                                 and client.lifecycle_state() == "unconfigured", 30)  # fmt: skip
        send_states(5)
        assert client.commands == []  # unconfigured: nothing
        assert client.transition(Transition.TRANSITION_CONFIGURE)
        assert client.lifecycle_state() == "inactive"
        send_states(5)
        assert client.commands == []  # inactive: nothing
        assert client.transition(Transition.TRANSITION_ACTIVATE)
        assert client.spin_until(lambda: client.states.get_subscription_count() > 0, 10)
        send_states(20)
        assert client.spin_until(lambda: len(client.commands) >= 15, 10)
        params = AsyncParameterClient(client.node, "controller")
        assert params.wait_for_services(timeout_sec=10.0)
        future = params.set_parameters([Parameter("fotsmc_pid.lam", value=1.5)])
        assert client.spin_until(future.done, 10)
        refused = future.result().results[0]
        assert not refused.successful and "runtime_changes is false" in refused.reason
        assert client.transition(Transition.TRANSITION_DEACTIVATE)
        assert client.spin_until(lambda: client.commands[-1] == [0.0, 0.0, 0.0], 5)
        n = len(client.commands)
        send_states(10)
        assert len(client.commands) == n  # inactive: no more commands
        future = params.set_parameters([Parameter("fotsmc_pid.lam", value=1.5)])
        assert client.spin_until(future.done, 10) and future.result().results[0].successful
        assert client.transition(Transition.TRANSITION_ACTIVATE)
        assert client.spin_until(lambda: client.states.get_subscription_count() > 0, 10)
        send_states(10)
        assert client.spin_until(lambda: len(client.commands) > n + 5, 10)
        assert client.transition(Transition.TRANSITION_DEACTIVATE)
        assert client.transition(Transition.TRANSITION_CLEANUP)
        assert client.lifecycle_state() == "unconfigured"
    finally:
        client.close()
        stop_process(ctrl)
    text = log.read_text()
    assert text.count("active: commanding from the next state") == 2


CONFIG = Path(__file__).resolve().parents[2] / "config"


def every_read_only_parameter() -> dict:
    """A valid, non-default value for every read-only parameter of the 3-joint controller."""
    joints = ["joint1", "joint2", "joint3"]
    params = {
        "joints": joints, "period": 0.001, "trajectory": "hold", "executor": "single",
        "autostart": True, "runtime_changes": False, "effort_limits": [97.6, 186.4, 89.4],
        "on_fault": "zero", "fault_hold_time": 0.2, "state_timeout": 0.0,
        "max_joint_speed": 10.0, "exclusive_inputs": False, "switch_history": 10.0,
        "allow_partial_joints_goal": True, "position_limits": [-3.0, 3.0] * 3,
        "trajectory_file": str(CONFIG / "trajectories" / "pick.yaml"),
        "constraints.goal_time": 1.0, "cpu_affinity": [0], "realtime_priority": 0,
        "constraints.stopped_velocity_tolerance": 0.05, "action_monitor_rate": 10.0,
        "state_publish_rate": 25.0, "cancel_stop_time": 0.3, "action_result_timeout": 5.0,
    }  # fmt: skip
    for traj, keys in TRAJECTORY_PARAMETERS.items():
        for key, default in keys.items():
            params[f"{traj}.{key}"] = [0.1, 0.05, 0.1] if default is None else [default + 0.1] * 3
    for j in joints:
        params[f"constraints.{j}.trajectory"] = 0.5
        params[f"constraints.{j}.goal"] = 0.1
    return params


def test_runtime_changes_false_starts_with_autostart_and_every_read_only_parameter_set(
    tmp_path,
):
    """``runtime_changes:=false`` with autostart (the default): the node starts active (it
    used to exit 2: the process's ``cpu_affinity`` was declared after autostart had activated
    the node, and its own guard refused the declaration), with every read-only parameter
    given in a params file (the test fails if the node has a read-only parameter the file
    does not set); it answers states and refuses a change while active."""
    values = every_read_only_parameter()
    params_file = tmp_path / "controller.yaml"
    params_file.write_text(yaml.safe_dump({"controller": {"ros__parameters": values}}))
    env = loop_env(_BASE + 6)
    log = tmp_path / "controller.log"
    ctrl = subprocess.Popen(
        [sys.executable, "-m", "tde_control.nodes.controller", "--ros-args",
         "--params-file", str(params_file)],
        env=env, stdout=log.open("wb"), stderr=subprocess.STDOUT,
    )  # fmt: skip
    client = Client(_BASE + 6)
    try:
        assert client.spin_until(lambda: client.node.count_subscribers("/joint_states") > 0
                                 or ctrl.poll() is not None, 30), log.read_text()  # fmt: skip
        assert ctrl.poll() is None, log.read_text()
        assert client.lifecycle_state() == "active"
        params = AsyncParameterClient(client.node, "controller")
        assert params.wait_for_services(timeout_sec=10.0)
        names = params.list_parameters()
        assert client.spin_until(names.done, 10)
        described = params.describe_parameters(names.result().result.names)
        assert client.spin_until(described.done, 10)
        read_only = {d.name for d in described.result().descriptors if d.read_only}
        read_only.discard("start_type_description_service")  # rclpy's own
        assert read_only <= set(values), sorted(read_only - set(values))
        got = params.get_parameters(sorted(values))
        assert client.spin_until(got.done, 10)
        for name, value in zip(sorted(values), got.result().values, strict=True):
            got_value = parameter_value_to_python(value)
            if not isinstance(got_value, str | bool | int | float):
                got_value = list(got_value)  # arrays
            assert got_value == values[name], name  # the file's values took effect
        for k in range(5):
            client.states.publish(joint_state(k, [0.1, 0.05, 0.1], [0.0] * 3, [0.0] * 3))
        assert client.spin_until(lambda: len(client.commands) >= 5, 10)
        future = params.set_parameters([Parameter("fotsmc_pid.lam", value=1.5)])
        assert client.spin_until(future.done, 10)
        refused = future.result().results[0]
        assert not refused.successful and "runtime_changes is false" in refused.reason
    finally:
        client.close()
        code = stop_process(ctrl)
    assert code == 0, log.read_text()


def test_no_command_after_deactivation_even_when_the_state_timeout_passes(tmp_path):
    """``state_timeout:=0.2``, deactivated while states are fresh: the deactivation's zero is
    the last command, although the state timeout passes three times after it (fails with the
    watchdog's ``not self.active`` test removed: it would time out and send its fault
    command; the lifecycle test above runs with ``state_timeout:=0``, where that survived)."""
    env = loop_env(_BASE + 7)
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["state_timeout:=0.2"], env, log)
    client = Client(_BASE + 7)
    try:
        assert client.spin_until(lambda: client.states.get_subscription_count() > 0, 30)
        client.spin_until(lambda: False, 0.3)  # the other side's matching
        for k in range(5):
            client.states.publish(joint_state(k, [0.1, 0.05, 0.1], [0.0] * 3, [0.0] * 3))
        assert client.spin_until(lambda: len(client.commands) >= 5, 10)
        assert client.transition(Transition.TRANSITION_DEACTIVATE)  # before the timeout
        assert client.spin_until(lambda: client.commands[-1] == [0.0, 0.0, 0.0], 5)
        n = len(client.commands)
        client.spin_until(lambda: False, 0.6)  # three state timeouts
        assert len(client.commands) == n, client.commands[n:]
    finally:
        client.close()
        stop_process(ctrl)


def test_a_bad_parameter_without_autostart_fails_configure_and_stays_unconfigured(tmp_path):
    env = loop_env(_BASE + 4)
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["autostart:=false", "fotsmc_pid.K1:=[1.0, 2.0]"], env, log)
    client = Client(_BASE + 4)
    try:
        assert client.spin_until(lambda: client.lifecycle_state() == "unconfigured", 30)
        assert not client.transition(Transition.TRANSITION_CONFIGURE)
        assert client.lifecycle_state() == "unconfigured"
        assert ctrl.poll() is None  # still running, waiting for a good configuration
    finally:
        client.close()
        stop_process(ctrl)
    lines = [ln for ln in log.read_text().splitlines() if "configure failed" in ln]
    assert len(lines) == 1 and "K1" in lines[0], lines


def test_trajectory_files_are_checked_by_tde_sim_and_demo_alike(tmp_path):
    """``tde demo --trajectory-file`` (the controller's trajectory_file) equals ``tde sim
    --trajectory-file``: the same run to 1e-9 rad."""
    path = tmp_path / "t.yaml"
    path.write_text(
        "joint_names: [joint1, joint2, joint3]\nstart_time: 0.3\npoints:\n"
        "  - {time_from_start: 0.5, positions: [0.2, 0.0, 0.0]}\n"
        "  - {time_from_start: 1.0, positions: [0.1, 0.1, 0.1], velocities: [0, 0, 0]}\n"
    )
    run = subprocess.run(
        [sys.executable, "-m", "tde_control.cli", "sim", "--trajectory-file", str(path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 2 and "every point gives the same fields" in run.stderr
    path.write_text(path.read_text().replace(", velocities: [0, 0, 0]", ""))
    env = loop_env(_BASE + 5)
    out = tmp_path / "demo"
    demo = subprocess.run(
        [sys.executable, "-m", "tde_control.cli", "demo", "--trajectory-file", str(path),
         "--duration", "1.5", "--output", str(out)],
        env=env, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert demo.returncode == 0, demo.stdout + demo.stderr
    from tde_control.control.joint_trajectory import read_trajectory_file

    sim = simulate("fotsmc_pid", "stribeck", 1.5, trajectory="hold",
                   commanded=read_trajectory_file(path, JOINTS))  # fmt: skip
    states = read_joint_states(out).once_per_stamp()
    assert np.max(np.abs(states.position[:1500] - sim.q)) <= 1e-9
    assert np.abs(sim.ref_q[800] - sim.ref_q[0]).max() > 0.05


def _event(event: str, received: int, **extra: str) -> DiagnosticStatus:
    from diagnostic_msgs.msg import KeyValue

    values = {"event": event, "trajectories_received": str(received), **extra}
    return DiagnosticStatus(values=[KeyValue(key=k, value=v) for k, v in values.items()])


@pytest.mark.parametrize(
    ("events", "outcome"),
    [
        # every event seen: ours (4) is replaced by the next (5)
        ([("pending", 4), ("active", 4), ("pending", 5), ("active", 5)], "replaced"),
        # our `pending` missed (keep-last-1 events): `active` is the first count after baseline 3
        ([("active", 4), ("pending", 5), ("active", 5), ("goal_reached", 5)], "replaced"),
        # the other's `pending` missed too: its goal_reached is not ours
        ([("active", 4), ("goal_reached", 5)], "replaced"),
        ([("active", 4), ("goal_reached", 4)], "goal_reached"),
        ([("rejected", 4)], "rejected"),
        ([("goal_reached", 3), ("pending", 4), ("path_violated", 4)], "path_violated"),  # 3: old
    ],
)
def test_send_trajectory_follows_its_own_trajectory_when_events_are_missed(events, outcome):
    """``tde send-trajectory`` takes the first trajectory count after the one it saw before
    sending as its own, on whatever event carries it, and any later count as "replaced": under
    load a keep-last-1 event (its own ``pending``, published one state before ``active``) can be
    missed, and the client then took the next trajectory for its own and reported its goal
    (exit 0 instead of 3; seen under a CPU hog)."""
    from tde_control.nodes.send_trajectory import _follow

    class Idle:
        def spin_once(self, timeout_sec: float) -> None:
            pass

    statuses = [
        _event(e, n, start_stamp_ns="0", end_stamp_ns="1") if e == "active" else _event(e, n)
        for e, n in events
    ]
    result = _follow(Idle(), statuses, [0], 3, 1.0, 0.5, lambda line: None)
    assert result.outcome == outcome, result
