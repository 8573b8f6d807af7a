"""FOTSMC-PID with TDE: the paper's proposed law (eqs. 16, 22, 26-31; DESIGN.md 3.3).

One step k, element-wise per joint, with ``e = q - qd`` and ``sig(x, p) = sgn(x)|x|^p``::

    Mhat     = Mlump(k-1),  zeta_hat = Mlump(k-1) - Mlump(k-2)      eqs. 29, 31 (reduced)
    S        = e + K I_int,  I_int = int_0^t sig(e, lam)             eq. 16
    S'       = e' + K sig(e, lam)
    J        = I^(1-g)[S],  DgS = (J_k - J_{k-1}) / h                DESIGN.md 3.1
    Spid     = Kp S + Ki J + Kd S'                                   eq. 22
    tau_nom  = alpha (qd'' - lam K |e|^(lam-1) e' - (Kp/Kd) S' - (Ki/Kd) DgS)    eq. 27
    tau_est  = -alpha Mhat                                           eq. 28
    tau_aug  = -alpha ((K1/Kd) tanh(Spid/phi) + zeta_hat)            eq. 31
    tau      = tau_nom + tau_est + tau_aug                           eq. 26

Typos of the paper resolved as in DESIGN.md 3.3: eq. 13's "-alpha q'" is "-alpha q''"; eq. 24's
"q''" is the error acceleration; eq. 31's "zeta~" is "zeta_hat", with the delayed Spid'; eq. 32
lacks a Kd factor; the tanh of section 6 replaces the only switching term (in tau_aug), width
``phi``. Discretisation: ``I_int`` is the left-rectangle sum, updated after S is formed at step k
(``I_int(0) = 0``, or ``-e(0)/K`` with ``integral_init = surface`` so that ``S(0) = 0``).

The element-wise arithmetic runs in two compiled kernels (:mod:`tde_control.compiled`), one
before the GL operator (``_surface``: e, e', S, S') and one after it (``_torque``), for one run
(n,) and a batch (B, n) alike (issue 22: 31 -> 19 us per step). They do the numpy code's
operations in its order; the one difference is ``tanh``, the C library's instead of numpy's
SIMD one, which differ in the last bit for about a quarter of arguments: over the paper's 20 s
runs, positions differ by <= 6e-17 rad and torques by <= 2.3e-12 N m from the numpy version.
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

__all__ = ["FotsmcPid", "FotsmcPidTerms"]

_POS = POSITIVE  # strictly positive


class FotsmcPidTerms(NamedTuple):
    """The intermediate quantities of the last step (for tests, diagnostics and replay)."""

    e: NDArray[np.float64]
    ed: NDArray[np.float64]
    s: NDArray[np.float64]  # S, eq. 16
    sd: NDArray[np.float64]  # S'
    j: NDArray[np.float64]  # I^(1-g) S
    dgs: NDArray[np.float64]  # D^g S
    spid: NDArray[np.float64]  # eq. 22
    tau_nom: NDArray[np.float64]
    tau_est: NDArray[np.float64]
    tau_aug: NDArray[np.float64]
    mhat: NDArray[np.float64]
    zeta_hat: NDArray[np.float64]
    accel_prev: NDArray[np.float64]


class FotsmcPid:
    """Fractional-order terminal sliding mode + PID surface with TDE (the proposed law).

    Parameters
    ----------
    params : mapping
        A complete parameter set (see :attr:`SPECS`; defaults in ``config/controllers.yaml``).
    h : float
        Control period = TDE delay psi (s).
    accel_estimator : AccelerationEstimator, optional
        Replaces the estimator named by ``accel_source`` in the TDE (see
        :class:`~tde_control.control.laws.base.TdeFrontEnd`).
    """

    name: ClassVar[str] = "fotsmc_pid"
    SPECS: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("K", "vector", "terminal surface gain, eq. 16", **_POS, unit="1/(s rad^0.9)"),
        ParamSpec("Kp", "vector", "proportional gain of the PID surface, eq. 22", **_POS),
        ParamSpec("Ki", "vector", "integral gain of the PID surface, eq. 22", **_POS),
        ParamSpec("Kd", "vector", "derivative gain of the PID surface, eq. 22", **_POS),
        ParamSpec("alpha", "vector", "TDE gain, eq. 13", **_POS, unit="kg m^2"),
        ParamSpec("gamma", "float", "fractional order g of eq. 22", 0.0, 1.0),
        ParamSpec("lam", "float", "terminal exponent lambda, eq. 16", 1.0, 2.0),
        ParamSpec("K1", "vector", "switching gain, eq. 31", **_POS, unit="rad/s^2"),
        ParamSpec("phi", "float", "tanh width replacing sgn in eq. 31", **_POS),
        ACCEL_SOURCE_SPEC,
        ACCEL_CUTOFF_SPEC,
        SECOND_TDE_SPEC,
        ParamSpec(
            "fractional",
            "choice",
            "definition of I^(1-g), D^g: Riemann-Liouville or Caputo",
            choices=("rl", "caputo"),
        ),
        ParamSpec(
            "integral_init",
            "choice",
            "I_int(0) = 0 (zero) or -e(0)/K so S(0) = 0 (surface)",
            choices=("zero", "surface"),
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
        self._K = np.array(p["K"])
        alpha = np.array(p["alpha"])
        kd = np.array(p["Kd"])
        shape = self._K.shape  # (n,), or (B, n) for a batch of runs
        self._lam_1 = state_exponent(p["lam"] - 1.0, shape)  # lambda - 1
        # Rows in the order of the _G_* indices of the kernels.
        self._gains = element_parameters(
            shape, self._K, self._lam_1, p["Kp"], p["Ki"], kd, alpha, p["lam"] * self._K,
            np.array(p["Kp"]) / kd, np.array(p["Ki"]) / kd, np.array(p["K1"]) / kd,
            1.0 / p["phi"],
        )  # fmt: skip
        self._surface_init = p["integral_init"] == "surface"
        self._front = TdeFrontEnd(
            p["accel_source"], alpha, p["second_tde"], self.h, accel_estimator, p
        )
        # One GL sequence for I^(1-g) S; D^g S is its backward difference (DESIGN.md 3.1).
        self._gl = fractional_operator(
            p["fractional_memory"], p["gamma"] - 1.0, self.h, shape[-1],
            caputo=p["fractional"] == "caputo", initial_capacity=32_768,
        )  # fmt: skip
        # The kernels' first call loads their compiled code (~0.3 s): here, not in the
        # controller's first period (zeros of the states' shape, as a node passes them).
        zero, ref = np.zeros(shape), np.zeros(shape[-1])
        surface = _surface(zero, zero, ref, ref, zero.copy(), self._gains, False)
        _torque(surface, zero, zero, ref, zero, zero, zero.copy(), self._gains, self.h)
        self.reset()

    def reset(self, previous: PreviousSample | None = None) -> None:
        self._front.reset(previous)
        self._gl.reset()
        self._i_int = np.zeros(self._K.shape)
        self._k = 0
        self._last: tuple[Any, ...] | None = None

    def seed(self, errors: NDArray[np.float64]) -> None:
        e = np.asarray(errors, dtype=float)
        if len(e) == 0:
            return
        sig_e = np.power(np.abs(e), self._lam_1) * e
        i0 = -e[0] / self._K if self._surface_init else np.zeros(self._K.shape[-1])
        # I_int(j) = i0 + h sum_{i<j} sig(e_i), accumulated in the order step() uses.
        i_int = np.cumsum(np.vstack((i0, self.h * sig_e)), axis=0)
        self._gl.load(e + self._K * i_int[:-1])
        self._i_int = np.ascontiguousarray(i_int[-1])
        self._k = len(e)

    def step(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        ref: Reference,
        tau_prev: NDArray[np.float64] | None = None,
        qdd_true: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        est = self._front.estimate(q, qd, tau_prev, qdd_true)
        shape = self._i_int.shape
        surface = _surface(
            q, qd, ref.q, ref.qd, self._i_int, self._gains, self._k == 0 and self._surface_init
        )
        j = self._gl.step(surface[_S].reshape(shape))
        dgs = self._gl.backward_difference()
        torque = _torque(surface, j, dgs, ref.qdd, est.mhat, est.zeta_hat, self._i_int,
                         self._gains, self.h)  # fmt: skip
        tau = torque[_TAU].reshape(shape)
        self._front.commanded(tau)
        self._k += 1
        self._last = (surface, torque, j, dgs, est)
        return tau

    @property
    def terms(self) -> FotsmcPidTerms | None:
        """The intermediate quantities of the last step (None before the first)."""
        if self._last is None:
            return None
        surface, torque, j, dgs, est = self._last
        shape = j.shape
        s_rows = [surface[i].reshape(shape) for i in (_E, _ED, _S, _SD)]
        t_rows = [torque[i].reshape(shape) for i in (_SPID, _TAU_NOM, _TAU_EST, _TAU_AUG)]
        return FotsmcPidTerms(*s_rows, j, dgs, *t_rows, est.mhat, est.zeta_hat, est.accel_prev)


# The kernels: one element i of the states (run and joint) at a time, the reference per joint.
# Parameter rows of ``gains`` (FotsmcPid._gains):
(
    _G_K,
    _G_LAM_1,
    _G_KP,
    _G_KI,
    _G_KD,
    _G_ALPHA,
    _G_LAM_K,
    _G_KP_KD,
    _G_KI_KD,
    _G_K1_KD,
    _G_INV_PHI,
) = range(11)
# Rows of the surface kernel's result, and of the torque kernel's.
_E, _ED, _ABS_POW, _SIG_E, _S, _SD = range(6)
_TAU, _SPID, _TAU_NOM, _TAU_EST, _TAU_AUG = range(5)


@jit
def _surface(q, qd, ref_q, ref_qd, i_int, gains, first_surface):  # type: ignore[no-untyped-def]
    """e, e', |e|^(lam-1), sig(e, lam), S and S' of eq. 16 (rows _E.._SD); at the first step
    with ``integral_init = surface`` sets ``i_int`` to -e/K in place, so S(0) = 0."""
    size = i_int.size
    q_f, qd_f = flat(q), flat(qd)
    i_f = i_int.reshape(size)  # written in place
    n = ref_q.size
    out = np.empty((6, size))
    for i in range(size):
        r = i % n
        k = gains[_G_K, i]
        e = q_f[i] - ref_q[r]
        ed = qd_f[i] - ref_qd[r]
        abs_pow = abs(e) ** gains[_G_LAM_1, i]  # |e|^(lam-1)
        sig_e = abs_pow * e  # sig(e, lam) = |e|^(lam-1) e
        if first_surface:
            i_f[i] = -e / k
        out[_E, i] = e
        out[_ED, i] = ed
        out[_ABS_POW, i] = abs_pow
        out[_SIG_E, i] = sig_e
        out[_S, i] = e + k * i_f[i]
        out[_SD, i] = ed + k * sig_e
    return out


@jit
def _torque(surface, j, dgs, ref_qdd, mhat, zeta_hat, i_int, gains, h):  # type: ignore[no-untyped-def]
    """Spid (eq. 22) and the torque of eqs. 26-28 and 31 (rows _TAU.._TAU_AUG) from the surface
    rows, J = I^(1-g) S and DgS; then I_int += h sig(e, lam) in place (left rectangle)."""
    size = i_int.size
    j_f, dgs_f, mhat_f, zeta_f = flat(j), flat(dgs), flat(mhat), flat(zeta_hat)
    i_f = i_int.reshape(size)  # written in place
    n = ref_qdd.size
    out = np.empty((5, size))
    for i in range(size):
        s = surface[_S, i]
        sd = surface[_SD, i]
        alpha = gains[_G_ALPHA, i]
        spid = gains[_G_KP, i] * s + gains[_G_KI, i] * j_f[i] + gains[_G_KD, i] * sd
        tau_nom = alpha * (
            ref_qdd[i % n]
            - gains[_G_LAM_K, i] * surface[_ABS_POW, i] * surface[_ED, i]
            - gains[_G_KP_KD, i] * sd
            - gains[_G_KI_KD, i] * dgs_f[i]
        )
        tau_est = -alpha * mhat_f[i]
        tau_aug = -alpha * (gains[_G_K1_KD, i] * math.tanh(spid * gains[_G_INV_PHI, i]) + zeta_f[i])
        out[_TAU, i] = tau_nom + tau_est + tau_aug
        out[_SPID, i] = spid
        out[_TAU_NOM, i] = tau_nom
        out[_TAU_EST, i] = tau_est
        out[_TAU_AUG, i] = tau_aug
        i_f[i] = i_f[i] + h * surface[_SIG_E, i]
    return out
