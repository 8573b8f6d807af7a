"""``~/controller_state`` (``control_msgs/msg/JointTrajectoryControllerState``), JTC's state topic.

At ``state_publish_rate`` while active, from the last state answered (its stamp): per joint the
reference (desired position, velocity, acceleration), the feedback (measured position and
velocity), the error (reference - feedback) and the output (the effort commanded for that
state); ``speed_scaling_factor`` 1. Built on its own timer, not in the state callback.
"""

from __future__ import annotations

from typing import Any

from tde_control.nodes.common import LOOP_QOS, ns_to_stamp
from tde_control.nodes.trajectory.follower import trajectory_point
from tde_control.nodes.trajectory.host import TrajectoryHost

__all__ = ["ControllerStatePublisher"]


class ControllerStatePublisher:
    """Publishes the controller's state at ``state_publish_rate`` while active."""

    def __init__(self, node: TrajectoryHost, state_type: Any) -> None:
        self.node = node
        self._type = state_type
        self._pub = node.create_publisher(state_type, "~/controller_state", LOOP_QOS)
        self._timer: Any = None
        self._last_ns: int | None = None

    def activate(self) -> None:
        rate = float(self.node.get_parameter("state_publish_rate").value)
        self._timer = self.node.create_timer(1.0 / rate, self._publish)

    def deactivate(self) -> None:
        self.node.destroy_timer(self._timer)
        self._timer = None

    def _publish(self) -> None:
        state = self.node.last_state
        if state is None or state.stamp_ns == self._last_ns:
            return
        self._last_ns = state.stamp_ns
        msg = self._type()
        ns_to_stamp(state.stamp_ns, msg.header.stamp)
        msg.joint_names = list(self.node.joints)
        msg.reference = trajectory_point(state.ref.q, state.ref.qd, state.ref.qdd)
        msg.feedback = trajectory_point(state.q, state.qd)
        msg.error = trajectory_point(state.ref.q - state.q, state.ref.qd - state.qd)
        msg.output.effort = state.tau.tolist()
        msg.speed_scaling_factor = 1.0
        self._pub.publish(msg)
