"""The controller's commanded trajectories on a ROS graph (docs/trajectories.md).

``~/joint_trajectory`` (``trajectory_msgs/JointTrajectory``) in, with joint_trajectory_controller's
semantics where they are sound: a zero ``header.stamp`` starts at the next state, a non-zero
one at that state time; the current reference runs until then. Each message is validated
(:func:`~tde_control.control.joint_trajectory.make_command`, ``max_joint_speed``, an end before
the current state time); a rejected one gives one ERROR line with the reason and the point
index, is counted and changes nothing. An accepted one is planned from the current desired
state when it starts (``ReferenceSchedule``), so it blends into the running one.

Out: ``~/active_trajectory`` (JointTrajectory, transient local): every trajectory the controller
starts to follow, its ``header.stamp`` the state time it started at, including the hold that a
path-tolerance violation begins (one point at time 0: the measured position); a bag with it
replays bit for bit. ``~/trajectory_status`` (``diagnostic_msgs/DiagnosticStatus``, transient
local): one message per event (``pending``, ``rejected``, ``active``, ``path_violated``,
``goal_reached``, ``goal_missed``), what ``tde send-trajectory`` follows. Tolerances are JTC's
``constraints.<joint>.trajectory``, ``constraints.<joint>.goal`` and ``constraints.goal_time``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tde_control.control.joint_trajectory import (
    ToleranceMonitor,
    Tolerances,
    TrajectoryCommand,
    TrajectoryPlan,
    TrajectoryRejectedError,
    check_speed,
    command_from_message,
    make_command,
    read_trajectory_file,
)
from tde_control.control.trajectory import Reference
from tde_control.errors import ConfigError
from tde_control.nodes.common import EVENT_QOS, LOOP_QOS, descriptor, ns_to_stamp, optional_value

if TYPE_CHECKING:
    from tde_control.nodes.controller import ControllerNode

__all__ = [
    "TRAJECTORY_QOS",
    "TrajectoryInput",
    "declare_trajectory_parameters",
    "msg_from_command",
]

TRAJECTORY_QOS = LOOP_QOS
"""``~/joint_trajectory``: reliable, volatile (JTC's subscription is the default QoS)."""


def declare_trajectory_parameters(node: Any) -> None:
    """The trajectory input's parameters on the controller (joints known)."""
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
                   ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=1e6),
    )  # fmt: skip
    for joint in node.joints:
        for kind, what in (("trajectory", "path"), ("goal", "goal")):
            node.declare_parameter(
                f"constraints.{joint}.{kind}", 0.0,
                descriptor(f"{what} tolerance of {joint} (rad); 0: not checked",
                           ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=1e6),
            )  # fmt: skip


def msg_from_command(command: TrajectoryCommand, stamp_ns: int = 0) -> JointTrajectory:
    """The JointTrajectory of a command, stamped ``stamp_ns`` (0: start at the next state)."""
    msg = JointTrajectory()
    ns_to_stamp(stamp_ns, msg.header.stamp)
    msg.joint_names = list(command.joint_names)
    for k, t in enumerate(command.times):
        point = JointTrajectoryPoint()
        point.positions = command.positions[k].tolist()
        if command.velocities is not None:
            point.velocities = command.velocities[k].tolist()
        if command.accelerations is not None:
            point.accelerations = command.accelerations[k].tolist()
        ns_to_stamp(round(float(t) * 1e9), point.time_from_start)
        msg.points.append(point)
    return msg


class TrajectoryInput:
    """The controller's trajectory subscription, pending command, tolerances and reports."""

    def __init__(self, node: ControllerNode) -> None:
        self.node = node
        self.received = 0
        self.rejected = 0
        self.state = "none"
        self.reason = ""
        self._sub: Any = None
        # The command to start and its start stamp (ns; None: the next state).
        self._pending: tuple[TrajectoryCommand, int | None] | None = None
        self._file_command: tuple[TrajectoryCommand, int | None] | None = None
        self._start_ns = 0  # state time at which the active trajectory started
        self._active_pub = node.create_publisher(JointTrajectory, "~/active_trajectory", EVENT_QOS)
        self._status_pub = node.create_publisher(DiagnosticStatus, "~/trajectory_status", EVENT_QOS)
        self.monitor = ToleranceMonitor(Tolerances(np.zeros(0), np.zeros(0)))

    # -- lifecycle ----------------------------------------------------------------------------

    def configure(self) -> None:
        """Read and check the parameters (ConfigError), the trajectory file included."""
        node, n = self.node, self.node.n_joints
        limits = optional_value(node, "position_limits")
        if limits is not None:
            arr = np.asarray(limits, dtype=float)
            if len(arr) != 2 * n or not np.all(np.isfinite(arr)):
                raise ConfigError(
                    f"position_limits = {limits!r}: expected {2 * n} finite numbers (lower and "
                    "upper per joint, in joint order)"
                )
            arr = arr.reshape(n, 2)
            bad = np.flatnonzero(arr[:, 0] >= arr[:, 1])
            if bad.size:
                raise ConfigError(
                    f"position_limits of {node.joints[bad[0]]}: lower {arr[bad[0], 0]:g} is not "
                    f"below upper {arr[bad[0], 1]:g}"
                )
            limits = arr
        self.position_limits = limits
        self.allow_partial = bool(node.get_parameter("allow_partial_joints_goal").value)
        self.monitor = ToleranceMonitor(Tolerances(
            path=np.array([node.get_parameter(f"constraints.{j}.trajectory").value
                           for j in node.joints]),
            goal=np.array([node.get_parameter(f"constraints.{j}.goal").value
                           for j in node.joints]),
            goal_time=float(node.get_parameter("constraints.goal_time").value),
        ))  # fmt: skip
        path = node.get_parameter("trajectory_file").value
        self._file_command = None
        if path:
            command = read_trajectory_file(path, node.joints, allow_partial=self.allow_partial,
                                           position_limits=limits)  # fmt: skip
            start = None if command.start is None else round(command.start * 1e9)
            self._file_command = (command, start)

    def activate(self) -> None:
        self._sub = self.node.create_subscription(
            JointTrajectory, "~/joint_trajectory", self._on_message, TRAJECTORY_QOS
        )

    def begin_run(self) -> None:
        """A new run (activation, a restarted plant): no trajectory followed, the
        ``trajectory_file`` pending from its first state."""
        self._pending = self._file_command
        self._start_ns = 0
        self.state, self.reason = "none", ""
        if self._pending is not None:
            self._report("pending", "the trajectory_file")

    def deactivate(self) -> None:
        self.node.destroy_subscription(self._sub)
        self._pending = None

    # -- receiving ----------------------------------------------------------------------------

    def _on_message(self, msg: JointTrajectory) -> None:
        self.received += 1
        node = self.node
        try:
            command, stamp_ns = command_from_message(
                msg, node.joints, allow_partial=self.allow_partial,
                position_limits=self.position_limits,
            )  # fmt: skip
            last = node.last_stamp_ns
            if stamp_ns is not None and last is not None:
                end_ns = stamp_ns + round(command.duration * 1e9)
                if end_ns < last:
                    raise TrajectoryRejectedError(
                        f"it ends at state time {end_ns / 1e9:.6f} s, before the current "
                        f"state's {last / 1e9:.6f} s"
                    )
            if node.schedule is not None and last is not None:  # speed, from the best estimate
                check_speed(self._plan(command, stamp_ns, last), node.joints, node.max_speed)
        except TrajectoryRejectedError as err:
            self._reject(err)
            return
        self._pending = (command, stamp_ns)
        start = "the next state" if stamp_ns is None else f"state time {stamp_ns / 1e9:.6f} s"
        self._report(
            "pending", f"{len(command.times)} points, {command.duration:g} s, from {start}"
        )

    def _reject(self, err: TrajectoryRejectedError) -> None:
        self.rejected += 1
        self.node.get_logger().error(f"trajectory rejected: {err}; the current one continues")
        self._report("rejected", str(err), keep_state=True)

    def _start_ns_of(self, start_ns: int | None, stamp_ns: int) -> int:
        """State time (ns) at which a command stamped ``start_ns`` starts when the state at
        ``stamp_ns`` is the next one: its stamp, else ``stamp_ns``; never before the active
        trajectory's start."""
        return max(stamp_ns if start_ns is None else start_ns, self._start_ns)

    def _plan(
        self, command: TrajectoryCommand, start_ns: int | None, stamp_ns: int
    ) -> TrajectoryPlan:
        node = self.node
        start = self._start_ns_of(start_ns, stamp_ns)
        return node.schedule.planned(command, node.joints, (start - node.t0_ns) / 1e9)

    # -- each state ---------------------------------------------------------------------------

    def on_state(self, stamp_ns: int, t: float) -> None:
        """Start the pending trajectory when its time has come (called before the reference
        of the state at ``stamp_ns`` is evaluated)."""
        if self._pending is None:
            return
        command, start_ns = self._pending
        if start_ns is not None and stamp_ns < start_ns:
            return
        self._pending = None
        node = self.node
        try:
            trajectory_plan = self._plan(command, start_ns, stamp_ns)
            check_speed(trajectory_plan, node.joints, node.max_speed)
        except TrajectoryRejectedError as err:
            self._reject(err)
            return
        self._follow(command, trajectory_plan, self._start_ns_of(start_ns, stamp_ns))
        self.monitor.start()
        self._report("active", f"{len(command.times)} points until state time "
                               f"{self._start_ns / 1e9 + command.duration:.6f} s")  # fmt: skip

    def _follow(self, command: TrajectoryCommand, trajectory_plan: TrajectoryPlan, start_ns: int):
        """Follow ``trajectory_plan`` (of ``command``, from state time ``start_ns``) and say so
        on ``~/active_trajectory``."""
        self._start_ns = start_ns
        self.node.schedule.replace(trajectory_plan)
        self._active_pub.publish(msg_from_command(command, self._start_ns))

    def check_tolerances(self, stamp_ns: int, t: float, q: np.ndarray, ref: Reference) -> None:
        """Path and goal tolerances of the active trajectory against the measured ``q``."""
        node = self.node
        trajectory_plan = node.schedule.plan
        if trajectory_plan is None or self.monitor.state != "active":
            return
        event = self.monitor.check(trajectory_plan, t, q, ref)
        if event is None:
            return
        logger = node.get_logger()
        if event == "path_violated":
            j, error = self.monitor.violation
            why = (
                f"{node.joints[j]} is {error:.4g} rad from its reference (path tolerance "
                f"{self.monitor.tolerances.path[j]:g} rad) at state time {stamp_ns / 1e9:.6f} s"
            )
            logger.error(f"path tolerance violated: {why}; holding the measured position")
            hold = make_command(node.joints, [(0.0, q.tolist(), [], [])], node.joints)
            next_ns = stamp_ns + round(node.h * 1e9)  # from the next state on
            self._start_ns = max(self._start_ns, next_ns)
            self._follow(
                hold,
                node.schedule.planned(hold, node.joints, (next_ns - node.t0_ns) / 1e9),
                next_ns,
            )
            self._report("path_violated", why)
        elif event == "goal_reached":
            logger.info(f"goal reached at state time {stamp_ns / 1e9:.6f} s")
            self._report("goal_reached", f"at state time {stamp_ns / 1e9:.6f} s")
        else:
            j, error = self.monitor.violation
            why = (f"{node.joints[j]} is {error:.4g} rad from its goal (goal tolerance "
                   f"{self.monitor.tolerances.goal[j]:g} rad) {self.monitor.tolerances.goal_time:g}"
                   " s after the last point")  # fmt: skip
            logger.warning(f"goal not reached: {why}")
            self._report("goal_missed", why)

    # -- reports ------------------------------------------------------------------------------

    def _report(self, state: str, reason: str, keep_state: bool = False) -> None:
        if not keep_state:
            self.state = state
        self.reason = reason
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if state in ("rejected", "path_violated")
            else DiagnosticStatus.WARN if state == "goal_missed" else DiagnosticStatus.OK,
            name="tde_control: controller trajectory",
            message=state,
            hardware_id="tde_control",
            values=[KeyValue(key=k, value=str(v)) for k, v in (
                ("event", state), ("reason", reason), ("trajectories_received", self.received),
                ("rejected_trajectories", self.rejected),
                ("start_stamp_ns", self._start_ns),
                ("end_stamp_ns", self._end_ns()),
            )],
        )  # fmt: skip
        self._status_pub.publish(status)

    def _end_ns(self) -> int:
        trajectory_plan = self.node.schedule.plan if self.node.schedule is not None else None
        if trajectory_plan is None:
            return 0
        return self._start_ns + round(float(trajectory_plan.knots[-1]) * 1e9)

    def diagnostics(self) -> Iterator[tuple[str, Any]]:
        """The keys of ``/diagnostics``: counters, the active trajectory's start stamp,
        progress, time left and tolerance state."""
        node = self.node
        last = node.last_stamp_ns
        end = self._end_ns()
        progress = time_left = ""
        if end and last is not None:
            span = end - self._start_ns
            progress = f"{min(1.0, max(0.0, (last - self._start_ns) / span)) if span else 1.0:.3f}"
            time_left = f"{max(0, end - last) / 1e9:.3f}"
        yield from (
            ("trajectories_received", self.received),
            ("rejected_trajectories", self.rejected),
            ("trajectory_state", self.state),
            ("trajectory_start_stamp_ns", self._start_ns if end else ""),
            ("trajectory_progress", progress),
            ("trajectory_time_left_s", time_left),
        )

    def summary(self) -> str:
        return f"trajectories_received={self.received} rejected_trajectories={self.rejected}"
