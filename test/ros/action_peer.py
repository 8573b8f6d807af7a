"""A FollowJointTrajectory client that is also the controller's plant, in the test process.

The client publishes each state itself (``step``) and waits for the controller's reference of
it, so a test knows exactly which state an event happened at: a preempted goal's result that
arrives before the next state is sent arrived "within one state". The action's types are
control_msgs' (the venv's build, or a sourced ROS's): clients built against the upstream
package have the same type hashes (test_control_msgs.py).
"""

from __future__ import annotations

import os
import time

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus
from action_msgs.srv import CancelGoal
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from peers import JOINTS, SETTLE_S
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from tde_control.nodes.common import EVENT_QOS, LOOP_QOS, ns_to_stamp
from tde_control.nodes.trajectory import msg_from_command

__all__ = ["GoalClient", "GoalStatus", "JointTolerance", "Result", "goal_of"]

Result = FollowJointTrajectory.Result
H_NS = 1_000_000  # the states' period (1 ms)


def goal_of(command, stamp_ns: int = 0, **fields) -> FollowJointTrajectory.Goal:
    """A goal of a TrajectoryCommand, its trajectory stamped ``stamp_ns``; ``fields``: the
    goal's other fields (path_tolerance, goal_tolerance, goal_time_tolerance as seconds)."""
    goal = FollowJointTrajectory.Goal()
    goal.trajectory = msg_from_command(command, stamp_ns)
    for name, value in fields.items():
        if name == "goal_time_tolerance":
            ns_to_stamp(round(value * 1e9), goal.goal_time_tolerance)
        else:
            setattr(goal, name, value)
    return goal


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class GoalClient:
    """Goals out; states out (the plant); references, commands, feedback, statuses in."""

    def __init__(self, domain_id: int, name: str = "") -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name or f"goal_client_{os.getpid()}", context=self.context)
        self.action = ActionClient(self.node, FollowJointTrajectory,
                                   "/controller/follow_joint_trajectory")  # fmt: skip
        self.states = self.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
        self.refs: dict[int, JointState] = {}
        self.feedback: list = []
        self.feedback_wall: list[float] = []
        self.controller_states: list[JointTrajectoryControllerState] = []
        self.statuses: list[DiagnosticStatus] = []
        self.diagnostics: list[dict[str, str]] = []
        self.node.create_subscription(
            JointState, "/controller/reference",
            lambda m: self.refs.__setitem__(stamp_ns(m.header.stamp), m), LOOP_QOS,
        )  # fmt: skip
        self.node.create_subscription(JointTrajectoryControllerState,
                                      "/controller/controller_state",
                                      self.controller_states.append, LOOP_QOS)  # fmt: skip
        events = QoSProfile(depth=100, reliability=EVENT_QOS.reliability,
                            durability=EVENT_QOS.durability)  # fmt: skip
        self.node.create_subscription(DiagnosticStatus, "/controller/trajectory_status",
                                      self.statuses.append, events)  # fmt: skip
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: self.diagnostics.extend(
                {kv.key: kv.value for kv in s.values} for s in m.status
                if s.name == "tde_control: controller"
            ), 10,
        )  # fmt: skip
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.k = 0  # the next state's index (stamp k ms)
        self.q = np.zeros(len(JOINTS))
        self.qd = np.zeros(len(JOINTS))

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.002)
        return cond()

    def wait_ready(self, timeout: float = 30.0) -> None:
        assert self.spin_until(
            lambda: self.action.server_is_ready() and self.states.get_subscription_count() > 0,
            timeout,
        ), "no controller"
        self.spin_until(lambda: False, SETTLE_S)

    # -- the plant ---------------------------------------------------------------------------

    def step(self, q=None, qd=None) -> JointState:
        """Publish state k (``q``, ``qd``; default: the last reference, tracked perfectly one
        state late) and return the controller's reference of it."""
        if q is not None:
            self.q = np.asarray(q, dtype=float)
        if qd is not None:
            self.qd = np.asarray(qd, dtype=float)
        msg = JointState()
        ns_to_stamp(self.k * H_NS, msg.header.stamp)
        msg.name = list(JOINTS)
        msg.position, msg.velocity = self.q.tolist(), self.qd.tolist()
        msg.effort = [0.0] * len(JOINTS)
        stamp = self.k * H_NS
        self.states.publish(msg)
        self.k += 1
        assert self.spin_until(lambda: stamp in self.refs, 10), f"no reference of state {stamp}"
        return self.refs[stamp]

    def follow(self, n: int, offset=None) -> None:
        """n states that track the reference (one state late), plus ``offset``."""
        for _ in range(n):
            last = self.refs.get((self.k - 1) * H_NS)
            if last is None:
                self.step()
                continue
            q = np.array(last.position) + (0.0 if offset is None else np.asarray(offset))
            self.step(q, np.array(last.velocity))

    # -- goals -------------------------------------------------------------------------------

    def send(self, goal, timeout: float = 10.0):
        """Send a goal; its handle once answered (``.accepted``), with ``result_future``."""

        def on_feedback(msg) -> None:
            self.feedback.append(msg.feedback)
            self.feedback_wall.append(time.monotonic())

        future = self.action.send_goal_async(goal, feedback_callback=on_feedback)
        assert self.spin_until(future.done, timeout), "no answer to the goal"
        handle = future.result()
        if handle.accepted:
            handle.result_future = handle.get_result_async()
        return handle

    def result(self, handle, timeout: float = 10.0):
        """The goal's (status, Result), spinning (no states sent) until it arrives."""
        assert self.spin_until(handle.result_future.done, timeout), "no result"
        wrapped = handle.result_future.result()
        return wrapped.status, wrapped.result

    def cancel(self, handle, timeout: float = 10.0) -> CancelGoal.Response:
        future = handle.cancel_goal_async()
        assert self.spin_until(future.done, timeout), "no answer to the cancel"
        return future.result()

    def events(self) -> list[str]:
        return [s.message for s in self.statuses]

    def close(self) -> None:
        self.action.destroy()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
