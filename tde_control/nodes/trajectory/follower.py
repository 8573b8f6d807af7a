"""The trajectory the controller follows, whichever input it came from (docs/trajectories.md).

An input (the ``~/joint_trajectory`` topic, a FollowJointTrajectory goal, the
``trajectory_file``) validates a command with :meth:`TrajectoryFollower.validate` and hands it
to :meth:`TrajectoryFollower.submit`; it becomes the pending trajectory, started at its stamp (a
zero stamp: the next state) and planned then from the current desired state, so it blends in.
Until then the current reference runs. A command submitted with a :class:`TrajectoryListener`
(an action goal) is told how it ended: preempted at once by the next submission, rejected at
its start, the goal reached or missed, the path violated, or the controller deactivated.
:meth:`TrajectoryFollower.cancel` brings the motion to rest (:func:`stop_command`).

Out: ``~/active_trajectory`` (JointTrajectory, transient local): every trajectory the controller
starts to follow, its ``header.stamp`` the state time it started at, including the hold that a
path-tolerance violation begins (one point at time 0: the measured position) and a cancel's
stop; a bag with it replays bit for bit. ``~/trajectory_status`` (DiagnosticStatus, transient
local): one message per event (``pending``, ``rejected``, ``active``, ``path_violated``,
``goal_reached``, ``goal_missed``, ``stopping``), what ``tde send-trajectory`` follows.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tde_control.control.joint_trajectory import (
    ToleranceMonitor,
    Tolerances,
    TrajectoryCommand,
    TrajectoryPlan,
    TrajectoryRejectedError,
    check_speed,
    make_command,
    read_trajectory_file,
    stop_command,
)
from tde_control.control.trajectory import Reference
from tde_control.errors import ConfigError
from tde_control.nodes.common import EVENT_QOS, ns_to_stamp, optional_value
from tde_control.nodes.trajectory.host import TrajectoryHost

__all__ = ["TrajectoryFollower", "TrajectoryListener", "msg_from_command", "trajectory_point"]


class TrajectoryListener(Protocol):
    """Told what became of a submitted trajectory (an action goal)."""

    def started(self) -> None:
        """It is followed from this state on."""

    def ended(self, outcome: str, why: str) -> None:
        """It ended: ``goal_reached``, ``goal_missed``, ``path_violated``, ``rejected`` (at its
        start), ``preempted`` or ``stopped`` (deactivation, a new run); nothing more is said."""


@dataclass(frozen=True)
class _Pending:
    """A trajectory to start: its command (None: a stop from the desired state then), start
    stamp (ns; None: the next state), tolerances (None: none checked), input and listener."""

    command: TrajectoryCommand | None
    start_ns: int | None
    tolerances: Tolerances | None
    source: str
    listener: TrajectoryListener | None = None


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


def trajectory_point(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None
) -> JointTrajectoryPoint:
    """A JointTrajectoryPoint of positions, velocities and (given) accelerations."""
    point = JointTrajectoryPoint()
    point.positions = q.tolist()
    point.velocities = qd.tolist()
    if qdd is not None:
        point.accelerations = qdd.tolist()
    return point


class TrajectoryFollower:
    """The pending and active trajectory of the controller, their tolerances and reports."""

    def __init__(self, node: TrajectoryHost) -> None:
        self.node = node
        self.received = 0
        self.rejected = 0
        self.state = "none"
        self.reason = ""
        self._pending: _Pending | None = None
        self._file: _Pending | None = None
        self._listener: TrajectoryListener | None = None  # of the active trajectory
        self._start_ns = 0  # state time at which the active trajectory started
        self._active_pub = node.create_publisher(JointTrajectory, "~/active_trajectory", EVENT_QOS)
        self._status_pub = node.create_publisher(DiagnosticStatus, "~/trajectory_status", EVENT_QOS)
        self.defaults = Tolerances(np.zeros(0), np.zeros(0))
        self.monitor = ToleranceMonitor(self.defaults)
        self.position_limits: np.ndarray | None = None
        self.allow_partial = False
        self.stop_time = 0.2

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
        self.stop_time = float(node.get_parameter("cancel_stop_time").value)
        stopped = float(node.get_parameter("constraints.stopped_velocity_tolerance").value)
        self.defaults = Tolerances(
            path=np.array([node.get_parameter(f"constraints.{j}.trajectory").value
                           for j in node.joints]),
            goal=np.array([node.get_parameter(f"constraints.{j}.goal").value
                           for j in node.joints]),
            goal_time=float(node.get_parameter("constraints.goal_time").value),
            goal_velocity=np.full(n, stopped),
        )  # fmt: skip
        self.monitor = ToleranceMonitor(self.defaults)
        path = node.get_parameter("trajectory_file").value
        self._file = None
        if path:
            command = read_trajectory_file(path, node.joints, allow_partial=self.allow_partial,
                                           position_limits=limits)  # fmt: skip
            start = None if command.start is None else round(command.start * 1e9)
            self._file = _Pending(command, start, self.defaults, "the trajectory_file")

    def begin_run(self) -> None:
        """A new run (activation, a restarted plant): no trajectory followed, the
        ``trajectory_file`` pending from its first state."""
        self._end_listener(self._pending_listener(), "stopped", "a new run of the plant began")
        self._end_listener(self._listener, "stopped", "a new run of the plant began")
        self._pending, self._listener = self._file, None
        self._start_ns = 0
        self.state, self.reason = "none", ""
        if self._pending is not None:
            self._report("pending", "the trajectory_file")

    def deactivate(self, why: str) -> None:
        """Nothing pending or followed any more; a listener is told ``why``."""
        self._end_listener(self._pending_listener(), "stopped", why)
        self._end_listener(self._listener, "stopped", why)
        self._pending, self._listener = None, None

    # -- receiving ----------------------------------------------------------------------------

    def validate(self, command: TrajectoryCommand, stamp_ns: int | None) -> None:
        """TrajectoryRejectedError when a command (validated by ``make_command``) stamped
        ``stamp_ns`` cannot be followed now: it ends before the current state, or a segment
        is faster than ``max_joint_speed`` as planned from the current best estimate."""
        node = self.node
        last = node.last_stamp_ns
        if stamp_ns is not None and last is not None:
            end_ns = stamp_ns + round(command.duration * 1e9)
            if end_ns < last:
                raise TrajectoryRejectedError(
                    f"it ends at state time {end_ns / 1e9:.6f} s, before the current "
                    f"state's {last / 1e9:.6f} s"
                )
        if node.schedule is not None and last is not None:
            check_speed(self._plan(command, stamp_ns, last), node.joints, node.max_speed)

    def submit(
        self,
        command: TrajectoryCommand,
        stamp_ns: int | None,
        source: str,
        *,
        tolerances: Tolerances | None = None,
        listener: TrajectoryListener | None = None,
    ) -> None:
        """Make a validated command the pending one (``tolerances`` None: the node's). The
        trajectory it replaces is preempted now (its listener told), and followed until the
        new one starts."""
        self.received += 1
        self._preempt(f"preempted by a new {'goal' if listener is not None else source}")
        self._pending = _Pending(command, stamp_ns, tolerances or self.defaults, source, listener)
        start = "the next state" if stamp_ns is None else f"state time {stamp_ns / 1e9:.6f} s"
        self._report(
            "pending", f"{len(command.times)} points, {command.duration:g} s, from {start}"
        )

    def reject(self, err: TrajectoryRejectedError, source: str) -> None:
        """Count, log at ERROR and report a trajectory that is not followed."""
        self.received += 1
        self.rejected += 1
        self.node.get_logger().error(f"{source} rejected: {err}; the current one continues")
        self._report("rejected", str(err), keep_state=True)

    def cancel(self, listener: TrajectoryListener) -> bool:
        """Stop ``listener``'s trajectory (pending or active): from the next state the desired
        state comes to rest in ``cancel_stop_time`` and holds. False when it is neither."""
        if listener is self._pending_listener():
            self._pending = None
        elif listener is self._listener:
            self._listener = None
        else:
            return False
        self.monitor.state = "none"
        self._pending = _Pending(None, None, None, "a cancel")
        self._report("stopping", f"cancelled: to rest in {self.stop_time:g} s")
        return True

    def _pending_listener(self) -> TrajectoryListener | None:
        return self._pending.listener if self._pending is not None else None

    def _preempt(self, why: str) -> None:
        self._end_listener(self._pending_listener(), "preempted", why)
        self._end_listener(self._listener, "preempted", why)
        self._listener = None

    @staticmethod
    def _end_listener(listener: TrajectoryListener | None, outcome: str, why: str) -> None:
        if listener is not None:
            listener.ended(outcome, why)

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

    def on_state(self, stamp_ns: int) -> None:
        """Start the pending trajectory when its time has come (called before the reference
        of the state at ``stamp_ns`` is evaluated)."""
        pending = self._pending
        if pending is None or (pending.start_ns is not None and stamp_ns < pending.start_ns):
            return
        self._pending = None
        node = self.node
        command = pending.command
        if command is None:  # a cancel: to rest from the desired state now
            start = self._start_ns_of(None, stamp_ns)
            current = node.schedule.evaluate((start - node.t0_ns) / 1e9)
            command = stop_command(current, node.joints, self.stop_time)
            self._follow(command, self._plan(command, None, stamp_ns), start)
            return
        try:
            trajectory_plan = self._plan(command, pending.start_ns, stamp_ns)
            check_speed(trajectory_plan, node.joints, node.max_speed)
        except TrajectoryRejectedError as err:
            self.rejected += 1
            node.get_logger().error(f"{pending.source} rejected at its start: {err}")
            self._report("rejected", str(err), keep_state=True)
            self._end_listener(pending.listener, "rejected", str(err))
            return
        self._follow(command, trajectory_plan, self._start_ns_of(pending.start_ns, stamp_ns))
        self.monitor.start(pending.tolerances)
        self._listener = pending.listener
        self._report("active", f"{len(command.times)} points until state time "
                               f"{self._start_ns / 1e9 + command.duration:.6f} s")  # fmt: skip
        if self._listener is not None:
            self._listener.started()

    def _follow(self, command: TrajectoryCommand, trajectory_plan: TrajectoryPlan, start_ns: int):
        """Follow ``trajectory_plan`` (of ``command``, from state time ``start_ns``) and say so
        on ``~/active_trajectory``."""
        self._start_ns = start_ns
        self.node.schedule.replace(trajectory_plan)
        self._active_pub.publish(msg_from_command(command, self._start_ns))

    def check_tolerances(
        self, stamp_ns: int, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference
    ) -> None:
        """Path and goal tolerances of the active trajectory against the measured state."""
        node = self.node
        trajectory_plan = node.schedule.plan
        if trajectory_plan is None or self.monitor.state != "active":
            return
        event = self.monitor.check(trajectory_plan, t, q, ref, qd)
        if event is None:
            return
        logger = node.get_logger()
        j, error, what = self.monitor.violation or (0, 0.0, "")
        unit = "rad" if what == "position" else "rad/s"
        if event == "path_violated":
            why = (
                f"{node.joints[j]} {what} is {error:.4g} {unit} from its reference (path "
                f"tolerance {self.monitor.limit():g} {unit}) at state time {stamp_ns / 1e9:.6f} s"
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
        elif event == "goal_reached":
            why = f"goal reached at state time {stamp_ns / 1e9:.6f} s"
            logger.info(why)
        else:
            off = "from its goal" if what == "position" else "moving (at rest below"
            why = (f"{node.joints[j]} {what} is {error:.4g} {unit} {off} "
                   f"{'(goal tolerance ' if what == 'position' else ''}"
                   f"{self.monitor.limit():g} {unit}) {self.monitor.tolerances.goal_time:g} s "
                   f"after the last point, at state time {stamp_ns / 1e9:.6f} s")  # fmt: skip
            logger.warning(f"goal not reached: {why}")
        self._report(event, why)
        listener, self._listener = self._listener, None
        self._end_listener(listener, event, why)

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
