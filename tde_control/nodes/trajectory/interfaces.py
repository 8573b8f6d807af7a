"""control_msgs, when this machine has it (interfaces/README.md).

The FollowJointTrajectory action and ``~/controller_state`` need ``control_msgs`` with its C type
support: a sourced ROS 2 Jazzy's, or the subset the Makefile's set-up builds into the venv.
Without it the controller serves the topic interface alone and says why once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["ControlMsgs", "load_control_msgs"]


@dataclass(frozen=True)
class ControlMsgs:
    """The types the controller serves (and its clients' tolerances)."""

    FollowJointTrajectory: Any
    JointTrajectoryControllerState: Any
    JointTolerance: Any


def load_control_msgs() -> ControlMsgs | str:
    """The types, or why they cannot be used (one sentence)."""
    try:
        from control_msgs.action import FollowJointTrajectory
        from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
    except ImportError as err:
        return (
            f"control_msgs is not installed ({err}): `make` builds it into .venv where a C "
            "compiler and cmake are found (docs/moveit.md)"
        )
    try:
        FollowJointTrajectory.Goal.__class__.__import_type_support__()
        JointTrajectoryControllerState.__class__.__import_type_support__()
    except Exception as err:  # rclpy's UnsupportedTypeSupport, or a library not found
        return f"control_msgs' type support does not load ({err})"
    return ControlMsgs(FollowJointTrajectory, JointTrajectoryControllerState, JointTolerance)
