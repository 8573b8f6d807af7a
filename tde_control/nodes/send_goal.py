"""``tde send-trajectory FILE --action``: a trajectory file as a FollowJointTrajectory goal.

Sends the file (docs/trajectories.md) to ``<namespace>/controller/follow_joint_trajectory``, its
trajectory stamped with the file's ``start_time`` (none: zero, the next state), with the given
tolerances for every joint of the file (none: the controller's ``constraints``), prints the
progress from the goal's feedback, and ends with the result. Exit status: 0 ``SUCCESSFUL``; 3 a
tolerance violated (``PATH_TOLERANCE_VIOLATED``, ``GOAL_TOLERANCE_VIOLATED``) or the goal
preempted by another; 1 rejected or aborted as invalid (the controller's reason is in its log
and on ``~/trajectory_status``, which this prints); 4 no action server, or no result within
``--timeout``; 130 on Ctrl-C, after the goal was cancelled (the arm comes to rest and holds).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from tde_control.control.joint_trajectory import read_trajectory_file
from tde_control.errors import ConfigError, RunInterrupted
from tde_control.nodes.common import EVENT_QOS, ns_to_stamp, stamp_to_ns
from tde_control.nodes.send_trajectory import PROGRESS_PERIOD_S, SendResult
from tde_control.nodes.trajectory import msg_from_command
from tde_control.nodes.trajectory.interfaces import load_control_msgs

__all__ = ["send_goal"]

CANCEL_WAIT_S = 5.0  # for the cancel's answer and the result after a Ctrl-C


def _spin_until(executor: Any, done: Any, deadline: float) -> bool:
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def send_goal(
    path: Path,
    namespace: str = "",
    *,
    wait_s: float = 10.0,
    timeout_s: float | None = None,
    path_tolerance: float | None = None,
    goal_tolerance: float | None = None,
    goal_time_tolerance: float | None = None,
    printer: Any = print,
) -> SendResult:
    """Send the file as a goal and follow it (module docstring)."""
    probe = read_trajectory_file(path)
    types = load_control_msgs()
    if isinstance(types, str):
        raise ConfigError(types)
    action_type = types.FollowJointTrajectory
    goal = action_type.Goal()
    goal.trajectory = msg_from_command(
        probe, round(probe.start * 1e9) if probe.start is not None else 0
    )
    tolerance = types.JointTolerance
    for field, value in (("path_tolerance", path_tolerance), ("goal_tolerance", goal_tolerance)):
        if value is not None:
            setattr(goal, field, [tolerance(name=j, position=value) for j in probe.joint_names])
    if goal_time_tolerance is not None:
        ns_to_stamp(round(goal_time_tolerance * 1e9), goal.goal_time_tolerance)
    base = "/" + namespace.strip("/") if namespace.strip("/") else ""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("send_trajectory_goal")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client = ActionClient(node, action_type, f"{base}/controller/follow_joint_trajectory")
    statuses: list[DiagnosticStatus] = []
    node.create_subscription(DiagnosticStatus, f"{base}/controller/trajectory_status",
                             statuses.append, EVENT_QOS)  # fmt: skip
    progress = {"stamp": 0, "first": 0, "error": 0.0}
    handle = None
    try:
        if not _spin_until(executor, client.server_is_ready, time.monotonic() + wait_s):
            name = f"{base}/controller/follow_joint_trajectory"
            return SendResult("no_controller", f"no action server {name} within {wait_s:g} s")

        def on_feedback(msg: Any) -> None:
            fb = msg.feedback
            progress["stamp"] = stamp_to_ns(fb.header.stamp)
            progress["first"] = progress["first"] or progress["stamp"]
            progress["error"] = max((abs(e) for e in fb.error.positions), default=0.0)

        statuses.clear()
        sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        _spin_until(executor, sent.done, time.monotonic() + wait_s)
        if not sent.done():
            return SendResult("no_controller", "the goal was not answered")
        handle = sent.result()
        if not handle.accepted:
            _spin_until(executor, lambda: bool(statuses), time.monotonic() + 1.0)
            reasons = [kv.value for s in statuses for kv in s.values if kv.key == "reason"]
            return SendResult("rejected", reasons[-1] if reasons else "the goal was rejected")
        printer(f"goal accepted: {len(probe.times)} points ({probe.duration:g} s) to "
                f"{base}/controller/follow_joint_trajectory")  # fmt: skip
        result_future = handle.get_result_async()
        deadline = time.monotonic() + (timeout_s if timeout_s is not None
                                       else probe.duration + 30.0)  # fmt: skip
        next_print = time.monotonic() + PROGRESS_PERIOD_S
        while not result_future.done():
            if time.monotonic() > deadline:
                return SendResult("timeout", "no result before the timeout")
            executor.spin_once(timeout_sec=0.05)
            if progress["stamp"] and time.monotonic() >= next_print:
                done = (progress["stamp"] - progress["first"]) / 1e9
                printer(f"progress {min(1.0, done / max(probe.duration, 1e-9)):6.1%} (state "
                        f"time {progress['stamp'] / 1e9:.3f} s, max |error| "
                        f"{progress['error']:.3g} rad)")  # fmt: skip
                next_print = time.monotonic() + PROGRESS_PERIOD_S
        return _outcome(action_type.Result, result_future.result().result)
    except KeyboardInterrupt as err:
        if isinstance(err, RunInterrupted):
            raise
        reached = (progress["stamp"] - progress["first"]) / 1e9 if progress["stamp"] else 0.0
        if handle is None or not handle.accepted:
            raise RunInterrupted(0.0, probe.duration, "no goal was running") from None
        raise RunInterrupted(min(reached, probe.duration), probe.duration,
                             _cancel(executor, handle, printer)) from None  # fmt: skip
    finally:
        client.destroy()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def _cancel(executor: Any, handle: Any, printer: Any) -> str:
    """Cancel the goal; what became of it."""
    answer = handle.cancel_goal_async()
    result = handle.get_result_async()
    deadline = time.monotonic() + CANCEL_WAIT_S
    if not _spin_until(executor, lambda: answer.done() and result.done(), deadline):
        return "the goal's cancel was not answered within 5 s"
    printer(f"canceled: {result.result().result.error_string}")
    return "the goal was canceled (the arm comes to rest and holds)"


def _outcome(codes: Any, result: Any) -> SendResult:
    """The SendResult of a goal's Result."""
    why = result.error_string
    if result.error_code == codes.SUCCESSFUL:
        return SendResult("goal_reached", f"SUCCESSFUL: {why}")
    if result.error_code == codes.PATH_TOLERANCE_VIOLATED:
        return SendResult("path_violated", f"PATH_TOLERANCE_VIOLATED: {why}")
    if result.error_code == codes.GOAL_TOLERANCE_VIOLATED:
        return SendResult("goal_missed", f"GOAL_TOLERANCE_VIOLATED: {why}")
    if why.startswith("preempted by"):
        return SendResult("replaced", f"INVALID_GOAL: {why}")
    return SendResult("rejected", f"error_code {result.error_code}: {why}")
