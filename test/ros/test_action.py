"""The controller's FollowJointTrajectory action on a real graph (docs/moveit.md).

The test process is the action client and the plant (``action_peer.GoalClient``): it sends
each state itself and waits for its reference, so every event is placed at a known state and
every run is deterministic; the recorded references are compared with the sampler's
(``ReferenceSchedule``, unit-tested) to 1e-9. One test closes the loop with the real-time plant.
Isolation: ROS_DOMAIN_ID in 120-149, localhost discovery, bounded waits, processes ended by PID.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from action_peer import H_NS, GoalClient, GoalStatus, JointTolerance, Result, goal_of, stamp_ns
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from peers import JOINTS, SETTLE_S

from tde_control.control.joint_trajectory import (
    ReferenceSchedule,
    make_command,
    plan,
    stop_command,
)
from tde_control.control.trajectory import HoldTrajectory
from tde_control.nodes.demo import loop_env, start_node, stop_process

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # test/: child_signals
from child_signals import interruptible

pytestmark = pytest.mark.ros

_BASE = 120 + (os.getpid() % 2) * 15  # 15 consecutive ids per run, all in 120-149
ROOT = Path(__file__).resolve().parents[2]
Q0 = [0.1, 0.2, 0.3]
H = H_NS / 1e9


def domain(i: int) -> int:
    assert 0 <= i < 15
    return _BASE + i


def _cmd(points, names=JOINTS):
    return make_command(names, points, JOINTS, allow_partial=True)


def _controller(tmp_path: Path, i: int, *params: str) -> tuple:
    log = tmp_path / f"controller{i}.log"
    proc = start_node("controller", ["trajectory:=hold", "state_timeout:=0.0", *params],
                      loop_env(domain(i)), log)  # fmt: skip
    client = GoalClient(domain(i))
    client.wait_ready()
    return proc, client, log


def _refs(client: GoalClient, since_k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps (s), positions and velocities of the references from state ``since_k`` on."""
    stamps = sorted(s for s in client.refs if s >= since_k * H_NS)
    return (
        np.array(stamps) / 1e9,
        np.array([client.refs[s].position for s in stamps]),
        np.array([client.refs[s].velocity for s in stamps]),
    )


def _assert_sampler(client: GoalClient, schedule: ReferenceSchedule, since_k: int = 0) -> None:
    t, q, qd = _refs(client, since_k)
    want = [schedule.evaluate(x) for x in t]
    np.testing.assert_allclose(q, [w.q for w in want], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, [w.qd for w in want], rtol=0, atol=1e-9)


def test_goals_follow_preempt_and_cancel_as_the_sampler(tmp_path):
    """A future-stamped goal is followed as the sampler plans it; a second goal preempts it
    (the first's result, aborted INVALID_GOAL, arrives before another state is sent) and
    blends in C2; a cancel gives CANCELED before the next state, then the stop profile and a
    constant hold; feedback and ~/controller_state report what the references and the states
    were; the recorded references equal the sampler's to 1e-9 throughout."""
    proc, client, log = _controller(tmp_path, 0, "action_monitor_rate:=50.0")
    try:
        # on the wire: the feedback topic's type hash is upstream Jazzy's (DESIGN.md section 7)
        infos = client.node.get_publishers_info_by_topic(
            "/controller/follow_joint_trajectory/_action/feedback"
        )
        assert [str(i.topic_type_hash) for i in infos] == [
            "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71"
        ]
        schedule = ReferenceSchedule(HoldTrajectory(np.array(Q0)), keep=True)
        a = _cmd([(0.3, [0.3, 0.1, 0.35], [], []), (0.6, [0.4, 0.0, 0.3], [], [])])
        a_start = 0.05
        ha = client.send(goal_of(a, round(a_start * 1e9)))  # before the first state
        assert ha.accepted
        client.step(Q0, [0, 0, 0])
        client.follow(199)  # to state 200: A is running
        schedule.replace(schedule.planned(a, JOINTS, a_start))
        b = _cmd([(0.4, [0.0, 0.3, 0.2], [0, 0, 0], [0, 0, 0])])
        hb = client.send(goal_of(b))  # starts at the next state, 200
        assert hb.accepted
        k_b = client.k
        status, result = client.result(ha)  # no state sent meanwhile: within one state
        assert client.k == k_b
        assert status == GoalStatus.STATUS_ABORTED
        assert (result.error_code, result.error_string) == (
            Result.INVALID_GOAL, "preempted by a new goal")  # fmt: skip
        b_plan = schedule.planned(b, JOINTS, k_b * H)
        before = schedule.evaluate(k_b * H)
        for got, want in zip(b_plan.evaluate(0.0), before, strict=True):  # C2 at the blend
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        assert np.abs(before.qd).max() > 0.1  # (a blend from a moving reference)
        schedule.replace(b_plan)
        client.follow(200)  # B half way
        k_c = client.k
        answer = client.cancel(hb)
        assert answer.return_code == 0 and len(answer.goals_canceling) == 1
        status, result = client.result(hb)
        assert client.k == k_c and status == GoalStatus.STATUS_CANCELED, status
        stop = stop_command(schedule.evaluate(k_c * H), JOINTS, 0.2)
        schedule.replace(plan(stop, JOINTS, k_c * H, schedule.evaluate(k_c * H)))
        client.follow(400)  # the stop (200 states) and a hold
        _assert_sampler(client, schedule)
        _, q, qd = _refs(client, k_c + 201)  # (at k_c + 200 itself: the polynomial, 1e-12)
        assert np.all(q == q[0]) and np.all(qd == 0.0)  # held, at rest
    finally:
        client.close()
        assert stop_process(proc) == 0
    # feedback: one per message of a running goal, from states answered, desired - actual
    assert len(client.feedback) >= 5
    for fb in client.feedback:
        s = stamp_ns(fb.header.stamp)
        assert s in client.refs and list(fb.joint_names) == JOINTS
        np.testing.assert_array_equal(fb.desired.positions, client.refs[s].position)
        np.testing.assert_allclose(np.array(fb.desired.positions) - fb.actual.positions,
                                   fb.error.positions, atol=1e-12)  # fmt: skip
    gaps = np.diff(client.feedback_wall)
    assert 0.014 <= float(np.median(gaps)) <= 0.03, np.median(gaps)  # 50 Hz
    states = client.controller_states
    assert len(states) >= 10
    for msg in states:
        s = stamp_ns(msg.header.stamp)
        ref = client.refs[s]
        np.testing.assert_array_equal(msg.reference.positions, ref.position)
        np.testing.assert_array_equal(msg.reference.velocities, ref.velocity)
        np.testing.assert_array_equal(msg.output.effort, ref.effort)  # the command of s
        np.testing.assert_allclose(np.array(msg.reference.positions) - msg.feedback.positions,
                                   msg.error.positions, atol=1e-12)  # fmt: skip
        assert msg.speed_scaling_factor == 1.0 and list(msg.joint_names) == JOINTS
    text = log.read_text()
    assert "ERROR" not in text and "WARN" not in text, text


def test_tolerance_outcomes_and_success_only_with_every_joint_in(tmp_path):
    """PATH_TOLERANCE_VIOLATED (the measured position held from the next state),
    GOAL_TOLERANCE_VIOLATED at the first state past the end plus goal_time_tolerance, and
    SUCCESSFUL only at the first state where the slow joint too is within its tolerance."""
    # (offsets of 0.05 rad in a state: not a position_jump with max_joint_speed 1000 rad/s)
    proc, client, log = _controller(tmp_path, 1, "constraints.goal_time:=5.0",
                                    "max_joint_speed:=1000.0")  # fmt: skip
    try:
        client.step(Q0, [0, 0, 0])
        client.follow(9)
        tight = [JointTolerance(name="joint1", position=0.01)]
        move = _cmd([(0.2, [0.2, 0.2, 0.3], [], [])])
        h = client.send(goal_of(move, path_tolerance=tight))
        client.follow(20)
        k = client.k
        client.follow(1, offset=[0.05, 0, 0])  # 0.05 rad off on joint1: violated at k
        measured = client.q.copy()
        status, result = client.result(h)
        assert status == GoalStatus.STATUS_ABORTED
        assert result.error_code == Result.PATH_TOLERANCE_VIOLATED
        assert re.search(
            r"joint1 position is 0\.0[45]\d* rad from its reference \(path "
            rf"tolerance 0\.01 rad\) at state time {k * H:.6f} s",
            result.error_string,
        )
        client.follow(20)
        _, q, qd = _refs(client, k + 1)
        np.testing.assert_array_equal(q, np.repeat(measured[None, :], len(q), axis=0))
        assert np.all(qd == 0)

        # goal missed: joint2 stays 0.01 off, goal tolerance 0.001, 0.05 s to get there
        start_k = client.k
        move = _cmd([(0.1, [0.25, 0.25, 0.3], [], [])])
        h = client.send(goal_of(move, goal_tolerance=[JointTolerance(name="joint2",
                                                                     position=0.001)],
                                goal_time_tolerance=0.05))  # fmt: skip
        end_k = start_k + 100
        while not h.result_future.done() and client.k < end_k + 100:
            client.follow(1, offset=[0, 0.01, 0])
        status, result = client.result(h)
        assert result.error_code == Result.GOAL_TOLERANCE_VIOLATED, result
        # decided at the first state with t > end + 0.05 s
        assert (
            f"after the last point, at state time {(end_k + 51) * H:.6f} s" in result.error_string
        )
        assert "joint2 position is 0.01 rad from its goal" in result.error_string, result

        # success only with every joint in: joint3 lags 0.02 rad, then arrives
        start_k = client.k
        move = _cmd([(0.1, [0.3, 0.2, 0.3], [], [])])
        h = client.send(goal_of(move, goal_tolerance=[JointTolerance(name=j, position=0.005)
                                                      for j in JOINTS]))  # fmt: skip
        client.follow(150, offset=[0, 0, 0.02])  # 50 states past the end: not there
        assert not h.result_future.done()
        client.step(np.array(client.refs[(client.k - 1) * H_NS].position), [0, 0, 0])
        status, result = client.result(h)
        assert status == GoalStatus.STATUS_SUCCEEDED and result.error_code == Result.SUCCESSFUL
        assert f"at state time {(client.k - 1) * H:.6f} s" in result.error_string
    finally:
        client.close()
        assert stop_process(proc) == 0
    text = log.read_text()
    assert len(re.findall(r"ERROR.*path tolerance violated", text)) == 1
    assert len(re.findall(r"WARN.*goal not reached", text)) == 1


def _bad_goals():
    from control_msgs.action import FollowJointTrajectory

    def raw(names, points, stamp=0):
        goal = FollowJointTrajectory.Goal()
        from trajectory_msgs.msg import JointTrajectoryPoint

        goal.trajectory.joint_names = list(names)
        goal.trajectory.header.stamp.sec, goal.trajectory.header.stamp.nanosec = divmod(
            stamp, 10**9
        )
        for t, q in points:
            p = JointTrajectoryPoint()
            p.positions = [float(x) for x in q]
            p.time_from_start.sec, p.time_from_start.nanosec = divmod(round(t * 1e9), 10**9)
            goal.trajectory.points.append(p)
        return goal

    ok = [(0.5, [0.1, 0.2, 0.3])]
    multi = raw(JOINTS, ok)
    multi.multi_dof_trajectory.joint_names = ["base"]
    component = raw(JOINTS, ok)
    from control_msgs.msg import JointComponentTolerance

    component.component_goal_tolerance = [JointComponentTolerance(joint_name="joint1")]
    unknown_tol = raw(JOINTS, ok)
    unknown_tol.goal_tolerance = [JointTolerance(name="joint9", position=0.1)]
    return [
        ("point 0: NaN or Inf", raw(JOINTS, [(0.5, [0.1, float("nan"), 0.3])])),
        ("unknown joints joint9", raw(["joint1", "joint2", "joint9"], ok)),
        ("joint names given twice: joint1", raw(["joint1", "joint1", "joint3"], ok)),
        ("no points", raw(JOINTS, [])),
        ("point 1: time_from_start 0.5 s is not after", raw(JOINTS, ok + ok)),
        ("outside position_limits", raw(JOINTS, [(0.5, [0.1, 2.0, 0.3])])),
        ("max_joint_speed", raw(JOINTS, [(0.01, [0.9, 0.2, 0.3])])),
        ("before the current state's", raw(JOINTS, [(0.001, Q0)], stamp=1_000_000)),
        ("multi_dof_trajectory is not supported", multi),
        ("component tolerances", component),
        ("goal tolerance for unknown joint 'joint9'", unknown_tol),
    ]


def test_every_bad_goal_is_rejected_with_one_error_line_and_no_motion(tmp_path):
    """Each bad goal of the table is rejected (not accepted), with one ERROR line naming its
    reason and a ``rejected`` event, and the hold continues; then a cancel of a finished goal
    is refused (ERROR_GOAL_TERMINATED) with no motion; a goal running when the controller is
    deactivated aborts with that reason; goals while inactive and unconfigured are rejected."""
    proc, client, log = _controller(
        tmp_path, 2, "position_limits:=[-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]"
    )
    try:
        client.step(Q0, [0, 0, 0])
        client.follow(9)
        bad = _bad_goals()
        for i, (reason, goal) in enumerate(bad):
            h = client.send(goal)
            assert not h.accepted, reason
            assert client.spin_until(lambda i=i: client.events().count("rejected") > i, 10)
            assert reason in client.statuses[-1].values[1].value, (reason, client.statuses[-1])
            ref = client.step(Q0, [0, 0, 0])
            np.testing.assert_array_equal(ref.position, Q0)  # still the hold
        # a cancel of a finished goal
        h = client.send(goal_of(_cmd([(0.01, Q0, [], [])])))
        client.follow(20)
        assert client.result(h)[0] == GoalStatus.STATUS_SUCCEEDED
        answer = client.cancel(h)
        assert answer.return_code == answer.ERROR_GOAL_TERMINATED and not answer.goals_canceling
        ref = client.step(Q0, [0, 0, 0])
        np.testing.assert_array_equal(ref.position, Q0)
        # deactivation during a goal
        h = client.send(goal_of(_cmd([(1.0, [0.3, 0.2, 0.3], [], [])])))
        client.follow(10)
        change = client.node.create_client(ChangeState, "/controller/change_state")
        assert change.wait_for_service(timeout_sec=10)
        client.spin_until(lambda: False, SETTLE_S)

        def transition(tid: int) -> None:
            req = ChangeState.Request()
            req.transition.id = tid
            future = change.call_async(req)
            assert client.spin_until(future.done, 10) and future.result().success

        transition(Transition.TRANSITION_DEACTIVATE)
        status, result = client.result(h)
        assert status == GoalStatus.STATUS_ABORTED
        assert result.error_string == "the controller was deactivated", result
        inactive = client.send(goal_of(_cmd([(0.5, Q0, [], [])])))
        assert not inactive.accepted
        transition(Transition.TRANSITION_CLEANUP)
        unconfigured = client.send(goal_of(_cmd([(0.5, Q0, [], [])])))
        assert not unconfigured.accepted
    finally:
        client.close()
        assert stop_process(proc) == 0
    text = log.read_text()
    errors = [ln for ln in text.splitlines() if "ERROR" in ln]
    assert len(errors) == len(bad) + 2, "\n".join(errors)
    for reason, _ in bad:
        assert sum(f"goal rejected: {reason}" in ln or (reason in ln and "goal rejected" in ln)
                   for ln in errors) == 1, reason  # fmt: skip
    assert sum("the controller is not active (inactive)" in ln for ln in errors) == 1
    assert sum("the controller is not active (unconfigured)" in ln for ln in errors) == 1


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_a_thousand_goals_each_preempting_the_last_hold_no_memory(tmp_path):
    """1,000 goals in a row, each preempting the last, one state between two: every result
    arrives (999 preempted, the last succeeds), the goals running stay at most 2, and the
    controller's memory does not grow from the 300th to the 1,000th goal."""
    proc, client, log = _controller(tmp_path, 3, "action_result_timeout:=1.0")
    rss = {}
    try:
        client.step(Q0, [0, 0, 0])
        handles = []
        for i in range(1000):
            target = [0.1 + 0.001 * (i % 50), 0.2, 0.3]
            handles.append(client.send(goal_of(_cmd([(0.05, target, [], [])]))))
            assert handles[-1].accepted
            client.follow(1)
            if i in (300, 999):
                rss[i] = _rss_kib(proc.pid)
        client.follow(100)
        results = [client.result(h) for h in handles]
        assert client.spin_until(lambda: bool(client.diagnostics), 5)
        running = max(int(d["goals_running"]) for d in client.diagnostics)
    finally:
        client.close()
        assert stop_process(proc) == 0
    codes = [r.error_string for _, r in results]
    assert codes[:-1] == ["preempted by a new goal"] * 999
    assert results[-1][0] == GoalStatus.STATUS_SUCCEEDED
    assert running <= 2, running
    assert rss[999] - rss[300] < 4 * 1024, rss  # KiB: less than 4 MiB over 700 goals
    assert "goals_received=1000" in log.read_text()


CLIENT = """
import sys, time
sys.path.insert(0, {peers!r})
from action_peer import GoalClient, goal_of
from tde_control.control.joint_trajectory import make_command
J = ["joint1", "joint2", "joint3"]
c = GoalClient({domain}, name="doomed_client")
c.wait_ready()
h = c.send(goal_of(make_command(J, [(0.3, [0.3, 0.2, 0.3], [], [])], J), {stamp}))
print("accepted" if h.accepted else "rejected", flush=True)
time.sleep(60)
"""


def test_a_client_that_dies_mid_goal_leaves_the_motion_to_its_end(tmp_path):
    """The client is SIGKILLed after its goal was accepted: the controller follows the goal to
    its end (as JTC), the references equal the sampler's, and it reports the goal reached."""
    proc = start_node("controller", ["trajectory:=hold", "state_timeout:=0.0"],
                      loop_env(domain(4)), tmp_path / "controller.log")  # fmt: skip
    plant = GoalClient(domain(4), name="plant_peer")
    doomed = subprocess.Popen(
        [sys.executable, "-c", CLIENT.format(peers=str(Path(__file__).parent), domain=domain(4),
                                             stamp=50 * H_NS)],
        env=loop_env(domain(4)), stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert doomed.stdout.readline().strip() == "accepted"
        doomed.kill()
        doomed.wait(10)
        assert plant.spin_until(lambda: plant.states.get_subscription_count() > 0, 30)
        plant.spin_until(lambda: False, SETTLE_S)
        plant.step(Q0, [0, 0, 0])
        plant.follow(499)
        assert plant.spin_until(lambda: "goal_reached" in plant.events(), 10), plant.events()
    finally:
        plant.close()
        assert stop_process(proc) == 0
    schedule = ReferenceSchedule(HoldTrajectory(np.array(Q0)), keep=True)
    command = make_command(JOINTS, [(0.3, [0.3, 0.2, 0.3], [], [])], JOINTS)
    schedule.replace(schedule.planned(command, JOINTS, 0.05))
    _assert_sampler(plant, schedule)


def test_a_goal_running_when_the_controller_process_ends_is_aborted_with_that_reason(tmp_path):
    """SIGTERM (as SIGINT) to the controller during a goal: the client gets the result, aborted
    with the reason, before the process exits 0."""
    proc, client, log = _controller(tmp_path, 7)
    try:
        client.step(Q0, [0, 0, 0])
        h = client.send(goal_of(_cmd([(1.0, [0.3, 0.2, 0.3], [], [])])))
        client.follow(10)
        proc.send_signal(signal.SIGTERM)
        status, result = client.result(h)
        assert status == GoalStatus.STATUS_ABORTED
        assert result.error_string == "the controller process is ending", result
        assert proc.wait(15) == 0
    finally:
        client.close()
        stop_process(proc)
    assert "goals_received=1" in log.read_text()


def test_without_control_msgs_the_topic_works_and_one_warn_says_why(tmp_path):
    """control_msgs hidden (a package of that name that fails to import): one WARN naming why,
    no action server, and ~/joint_trajectory still followed."""
    hidden = tmp_path / "hide" / "control_msgs"
    hidden.mkdir(parents=True)
    (hidden / "__init__.py").write_text('raise ImportError("hidden by the test")\n')
    env = loop_env(domain(5))
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(hidden.parent),
                                                      env.get("PYTHONPATH")]))  # fmt: skip
    log = tmp_path / "controller.log"
    proc = start_node("controller", ["trajectory:=hold", "state_timeout:=0.0"], env, log)
    client = GoalClient(domain(5))
    try:
        from trajectory_msgs.msg import JointTrajectory

        from tde_control.nodes.trajectory import TRAJECTORY_QOS, msg_from_command

        pub = client.node.create_publisher(JointTrajectory, "/controller/joint_trajectory",
                                           TRAJECTORY_QOS)  # fmt: skip
        assert client.spin_until(lambda: pub.get_subscription_count() > 0
                                 and client.states.get_subscription_count() > 0, 30)  # fmt: skip
        client.spin_until(lambda: False, SETTLE_S)
        assert not client.action.server_is_ready()
        client.step(Q0, [0, 0, 0])
        pub.publish(msg_from_command(_cmd([(0.05, [0.2, 0.2, 0.3], [], [])])))
        assert client.spin_until(lambda: "pending" in client.events(), 10)
        client.follow(100)
        assert client.refs[(client.k - 1) * H_NS].position[0] == pytest.approx(0.2, abs=1e-9)
        assert not client.action.server_is_ready()
    finally:
        client.close()
        assert stop_process(proc) == 0
    warns = [ln for ln in log.read_text().splitlines() if "WARN" in ln]
    assert len(warns) == 1 and "hidden by the test" in warns[0], warns
    assert "no ~/follow_joint_trajectory action" in warns[0]


def _send(args, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "tde_control.cli", "send-trajectory", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            **kw)  # fmt: skip


def test_a_real_time_round_trip_and_send_trajectory_action_exit_statuses(tmp_path):
    """The real-time plant, the controller and ``tde send-trajectory FILE --action``: exit 0
    with the goal reached; 3 when a goal tolerance is violated; 1 for a goal rejected; 130 on
    Ctrl-C after cancelling the goal (the controller says the goal was canceled)."""
    env = loop_env(domain(6))
    log = tmp_path / "controller.log"
    ctrl = start_node("controller", ["trajectory:=hold"], env, log)
    plant = start_node("plant", ["mode:=realtime", "friction:=stribeck"], env,
                       tmp_path / "plant.log")  # fmt: skip
    good = tmp_path / "good.yaml"
    good.write_text("joint_names: [joint1, joint2, joint3]\npoints:\n"
                    "  - {time_from_start: 1.0, positions: [0.1, 0.0, 0.1]}\n")  # fmt: skip
    slow = tmp_path / "slow.yaml"
    slow.write_text("joint_names: [joint1, joint2, joint3]\npoints:\n"
                    "  - {time_from_start: 20.0, positions: [0.2, 0.1, 0.2]}\n")  # fmt: skip
    bad = tmp_path / "bad.yaml"
    bad.write_text("joint_names: [joint1, joint2, joint3]\npoints:\n"
                   "  - {time_from_start: 0.001, positions: [1.5, 0.0, 0.1]}\n")  # fmt: skip
    try:
        run = _send([str(good), "--action", "--goal-tolerance", "0.05", "--timeout", "60"], env)
        out, _ = run.communicate(timeout=90)
        assert run.returncode == 0, out
        assert "SUCCESSFUL" in out, out
        run = _send([str(good), "--action", "--goal-tolerance", "0.00001",
                     "--goal-time-tolerance", "0.05", "--timeout", "60"], env)  # fmt: skip
        out, _ = run.communicate(timeout=90)
        assert run.returncode == 3 and "GOAL_TOLERANCE_VIOLATED" in out, out
        run = _send([str(bad), "--action", "--timeout", "60"], env)
        out, _ = run.communicate(timeout=90)
        assert run.returncode == 1 and "rejected" in out, out
        run = _send([str(slow), "--action", "--timeout", "60"], env, preexec_fn=interruptible)
        line = ""
        deadline = time.monotonic() + 60
        while "accepted" not in line and time.monotonic() < deadline:
            line = run.stdout.readline()
        assert "accepted" in line, line
        run.send_signal(signal.SIGINT)
        out, _ = run.communicate(timeout=60)
        assert run.returncode == 130, out
        assert "canceled" in out, out
    finally:
        codes = [stop_process(plant), stop_process(ctrl)]
    assert codes[1] == 0, codes
    text = log.read_text()
    assert text.count("goal canceled: coming to rest") == 1, text
