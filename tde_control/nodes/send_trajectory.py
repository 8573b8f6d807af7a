"""``tde send-trajectory FILE``: a trajectory file to a running controller, followed to its end.

Publishes the file (docs/trajectories.md) on ``<namespace>/controller/joint_trajectory``,
stamped with the file's ``start_time`` (none: zero, the next state), and follows the
controller's ``~/trajectory_status`` events and the ``joint_states`` stamps, printing progress
until the goal or a fault. Exit status: 0 goal reached, 1 rejected (the controller's reason is
printed), 3 a path-tolerance violation, a goal missed or the trajectory replaced by another,
4 no controller subscribed or no end within ``--timeout``; 2 for a bad file (``tde``'s rule);
130 on Ctrl-C, with the one line "interrupted at t = X s of Y s" (X: the state time reached
since the trajectory became active; the controller goes on with it: the topic has no cancel).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from tde_control.control.joint_trajectory import read_trajectory_file
from tde_control.errors import RunInterrupted
from tde_control.nodes.common import EVENT_QOS, LOOP_QOS, stamp_to_ns
from tde_control.nodes.trajectory import TRAJECTORY_QOS, msg_from_command

__all__ = ["EXIT", "SendResult", "send_trajectory"]

EXIT = {"goal_reached": 0, "rejected": 1, "path_violated": 3, "goal_missed": 3, "replaced": 3,
        "no_controller": 4, "timeout": 4}  # fmt: skip
PROGRESS_PERIOD_S = 0.5


@dataclass
class SendResult:
    outcome: str  # a key of EXIT
    detail: str = ""
    events: list[str] = field(default_factory=list)
    start_ns: int = 0  # state time the trajectory became active at (0: not yet)

    @property
    def exit_status(self) -> int:
        return EXIT[self.outcome]


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def send_trajectory(
    path: Path,
    namespace: str = "",
    *,
    wait_s: float = 10.0,
    timeout_s: float | None = None,
    printer: Any = print,
) -> SendResult:
    """Send the file and follow it (module docstring); ``printer`` gets each progress line."""
    # The controller validates against its own joints; here the file's structure is checked.
    probe = read_trajectory_file(path)
    base = "/" + namespace.strip("/") if namespace.strip("/") else ""
    # Python's SIGINT handler, not rclpy's: a Ctrl-C ends the command with its one line.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("send_trajectory")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    statuses: list[DiagnosticStatus] = []
    last_stamp = [0]
    events = node.create_subscription(DiagnosticStatus, f"{base}/controller/trajectory_status",
                                      statuses.append, EVENT_QOS)  # fmt: skip
    node.create_subscription(
        JointState, f"{base}/joint_states",
        lambda m: last_stamp.__setitem__(0, stamp_to_ns(m.header.stamp)), LOOP_QOS,
    )  # fmt: skip
    pub = node.create_publisher(JointTrajectory, f"{base}/controller/joint_trajectory",
                                TRAJECTORY_QOS)  # fmt: skip
    sent = False
    try:
        deadline = time.monotonic() + wait_s
        # Both ways matched before sending: the controller reads the trajectory, and its
        # events reach us (an event published before our reader matched would be lost).
        while pub.get_subscription_count() == 0 or events.get_publisher_count() == 0:
            if time.monotonic() > deadline:
                return SendResult("no_controller", f"nobody subscribed to {pub.topic_name} "
                                                   f"within {wait_s:g} s")  # fmt: skip
            executor.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 0.3  # the last status (transient local), if any
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        baseline = max((int(_values(s).get("trajectories_received", 0)) for s in statuses),
                       default=0)  # fmt: skip
        statuses.clear()
        stamp_ns = round(probe.start * 1e9) if probe.start is not None else 0
        pub.publish(msg_from_command(probe, stamp_ns))
        sent = True
        printer(f"sent {len(probe.times)} points ({probe.duration:g} s) to {pub.topic_name}")
        return _follow(executor, statuses, last_stamp, baseline, probe.duration, timeout_s,
                       printer)  # fmt: skip
    except KeyboardInterrupt as err:
        if isinstance(err, RunInterrupted):
            raise
        raise RunInterrupted(0.0, probe.duration, "nothing was sent" if not sent else (
            "the controller was told nothing more (the topic has no cancel)"
        )) from None  # fmt: skip
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def _follow(
    executor: Any, statuses: list, last_stamp: list, baseline: int, duration: float,
    timeout_s: float | None, printer: Any,
) -> SendResult:  # fmt: skip
    result = SendResult("timeout")
    deadline = time.monotonic() + (timeout_s if timeout_s is not None else duration + 30.0)
    try:
        return _watch(executor, statuses, last_stamp, baseline, deadline, printer, result)
    except KeyboardInterrupt:
        reached = max(0.0, (last_stamp[0] - result.start_ns) / 1e9) if result.start_ns else 0.0
        raise RunInterrupted(
            min(reached, duration), duration,
            "the controller goes on with it (the topic has no cancel)",
        ) from None  # fmt: skip


def _watch(
    executor: Any, statuses: list, last_stamp: list, baseline: int, deadline: float,
    printer: Any, result: SendResult,
) -> SendResult:  # fmt: skip
    mine: int | None = None
    end_ns = 0
    next_print = time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        while statuses:
            status = statuses.pop(0)
            values = _values(status)
            event, received = values.get("event", ""), int(values.get("trajectories_received", 0))
            if received <= baseline:
                continue
            # The first count after ours was sent is ours, whichever event carries it: with
            # keep-last-1 events a reader can miss one published right after another (the
            # `pending` of the next state's `active`). A later count, on any event, means
            # another trajectory was received since: ours is replaced.
            if mine is None:
                mine = received
            elif received > mine:
                return SendResult("replaced", "another trajectory was received", result.events)
            result.events.append(event)
            printer(f"{event}: {values.get('reason', '')}")
            if event == "rejected" and received == mine:
                return SendResult("rejected", values.get("reason", ""), result.events)
            if event == "active":
                result.start_ns = int(values["start_stamp_ns"])
                end_ns = int(values["end_stamp_ns"])
            if event in ("goal_reached", "path_violated", "goal_missed"):
                return SendResult(event, values.get("reason", ""), result.events)
        if end_ns and time.monotonic() >= next_print:
            span = max(1, end_ns - result.start_ns)
            progress = min(1.0, max(0.0, (last_stamp[0] - result.start_ns) / span))
            printer(f"progress {progress:6.1%} (state time {last_stamp[0] / 1e9:.3f} s)")
            next_print = time.monotonic() + PROGRESS_PERIOD_S
    result.detail = "no goal or fault reported before the timeout"
    return result
