"""Commanded trajectories: waypoints in, a reference ``q_d(t)`` with two derivatives out.

The content of a ``trajectory_msgs/JointTrajectory`` (or of a trajectory file) without ROS:
:class:`TrajectoryCommand`. :func:`make_command` builds one from plain lists and rejects what
joint_trajectory_controller (JTC, ros2_controllers jazzy) rejects and more (duplicated names,
NaN/Inf, positions outside limits; docs/trajectories.md has the table), raising
:class:`TrajectoryRejectedError` with the reason and the point index. :func:`plan` turns a
command into a :class:`TrajectoryPlan` that starts at the **current desired** state (position,
velocity and acceleration of the reference it replaces), so a new trajectory blends in without
a jump in any of the three: the segment into the first point is a quintic whenever that state
moves. Segments between points are interpolated by the fields the points give: positions only
linear, positions and velocities cubic Hermite, all three quintic Hermite; after the last point
its position is held with zero velocity and acceleration.

:class:`ReferenceSchedule` is the reference a controller follows: a preset
(:mod:`~tde_control.control.trajectory`) until a command replaces it, then each command from its
start time on; it implements the :class:`~tde_control.control.trajectory.Trajectory` protocol,
so the controller node, ``tde sim`` (the batched engine) and replay evaluate the same object.
:class:`ToleranceMonitor` checks path and goal tolerances as JTC does (:meth:`Tolerances.resolved`:
a FollowJointTrajectory goal's over the controller's); :func:`stop_command` brings a cancelled
motion to rest without a jump.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from tde_control.control.trajectory import Reference, Trajectory
from tde_control.errors import ConfigError

__all__ = [
    "DEFAULT_MAX_JOINT_SPEED",
    "ReferenceSchedule",
    "ToleranceMonitor",
    "Tolerances",
    "TrajectoryCommand",
    "TrajectoryPlan",
    "TrajectoryRejectedError",
    "check_speed",
    "command_from_message",
    "commanded_reference",
    "make_command",
    "plan",
    "read_trajectory_file",
    "stop_command",
]

SPEED_SAMPLES = 64  # intervals per segment at which max_joint_speed is checked
DEFAULT_MAX_JOINT_SPEED = 20.0  # rad/s: the controller's max_joint_speed default


class TrajectoryRejectedError(ConfigError):
    """A trajectory that is not followed; ``reason`` says why, ``point`` which point (or None)."""

    def __init__(self, reason: str, point: int | None = None) -> None:
        super().__init__(reason if point is None else f"point {point}: {reason}")
        self.reason = reason
        self.point = point


@dataclass(frozen=True)
class TrajectoryCommand:
    """Waypoints for some of a controller's joints (a JointTrajectory's content).

    ``times`` (K,) are the points' ``time_from_start`` (s, strictly increasing, >= 0);
    ``positions`` (K, m) for the m ``joint_names``; ``velocities`` and ``accelerations`` (K, m)
    or None (not given); ``start`` the state time (s) at which it starts, or None for the next
    state received.
    """

    joint_names: tuple[str, ...]
    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64] | None = None
    accelerations: NDArray[np.float64] | None = None
    start: float | None = None

    @property
    def fields(self) -> int:
        """1 (positions), 2 (and velocities) or 3 (and accelerations)."""
        return 1 + (self.velocities is not None) + (self.accelerations is not None)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def as_dict(self) -> dict[str, Any]:
        """The trajectory file's content (:func:`read_trajectory_file` reads it back)."""
        points = []
        for k, t in enumerate(self.times):
            point: dict[str, Any] = {"time_from_start": float(t)}
            point["positions"] = self.positions[k].tolist()
            for name in ("velocities", "accelerations"):
                values = getattr(self, name)
                if values is not None:
                    point[name] = values[k].tolist()
            points.append(point)
        out: dict[str, Any] = {"joint_names": list(self.joint_names)}
        if self.start is not None:
            out["start_time"] = self.start
        return {**out, "points": points}


def _field(points: Sequence[Sequence[Any]], which: int, name: str, m: int) -> NDArray | None:
    """The (K, m) array of one field of every point, None when no point gives it."""
    given = [len(p[which]) > 0 for p in points]
    if not any(given):
        return None
    if not all(given):
        first = given.index(not given[0])
        raise TrajectoryRejectedError(
            f"{'has' if given[first] else 'has no'} {name} where point 0 "
            f"{'has' if given[0] else 'has none'}: every point gives the same fields",
            first,
        )
    for k, p in enumerate(points):
        if len(p[which]) != m:
            raise TrajectoryRejectedError(f"{len(p[which])} {name} for {m} joint names", k)
    return np.array([p[which] for p in points], dtype=float)


def make_command(
    joint_names: Sequence[str],
    points: Sequence[tuple[float, Sequence[float], Sequence[float], Sequence[float]]],
    joints: Sequence[str],
    *,
    start: float | None = None,
    allow_partial: bool = False,
    position_limits: ArrayLike | None = None,
) -> TrajectoryCommand:
    """Validate waypoints for a controller of ``joints`` and build the command.

    ``points``: ``(time_from_start, positions, velocities, accelerations)`` each, an empty
    sequence for a field not given. ``position_limits``: (n, 2) lower and upper bound per joint
    of ``joints``, or None. Raises :class:`TrajectoryRejectedError` (the first reason found).
    """
    names = tuple(joint_names)
    if not names:
        raise TrajectoryRejectedError("no joint names")
    if not points:
        raise TrajectoryRejectedError("no points")
    duplicated = sorted({j for j in names if names.count(j) > 1})
    if duplicated:
        raise TrajectoryRejectedError(f"joint names given twice: {', '.join(duplicated)}")
    unknown = [j for j in names if j not in joints]
    if unknown:
        raise TrajectoryRejectedError(
            f"unknown joints {', '.join(unknown)} (this controller's: {', '.join(joints)})"
        )
    missing = [j for j in joints if j not in names]
    if missing and not allow_partial:
        raise TrajectoryRejectedError(
            f"joints {', '.join(missing)} missing (allow_partial_joints_goal is false)"
        )
    m = len(names)
    positions = _field(points, 1, "positions", m)
    if positions is None:
        raise TrajectoryRejectedError("no positions", 0)
    velocities = _field(points, 2, "velocities", m)
    accelerations = _field(points, 3, "accelerations", m)
    if accelerations is not None and velocities is None:
        raise TrajectoryRejectedError("accelerations without velocities", 0)
    times = np.array([p[0] for p in points], dtype=float)
    for k in range(len(points)):
        arrays = [times[k : k + 1]] + [
            a[k] for a in (positions, velocities, accelerations) if a is not None
        ]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise TrajectoryRejectedError("NaN or Inf in time_from_start or a field", k)
    if start is not None and not math.isfinite(start):
        raise TrajectoryRejectedError(f"start stamp {start!r} is not finite")
    if times[0] < 0:
        raise TrajectoryRejectedError(f"time_from_start {times[0]:g} s is negative", 0)
    later = np.diff(times) > 0
    if not np.all(later):
        k = int(np.argmin(later)) + 1
        raise TrajectoryRejectedError(
            f"time_from_start {times[k]:g} s is not after the previous point's "
            f"{times[k - 1]:g} s (strictly increasing)",
            k,
        )
    if position_limits is not None:
        limits = np.asarray(position_limits, dtype=float)
        for col, name in enumerate(names):
            lo, hi = limits[list(joints).index(name)]
            bad = np.flatnonzero((positions[:, col] < lo) | (positions[:, col] > hi))
            if bad.size:
                k = int(bad[0])
                raise TrajectoryRejectedError(
                    f"{name} position {positions[k, col]:g} rad outside position_limits "
                    f"[{lo:g}, {hi:g}]",
                    k,
                )
    last = len(points) - 1
    for values, what in ((velocities, "velocity"), (accelerations, "acceleration")):
        if values is not None and np.any(values[last] != 0):
            raise TrajectoryRejectedError(
                f"the last point has a non-zero {what}: the hold after it would jump", last
            )
    return TrajectoryCommand(names, times, positions, velocities, accelerations, start)


def command_from_message(
    msg: Any,
    joints: Sequence[str],
    *,
    allow_partial: bool = False,
    position_limits: ArrayLike | None = None,
) -> tuple[TrajectoryCommand, int | None]:
    """A ``trajectory_msgs/JointTrajectory`` (rclpy's or a bag reader's: any object with its
    fields) as a validated command and its start stamp (ns; None for a zero stamp, the next
    state). Points' ``effort`` is not used. Raises :class:`TrajectoryRejectedError`."""
    # (sec * 1e9 + nanosec) / 1e9, not sec + nanosec * 1e-9: a time written as round(t * 1e9)
    # ns reads back as t (0.3 s stays 0.3, not 0.30000000000000004)
    points = [
        ((p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec) / 1e9,
         p.positions, p.velocities, p.accelerations)
        for p in msg.points
    ]  # fmt: skip
    stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    command = make_command(
        list(msg.joint_names), points, joints,
        start=stamp_ns / 1e9 if stamp_ns else None,
        allow_partial=allow_partial, position_limits=position_limits,
    )  # fmt: skip
    return command, stamp_ns or None


def _coefficients(
    duration: float,
    p0: NDArray, v0: NDArray, a0: NDArray,
    p1: NDArray, v1: NDArray, a1: NDArray,
    degree: int,
) -> NDArray[np.float64]:  # fmt: skip
    """Power-basis coefficients (6, n) in tau = t - segment start of the segment's polynomial
    that meets both ends in position (degree 1), and velocity (3), and acceleration (5)."""
    T = duration
    d = p1 - p0
    c = np.zeros((6, len(p0)))
    c[0] = p0
    if degree == 1:
        c[1] = d / T
    elif degree == 3:
        c[1] = v0
        c[2] = (3.0 * d - (2.0 * v0 + v1) * T) / T**2
        c[3] = (-2.0 * d + (v0 + v1) * T) / T**3
    else:
        c[1] = v0
        c[2] = 0.5 * a0
        c[3] = (20.0 * d - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / (2.0 * T**3)
        c[4] = (-30.0 * d + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / (
            2.0 * T**4
        )
        c[5] = (12.0 * d - 6.0 * (v1 + v0) * T + (a1 - a0) * T**2) / (2.0 * T**5)
    return c


@dataclass(frozen=True)
class TrajectoryPlan:
    """The interpolated command for every joint of the controller, in time since its start.

    Segment ``s`` runs from ``knots[s]`` to ``knots[s + 1]`` (s) with the polynomial
    ``coefficients[s]`` (6, n) in ``tau = t - knots[s]``; ``degrees[s]`` is 1, 3 or 5; the
    point it ends at is ``points[s]`` (the index in the command). After the last knot the last
    position is held. ``start`` is the state time (s) of ``t = 0``.
    """

    start: float
    knots: NDArray[np.float64]
    coefficients: NDArray[np.float64]
    degrees: tuple[int, ...]
    points: tuple[int, ...]
    final: NDArray[np.float64]
    name: str = field(default="joint_trajectory", init=False)

    @property
    def end(self) -> float:
        """State time (s) of the last point."""
        return self.start + float(self.knots[-1])

    def evaluate(self, t: float) -> Reference:
        """The reference ``t`` s after the start (``t >= 0``)."""
        if t >= self.knots[-1]:
            zero = np.zeros(len(self.final))
            return Reference(self.final.copy(), zero, zero.copy())
        s = max(0, bisect.bisect_right(self.knots, t) - 1)
        tau = t - float(self.knots[s])
        c = self.coefficients[s]
        q = ((((c[5] * tau + c[4]) * tau + c[3]) * tau + c[2]) * tau + c[1]) * tau + c[0]
        qd = (((5.0 * c[5] * tau + 4.0 * c[4]) * tau + 3.0 * c[3]) * tau + 2.0 * c[2]) * tau + c[1]
        qdd = ((20.0 * c[5] * tau + 12.0 * c[4]) * tau + 6.0 * c[3]) * tau + 2.0 * c[2]
        return Reference(q, qd, qdd)

    def max_speeds(self) -> NDArray[np.float64]:
        """(S, n): the largest |velocity| of each segment and joint, sampled at
        :data:`SPEED_SAMPLES` + 1 points of the segment (ends included)."""
        widths = np.diff(self.knots)
        frac = np.linspace(0.0, 1.0, SPEED_SAMPLES + 1)
        tau = widths[:, None] * frac[None, :]  # (S, P)
        c = self.coefficients  # (S, 6, n)
        powers = np.stack([k * tau ** max(k - 1, 0) for k in range(6)], axis=1)  # (S, 6, P)
        v = np.einsum("skp,skn->spn", powers, c)
        return np.abs(v).max(axis=1)


def plan(
    command: TrajectoryCommand, joints: Sequence[str], start: float, current: Reference
) -> TrajectoryPlan:
    """The plan of ``command`` for a controller of ``joints``, starting at state time ``start``
    (s) from ``current``, the desired state of the reference it replaces at that time.

    Joints the command does not name hold their current desired position. A first point at
    ``time_from_start`` 0 is reached at once (no segment into it: a jump, as JTC).
    """
    n = len(joints)
    cols = [command.joint_names.index(j) if j in command.joint_names else -1 for j in joints]

    def full(values: NDArray | None, fill: NDArray) -> NDArray:
        out = np.repeat(fill[None, :], len(command.times), axis=0)
        if values is not None:
            for i, col in enumerate(cols):
                if col >= 0:
                    out[:, i] = values[:, col]
        return out

    zero = np.zeros(n)
    positions = full(command.positions, np.asarray(current.q, dtype=float))
    velocities = full(command.velocities, zero)
    accelerations = full(command.accelerations, zero)
    degree = (1, 3, 5)[command.fields - 1]
    starts_moving = bool(np.any(current.qd != 0) or np.any(current.qdd != 0))
    knots = [0.0]
    coefficients, degrees, points = [], [], []
    p, v, a = (np.asarray(x, dtype=float) for x in current)
    for k, t in enumerate(command.times):
        if t <= knots[-1]:  # a first point at time_from_start 0: reached at once
            p, v, a = positions[k], velocities[k], accelerations[k]
            continue
        d = 5 if (k == 0 and starts_moving) else degree
        coefficients.append(
            _coefficients(t - knots[-1], p, v, a, positions[k], velocities[k], accelerations[k], d)
        )
        degrees.append(d)
        points.append(k)
        knots.append(float(t))
        p, v, a = positions[k], velocities[k], accelerations[k]
    return TrajectoryPlan(
        start=float(start),
        knots=np.array(knots),
        coefficients=np.array(coefficients).reshape(len(coefficients), 6, n),
        degrees=tuple(degrees),
        points=tuple(points),
        final=positions[-1].copy(),
    )


def check_speed(trajectory_plan: TrajectoryPlan, joints: Sequence[str], max_speed: float) -> None:
    """TrajectoryRejectedError when a segment's interpolated speed exceeds ``max_speed`` (rad/s)."""
    if not len(trajectory_plan.degrees):
        return
    speeds = trajectory_plan.max_speeds()
    if np.all(speeds <= max_speed):
        return
    s, j = np.unravel_index(int(np.argmax(speeds > max_speed)), speeds.shape)
    raise TrajectoryRejectedError(
        f"the segment into it moves {joints[j]} at {speeds[s, j]:.4g} rad/s > max_joint_speed "
        f"{max_speed:g} rad/s",
        trajectory_plan.points[s],
    )


def commanded_reference(
    base: Trajectory,
    commands: TrajectoryCommand | Sequence[TrajectoryCommand],
    joints: Sequence[str],
    max_speed: float = DEFAULT_MAX_JOINT_SPEED,
) -> ReferenceSchedule:
    """``base`` until the first command starts (its ``start``, or t = 0), then each command from
    its start on: the reference of an in-process run given trajectory files, as the controller
    node follows them when received in time (TrajectoryRejectedError for a segment faster than
    ``max_speed``, or starts that do not increase)."""
    schedule = ReferenceSchedule(base, keep=True)
    for k, command in enumerate([commands] if isinstance(commands, TrajectoryCommand)
                                else commands):  # fmt: skip
        start = command.start or 0.0
        if k and start <= schedule.active[0]:
            raise TrajectoryRejectedError(
                f"trajectory {k} starts at {start:g} s, not after the previous one"
            )
        trajectory_plan = schedule.planned(command, joints, start)
        check_speed(trajectory_plan, joints, max_speed)
        schedule.replace(trajectory_plan)
    return schedule


class ReferenceSchedule:
    """The reference a controller follows: ``base`` until a command replaces it.

    Times are seconds of the controller's reference clock (the time since its first state).
    :meth:`replace` starts a plan at a time from the schedule's own desired state there (a
    command of one point at time 0 holds that point). Entries older than the one replaced are
    dropped (a node's memory stays bounded) unless ``keep``: then every time can be evaluated.
    """

    def __init__(self, base: Trajectory, keep: bool = False) -> None:
        self._entries: list[tuple[float, Trajectory]] = [(-math.inf, base)]
        self._keep = keep

    @property
    def active(self) -> tuple[float, Trajectory]:
        """(start time, trajectory) of the latest entry."""
        return self._entries[-1]

    @property
    def plan(self) -> TrajectoryPlan | None:
        """The latest entry when it is a commanded trajectory."""
        entry = self._entries[-1][1]
        return entry if isinstance(entry, TrajectoryPlan) else None

    def evaluate(self, t: float) -> Reference:
        start, trajectory = next(
            e for e in reversed(self._entries) if t >= e[0] or e is self._entries[0]
        )
        if isinstance(trajectory, TrajectoryPlan):
            return trajectory.evaluate(t - start)
        return trajectory.evaluate(t)

    def planned(
        self, command: TrajectoryCommand, joints: Sequence[str], start: float
    ) -> TrajectoryPlan:
        """The plan ``command`` would follow from ``start`` (not scheduled)."""
        return plan(command, joints, start, self.evaluate(start))

    def replace(self, trajectory_plan: TrajectoryPlan) -> None:
        """Follow ``trajectory_plan`` from its start on (not before the latest entry's)."""
        self._append(trajectory_plan.start, trajectory_plan)

    def _append(self, start: float, trajectory: Trajectory) -> None:
        if start < self._entries[-1][0]:
            raise ValueError("a plan cannot start before the trajectory it replaces")
        kept = self._entries if self._keep else self._entries[-1:]
        self._entries = [*kept, (start, trajectory)]


@dataclass(frozen=True)
class Tolerances:
    """JTC's ``constraints``: per joint ``trajectory`` (path) and ``goal`` position tolerances
    (rad, 0 = not checked), ``goal_time`` (s after the last point, 0 = not checked), and per
    joint path and goal velocity tolerances (rad/s, 0 or None = not checked; the goal's is
    JTC's ``stopped_velocity_tolerance``: the speed below which a joint counts as at rest)."""

    path: NDArray[np.float64]
    goal: NDArray[np.float64]
    goal_time: float = 0.0
    path_velocity: NDArray[np.float64] | None = None
    goal_velocity: NDArray[np.float64] | None = None

    def resolved(
        self,
        joints: Sequence[str],
        path: Sequence[tuple[str, float, float, float]] = (),
        goal: Sequence[tuple[str, float, float, float]] = (),
        goal_time: float = 0.0,
    ) -> Tolerances:
        """These tolerances overridden by a goal's, joint by joint (``control_msgs``'
        ``JointTolerance`` rule, as JTC): ``(name, position, velocity, acceleration)`` each; a
        value > 0 replaces this one, 0 keeps it, < 0 turns the check off. ``goal_time`` the
        same. Accelerations are not checked (no measured acceleration; JTC checks them only
        with an acceleration state interface). Raises :class:`TrajectoryRejectedError` for a
        name that is not one of ``joints``, a name given twice, or a value that is not finite.
        """
        n = len(joints)
        zero = np.zeros(n)

        def override(
            defaults: tuple[NDArray, NDArray], given: Sequence[tuple[str, float, float, float]],
            what: str,
        ) -> tuple[NDArray, NDArray]:  # fmt: skip
            position, velocity = defaults[0].copy(), defaults[1].copy()
            seen: set[str] = set()
            for name, pos, vel, acc in given:
                if name not in joints:
                    raise TrajectoryRejectedError(
                        f"{what} tolerance for unknown joint {name!r} (this controller's: "
                        f"{', '.join(joints)})"
                    )
                if name in seen:
                    raise TrajectoryRejectedError(f"{what} tolerance of {name} given twice")
                seen.add(name)
                if not all(math.isfinite(v) for v in (pos, vel, acc)):
                    raise TrajectoryRejectedError(f"{what} tolerance of {name} is not finite")
                j = list(joints).index(name)
                for values, value in ((position, pos), (velocity, vel)):
                    if value > 0:
                        values[j] = value
                    elif value < 0:
                        values[j] = 0.0
            return position, velocity

        path_pos, path_vel = override((self.path, _or_zero(self.path_velocity, zero)), path, "path")
        goal_pos, goal_vel = override((self.goal, _or_zero(self.goal_velocity, zero)), goal, "goal")
        if not math.isfinite(goal_time):
            raise TrajectoryRejectedError("goal_time_tolerance is not finite")
        time = self.goal_time if goal_time == 0 else max(goal_time, 0.0)
        return Tolerances(path_pos, goal_pos, time, path_vel, goal_vel)


def _or_zero(values: NDArray | None, zero: NDArray) -> NDArray:
    return zero if values is None else np.asarray(values, dtype=float)


class ToleranceMonitor:
    """The tolerance state of the active plan: ``"active"``, ``"goal_reached"``,
    ``"goal_missed"`` (``goal_time`` passed outside ``goal``), ``"path_violated"``.

    Position errors are ``|q - q_d|``; on the path velocity errors ``|qd - qd_d|``; at the goal
    ``|q - q_final|`` and the speed ``|qd|``. The goal is reached only when every checked joint
    is within its tolerances at the same state.
    """

    def __init__(self, tolerances: Tolerances) -> None:
        self.tolerances = tolerances
        self.state = "none"
        # joint, error and what it is ("position" or "velocity") of a violation
        self.violation: tuple[int, float, str] | None = None

    def start(self, tolerances: Tolerances | None = None) -> None:
        """Monitor a new plan, with ``tolerances`` (None: the ones given before)."""
        if tolerances is not None:
            self.tolerances = tolerances
        self.state = "active"
        self.violation = None

    def limit(self) -> float:
        """The tolerance the last violation broke."""
        j, _, what = self.violation
        tol = self.tolerances
        if self.state == "path_violated":
            return float(tol.path[j] if what == "position" else tol.path_velocity[j])
        return float(tol.goal[j] if what == "position" else tol.goal_velocity[j])

    def check(
        self,
        trajectory_plan: TrajectoryPlan,
        t: float,
        q: NDArray,
        ref: Reference,
        qd: NDArray | None = None,
    ) -> str | None:
        """Update with the measured ``q`` (and ``qd``) against ``ref`` at reference time ``t``;
        returns the new state when it changed (once per plan: a path violation, the goal
        reached or missed)."""
        if self.state != "active":
            return None
        tol = self.tolerances
        if t <= trajectory_plan.end:
            over = _first_over(tol.path, np.abs(q - ref.q), tol.path_velocity,
                               None if qd is None else np.abs(qd - ref.qd))  # fmt: skip
            if over is not None:
                self.violation = over
                self.state = "path_violated"
                return self.state
            return None
        over = _first_over(tol.goal, np.abs(q - trajectory_plan.final), tol.goal_velocity,
                           None if qd is None else np.abs(qd))  # fmt: skip
        if over is None:
            self.state = "goal_reached"
            return self.state
        if tol.goal_time > 0 and t > trajectory_plan.end + tol.goal_time:
            self.violation = over
            self.state = "goal_missed"
            return self.state
        return None


def _first_over(
    position_tol: NDArray, position_error: NDArray,
    velocity_tol: NDArray | None, velocity_error: NDArray | None,
) -> tuple[int, float, str] | None:  # fmt: skip
    """(joint, error, what) of the first joint outside a checked (> 0) tolerance, or None."""
    over = (position_tol > 0) & (position_error > position_tol)
    if np.any(over):
        j = int(np.argmax(over))
        return j, float(position_error[j]), "position"
    if velocity_tol is not None and velocity_error is not None:
        over = (velocity_tol > 0) & (velocity_error > velocity_tol)
        if np.any(over):
            j = int(np.argmax(over))
            return j, float(velocity_error[j]), "velocity"
    return None


def stop_command(current: Reference, joints: Sequence[str], stop_time: float) -> TrajectoryCommand:
    """The command that brings the desired state ``current`` to rest in ``stop_time`` s: one
    point where its velocity, decaying as the cubic from ``(qd, qdd)`` to ``(0, 0)``, takes the
    position (``q + qd T / 2 + qdd T^2 / 12``), with zero velocity and acceleration; planned
    from ``current`` it is the quintic (here a quartic) that meets both ends in position,
    velocity and acceleration (:func:`plan`), then the hold of that position."""
    T = float(stop_time)
    q, qd, qdd = (np.asarray(x, dtype=float) for x in current)
    rest = q + qd * T / 2.0 + qdd * T**2 / 12.0
    zero = np.zeros(len(joints))
    return TrajectoryCommand(tuple(joints), np.array([T]), rest[None, :], zero[None, :],
                             zero[None, :])  # fmt: skip


def _points_of(data: Mapping[str, Any], source: str) -> list[tuple]:
    points = data.get("points")
    if not isinstance(points, list):
        raise ConfigError(f"{source}: 'points' must be a list of points")
    out = []
    for k, point in enumerate(points):
        if not isinstance(point, Mapping):
            raise ConfigError(f"{source}: point {k} is not a mapping")
        unknown = sorted(set(point) - {"time_from_start", "positions", "velocities",
                                       "accelerations"})  # fmt: skip
        if unknown:
            raise ConfigError(f"{source}: point {k} has unknown keys {', '.join(unknown)}")
        if "time_from_start" not in point:
            raise ConfigError(f"{source}: point {k} has no time_from_start")
        try:
            out.append((
                float(point["time_from_start"]),
                [float(x) for x in point.get("positions") or []],
                [float(x) for x in point.get("velocities") or []],
                [float(x) for x in point.get("accelerations") or []],
            ))  # fmt: skip
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{source}: point {k}: {err}") from None
    return out


def read_trajectory_file(
    path: str | Path,
    joints: Sequence[str] | None = None,
    *,
    allow_partial: bool = False,
    position_limits: ArrayLike | None = None,
) -> TrajectoryCommand:
    """A trajectory file (YAML: ``joint_names``, optional ``start_time`` (s, state time; omitted:
    the first state), ``points`` with ``time_from_start``, ``positions`` and optional
    ``velocities``, ``accelerations``), validated for a controller of ``joints`` (None: the
    file's own joint names, its structure only)."""
    source = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise ConfigError(f"trajectory file {source}: {err.strerror or err}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"trajectory file {source}: not YAML ({err})") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"trajectory file {source}: expected a mapping with joint_names, points")
    unknown = sorted(set(data) - {"joint_names", "points", "start_time"})
    if unknown:
        raise ConfigError(f"trajectory file {source}: unknown keys {', '.join(unknown)}")
    names = data.get("joint_names")
    if not isinstance(names, list) or not all(isinstance(j, str) for j in names):
        raise ConfigError(f"trajectory file {source}: 'joint_names' must be a list of names")
    start = data.get("start_time")
    points = _points_of(data, f"trajectory file {source}")
    try:
        return make_command(
            names, points, names if joints is None else joints,
            start=None if start is None else float(start),
            allow_partial=allow_partial, position_limits=position_limits,
        )  # fmt: skip
    except TrajectoryRejectedError as err:
        raise TrajectoryRejectedError(f"trajectory file {source}: {err}") from None
