"""Tests of tde_control.control.differentiator (DESIGN.md 3.2, 3.3 cold start, 3.7).

Oracles: analytic signals sampled at 1 kHz. The reference for ``a(k-1)`` is the mean of ``q''``
over ``[t_{k-1}, t_k]``, i.e. ``(q'(t_k) - q'(t_{k-1})) / h`` from the closed-form ``q'``; that is
what a torque held over step ``k-1`` produced, so it is the quantity the TDE needs. The SOED
bounds are stated in units of ``h L`` (``L`` = bound on ``|q'''|`` used to scale the gains as in
Levant 2003): the explicit-Euler sgn term moves the acceleration state by ``+-1.1 h L`` per step,
and the measured chattering band is 1.7-2.9 ``h L`` (numbers in each test).
"""

from __future__ import annotations

import copy
import timeit

import numpy as np
import pytest
from numpy.typing import NDArray

from tde_control.control.differentiator import (
    ACCEL_SOURCES,
    AccelerationEstimator,
    BackwardDifference,
    PlantAcceleration,
    Soed,
    make_accel_estimator,
)
from tde_control.errors import ConfigError

H = 1e-3
# Three joints with increasing bandwidth; |q'''| = A w^3 = 0.069, 2.4, 62.5 rad/s^3.
AMP = np.array([0.2, 0.3, 0.5])
OMEGA = np.array([0.7, 2.0, 5.0])
L_SCALE = 100.0  # bound on |q'''| used to scale the SOED gains (>= 62.5)


def levant_gains(signal: str, lipschitz: float) -> dict[str, float]:
    """Levant's recursive-form gains for a bound ``lipschitz`` on ``|q'''|``."""
    if signal == "position":
        return {"d1": 2.0 * lipschitz ** (1 / 3), "d2": 1.5 * lipschitz**0.5, "d3": 1.1 * lipschitz}
    return {"d1": 1.5 * lipschitz**0.5, "d2": 1.1 * lipschitz}


def cosine_signal(n_steps: int) -> tuple[NDArray[np.float64], ...]:
    """q = A cos(w t) per joint: samples of q, q' and the mean of q'' over each step.

    ``q''(0) = -A w^2 != 0`` so the SOED (acceleration state starting at 0) has a real transient.
    Row ``k`` of the mean is over ``[t_{k-1}, t_k]`` (row 0: cold start, zeros).
    """
    t = np.arange(n_steps)[:, None] * H
    q = AMP * np.cos(OMEGA * t)
    qd = -AMP * OMEGA * np.sin(OMEGA * t)
    t_prev = t - H
    qd_prev = -AMP * OMEGA * np.sin(OMEGA * t_prev)
    mean_acc = (qd - qd_prev) / H
    mean_acc[0] = 0.0
    return q, qd, mean_acc


def run(
    est: AccelerationEstimator, q: NDArray[np.float64], qd: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Reset on the first sample and feed every sample; outputs stacked, shape (N, n)."""
    est.reset(q[0], qd[0])
    return np.array([est.update(q[k], qd[k]) for k in range(len(q))])


def rms(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.sqrt(np.mean(x**2, axis=0))


# --------------------------------------------------------------------------------------------
# Backward difference


def test_backdiff_is_exactly_the_mean_acceleration_over_the_step() -> None:
    q, qd, mean_acc = cosine_signal(3000)
    out = run(BackwardDifference(H), q, qd)
    # Only rounding: |q'| <= 2.5 rad/s, eps * 2.5 / h ~ 1e-12.
    np.testing.assert_allclose(out, mean_acc, rtol=0.0, atol=1e-11)


def test_backdiff_error_is_first_order_against_the_end_of_step_acceleration() -> None:
    q, qd, _ = cosine_signal(3000)
    t = np.arange(3000)[:, None] * H
    qdd_end = -AMP * OMEGA**2 * np.cos(OMEGA * t)  # q''(t_k)
    qdd_mid = -AMP * OMEGA**2 * np.cos(OMEGA * (t - H / 2))  # q''(t_{k-1/2})
    out = run(BackwardDifference(H), q, qd)[1:]
    jerk = AMP * OMEGA**3
    snap = AMP * OMEGA**4
    # Taylor: vs q''(t_k) the error is h/2 q''' + O(h^2); vs the midpoint it is h^2/24 q''''.
    err_end = np.abs(out - qdd_end[1:]).max(axis=0)
    err_mid = np.abs(out - qdd_mid[1:]).max(axis=0)
    assert np.all(err_end <= 0.5 * H * jerk * 1.01 + 1e-11)
    assert np.all(err_end >= 0.5 * H * jerk * 0.99)  # it really is O(h), not better
    assert np.all(err_mid <= H**2 / 24 * snap * 1.01 + 1e-11)


def test_backdiff_is_exact_for_a_cubic_at_the_midpoint() -> None:
    # q = 1 + 2 t - 3 t^2 + 4 t^3: q'' = -6 + 24 t is linear, so its mean over the step is its
    # value at the midpoint t_k - h/2, which the backward difference reproduces exactly.
    t = np.arange(2000) * H
    q = np.stack([1 + 2 * t - 3 * t**2 + 4 * t**3] * 3, axis=1)
    qd = np.stack([2 - 6 * t + 12 * t**2] * 3, axis=1)
    out = run(BackwardDifference(H), q, qd)
    expected = (-6 + 24 * (t - H / 2))[:, None] * np.ones(3)
    np.testing.assert_allclose(out[1:], expected[1:], rtol=0.0, atol=1e-9)


def test_backdiff_cold_start_returns_zeros() -> None:
    est = BackwardDifference(H)
    est.reset(np.array([0.1, 0.05, 0.1]), np.array([1.0, -2.0, 3.0]))
    first = est.update(np.array([0.1, 0.05, 0.1]), np.array([1.0, -2.0, 3.0]))
    np.testing.assert_array_equal(first, np.zeros(3))
    second = est.update(np.zeros(3), np.array([1.001, -2.0, 3.002]))
    np.testing.assert_allclose(second, [1.0, 0.0, 2.0], atol=1e-9)


def test_backdiff_noise_gain_is_sqrt2_over_h() -> None:
    # Noise of std sigma on q' becomes std sqrt(2) sigma / h = 0.1414 rad/s^2 at sigma = 1e-4.
    # Measured (seed 1, 6000 samples x 3 joints): 0.139-0.143 rms, max 0.58.
    rng = np.random.default_rng(1)
    q, qd, mean_acc = cosine_signal(6000)
    noisy = qd + 1e-4 * rng.standard_normal(qd.shape)
    err = (run(BackwardDifference(H), q, noisy) - mean_acc)[1:]
    np.testing.assert_allclose(rms(err), np.sqrt(2) * 1e-4 / H, rtol=0.1)
    assert np.abs(err).max() < 0.8


def test_backdiff_output_is_a_new_array() -> None:
    est = BackwardDifference(H)
    est.reset(np.zeros(3), np.zeros(3))
    qd = np.array([0.001, 0.0, 0.0])
    out = est.update(np.zeros(3), qd)
    qd[0] = 5.0  # the caller's buffer is reused: the estimator must have copied it
    out[1] = 99.0  # and the caller may modify the result
    np.testing.assert_allclose(est.update(np.zeros(3), np.array([0.002, 0, 0])), [1.0, 0, 0])


# --------------------------------------------------------------------------------------------
# SOED (paper eq. 33 corrected, DESIGN.md 3.2)


@pytest.mark.parametrize("signal", ["position", "velocity"])
def test_soed_first_call_returns_zeros_and_keeps_state_consistent(signal: str) -> None:
    q0 = np.array([0.1, 0.05, 0.1])
    qd0 = np.array([0.3, -0.2, 0.5])
    est = Soed(H, signal=signal)
    est.reset(q0, qd0)
    np.testing.assert_array_equal(est.update(q0, qd0), np.zeros(3))


@pytest.mark.parametrize("signal", ["position", "velocity"])
def test_soed_converges_to_the_mean_acceleration(signal: str) -> None:
    """Levant-scaled gains, L = 100 rad/s^3, noise-free cosines (q''(0) = -12.5 on joint 3).

    Measured: the error leaves the 4 h L band for the last time at 0.22 s (position) / 0.15 s
    (velocity); the acceleration state must slew 12.5 rad/s^2 at <= 1.1 L, at least 0.11 s.
    After 0.5 s: max error 0.24-0.28 (position) / 0.17-0.21 (velocity) rad/s^2, rms 0.11-0.12 /
    0.086-0.089 rad/s^2, i.e. the Euler chattering band of 1.7-2.9 h L.
    """
    q, qd, mean_acc = cosine_signal(6000)
    err = np.abs(run(Soed(H, signal=signal, **levant_gains(signal, L_SCALE)), q, qd) - mean_acc)
    settled = err[500:]
    band = H * L_SCALE
    assert settled.max() < 4.0 * band
    assert np.all(rms(settled) < 1.5 * band)
    assert err[:50, 2].max() > 10.0  # there really was a transient on joint 3


def test_soed_position_converges_on_a_cubic() -> None:
    # q = J t^3 / 6 with constant jerk J = 50 < L: q'' = J t is a ramp from 0.
    jerk = 50.0
    t = np.arange(4000) * H
    q = np.stack([jerk * t**3 / 6] * 3, axis=1)
    qd = np.stack([jerk * t**2 / 2] * 3, axis=1)
    mean_acc = jerk * (t - H / 2)[:, None] * np.ones(3)
    mean_acc[0] = 0.0
    out = run(Soed(H, **levant_gains("position", L_SCALE)), q, qd)
    assert np.abs(out - mean_acc)[500:].max() < 4.0 * H * L_SCALE


@pytest.mark.parametrize(
    ("signal", "max_bound", "rms_bound"),
    [
        # Measured (seed 1): max 0.48-0.59, rms 0.144-0.18; Levant: ~ L^(2/3) eps^(1/3) = 0.22.
        ("position", 0.9, 0.25),
        # Measured (seed 1): max 0.33-0.36, rms 0.10-0.106; Levant: ~ L^(1/2) eps^(1/2) = 0.1.
        ("velocity", 0.5, 0.15),
    ],
)
def test_soed_with_measurement_noise(signal: str, max_bound: float, rms_bound: float) -> None:
    """Noise 1e-6 rad on q and 1e-4 rad/s on q' (Gaussian std), L = 100 gains.

    For comparison, the backward difference at the same noise has rms 0.14, max 0.58 rad/s^2
    and no lag (test_backdiff_noise_gain_is_sqrt2_over_h).
    """
    rng = np.random.default_rng(1)
    q, qd, mean_acc = cosine_signal(6000)
    q_noisy = q + 1e-6 * rng.standard_normal(q.shape)
    qd_noisy = qd + 1e-4 * rng.standard_normal(qd.shape)
    est = Soed(H, signal=signal, **levant_gains(signal, L_SCALE))
    err = (run(est, q_noisy, qd_noisy) - mean_acc)[500:]
    assert np.abs(err).max() < max_bound
    assert np.all(rms(err) < rms_bound)


@pytest.mark.parametrize("signal", ["position", "velocity"])
def test_soed_acceleration_state_is_slew_limited(signal: str) -> None:
    # Each Euler step moves the acceleration state by exactly 0 or +-h d_last (DESIGN.md 3.7:
    # with the paper's d3 = 5 it can move 5 rad/s^2 per second).
    q, qd, _ = cosine_signal(2000)
    out = run(Soed(H, signal=signal), q, qd)
    step = np.abs(np.diff(out, axis=0)) / (H * 5.0)
    assert np.all(np.isclose(step, 0.0, atol=1e-9) | np.isclose(step, 1.0, atol=1e-6))


@pytest.mark.parametrize("signal", ["position", "velocity"])
def test_soed_with_the_paper_gains_does_not_track(signal: str) -> None:
    """Paper gains (20, 5, 5) vs Levant-scaled gains with the same last gain 5 (L = 4.55).

    q = 0.2 sin(0.7 t) (the paper's reference scale), |q'''| <= 0.07 << 5, seconds 2-10.
    Measured rms error / rms q'': paper 0.89 (position) / 0.97 (velocity); scaled 0.08 / 0.06.
    """
    n_steps = 10_000
    t = np.arange(n_steps)[:, None] * H
    q = 0.2 * np.sin(0.7 * t)
    qd = 0.14 * np.cos(0.7 * t)
    mean_acc = np.vstack([np.zeros((1, 1)), np.diff(qd, axis=0) / H])
    scaled = levant_gains(signal, 5.0 / 1.1)
    ratios = {}
    for label, gains in (("paper", {"d1": 20.0, "d2": 5.0, "d3": 5.0}), ("scaled", scaled)):
        out = run(Soed(H, n_joints=1, signal=signal, **gains), q, qd)
        ratios[label] = float(rms((out - mean_acc)[2000:])[0] / rms(mean_acc[2000:])[0])
    assert ratios["paper"] > 0.5
    assert ratios["scaled"] < 0.15


@pytest.mark.parametrize("signal", ["position", "velocity"])
def test_soed_output_depends_on_the_current_sample(signal: str) -> None:
    # The returned value is the state *after* the Euler step that used the sample at t_k, so it
    # reacts to it (the pre-update state could not): no extra sample of delay in the TDE.
    q, qd, _ = cosine_signal(1000)
    est = Soed(H, signal=signal, **levant_gains(signal, L_SCALE))
    run(est, q[:-1], qd[:-1])
    twin = copy.deepcopy(est)
    bump = np.full(3, 1e-3)
    up = est.update(q[-1] + bump, qd[-1] + bump)
    down = twin.update(q[-1] - bump, qd[-1] - bump)
    # A larger sample pulls the estimate up by one full sgn step, +2 h d_last in total.
    np.testing.assert_allclose(up - down, 2.0 * H * 1.1 * L_SCALE * np.ones(3), rtol=1e-9)


def test_soed_ignores_the_true_acceleration() -> None:
    # Corrected eq. 33: the third line uses sgn(y3 - v2), never the unknown q''.
    q, qd, _ = cosine_signal(200)
    a = Soed(H)
    b = Soed(H)
    a.reset(q[0], qd[0])
    b.reset(q[0], qd[0])
    for k in range(200):
        np.testing.assert_array_equal(a.update(q[k], qd[k]), b.update(q[k], qd[k], np.ones(3)))


# --------------------------------------------------------------------------------------------
# Oracle, registry, validation, reset


def test_plant_acceleration_returns_a_copy_of_true_accel() -> None:
    est = PlantAcceleration()
    est.reset(np.zeros(3), np.zeros(3))
    true_accel = np.array([1.0, 2.0, 3.0])
    out = est.update(np.zeros(3), np.zeros(3), true_accel)
    np.testing.assert_array_equal(out, true_accel)
    assert out is not true_accel


def test_plant_acceleration_without_true_accel_raises() -> None:
    est = make_accel_estimator("true", H)
    est.reset(np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="accel_source 'true' needs the plant acceleration"):
        est.update(np.zeros(3), np.zeros(3))


def test_registry_names_and_classes() -> None:
    assert set(ACCEL_SOURCES) == {"soed", "backdiff", "filtered", "true"}
    for name, cls in ACCEL_SOURCES.items():
        est = make_accel_estimator(name, H, n_joints=2)
        assert type(est) is cls
        assert est.name == name
        assert isinstance(est, AccelerationEstimator)
        assert est.n_joints == 2  # type: ignore[attr-defined]
    with pytest.raises(TypeError):
        ACCEL_SOURCES["x"] = Soed  # type: ignore[index]  # read-only registry


def test_registry_forwards_options() -> None:
    est = make_accel_estimator("soed", H, d1=1.0, d2=2.0, d3=3.0, signal="velocity")
    assert isinstance(est, Soed)
    assert (est.h, est.d1, est.d2, est.d3, est.signal) == (H, 1.0, 2.0, 3.0, "velocity")


def test_registry_unknown_name_lists_valid_names() -> None:
    with pytest.raises(ConfigError, match=r"'accel_source' = 'sooed'.*backdiff, filtered, true"):
        make_accel_estimator("sooed", H)


@pytest.mark.parametrize(("name", "option"), [("soed", "d4"), ("backdiff", "d1"), ("true", "x")])
def test_registry_unknown_option(name: str, option: str) -> None:
    with pytest.raises(ConfigError, match=rf"accel_source '{name}' has no option '{option}'"):
        make_accel_estimator(name, H, **{option: 1.0})


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"h": 0.0}, r"'h' = 0\.0 is invalid: must be a finite number > 0"),
        ({"h": -1e-3}, r"'h' = -0\.001 is invalid"),
        ({"h": float("nan")}, r"'h' = nan is invalid"),
        ({"h": "fast"}, r"'h' = 'fast' is invalid"),
        ({"d1": 0.0}, r"'d1' = 0\.0 is invalid: must be a finite number > 0"),
        ({"d2": -5.0}, r"'d2' = -5\.0 is invalid"),
        ({"d3": float("inf")}, r"'d3' = inf is invalid"),
        ({"signal": "accel"}, r"'signal' = 'accel' is invalid: must be one of position, velocity"),
        ({"n_joints": 0}, r"'n_joints' = 0 is invalid: must be an integer >= 1"),
        ({"n_joints": 2.5}, r"'n_joints' = 2\.5 is invalid"),
        ({"n_joints": True}, r"'n_joints' = True is invalid"),
    ],
)
def test_soed_parameter_validation(kwargs: dict[str, object], pattern: str) -> None:
    args: dict[str, object] = {"h": H, **kwargs}
    with pytest.raises(ConfigError, match=pattern):
        Soed(**args)  # type: ignore[arg-type]


def test_factory_validates_h_even_for_the_oracle() -> None:
    with pytest.raises(ConfigError, match=r"'h' = 0 is invalid"):
        make_accel_estimator("true", 0)
    with pytest.raises(ConfigError, match=r"'h' = -1 is invalid"):
        BackwardDifference(-1)


@pytest.mark.parametrize("name", sorted(ACCEL_SOURCES))
def test_reset_validates_the_initial_state(name: str) -> None:
    est = make_accel_estimator(name, H)
    with pytest.raises(ConfigError, match=r"'q0' = .* must be a finite vector of shape \(3,\)"):
        est.reset(np.zeros(2), np.zeros(3))
    with pytest.raises(ConfigError, match=r"'qd0' = .* must be a finite vector of shape \(3,\)"):
        est.reset(np.zeros(3), np.array([0.0, np.nan, 0.0]))


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("backdiff", {}),
        ("soed", {}),
        ("soed", {"signal": "velocity"}),
        ("soed", levant_gains("position", L_SCALE)),
        ("true", {}),
    ],
)
def test_reset_really_resets(name: str, options: dict[str, object]) -> None:
    rng = np.random.default_rng(7)
    q, qd, mean_acc = cosine_signal(500)
    q = q + 1e-4 * rng.standard_normal(q.shape)
    est = make_accel_estimator(name, H, **options)
    outputs = []
    for _ in range(2):
        est.reset(q[0], qd[0])
        outputs.append(np.array([est.update(q[k], qd[k], mean_acc[k]) for k in range(500)]))
    np.testing.assert_array_equal(outputs[0], outputs[1])
    assert np.any(outputs[0] != 0.0)


@pytest.mark.parametrize(("name", "options"), [("backdiff", {}), ("soed", {}), ("true", {})])
def test_update_cost_is_a_few_microseconds(name: str, options: dict[str, object]) -> None:
    # Smoke guard, not a benchmark: measured 2026-12-18 on this machine 5 us (backdiff), 24 us
    # (SOED on the batched arrays), 3.5 us (true); fails only far above that (the bound was
    # 25 us, which SOED's 24 us crossed under load: a flaky guard, not a regression).
    est = make_accel_estimator(name, H, **options)
    q = np.array([0.1, 0.05, 0.1])
    est.reset(q, q)
    true_accel = np.ones(3)
    per_call = min(timeit.repeat(lambda: est.update(q, q, true_accel), number=500, repeat=5)) / 500
    assert per_call < 100e-6
