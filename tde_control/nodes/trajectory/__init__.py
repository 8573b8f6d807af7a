"""The controller's trajectory inputs, beside the controller node (docs/trajectories.md,
docs/moveit.md).

:class:`TrajectoryInputs` is what the node holds: the :class:`TrajectoryFollower` (pending and
active trajectory, tolerances, reports), the ``~/joint_trajectory`` topic, and, where
control_msgs loads (:mod:`.interfaces`), the ``~/follow_joint_trajectory`` action and
``~/controller_state``. The node calls :meth:`TrajectoryInputs.on_state` and
:meth:`TrajectoryInputs.check_tolerances` for each state it answers; everything else (goal
handling, feedback, the state topic) runs on its own callbacks. These modules import nothing
of the node: they know it as a :class:`~.host.TrajectoryHost`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from tde_control.control.trajectory import Reference
from tde_control.nodes.trajectory.action import ActionInput
from tde_control.nodes.trajectory.controller_state import ControllerStatePublisher
from tde_control.nodes.trajectory.follower import TrajectoryFollower, msg_from_command
from tde_control.nodes.trajectory.host import LastState, TrajectoryHost
from tde_control.nodes.trajectory.interfaces import load_control_msgs
from tde_control.nodes.trajectory.parameters import declare_trajectory_parameters
from tde_control.nodes.trajectory.topic import TRAJECTORY_QOS, TopicInput

__all__ = [
    "TRAJECTORY_QOS",
    "LastState",
    "TrajectoryHost",
    "TrajectoryInputs",
    "declare_trajectory_parameters",
    "msg_from_command",
]


class TrajectoryInputs:
    """The topic, the action (where control_msgs loads) and the state topic of a node."""

    def __init__(self, node: TrajectoryHost) -> None:
        self.follower = TrajectoryFollower(node)
        self.topic = TopicInput(self.follower)
        types = load_control_msgs()
        self.action: ActionInput | None = None
        self.state: ControllerStatePublisher | None = None
        self.unavailable = types if isinstance(types, str) else ""
        if self.unavailable:
            node.get_logger().warning(
                f"no ~/follow_joint_trajectory action and no ~/controller_state: "
                f"{self.unavailable}; ~/joint_trajectory works as before"
            )
        else:
            self.action = ActionInput(self.follower, types)
            self.state = ControllerStatePublisher(node, types.JointTrajectoryControllerState)

    def _parts(self) -> list[Any]:
        return [p for p in (self.topic, self.action, self.state) if p is not None]

    def configure(self) -> None:
        """Read and check the parameters (ConfigError)."""
        self.follower.configure()

    def activate(self) -> None:
        for part in self._parts():
            part.activate()

    def begin_run(self) -> None:
        self.follower.begin_run()

    def deactivate(self, why: str) -> None:
        """Stop receiving; a running goal aborts with ``why``."""
        for part in self._parts():
            part.deactivate()
        self.end_goals(why)

    def end_goals(self, why: str) -> None:
        """Nothing pending or followed any more: a running goal aborts with ``why``."""
        self.follower.deactivate(why)

    def destroy(self) -> None:
        if self.action is not None:
            self.action.destroy()

    def goals_running(self) -> int:
        """Action goals accepted and not finished."""
        return self.action.running if self.action is not None else 0

    def on_state(self, stamp_ns: int) -> None:
        self.follower.on_state(stamp_ns)

    def check_tolerances(
        self, stamp_ns: int, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference
    ) -> None:
        self.follower.check_tolerances(stamp_ns, t, q, qd, ref)

    def diagnostics(self) -> Iterator[tuple[str, Any]]:
        yield from self.follower.diagnostics()
        if self.action is not None:
            yield from self.action.diagnostics()

    def summary(self) -> str:
        line = self.follower.summary()
        if self.action is not None:
            line += " " + " ".join(f"{k}={v}" for k, v in self.action.diagnostics()[:2])
        return line
