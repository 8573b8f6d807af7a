"""Tests of tde_control.control.tde (paper eqs. 29, 31; DESIGN.md 3.3 cold start, stability).

Oracles: the defining identities of DESIGN.md 3.3 (``Mhat(k) = Mlump(k-1)``,
``zeta_hat(k) = Mlump(k-1) - Mlump(k-2)``), and the closed-form torque recursion of the module
docstring on a 1-DOF plant ``m a = tau + n``, whose characteristic roots give the stability
limits ``alpha < 2 m`` (plain TDE) and ``alpha < (4/3) m`` (extrapolating TDE).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from tde_control.control.differentiator import BackwardDifference
from tde_control.control.tde import TimeDelayEstimator, tde_stability_bound
from tde_control.errors import ConfigError

H = 1e-3
M_PLANT = 1.0833  # ~ smallest eigenvalue of the PUMA 560 inertia (DESIGN.md 2), kg m^2
N_DIST = 5.0  # constant unknown torque on the 1-DOF plant, N m
U_DES = 2.0  # desired acceleration of the open-loop variant, rad/s^2


# --------------------------------------------------------------------------------------------
# Estimator bookkeeping


def test_cold_start_sequence() -> None:
    alpha = 0.5
    tde = TimeDelayEstimator(alpha, n_joints=1)
    accel = [0.0, 3.0, -1.0, 4.0, 2.0]  # a(-1) = 0 (backdiff cold start), a(0), a(1), ...
    tau = [0.0, 1.0, 2.0, -0.5, 0.25]  # tau(-1) = 0, tau(0), ...
    mlump = [a - t / alpha for a, t in zip(accel, tau, strict=True)]  # Mlump(-1), Mlump(0), ...
    assert mlump[0] == 0.0
    for k in range(5):
        mhat, zeta = tde.update(np.array([accel[k]]), np.array([tau[k]]))
        assert mhat[0] == pytest.approx(mlump[k], abs=1e-15)  # Mhat(k) = Mlump(k-1)
        if k < 2:
            assert zeta[0] == 0.0  # zeta_hat(0) = zeta_hat(1) = 0
        else:
            assert zeta[0] == pytest.approx(mlump[k] - mlump[k - 1], abs=1e-15)
        assert tde.mlump[0] == pytest.approx(mlump[k], abs=1e-15)


def test_cold_start_with_backward_difference_gives_mhat_zero() -> None:
    # DESIGN.md 3.3: q'(-h) = q'(0), tau(-h) = 0 -> Mlump(-1) = 0 -> Mhat(0) = 0, whatever the
    # initial state.
    est = BackwardDifference(H)
    q0 = np.array([0.1, 0.05, 0.1])
    qd0 = np.array([0.4, -0.3, 0.2])
    est.reset(q0, qd0)
    tde = TimeDelayEstimator(0.77)
    mhat, zeta = tde.update(est.update(q0, qd0), np.zeros(3))
    np.testing.assert_array_equal(mhat, np.zeros(3))
    np.testing.assert_array_equal(zeta, np.zeros(3))


def test_identity_on_random_inputs() -> None:
    rng = np.random.default_rng(3)
    alpha = np.array([0.77, 1.5, 0.3])
    accel = rng.normal(scale=10.0, size=(200, 3))
    tau = rng.normal(scale=50.0, size=(200, 3))
    mlump = accel - tau / alpha  # row j is Mlump(j-1)
    tde = TimeDelayEstimator(alpha)
    for k in range(200):
        mhat, zeta = tde.update(accel[k], tau[k])
        np.testing.assert_allclose(mhat, mlump[k], rtol=1e-13, atol=1e-12)
        expected = mlump[k] - mlump[k - 1] if k >= 2 else np.zeros(3)
        np.testing.assert_allclose(zeta, expected, rtol=1e-12, atol=1e-12)
        # Mhat + zeta_hat is the linear extrapolation 2 Mlump(k-1) - Mlump(k-2).
        if k >= 2:
            np.testing.assert_allclose(mhat + zeta, 2 * mlump[k] - mlump[k - 1], atol=1e-11)


def test_second_tde_off_gives_zero_zeta_and_the_same_mhat() -> None:
    rng = np.random.default_rng(4)
    on = TimeDelayEstimator(0.77, second_tde=True)
    off = TimeDelayEstimator(0.77, second_tde=False)
    for _ in range(50):
        accel, tau = rng.normal(size=3), rng.normal(size=3)
        mhat_on, _ = on.update(accel, tau)
        mhat_off, zeta_off = off.update(accel, tau)
        np.testing.assert_array_equal(mhat_on, mhat_off)
        np.testing.assert_array_equal(zeta_off, np.zeros(3))


def test_per_joint_alpha() -> None:
    tde = TimeDelayEstimator([0.5, 1.0, 2.0])
    np.testing.assert_array_equal(tde.alpha, [0.5, 1.0, 2.0])
    mhat, _ = tde.update(np.array([1.0, 1.0, 1.0]), np.array([1.0, 1.0, 1.0]))
    np.testing.assert_allclose(mhat, [1.0 - 2.0, 1.0 - 1.0, 1.0 - 0.5])
    scalar = TimeDelayEstimator(0.8)
    vector = TimeDelayEstimator([0.8, 0.8, 0.8])
    accel, tau = np.array([1.0, -2.0, 3.0]), np.array([0.3, 0.2, -0.1])
    np.testing.assert_array_equal(scalar.update(accel, tau)[0], vector.update(accel, tau)[0])


def test_reset_and_returned_arrays_are_independent() -> None:
    rng = np.random.default_rng(5)
    inputs = rng.normal(size=(20, 2, 3))
    tde = TimeDelayEstimator(0.77)
    runs = []
    for _ in range(2):
        tde.reset()
        np.testing.assert_array_equal(tde.mlump, np.zeros(3))
        outputs = []
        for accel, tau in inputs:
            mhat, zeta = tde.update(accel, tau)
            outputs.append(np.concatenate([mhat, zeta]))
            mhat[:] = 1e9  # the caller may overwrite the results ...
            zeta[:] = 1e9
            tde.mlump[:] = 1e9  # ... and the property's copy
        runs.append(np.array(outputs))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.any(runs[0][2:, 3:] != 0.0)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"alpha": 0.0}, r"'alpha' = 0\.0 is invalid: must be a finite number > 0 or a vector"),
        ({"alpha": -0.77}, r"'alpha' = -0\.77 is invalid"),
        ({"alpha": float("nan")}, r"'alpha' = nan is invalid"),
        ({"alpha": [0.5, 0.5]}, r"'alpha' = \[0\.5, 0\.5\] is invalid: .* a vector of 3 such"),
        ({"alpha": [0.5, -1.0, 0.5]}, r"'alpha' = \[0\.5, -1\.0, 0\.5\] is invalid"),
        ({"alpha": "big"}, r"'alpha' = 'big' is invalid"),
        ({"alpha": True}, r"'alpha' = True is invalid"),
        ({"alpha": 0.77, "n_joints": 0}, r"'n_joints' = 0 is invalid: must be an integer >= 1"),
        ({"alpha": 0.77, "second_tde": "yes"}, r"'second_tde' = 'yes' is invalid: must be True"),
    ],
)
def test_parameter_validation(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        TimeDelayEstimator(**kwargs)  # type: ignore[arg-type]


def test_stability_bound_values() -> None:
    assert tde_stability_bound(1.0833, second_tde=False) == pytest.approx(2.1666)
    assert tde_stability_bound(1.0833, second_tde=True) == pytest.approx(1.0833 * 4 / 3)
    # The paper's alpha = 0.77 is inside both bounds for the PUMA (lambda_min = 1.083).
    assert 0.77 < tde_stability_bound(1.083, True) < tde_stability_bound(1.083, False)


@pytest.mark.parametrize("value", [0.0, -1.0, float("inf"), "one"])
def test_stability_bound_validation(value: object) -> None:
    with pytest.raises(ConfigError, match=r"'lambda_min' = .* is invalid: must be a finite"):
        tde_stability_bound(value, second_tde=True)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Closed loop on a discrete 1-DOF plant m q'' = tau + n


def simulate(
    alpha: float,
    second_tde: bool,
    n_steps: int = 2000,
    pd: bool = False,
    extra_delay: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closed loop ``tau = alpha (u - Mhat - zeta_hat)`` on ``m q'' = tau + n``; (tau, q) per step.

    The torque is held over each step and the plant integrated exactly over it; the acceleration
    is the backward difference of q' (exact mean over the step). ``u`` is ``U_DES`` or, with
    ``pd``, ``100 (0.5 - q) - 20 q'`` (critically damped, poles at -10 rad/s). ``extra_delay``
    pairs ``a(k-2)`` with ``tau(k-1)``: one sample more of acceleration delay.
    """
    est = BackwardDifference(H, n_joints=1)
    tde = TimeDelayEstimator(alpha, second_tde=second_tde, n_joints=1)
    q, qd = 0.0, 0.0
    est.reset(np.array([q]), np.array([qd]))
    tau_prev = np.zeros(1)
    accel_older = np.zeros(1)
    taus = np.empty(n_steps)
    qs = np.empty(n_steps)
    for k in range(n_steps):
        accel = est.update(np.array([q]), np.array([qd]))  # a(k-1)
        accel_used = accel_older if extra_delay else accel
        accel_older = accel
        mhat, zeta = tde.update(accel_used, tau_prev)
        u = 100.0 * (0.5 - q) - 20.0 * qd if pd else U_DES
        tau = alpha * (u - mhat - zeta)
        taus[k] = tau[0]
        qs[k] = q
        acc = (tau[0] + N_DIST) / M_PLANT  # exact, constant over [t_k, t_k+1]
        q += H * qd + 0.5 * H * H * acc
        qd += H * acc
        tau_prev = tau
    return taus, qs


def spectral_radius(alpha: float, second_tde: bool, extra_delay: bool = False) -> float:
    """Largest |root| of the torque recursion of the tde module docstring (closed form)."""
    r = alpha / M_PLANT
    c = 1.0 - r
    if extra_delay:  # tau_k = alpha u - alpha [a(k-2) - tau(k-1)/alpha] (- ... for second TDE)
        coeffs = [1.0, -2.0, 1.0 + 2.0 * r, -r] if second_tde else [1.0, -1.0, r]
    else:
        coeffs = [1.0, -2.0 * c, c] if second_tde else [1.0, -c]
    return float(np.max(np.abs(np.roots(coeffs))))


def test_closed_loop_matches_the_torque_recursion() -> None:
    # tau_0 = alpha u; tau_1 = alpha u - alpha Mlump(0); from k = 2 (second TDE):
    # tau_k = 2c tau_{k-1} - c tau_{k-2} + alpha (u - n/m), c = 1 - alpha/m.
    alpha = 0.77
    c = 1.0 - alpha / M_PLANT
    forcing = alpha * (U_DES - N_DIST / M_PLANT)
    ref = [alpha * U_DES]
    ref.append(c * ref[0] + forcing)  # Mhat(1) = Mlump(0), zeta_hat(1) = 0
    for _ in range(2, 300):
        ref.append(2 * c * ref[-1] - c * ref[-2] + forcing)
    taus, _ = simulate(alpha, second_tde=True, n_steps=300)
    np.testing.assert_allclose(taus, ref, rtol=1e-9, atol=1e-9)
    # Fixed point tau = m u - n: the TDE cancels the unknown torque, a = u.
    assert taus[-1] == pytest.approx(M_PLANT * U_DES - N_DIST, abs=1e-9)


@pytest.mark.parametrize("pd", [False, True], ids=["fixed-u", "pd"])
@pytest.mark.parametrize("second_tde", [False, True], ids=["plain", "extrapolating"])
def test_stability_threshold(second_tde: bool, pd: bool) -> None:
    """0.9 x bound: settles to the fixed point; 1.1 x bound: grows like the predicted root.

    Measured over 2000 steps: fixed-u runs settle to 1e-12 of the fixed point, PD runs (limited
    by the PD poles at -10 rad/s) to 1.6e-5 N m with |q - 0.5| < 3e-8; unstable runs reach
    |tau| ~ 1e159 (plain, root -1.2) and ~ 1e224 (extrapolating, root -1.29), 1e178 / 1e234 with
    the PD, whose derivative term adds about alpha kd h / m = 0.04 to the torque recursion and
    raises the measured growth factor to 1.224 / 1.307 (closed form 1.2 / 1.294).
    """
    bound = tde_stability_bound(M_PLANT, second_tde)
    tau_fixed = -N_DIST if pd else M_PLANT * U_DES - N_DIST

    stable, q_stable = simulate(0.9 * bound, second_tde, pd=pd)
    assert spectral_radius(0.9 * bound, second_tde) < 1.0
    assert np.abs(stable[-200:] - tau_fixed).max() < (1e-4 if pd else 1e-9)
    assert np.abs(stable[-200:]).max() < 10.0
    if pd:
        assert q_stable[-1] == pytest.approx(0.5, abs=1e-6)

    growing, _ = simulate(1.1 * bound, second_tde, pd=pd)
    rho = spectral_radius(1.1 * bound, second_tde)
    assert rho > 1.0
    assert np.all(np.isfinite(growing))
    assert np.abs(growing[-200:]).max() > 1e3 * np.abs(stable[-200:]).max()
    assert np.abs(growing[-200:]).max() > 1e100
    # The envelope grows by the predicted root per step (ratio of peaks 200 steps apart).
    ratio = np.abs(growing[-200:]).max() / np.abs(growing[-400:-200]).max()
    assert ratio ** (1 / 200) == pytest.approx(rho, rel=0.05 if pd else 1e-3)


def test_thresholds_are_where_the_closed_form_roots_cross_the_unit_circle() -> None:
    for second_tde in (False, True):
        bound = tde_stability_bound(M_PLANT, second_tde)
        assert spectral_radius(bound * (1 - 1e-6), second_tde) < 1.0
        assert spectral_radius(bound * (1 + 1e-6), second_tde) > 1.0
        assert spectral_radius(bound, second_tde) == pytest.approx(1.0, abs=1e-9)


def test_one_extra_sample_of_acceleration_delay_destabilises_the_extrapolating_tde() -> None:
    """DESIGN.md 3.7, and why Soed returns its post-update state (differentiator.Soed).

    With a(k-2) paired with tau(k-1) the recursion becomes z^3 - 2 z^2 + (1 + 2r) z - r
    (r = alpha/m): its spectral radius exceeds 1 for every alpha in (0, 4m/3) (1.34 at the
    paper's alpha = 0.77, 1.005 at alpha = 0.1), while the plain TDE (z^2 - z + r) stays stable.
    """
    alphas = np.linspace(0.01, 4.0 / 3.0 * M_PLANT, 50)
    assert all(spectral_radius(a, True, extra_delay=True) > 1.0 for a in alphas)
    assert spectral_radius(0.77, False, extra_delay=True) < 1.0

    delayed, _ = simulate(0.77, second_tde=True, extra_delay=True)
    assert np.abs(delayed[-200:]).max() > 1e100
    plain_delayed, _ = simulate(0.77, second_tde=False, extra_delay=True)
    assert np.abs(plain_delayed[-200:] - (M_PLANT * U_DES - N_DIST)).max() < 1e-6
