"""The trajectory sampler (control/joint_trajectory.py) against independent evaluations.

Cubic segments against scipy's CubicHermiteSpline, quintic ones against polynomials solved here
from their six boundary conditions, linear ones against numpy's interp; 10,000 times each.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from tde_control.control.joint_trajectory import (
    ReferenceSchedule,
    ToleranceMonitor,
    Tolerances,
    TrajectoryRejectedError,
    check_speed,
    command_from_message,
    commanded_reference,
    make_command,
    plan,
    read_trajectory_file,
    stop_command,
)
from tde_control.control.trajectory import HoldTrajectory, Reference, SinusoidTrajectory

JOINTS = ("a", "b", "c")
SAMPLES = 10_000


def at_rest(q) -> Reference:
    q = np.asarray(q, dtype=float)
    return Reference(q, np.zeros_like(q), np.zeros_like(q))


def random_points(rng, k: int, fields: int, m: int = 3, last_at_rest: bool = True):
    times = np.cumsum(rng.uniform(0.3, 1.5, k))
    pos = rng.uniform(-1, 1, (k, m))
    vel = rng.uniform(-1, 1, (k, m)) if fields >= 2 else None
    acc = rng.uniform(-2, 2, (k, m)) if fields >= 3 else None
    if last_at_rest:
        for arr in (vel, acc):
            if arr is not None:
                arr[-1] = 0.0
    points = [
        (times[i], pos[i].tolist(), [] if vel is None else vel[i].tolist(),
         [] if acc is None else acc[i].tolist())
        for i in range(k)
    ]  # fmt: skip
    return points, times, pos, vel, acc


def sample(p, t):
    refs = [p.evaluate(x) for x in t]
    return tuple(np.array([r[i] for r in refs]) for i in range(3))


def test_cubic_segments_equal_scipys_cubic_hermite_spline():
    rng = np.random.default_rng(1)
    points, times, pos, vel, _ = random_points(rng, 6, fields=2)
    start = np.array([0.1, -0.2, 0.3])
    p = plan(make_command(JOINTS, points, JOINTS), JOINTS, 0.0, at_rest(start))
    assert p.degrees == (3,) * 6  # the start is at rest: the first segment is cubic too
    spline = CubicHermiteSpline(
        np.r_[0.0, times], np.vstack([start, pos]), np.vstack([np.zeros(3), vel])
    )
    t = np.linspace(0.0, times[-1], SAMPLES, endpoint=False)  # the hold after it: the linear test
    q, qd, qdd = sample(p, t)
    np.testing.assert_allclose(q, spline(t), atol=1e-12)
    np.testing.assert_allclose(qd, spline(t, 1), atol=1e-12)
    np.testing.assert_allclose(qdd, spline(t, 2), atol=1e-11)


def quintic_from_boundary_conditions(duration, p0, v0, a0, p1, v1, a1):
    """Coefficients (in the time since the segment's start) of the quintic meeting both ends,
    by a 6x6 solve."""

    def rows(t):
        return [
            [t**k for k in range(6)],
            [k * t ** (k - 1) if k else 0.0 for k in range(6)],
            [k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 for k in range(6)],
        ]

    a = np.array(rows(0.0) + rows(duration))
    return np.linalg.solve(a, np.array([p0, v0, a0, p1, v1, a1]))


def test_quintic_segments_meet_their_six_boundary_conditions():
    rng = np.random.default_rng(2)
    points, times, pos, vel, acc = random_points(rng, 5, fields=3)
    current = Reference(np.array([0.2, 0.0, -0.1]), np.array([0.3, -0.1, 0.0]),
                        np.array([0.0, 0.5, -0.2]))  # fmt: skip
    p = plan(make_command(JOINTS, points, JOINTS), JOINTS, 3.0, current)
    assert p.degrees == (5,) * 5
    knots = np.r_[0.0, times]
    ends = [tuple(current)] + [(pos[i], vel[i], acc[i]) for i in range(5)]
    t = np.linspace(0.0, times[-1], SAMPLES, endpoint=False)
    q, qd, qdd = sample(p, t)
    for s in range(5):
        inside = (t >= knots[s]) & (t < knots[s + 1])
        for j in range(3):
            c = quintic_from_boundary_conditions(
                knots[s + 1] - knots[s], *(e[j] for e in ends[s]), *(e[j] for e in ends[s + 1])
            )
            poly, tau = np.polynomial.Polynomial(c), t[inside] - knots[s]
            np.testing.assert_allclose(q[inside, j], poly(tau), atol=1e-12)
            np.testing.assert_allclose(qd[inside, j], poly.deriv()(tau), atol=1e-12)
            np.testing.assert_allclose(qdd[inside, j], poly.deriv(2)(tau), atol=1e-11)


def test_positions_only_interpolate_linearly_and_hold_the_last_point():
    rng = np.random.default_rng(3)
    points, times, pos, _, _ = random_points(rng, 4, fields=1)
    start = np.zeros(3)
    p = plan(make_command(JOINTS, points, JOINTS), JOINTS, 0.0, at_rest(start))
    t = np.linspace(0.0, times[-1] + 2.0, SAMPLES)
    q, qd, qdd = sample(p, t)
    for j in range(3):
        np.testing.assert_allclose(q[:, j], np.interp(t, np.r_[0, times], np.r_[0, pos[:, j]]),
                                   atol=1e-12)  # fmt: skip
    after = t >= times[-1]
    np.testing.assert_array_equal(q[after], np.broadcast_to(pos[-1], (after.sum(), 3)))
    assert not np.any(qd[after]) and not np.any(qdd)


@pytest.mark.parametrize("fields", [1, 2, 3])
def test_a_replacement_mid_motion_is_continuous_in_position_velocity_acceleration(fields):
    """The new trajectory starts from the current desired state of the running one, whatever
    its own fields: no jump in q, q' or q'' (JTC restarts from the measured state, issue #84).

    To 1e-9 (docs/trajectories.md): the new plan's own start (its first quintic at tau = 0)
    equals the old reference's q, q', q'' at the replacement time; the schedule follows the old
    one until then and the new plan from then on (equal to the plan's own values just after,
    and to the old reference's just before); and just after, q and q' continue the old state's
    Taylor expansion (a jump in q' of d would show as d * eps). The check used to compare the
    values at the instant only, and q 1e-6 s later to 1e-4 (a plan whose q' jumped by up to
    100 rad/s just after its start would have passed)."""
    rng = np.random.default_rng(10 + fields)
    base = SinusoidTrajectory((0.2,) * 3, (1.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    schedule = ReferenceSchedule(base, keep=True)
    old = base.evaluate
    eps = 1e-6
    for replace_at in (0.7, 1.9, 2.45):  # a sinusoid, then a trajectory replaced mid-segment
        before = schedule.evaluate(replace_at)
        points, *_ = random_points(rng, 3, fields)
        new = schedule.planned(make_command(JOINTS, points, JOINTS), JOINTS, replace_at)
        schedule.replace(new)
        assert new.degrees[0] == 5  # the running reference moves: a quintic into point 0
        for x, y in zip(before, new.evaluate(0.0), strict=True):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-9)
        for x, y in zip(schedule.evaluate(replace_at), new.evaluate(0.0), strict=True):
            np.testing.assert_array_equal(y, x)  # the new plan from its start on
        just_after = new.evaluate((replace_at + eps) - replace_at)  # (the schedule's tau)
        for x, y in zip(schedule.evaluate(replace_at + eps), just_after, strict=True):
            np.testing.assert_array_equal(y, x)
        for x, y in zip(schedule.evaluate(replace_at - eps), old(replace_at - eps), strict=True):
            np.testing.assert_array_equal(y, x)  # the old one until then
        after = schedule.evaluate(replace_at + eps)
        np.testing.assert_allclose(
            after.q, before.q + before.qd * eps + 0.5 * before.qdd * eps**2, rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(after.qd, before.qd + before.qdd * eps, rtol=0, atol=1e-9)
        old = lambda t, plan=new, start=replace_at: plan.evaluate(t - start)  # noqa: E731


def test_partial_goals_hold_the_missing_joints_at_their_desired_position():
    current = Reference(np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3))
    cmd = make_command(["c", "a"], [(1.0, [1.0, -1.0], [], [])], JOINTS, allow_partial=True)
    p = plan(cmd, JOINTS, 0.0, current)
    np.testing.assert_allclose(p.evaluate(0.5).q, [-0.45, 0.2, 0.65])
    np.testing.assert_allclose(p.evaluate(9.0).q, [-1.0, 0.2, 1.0])
    with pytest.raises(TrajectoryRejectedError, match="joints b missing"):
        make_command(["c", "a"], [(1.0, [1.0, -1.0], [], [])], JOINTS)


def test_a_first_point_at_time_zero_is_reached_at_once():
    cmd = make_command(JOINTS, [(0.0, [1, 1, 1], [], []), (1.0, [2, 2, 2], [], [])], JOINTS)
    p = plan(cmd, JOINTS, 0.0, at_rest([0, 0, 0]))
    np.testing.assert_allclose(p.evaluate(0.0).q, [1, 1, 1])
    np.testing.assert_allclose(p.evaluate(0.5).q, [1.5, 1.5, 1.5])
    assert p.points == (1,)


P = [(1.0, [0.0, 0.0, 0.0], [], [])]
REJECTED = [
    ({"joint_names": [], "points": P}, "no joint names", None),
    ({"joint_names": JOINTS, "points": []}, "no points", None),
    ({"joint_names": ["a", "b", "a"], "points": P}, "given twice: a", None),
    ({"joint_names": ["a", "b", "x"], "points": P}, "unknown joints x", None),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0, 0.0], [], [])]}, "2 positions for 3", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0] * 3, [0.0], [])]}, "1 velocities for 3", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0] * 3, [], [0.0] * 3)]},
     "accelerations without velocities", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0] * 3, [1.0] * 3, []),
                                        (2.0, [0.0] * 3, [], [])]}, "every point gives", 1),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0, float("nan"), 0.0], [], [])]}, "NaN", 0),
    ({"joint_names": JOINTS, "points": [(float("inf"), [0.0] * 3, [], [])]}, "NaN or Inf", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0] * 3, [], []), (1.0, [1.0] * 3, [], [])]},
     "strictly increasing", 1),
    ({"joint_names": JOINTS, "points": [(-1.0, [0.0] * 3, [], [])]}, "negative", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0] * 3, [1.0, 0.0, 0.0], [])]},
     "non-zero velocity", 0),
    ({"joint_names": JOINTS, "points": [(1.0, [0.0, 0.0, 2.0], [], [])],
      "position_limits": [[-1, 1]] * 3}, "c position 2 rad outside position_limits", 0),
]  # fmt: skip


@pytest.mark.parametrize(("kwargs", "reason", "point"), REJECTED)
def test_every_bad_trajectory_is_rejected_with_its_reason_and_point(kwargs, reason, point):
    kwargs = dict(kwargs)
    names, points = kwargs.pop("joint_names"), kwargs.pop("points")
    with pytest.raises(TrajectoryRejectedError, match=reason) as info:
        make_command(names, points, JOINTS, **kwargs)
    assert info.value.point == point


def test_a_segment_faster_than_max_joint_speed_is_rejected_naming_it():
    cmd = make_command(JOINTS, [(1.0, [0.5, 0, 0], [], []), (1.1, [1.5, 0, 0], [], [])], JOINTS)
    p = plan(cmd, JOINTS, 0.0, at_rest([0, 0, 0]))
    check_speed(p, JOINTS, 10.0)  # 10 rad/s exactly: allowed
    with pytest.raises(TrajectoryRejectedError, match="moves a at 10 rad/s > max_joint_speed 9"):
        check_speed(p, JOINTS, 9.0)
    # A quintic's peak speed is inside the segment (1.875 x the mean for a rest-to-rest move).
    q = make_command(JOINTS, [(1.0, [1.0, 0, 0], [0.0] * 3, [0.0] * 3)], JOINTS)
    speeds = plan(q, JOINTS, 0.0, at_rest([0, 0, 0])).max_speeds()
    assert speeds[0, 0] == pytest.approx(1.875, rel=1e-3)


def test_tolerances_path_goal_and_goal_time():
    cmd = make_command(JOINTS, [(1.0, [1.0, 0, 0], [], [])], JOINTS)
    p = plan(cmd, JOINTS, 0.0, at_rest([0, 0, 0]))
    tol = Tolerances(path=np.array([0.1, 0.0, 0.0]), goal=np.array([0.01, 0.0, 0.0]),
                     goal_time=0.5)  # fmt: skip
    monitor = ToleranceMonitor(tol)
    monitor.start()
    assert monitor.check(p, 0.5, np.array([0.45, 5.0, 0.0]), p.evaluate(0.5)) is None  # b free
    assert monitor.check(p, 0.6, np.array([0.45, 0, 0]), p.evaluate(0.6)) == "path_violated"
    assert monitor.violation == (0, pytest.approx(0.15), "position")
    assert monitor.limit() == 0.1
    assert monitor.check(p, 0.7, np.array([0.7, 0, 0]), p.evaluate(0.7)) is None  # once
    monitor.start()
    assert monitor.check(p, 1.2, np.array([0.98, 0, 0]), p.evaluate(1.2)) is None
    assert monitor.check(p, 1.6, np.array([0.98, 0, 0]), p.evaluate(1.6)) == "goal_missed"
    monitor.start()
    assert monitor.check(p, 1.2, np.array([0.995, 0, 0]), p.evaluate(1.2)) == "goal_reached"


def test_velocity_tolerances_and_a_slow_joint_is_not_a_goal_reached():
    """Path velocity error, and at the goal every checked joint within position and speed at
    the same state: a joint still moving (or still outside) keeps the goal open (JTC once said
    "reached" before a slow joint arrived)."""
    cmd = make_command(JOINTS, [(1.0, [1.0, 0.5, 0], [], [])], JOINTS)
    p = plan(cmd, JOINTS, 0.0, at_rest([0, 0, 0]))
    zero = np.zeros(3)
    tol = Tolerances(path=zero, goal=np.array([0.01, 0.01, 0.0]), goal_time=1.0,
                     path_velocity=np.array([0.0, 0.5, 0.0]),
                     goal_velocity=np.array([0.02, 0.02, 0.0]))  # fmt: skip
    monitor = ToleranceMonitor(tol)
    monitor.start()
    ref = p.evaluate(0.5)
    fast = ref.qd + np.array([9.0, 0.4, 9.0])  # a and c unchecked
    assert monitor.check(p, 0.5, ref.q, ref, fast) is None
    assert monitor.check(p, 0.5, ref.q, ref, ref.qd + np.array([0, 0.6, 0])) == "path_violated"
    assert monitor.violation == (1, pytest.approx(0.6), "velocity") and monitor.limit() == 0.5
    monitor.start()
    final = np.array([1.0, 0.5, 0.0])
    slow = final - [0.0, 0.02, 0.0]  # b not there yet
    assert monitor.check(p, 1.1, slow, p.evaluate(1.1), zero) is None
    assert monitor.check(p, 1.2, final, p.evaluate(1.2), np.array([0, 0.05, 0])) is None  # moving
    assert monitor.check(p, 1.3, final, p.evaluate(1.3), np.array([0, 0.01, 0])) == "goal_reached"
    monitor.start()
    assert monitor.check(p, 2.01, final, p.evaluate(2.01), np.array([0.03, 0, 0])) == "goal_missed"
    assert monitor.violation == (0, pytest.approx(0.03), "velocity") and monitor.limit() == 0.02


def test_a_goals_tolerances_override_by_the_joint_tolerance_rule():
    """control_msgs' JointTolerance rule (JTC's): > 0 replaces, 0 keeps the node's, < 0 turns
    the check off; goal_time the same; bad names and values are rejected with the reason."""
    base = Tolerances(path=np.array([0.1, 0.2, 0.3]), goal=np.array([0.01, 0.02, 0.03]),
                      goal_time=2.0, goal_velocity=np.full(3, 0.05))  # fmt: skip
    got = base.resolved(JOINTS, path=[("a", 0.5, 1.0, 9.0), ("c", -1.0, 0.0, 0.0)],
                        goal=[("b", 0.0, -1.0, 0.0)], goal_time=0.0)  # fmt: skip
    np.testing.assert_array_equal(got.path, [0.5, 0.2, 0.0])
    np.testing.assert_array_equal(got.path_velocity, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(got.goal, [0.01, 0.02, 0.03])
    np.testing.assert_array_equal(got.goal_velocity, [0.05, 0.0, 0.05])
    assert got.goal_time == 2.0
    assert base.resolved(JOINTS, goal_time=0.5).goal_time == 0.5
    assert base.resolved(JOINTS, goal_time=-1.0).goal_time == 0.0  # not checked
    np.testing.assert_array_equal(base.path, [0.1, 0.2, 0.3])  # the node's are not changed
    for kwargs, reason in (
        ({"path": [("z", 0.1, 0, 0)]}, "path tolerance for unknown joint 'z'"),
        ({"goal": [("a", 0.1, 0, 0), ("a", 0.2, 0, 0)]}, "goal tolerance of a given twice"),
        ({"goal": [("a", float("nan"), 0, 0)]}, "goal tolerance of a is not finite"),
        ({"goal_time": float("inf")}, "goal_time_tolerance is not finite"),
    ):
        with pytest.raises(TrajectoryRejectedError, match=reason):
            base.resolved(JOINTS, **kwargs)


@pytest.mark.parametrize("seed", range(20))
def test_a_stop_comes_to_rest_without_a_jump_and_holds(seed):
    """The cancel's stop from any desired state: position, velocity and acceleration
    continuous at its start (C2), zero velocity and acceleration at its end and after, the
    position held; the quintic is the quartic whose velocity is the cubic to rest (c5 = 0)."""
    rng = np.random.default_rng(seed)
    current = Reference(*(rng.uniform(-2, 2, 3) for _ in range(3)))
    T = rng.uniform(0.05, 1.0)
    p = plan(stop_command(current, JOINTS, T), JOINTS, 0.0, current)
    assert p.degrees == (5,)
    start = p.evaluate(0.0)
    for got, want in zip(start, current, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(p.coefficients[0][5], 0.0, atol=1e-9)
    for t in (T - 1e-12, T, T + 0.5):  # (just before the end: the polynomial's rounding)
        end = p.evaluate(t)
        np.testing.assert_allclose(end.qd, 0.0, atol=1e-8)
        np.testing.assert_allclose(end.qdd, 0.0, atol=1e-7)
        np.testing.assert_allclose(end.q, p.final, atol=1e-9)
    # the velocity decays as the cubic Hermite from (qd, qdd) to (0, 0)
    tau = np.linspace(0, T, 7)
    v = CubicHermiteSpline([0, T], np.array([current.qd, np.zeros(3)]),
                           np.array([current.qdd, np.zeros(3)]))(tau)  # fmt: skip
    np.testing.assert_allclose([p.evaluate(t).qd for t in tau], v, atol=1e-9)


def test_times_written_as_nanoseconds_read_back_exactly():
    """A message's time_from_start (sec, nanosec) of round(t * 1e9) ns reads back as t for
    every t on a millisecond grid (sec + nanosec * 1e-9 gave 0.30000000000000004 for 0.3: the
    controller then followed a knot 5.6e-17 s late, one state off the sampler at the end)."""
    from types import SimpleNamespace as Fields

    def duration(t: float) -> Fields:
        sec, nanosec = divmod(round(t * 1e9), 10**9)
        return Fields(sec=sec, nanosec=nanosec)

    times = [k / 1000 for k in range(1, 5001)]
    msg = Fields(header=Fields(stamp=Fields(sec=0, nanosec=0)), joint_names=["a"],
             points=[Fields(time_from_start=duration(t), positions=[0.0], velocities=[],
                        accelerations=[]) for t in times])  # fmt: skip
    command, start = command_from_message(msg, ["a"])
    assert start is None and command.times.tolist() == times


def test_trajectory_files_round_trip_and_refuse_what_they_should(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text(
        "joint_names: [b, a, c]\nstart_time: 0.5\npoints:\n"
        "  - {time_from_start: 1.0, positions: [0.1, 0.2, 0.3], velocities: [1, 0, 0]}\n"
        "  - {time_from_start: 2.0, positions: [0.0, 0.0, 0.0], velocities: [0, 0, 0]}\n"
    )
    cmd = read_trajectory_file(path, JOINTS)
    assert cmd.joint_names == ("b", "a", "c") and cmd.start == 0.5 and cmd.fields == 2
    np.testing.assert_array_equal(cmd.positions[0], [0.1, 0.2, 0.3])
    for text, message in (
        ("joint_names: [a, b, c]\npoints: [{positions: [0, 0, 0]}]", "no time_from_start"),
        ("joint_names: [a, b, c]\npoints: []\nextra: 1", "unknown keys extra"),
        ("joint_names: [a, b, c]\npoints: [{time_from_start: 1, position: [0]}]", "unknown keys"),
        ("joint_names: [a, b, c]\npoints: [{time_from_start: 1, positions: [0, 0]}]",
         "point 0: 2 positions"),
        ("[1, 2", "not YAML"),
    ):  # fmt: skip
        path.write_text(text)
        with pytest.raises(ValueError, match=message):
            read_trajectory_file(path, JOINTS)
    with pytest.raises(ValueError, match="No such file"):
        read_trajectory_file(tmp_path / "missing.yaml", JOINTS)


def test_a_hold_replaces_from_its_time_and_older_times_see_the_old_reference():
    """A one-point command at time 0 holds that point (the node's hold after a path-tolerance
    violation); a kept schedule evaluates any time, the node's keeps the last two entries."""
    for keep in (True, False):
        schedule = ReferenceSchedule(HoldTrajectory((0.0, 0.0, 0.0)), keep=keep)
        cmd = make_command(JOINTS, [(1.0, [1.0, 1.0, 1.0], [], [])], JOINTS)
        schedule.replace(schedule.planned(cmd, JOINTS, 2.0))
        hold = make_command(JOINTS, [(0.0, [0.3, 0.3, 0.3], [], [])], JOINTS)
        schedule.replace(schedule.planned(hold, JOINTS, 2.5))
        np.testing.assert_allclose(schedule.evaluate(2.25).q, [0.25] * 3)
        np.testing.assert_array_equal(schedule.evaluate(3.0).q, [0.3] * 3)
        assert not np.any(schedule.evaluate(3.0).qd) and not np.any(schedule.evaluate(3.0).qdd)
        np.testing.assert_allclose(schedule.evaluate(1.0).q, [0.0] * 3 if keep else [-1.0] * 3)
        with pytest.raises(ValueError, match="cannot start before"):
            schedule.replace(schedule.planned(cmd, JOINTS, 1.0))


def test_commanded_reference_follows_files_in_sequence_and_refuses_a_bad_order():
    base = HoldTrajectory((0.0, 0.0, 0.0))
    a = make_command(JOINTS, [(1.0, [1.0] * 3, [], [])], JOINTS, start=0.5)
    b = make_command(JOINTS, [(1.0, [2.0] * 3, [], [])], JOINTS, start=1.0)
    schedule = commanded_reference(base, [a, b], JOINTS)
    np.testing.assert_array_equal(schedule.evaluate(0.4).q, [0.0] * 3)
    np.testing.assert_allclose(schedule.evaluate(0.75).q, [0.25] * 3)  # a, linear
    np.testing.assert_allclose(schedule.evaluate(2.0).q, [2.0] * 3)  # b from a's state at 1 s
    with pytest.raises(TrajectoryRejectedError, match="not after the previous one"):
        commanded_reference(base, [b, a], JOINTS)
    fast = make_command(JOINTS, [(0.01, [1.0] * 3, [], [])], JOINTS)
    with pytest.raises(TrajectoryRejectedError, match="max_joint_speed 20"):
        commanded_reference(base, fast, JOINTS)
