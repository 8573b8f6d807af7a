"""The trajectory inputs' parameters on the controller node (docs/trajectories.md, docs/moveit.md).

JTC's names and meanings where JTC has the parameter: ``allow_partial_joints_goal``,
``constraints.goal_time``, ``constraints.<joint>.trajectory`` and ``.goal``,
``constraints.stopped_velocity_tolerance``, ``state_publish_rate``, ``action_monitor_rate``.
"""

from __future__ import annotations

from collections.abc import Sequence

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from tde_control.nodes.common import descriptor
from tde_control.nodes.trajectory.host import TrajectoryHost

__all__ = ["declare_trajectory_parameters"]


def declare_trajectory_parameters(node: TrajectoryHost, joints: Sequence[str]) -> None:
    """Declare the inputs' parameters on ``node`` of ``joints``, all read-only."""
    double = ParameterType.PARAMETER_DOUBLE
    node.declare_parameter(
        "allow_partial_joints_goal", False,
        descriptor("a trajectory may name some of the joints; the others hold their desired "
                   "position", ParameterType.PARAMETER_BOOL, read_only=True),
    )  # fmt: skip
    node.declare_parameter(
        "position_limits", Parameter.Type.DOUBLE_ARRAY,
        descriptor("lower and upper position per joint (rad), 2 values a joint in joint order; "
                   "a trajectory point outside is rejected; unset: none",
                   ParameterType.PARAMETER_DOUBLE_ARRAY, read_only=True),
    )  # fmt: skip
    node.declare_parameter(
        "trajectory_file", "",
        descriptor("a trajectory file (docs/trajectories.md) followed from activation as if "
                   "received then; empty: none", ParameterType.PARAMETER_STRING, read_only=True),
    )  # fmt: skip
    node.declare_parameter(
        "constraints.goal_time", 0.0,
        descriptor("time after the last point to reach the goal tolerances (s); 0: not checked",
                   double, read_only=True, low=0.0, high=1e6),
    )  # fmt: skip
    node.declare_parameter(
        "constraints.stopped_velocity_tolerance", 0.0,
        descriptor("at the goal, the speed below which a joint counts as at rest (rad/s); 0: not "
                   "checked (JTC's default is 0.01)", double, read_only=True, low=0.0, high=1e6),
    )  # fmt: skip
    for joint in joints:
        for kind, what in (("trajectory", "path"), ("goal", "goal")):
            node.declare_parameter(
                f"constraints.{joint}.{kind}", 0.0,
                descriptor(f"{what} tolerance of {joint} (rad); 0: not checked",
                           double, read_only=True, low=0.0, high=1e6),
            )  # fmt: skip
    node.declare_parameter(
        "action_monitor_rate", 20.0,
        descriptor("rate of the FollowJointTrajectory feedback (Hz)", double, read_only=True,
                   low=0.1, high=1000.0),
    )  # fmt: skip
    node.declare_parameter(
        "state_publish_rate", 50.0,
        descriptor("rate of ~/controller_state (Hz)", double, read_only=True, low=0.1,
                   high=1000.0),
    )  # fmt: skip
    node.declare_parameter(
        "cancel_stop_time", 0.2,
        descriptor("a cancelled goal's motion comes to rest in this time (s): its desired "
                   "velocity and acceleration brought to zero by a quintic", double,
                   read_only=True, low=0.001, high=60.0),
    )  # fmt: skip
    node.declare_parameter(
        "action_result_timeout", 10.0,
        descriptor("how long a finished goal's result is kept for a late request (s); bounds the "
                   "goals held in memory", double, read_only=True, low=0.1, high=3600.0),
    )  # fmt: skip
