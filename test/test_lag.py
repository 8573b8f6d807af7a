"""The lag-aware TDE bound (issue 32, item 2): the largest stable alpha / m through a sensor
and an estimator, against closed forms and against the real Sensor, estimator and TDE closed
around a 1-DOF plant; the filtered backward difference against its closed form; the margin in
``tde robot check``."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim_plant.sensor import IDEAL, Sensor, SensorSettings
from tde_control.control.differentiator import (
    BackwardDifference,
    FilteredBackwardDifference,
    make_accel_estimator,
)
from tde_control.control.lag import acceleration_transfer, tde_gain_limit
from tde_control.control.laws.base import tde_lag_warning
from tde_control.control.tde import TimeDelayEstimator, tde_gain_margin
from tde_control.errors import ConfigError
from tde_control.experiments.robot_check import check_robot
from tde_control.experiments.sim import simulate

H = 1e-3
DIFFERENCED = SensorSettings(velocity_source="difference")
FILTERED = SensorSettings(velocity_source="filtered", velocity_cutoff_hz=100.0)


def _limit(sensor: SensorSettings, second: bool, estimator=None) -> float:
    estimator = estimator or BackwardDifference(H, 1)
    return tde_gain_limit(acceleration_transfer(sensor.transfer(H), estimator.transfer(H)), second)


@pytest.mark.parametrize(
    ("sensor", "second", "expected"),
    [
        (IDEAL, False, 2.0),  # z - 1 + beta
        (IDEAL, True, 4.0 / 3.0),  # z^2 - 2 c z + c, c = 1 - beta (tde.py's derivation)
        (replace(IDEAL, delay_steps=1), False, 1.0),  # z^2 - z + beta: Jury, beta < 1
        (replace(IDEAL, delay_steps=1), True, 0.0),  # DESIGN.md 3.7: unstable at every alpha
        (replace(IDEAL, delay_steps=2), False, (math.sqrt(5.0) - 1.0) / 2.0),  # z^3 - z^2 + beta
        # the differenced velocity averages two steps' accelerations, (1 + x) / 2: its zero at
        # z = -1 keeps the plain TDE's bound, z^2 - (1 - beta/2) z + beta/2: Jury, beta < 2
        (DIFFERENCED, False, 2.0),
    ],
)  # fmt: skip
def test_the_limit_against_closed_forms(sensor, second, expected):
    assert _limit(sensor, second) == pytest.approx(expected, rel=1e-7, abs=1e-12)


def test_a_low_pass_on_the_acceleration_raises_the_plain_bound():
    """``G = x g / (1 - (1 - g) x)``: ``z^2 - (2 - g - beta g) z + (1 - g)``, whose Jury
    condition at z = -1 gives beta < (4 - 2 g) / g (21.3 at 30 Hz and 1 kHz)."""
    g = 1.0 - math.exp(-2.0 * math.pi * 30.0 * H)
    limit = _limit(IDEAL, False, FilteredBackwardDifference(H, 1, 30.0))
    assert limit == pytest.approx((4.0 - 2.0 * g) / g, rel=1e-7)


def _tau_after(sensor: SensorSettings, estimator, beta: float, second: bool,
               steps: int = 6000) -> float:  # fmt: skip
    """|tau + n| after ``steps`` of the real sensor, estimator and TDE around m a = tau + n
    (zero-order hold, exact), from rest with n = 1: -> 0 when stable, grows when not."""
    m, n = 1.0, 1.0
    sensor = Sensor([sensor], [0], 1, H)
    estimator.reset(np.zeros(1), np.zeros(1))
    tde = TimeDelayEstimator(beta * m, second_tde=second, n_joints=1)
    q, v, tau = np.zeros(1), np.zeros(1), np.zeros(1)
    with np.errstate(all="ignore"):
        for k in range(steps):
            qm, vm = sensor.measure(k, q[None], v[None])
            mhat, zeta = tde.update(estimator.update(qm[0], vm[0]), tau)
            tau = -beta * m * (mhat + zeta)
            a = (tau + n) / m
            q, v = q + H * v + 0.5 * H * H * a, v + H * a
            if not abs(tau[0]) < 1e6:
                return math.inf  # grown (or overflowed)
    return float(abs(tau[0] + n))


@pytest.mark.parametrize(
    ("sensor", "second", "cutoff"),
    [
        (IDEAL, False, None), (IDEAL, True, None), (replace(IDEAL, delay_steps=1), False, None),
        (replace(IDEAL, delay_steps=1), True, None), (DIFFERENCED, False, None),
        (DIFFERENCED, True, None), (FILTERED, False, None), (FILTERED, True, None),
        (IDEAL, False, 30.0), (IDEAL, True, 30.0), (DIFFERENCED, False, 100.0),
        (IDEAL, False, 100.0),
    ],
)  # fmt: skip
def test_the_limit_is_where_the_real_loop_turns_unstable(sensor, second, cutoff):
    """5 % below the computed limit the loop settles (tau -> -n), 5 % above it grows; a limit of
    0 grows at a twentieth of the lag-free gain already."""

    def estimator():
        return BackwardDifference(H, 1) if cutoff is None else FilteredBackwardDifference(
            H, 1, cutoff)  # fmt: skip

    limit = _limit(sensor, second, estimator())
    if limit == 0.0:
        assert _tau_after(sensor, estimator(), 0.05, second) > 1e3
        return
    assert _tau_after(sensor, estimator(), 0.95 * limit, second) < 1e-6
    assert _tau_after(sensor, estimator(), 1.05 * limit, second) > 1e3


def test_the_filtered_backward_difference_is_the_first_order_low_pass():
    fc, c = 30.0, 2.0
    g = 1.0 - math.exp(-2.0 * math.pi * fc * H)
    est = FilteredBackwardDifference(H, 1, fc)
    est.reset(np.zeros(1), np.zeros(1))
    out = np.array([est.update(np.zeros(1), np.array([c * k * H]))[0] for k in range(300)])
    k = np.arange(300)
    np.testing.assert_allclose(out, c * (1.0 - (1.0 - g) ** k), rtol=1e-9, atol=1e-15)
    # per run of a batch: (B, 1) cutoffs, each run its own filter
    batch = FilteredBackwardDifference(H, 1, np.array([[30.0], [100.0]]))
    batch.reset(np.zeros((2, 1)), np.zeros((2, 1)))
    for step in range(5):
        last = batch.update(np.zeros((2, 1)), np.full((2, 1), c * step * H))
    g2 = 1.0 - math.exp(-2.0 * math.pi * 100.0 * H)
    np.testing.assert_allclose(last[:, 0], [c * (1 - (1 - g) ** 4), c * (1 - (1 - g2) ** 4)])
    for bad in (0.0, 500.0, -1.0, math.nan):
        with pytest.raises(ConfigError, match="accel_cutoff_hz"):
            make_accel_estimator("filtered", H, 1, cutoff_hz=bad)


def test_the_margin_with_a_limit_scales_the_lag_free_one():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(20, 3, 3))
    mass = a @ a.transpose(0, 2, 1) + 3.0 * np.eye(3)
    alpha = np.array([0.5, 1.0, 0.7])
    plain = tde_gain_margin(mass, alpha, False)
    assert tde_gain_margin(mass, alpha, False, limit=1.0) == pytest.approx(plain / 2.0)
    assert tde_gain_margin(mass, alpha, True, limit=4.0 / 3.0) == pytest.approx(
        tde_gain_margin(mass, alpha, True))  # fmt: skip


def test_robot_check_gives_the_margin_through_the_files_sensor(tmp_path):
    """The PUMA with Table 1's alpha: margin 1.88 with the ideal sensor; 1e-4 rad encoders with a
    differenced velocity leave the extrapolating TDE 2/3 of its gain, margin 0.94: an error
    that names the cause (the divergence of docs/sensing.md); the plain TDE keeps 2."""
    robot = tmp_path / "puma.yaml"
    text = ("/**/plant:\n  ros__parameters:\n    sensor: encoder_1e-4\n/**/controller:\n"
            "  ros__parameters:\n    fotsmc_pid:\n      alpha: [0.77, 0.77, 0.77]\n"
            "      second_tde: SECOND\n")  # fmt: skip
    robot.write_text(text.replace("SECOND", "true"))
    r = check_robot(robot)
    assert r.margins["fotsmc_pid"] > 1.5
    assert r.gain_limits["fotsmc_pid"] == pytest.approx(2.0 / 3.0, rel=1e-6)
    assert r.sensed_margins["fotsmc_pid"] == pytest.approx(r.margins["fotsmc_pid"] / 2.0)
    (error,) = [e for e in r.errors if "through sensor encoder_1e-4, backdiff" in e]
    assert "try second_tde: false" in error
    robot.write_text(text.replace("SECOND", "false"))
    r = check_robot(robot)
    assert r.sensed_margins["fotsmc_pid"] == pytest.approx(r.margins["fotsmc_pid"])
    assert r.errors == []


def test_a_node_warns_of_its_own_estimators_lag():
    """What the controller logs at start (it knows neither sensor nor inertia): the filtered
    estimate leaves the extrapolating TDE nothing; the backward difference, SOED (nonlinear)
    and the plain TDE behind a low-pass (whose bound rises) say nothing."""

    def warning(**params):
        return tde_lag_warning({"accel_source": "backdiff", "second_tde": False,
                                "accel_cutoff_hz": 30.0, **params}, H, 3)  # fmt: skip

    assert "unstable at every alpha" in warning(accel_source="filtered", second_tde=True)
    assert warning() is None and warning(second_tde=True) is None
    assert warning(accel_source="soed", second_tde=True) is None
    assert warning(accel_source="filtered") is None
    assert tde_lag_warning({"K": [1.0]}, H, 1) is None  # a law without a TDE


def test_simulate_warns_when_the_sensor_breaks_the_bound_and_the_run_diverges():
    """The paper's gains (extrapolating TDE, alpha 0.77) through 1e-5 rad encoders: the lag
    of the differenced velocity leaves alpha < 0.667 lambda_min, the warning says so before the
    run diverges; with the plain TDE there is no warning and the run completes."""
    run = simulate("fotsmc_pid", "stribeck", 1.0, sensor="encoder_1e-5")
    assert not run.success
    (warning,) = run.warnings
    assert "stable for alpha < 0.667 lambda_min only" in warning
    plain = simulate("fotsmc_pid", "stribeck", 1.0, sensor="encoder_1e-5",
                     overrides={"second_tde": False})  # fmt: skip
    assert plain.success and plain.warnings == ()
