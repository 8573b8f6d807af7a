"""``~/joint_trajectory`` (``trajectory_msgs/JointTrajectory``) in (docs/trajectories.md).

joint_trajectory_controller's semantics where they are sound: a zero ``header.stamp`` starts at
the next state, a non-zero one at that state time; the current reference runs until then. Each
message is validated (:func:`~tde_control.control.joint_trajectory.command_from_message`, then
:meth:`~tde_control.nodes.trajectory.follower.TrajectoryFollower.validate`); a rejected one
gives one ERROR line with the reason and the point index, is counted and changes nothing. An
accepted one preempts a running action goal.
"""

from __future__ import annotations

from typing import Any

from trajectory_msgs.msg import JointTrajectory

from tde_control.control.joint_trajectory import TrajectoryRejectedError, command_from_message
from tde_control.nodes.common import LOOP_QOS
from tde_control.nodes.trajectory.follower import TrajectoryFollower

__all__ = ["TRAJECTORY_QOS", "TopicInput"]

TRAJECTORY_QOS = LOOP_QOS
"""``~/joint_trajectory``: reliable, volatile (JTC's subscription is the default QoS)."""

SOURCE = "trajectory"  # how its log lines and preemptions name the topic's trajectories


class TopicInput:
    """The controller's ``~/joint_trajectory`` subscription, while active."""

    def __init__(self, follower: TrajectoryFollower) -> None:
        self.follower = follower
        self._sub: Any = None

    def activate(self) -> None:
        self._sub = self.follower.node.create_subscription(
            JointTrajectory, "~/joint_trajectory", self._on_message, TRAJECTORY_QOS
        )

    def deactivate(self) -> None:
        self.follower.node.destroy_subscription(self._sub)
        self._sub = None

    def _on_message(self, msg: JointTrajectory) -> None:
        follower = self.follower
        try:
            command, stamp_ns = command_from_message(
                msg, follower.node.joints, allow_partial=follower.allow_partial,
                position_limits=follower.position_limits,
            )  # fmt: skip
            follower.validate(command, stamp_ns)
        except TrajectoryRejectedError as err:
            follower.reject(err, SOURCE)
            return
        follower.submit(command, stamp_ns, SOURCE)
