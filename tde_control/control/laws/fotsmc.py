"""FOTSMC with TDE: the paper's baseline "without PID" (DESIGN.md 3.4).

The paper gives only Table 1 (K = 200, gamma = 0.1). Reading adopted (DESIGN.md 3.4): the same
TDE, lam = 1.9, K1 = 100 and tanh as FOTSMC-PID, with the integral of eq. 16 made fractional
and no PID surface::

    sigma = e' + K D^gamma[sig(e, lam)]        # d/dt of e + K D^(gamma-1)[sig(e, lam)]
    tau   = alpha (qd'' - K D^(1+gamma)[sig(e, lam)] - Mhat - zeta_hat - K1 tanh(sigma/phi))

``D^(1+gamma)`` is the backward difference of the same GL sequence (DESIGN.md 3.1). The
operators are Riemann-Liouville by default: with Caputo the initial error satisfies sigma = 0
and is never removed (DESIGN.md 3.7).

The element-wise arithmetic runs in two compiled kernels (:mod:`tde_control.compiled`) around
the GL operator, as in :mod:`~tde_control.control.laws.fotsmc_pid` (the C library's ``tanh``:
over the paper's 20 s runs, positions within 7e-15 rad and the chattering torques, up to
1.2e5 N m, within 5.5e-9 N m of the numpy version).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from tde_control.compiled import flat, jit
from tde_control.control.differentiator import AccelerationEstimator
from tde_control.control.fractional import fractional_operator
from tde_control.control.laws.base import (
    ACCEL_CUTOFF_SPEC,
    ACCEL_SOURCE_SPEC,
    FRACTIONAL_MEMORY_SPEC,
    POSITIVE,
    SECOND_TDE_SPEC,
    PreviousSample,
    TdeFrontEnd,
    element_parameters,
    state_exponent,
)
from tde_control.control.parameters import ParamSpec, resolve_params
from tde_control.control.trajectory import Reference

__all__ = ["Fotsmc", "FotsmcTerms"]

_POS = POSITIVE  # strictly positive


class FotsmcTerms(NamedTuple):
    """The intermediate quantities of the last step."""

    e: NDArray[np.float64]
    ed: NDArray[np.float64]
    sigma: NDArray[np.float64]
    mhat: NDArray[np.float64]
    zeta_hat: NDArray[np.float64]
    accel_prev: NDArray[np.float64]


class Fotsmc:
    """Fractional-order terminal sliding mode control with TDE (no PID surface).

    Parameters as :class:`~tde_control.control.laws.fotsmc_pid.FotsmcPid`: ``params``, ``h``
    and the optional ``accel_estimator`` that replaces the one named by ``accel_source``.
    """

    name: ClassVar[str] = "fotsmc"
    SPECS: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("K", "vector", "gain of the fractional terminal surface", **_POS),
        ParamSpec("gamma", "float", "fractional order of the surface", 0.0, 1.0),
        ParamSpec("alpha", "vector", "TDE gain, eq. 13", **_POS, unit="kg m^2"),
        ParamSpec("lam", "float", "terminal exponent lambda, eq. 16", 1.0, 2.0),
        ParamSpec("K1", "vector", "switching gain", **_POS, unit="rad/s^2"),
        ParamSpec("phi", "float", "tanh width replacing sgn", **_POS),
        ACCEL_SOURCE_SPEC,
        ACCEL_CUTOFF_SPEC,
        SECOND_TDE_SPEC,
        ParamSpec(
            "fractional",
            "choice",
            "definition of D^gamma: Riemann-Liouville or Caputo",
            choices=("rl", "caputo"),
        ),
        FRACTIONAL_MEMORY_SPEC,
    )

    def __init__(
        self,
        params: Mapping[str, Any] | Sequence[Mapping[str, Any]],
        h: float = 1e-3,
        *,
        accel_estimator: AccelerationEstimator | None = None,
    ) -> None:
        self.params = resolve_params(self.name, self.SPECS, params)
        p = self.params
        self.h = float(h)
        alpha = np.array(p["alpha"])
        shape = np.shape(p["K"])  # (n,), or (B, n) for a batch of runs
        self._lam_1 = state_exponent(p["lam"] - 1.0, shape)  # lambda - 1
        # Rows in the order of the _G_* indices of the kernels.
        self._gains = element_parameters(shape, p["K"], self._lam_1, alpha, p["K1"], 1.0 / p["phi"])
        self._front = TdeFrontEnd(
            p["accel_source"], alpha, p["second_tde"], self.h, accel_estimator, p
        )
        self._gl = fractional_operator(
            p["fractional_memory"], p["gamma"], self.h, shape[-1],
            caputo=p["fractional"] == "caputo", initial_capacity=32_768,
        )  # fmt: skip
        self._shape = shape
        # The kernels' first call loads their compiled code (~0.3 s): here, not in the
        # controller's first period (zeros of the states' shape, as a node passes them).
        zero, ref = np.zeros(shape), np.zeros(shape[-1])
        _torque(_error(zero, zero, ref, ref, self._gains), zero, zero, ref, zero, zero, self._gains)
        self.reset()

    def reset(self, previous: PreviousSample | None = None) -> None:
        self._front.reset(previous)
        self._gl.reset()
        self._last: tuple[Any, ...] | None = None

    def seed(self, errors: NDArray[np.float64]) -> None:
        e = np.asarray(errors, dtype=float)
        if len(e):
            self._gl.load(np.power(np.abs(e), self._lam_1) * e)

    def step(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        ref: Reference,
        tau_prev: NDArray[np.float64] | None = None,
        qdd_true: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        est = self._front.estimate(q, qd, tau_prev, qdd_true)
        error = _error(q, qd, ref.q, ref.qd, self._gains)
        d_gamma = self._gl.step(error[_SIG_E].reshape(self._shape))  # D^gamma sig(e, lam)
        d_1_gamma = self._gl.backward_difference()  # D^(1+gamma) sig(e, lam)
        torque = _torque(error, d_gamma, d_1_gamma, ref.qdd, est.mhat, est.zeta_hat, self._gains)
        tau = torque[_TAU].reshape(self._shape)
        self._front.commanded(tau)
        self._last = (error, torque, est)
        return tau

    @property
    def terms(self) -> FotsmcTerms | None:
        """The intermediate quantities of the last step (None before the first)."""
        if self._last is None:
            return None
        error, torque, est = self._last
        e, ed, sigma = (x.reshape(self._shape) for x in (error[_E], error[_ED], torque[_SIGMA]))
        return FotsmcTerms(e, ed, sigma, est.mhat, est.zeta_hat, est.accel_prev)


# The kernels: one element i of the states (run and joint) at a time, the reference per joint.
# Parameter rows of ``gains`` (Fotsmc._gains):
_G_K, _G_LAM_1, _G_ALPHA, _G_K1, _G_INV_PHI = range(5)
# Rows of the error kernel's result, and of the torque kernel's.
_E, _ED, _SIG_E = range(3)
_TAU, _SIGMA = range(2)


@jit
def _error(q, qd, ref_q, ref_qd, gains):  # type: ignore[no-untyped-def]
    """e, e' and sig(e, lam) = |e|^(lam-1) e (rows _E, _ED, _SIG_E)."""
    size = gains.shape[1]
    q_f, qd_f = flat(q), flat(qd)
    n = ref_q.size
    out = np.empty((3, size))
    for i in range(size):
        e = q_f[i] - ref_q[i % n]
        out[_E, i] = e
        out[_ED, i] = qd_f[i] - ref_qd[i % n]
        out[_SIG_E, i] = abs(e) ** gains[_G_LAM_1, i] * e
    return out


@jit
def _torque(error, d_gamma, d_1_gamma, ref_qdd, mhat, zeta_hat, gains):  # type: ignore[no-untyped-def]
    """sigma = e' + K D^gamma sig(e, lam) and the torque (rows _TAU, _SIGMA)."""
    size = gains.shape[1]
    dg_f, d1g_f, mhat_f, zeta_f = flat(d_gamma), flat(d_1_gamma), flat(mhat), flat(zeta_hat)
    n = ref_qdd.size
    out = np.empty((2, size))
    for i in range(size):
        k = gains[_G_K, i]
        sigma = error[_ED, i] + k * dg_f[i]
        out[_SIGMA, i] = sigma
        out[_TAU, i] = gains[_G_ALPHA, i] * (
            ref_qdd[i % n] - k * d1g_f[i] - mhat_f[i] - zeta_f[i]
            - gains[_G_K1, i] * math.tanh(sigma * gains[_G_INV_PHI, i])
        )  # fmt: skip
    return out
