"""The lag between the arm's acceleration and the TDE's estimate of it, and the largest stable
TDE gain it leaves (issue 32; the lag-free bounds are :mod:`tde_control.control.tde`'s).

The TDE loop of a 1-DOF plant ``m a_j = tau_j + n`` (``a_j`` the acceleration over step j,
zero-order hold) closes through the acceleration estimate the TDE pairs with ``tau(k-1)``.
When sensor and estimator are linear, that estimate is a rational transfer of the
accelerations, ``a_hat = G(x) a`` with ``x = z^-1`` the one-step delay. Without sensor lag and
with the backward difference ``G = x`` (the estimate at step k is exactly ``a(k-1)``). With
``beta = alpha / m``, the characteristic equations in ``x`` are

- plain TDE:           ``1 - x + beta G(x) = 0``;
- extrapolating TDE:   ``1 + (2 - x) (beta G(x) - x) = 0``

(``G = x``: ``z - 1 + beta``, stable for ``beta < 2``, and ``z^2 - 2 c z + c`` with ``c = 1 -
beta``, stable for ``beta < 4/3``: the bounds of
:func:`~tde_control.control.tde.tde_stability_bound`).
:func:`tde_gain_limit` finds the largest stable ``beta`` for any ``G``; on an arm, ``m`` is an
eigenvalue of the scaled inertia (:func:`~tde_control.control.tde.tde_gain_margin`'s
``limit``).

Every differentiating estimator cancels the plant's integrators, so ``G`` is written through
what the estimator differences: the sensor gives the second difference of the measured
positions ``d2q = (1 - x)^2 q_m`` and the first difference of the measured velocity ``dv =
(1 - x) v_m`` as transfers of ``a`` (:meth:`sim_plant.sensor.SensorSettings.transfer`; exact for
the ideal sensor: ``dv = h x a`` and ``d2q = h^2 x (1 + x) / 2 a``), the estimator gives its
estimate as transfers of those (its ``transfer(h)``), and ``G`` is their sum of products, with
no pole on the unit circle to cancel.

A transfer here is a pair ``(numerator, denominator)`` of coefficient arrays in ``x``, lowest
order first.
"""

from __future__ import annotations

import math
from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

from tde_control.control.tde import tde_stability_bound

__all__ = [
    "Transfer",
    "acceleration_transfer",
    "add",
    "delay",
    "ideal_measurement",
    "lag_warning",
    "lowpass",
    "lowpass_gain",
    "multiply",
    "reduced_gain_limit",
    "tde_gain_limit",
]

Transfer: TypeAlias = tuple[NDArray[np.float64], NDArray[np.float64]]
"""(numerator, denominator) in ``x = z^-1``, lowest order first."""

ZERO: Transfer = (np.zeros(1), np.ones(1))
_BETA_MAX = 1e4  # the search's largest beta (a strong low-pass lets the TDE go far beyond 2)
_GRID = 800  # geometric grid of beta in (1e-4, _BETA_MAX) before the bisection


def _array(c) -> NDArray[np.float64]:
    return np.atleast_1d(np.asarray(c, dtype=float))


def multiply(a: Transfer, b: Transfer) -> Transfer:
    """The product of two transfers (one after the other)."""
    return np.convolve(_array(a[0]), _array(b[0])), np.convolve(_array(a[1]), _array(b[1]))


def _plus(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.zeros(max(len(p), len(q)))
    out[: len(p)] += p
    out[: len(q)] += q
    return out


def add(a: Transfer, b: Transfer) -> Transfer:
    """The sum of two transfers (in parallel)."""
    return (_plus(np.convolve(_array(a[0]), _array(b[1])), np.convolve(_array(b[0]), _array(a[1]))),
            np.convolve(_array(a[1]), _array(b[1])))  # fmt: skip


def delay(steps: int) -> Transfer:
    """``x^steps``: the same signal ``steps`` samples later."""
    num = np.zeros(steps + 1)
    num[-1] = 1.0
    return num, np.ones(1)


def lowpass_gain(cutoff_hz, h: float):
    """``g = 1 - exp(-2 pi f_c h)``: the gain of the first-order low-pass ``y_k = y_k-1 + g
    (u_k - y_k-1)`` of cutoff ``f_c`` at the period ``h`` (a number, or an array of cutoffs)."""
    return 1.0 - np.exp(-2.0 * np.pi * np.asarray(cutoff_hz, dtype=float) * h)


def lowpass(gain: float) -> Transfer:
    """That low-pass as a transfer: ``g / (1 - (1 - g) x)``."""
    return np.array([gain]), np.array([1.0, gain - 1.0])


def ideal_measurement(h: float) -> tuple[Transfer, Transfer]:
    """The exact sensor's ``(d2q, dv)`` as transfers of the per-step accelerations at the
    period ``h`` (zero-order hold: ``q_k+1 - q_k = h v_k + h^2 a_k / 2``, ``v_k+1 - v_k = h
    a_k``): ``h^2 x (1 + x) / 2`` and ``h x``."""
    return (np.array([0.0, 0.5 * h * h, 0.5 * h * h]), np.ones(1)), (np.array([0.0, h]), np.ones(1))


def acceleration_transfer(
    sensor: tuple[Transfer, Transfer], estimator: tuple[Transfer | None, Transfer | None]
) -> Transfer:
    """``G = E_q S_q + E_v S_v``: the estimate as a transfer of the accelerations, from the
    sensor's ``(d2q, dv)`` and the estimator's transfers of those (None: the estimator does not
    read that signal)."""
    out = ZERO
    for s, e in zip(sensor, estimator, strict=True):
        if e is not None:
            out = add(out, multiply(e, s))
    return out


def _stable(num: NDArray[np.float64], den: NDArray[np.float64], beta: float, second: bool) -> bool:
    """Whether every root z of the characteristic equation lies inside the unit circle."""
    one_minus_x = np.array([1.0, -1.0])
    if second:  # D + (2 - x) (beta N - x D)
        x_den = np.convolve([0.0, 1.0], den)
        poly = _plus(den, np.convolve([2.0, -1.0], _plus(beta * num, -x_den)))
    else:  # D (1 - x) + beta N
        poly = _plus(np.convolve(den, one_minus_x), beta * num)
    poly = np.trim_zeros(poly, "b")
    # roots in x of sum c_i x^i; z = 1 / x inside the unit circle <=> |x| > 1. In z the
    # polynomial is sum c_i z^(d - i): np.roots takes the highest power first, i.e. c_0 first.
    z = np.roots(poly)
    return bool(np.all(np.abs(z) < 1.0 - 1e-12))


def tde_gain_limit(transfer: Transfer, second_tde: bool) -> float:
    """The largest stable ``beta = alpha / m`` of the TDE loop whose acceleration estimate is
    ``transfer`` (module docstring): 2 and 4/3 for the lag-free ``G = x``; 0 when no positive
    gain is stable, inf when every gain up to 1e4 is. Found on a geometric grid of beta, then
    by bisection to 1e-9."""
    num, den = _array(transfer[0]), _array(transfer[1])
    betas = np.geomspace(1e-4, _BETA_MAX, _GRID)
    stable = [_stable(num, den, b, second_tde) for b in betas]
    if not stable[0]:
        return 0.0
    first_unstable = next((i for i, s in enumerate(stable) if not s), None)
    if first_unstable is None:
        return math.inf
    lo, hi = float(betas[first_unstable - 1]), float(betas[first_unstable])
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _stable(num, den, mid, second_tde) else (lo, mid)
    return lo


def reduced_gain_limit(transfer: Transfer, second_tde: bool) -> float | None:
    """:func:`tde_gain_limit` when the loop's lag lowers it below the lag-free bound (2, 4/3),
    None when the loop is stable just below that bound (one root computation: the common case
    of an exact sensor and the backward difference costs ~1 ms, not the search's ~0.1 s)."""
    num, den = _array(transfer[0]), _array(transfer[1])
    if _stable(num, den, tde_stability_bound(1.0, second_tde) * (1.0 - 1e-6), second_tde):
        return None
    return tde_gain_limit((num, den), second_tde)


def lag_warning(limit: float | None, second_tde: bool) -> str | None:
    """What a node can say of its own estimator before it sees the arm (it knows neither the
    sensor nor the inertia), given ``limit``, the largest stable ``alpha / m`` through an exact
    sensor: a warning when the estimator's lag lowers it below the lag-free bound (2, 4/3
    extrapolating) or leaves none; None otherwise (and for ``limit`` None, a nonlinear
    estimator)."""
    lag_free = tde_stability_bound(1.0, second_tde)
    if limit is None or limit >= lag_free * (1.0 - 1e-6):
        return None
    kind = "the extrapolating TDE" if second_tde else "the TDE"
    if limit == 0.0:
        return (f"the acceleration estimate's lag leaves {kind} unstable at every alpha "
                "(docs/sensing.md); use second_tde: false or another accel_source")  # fmt: skip
    return (
        f"the acceleration estimate's lag lowers the stable alpha of {kind} to "
        f"{limit:.3g} lambda_min(M) (from {lag_free:.3g}); tde robot check gives the margin"
    )
