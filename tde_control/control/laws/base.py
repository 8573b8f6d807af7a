"""What the control laws share: the step protocol, common parameters, and the TDE front end.

Every law is one class with the same life cycle (STYLE.md point 3; DESIGN.md section 3):

- construct with a complete, validated parameter set and the control period ``h``;
- :meth:`ControlLaw.reset` forgets every state;
- :meth:`ControlLaw.step` is called once per period with the measurement at ``t_k`` and the
  reference evaluated at ``t_k``; the first step after construction or ``reset`` seeds the
  law's states from that measurement.

Batches (the batched engine, :mod:`tde_control.experiments.batch`): constructed with a sequence of
B parameter sets, a law takes states of shape (B, n), gains of shape (B, n) and scalar
parameters of shape (B, 1), with the same element-wise code. A power with a parameter exponent
takes the exponent at the full shape of the states (:func:`state_exponent`): numpy's power
computes ``sqrt`` (or a square) when the exponent is 0.5 (or 2) *and is a single element* (a
Python float, or the (1, 1) array of a batch of one), ``pow`` otherwise, and the two can differ
in the last bit, which would make a run's bits depend on its batch size (docs/batch.md).

The laws are discrete-time with period ``h`` (their fractional memories and the TDE delay are
counted in samples), so ``step`` takes no time argument: DESIGN.md's ``step(t, q, q', ref)``
without ``t``, which only the caller needs, to evaluate the reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from tde_control.control.differentiator import (
    ACCEL_SOURCES,
    AccelerationEstimator,
    law_options,
    make_accel_estimator,
)
from tde_control.control.fractional import FRACTIONAL_MEMORIES
from tde_control.control.lag import (
    Transfer,
    acceleration_transfer,
    ideal_measurement,
    lag_warning,
    reduced_gain_limit,
)
from tde_control.control.parameters import ParamSpec
from tde_control.control.tde import TimeDelayEstimator, tde_stability_bound
from tde_control.control.trajectory import Reference

__all__ = [
    "ACCEL_CUTOFF_SPEC",
    "ACCEL_SOURCE_SPEC",
    "FRACTIONAL_MEMORY_SPEC",
    "POSITIVE",
    "SECOND_TDE_SPEC",
    "ControlLaw",
    "PreviousSample",
    "TdeEstimate",
    "TdeFrontEnd",
    "element_parameters",
    "law_gain_limit",
    "state_exponent",
    "tde_lag_warning",
]

# Parameter declarations shared by several laws (one place, STYLE.md point 5).
POSITIVE = {"low": 0.0, "low_open": True}
ACCEL_SOURCE_SPEC = ParamSpec(
    "accel_source", "choice", "acceleration estimate for the TDE (DESIGN.md 3.2)",
    choices=tuple(ACCEL_SOURCES),
)  # fmt: skip
ACCEL_CUTOFF_SPEC = ParamSpec(
    "accel_cutoff_hz", "float",
    "accel_source filtered: low-pass cutoff of the acceleration estimate (below the Nyquist "
    "rate; docs/sensing.md)", **POSITIVE, unit="Hz",
)  # fmt: skip
SECOND_TDE_SPEC = ParamSpec("second_tde", "bool", "extrapolating TDE zeta_hat of eq. 31")
FRACTIONAL_MEMORY_SPEC = ParamSpec(
    "fractional_memory", "choice",
    "memory of the GL operators: full (O(k) per step, the reference) or bounded "
    "(O(1): exact recent weights + sum of exponentials, docs/fractional_memory.md)",
    choices=tuple(FRACTIONAL_MEMORIES),
)  # fmt: skip


def state_exponent(
    value: float | NDArray[np.float64], shape: tuple[int, ...]
) -> NDArray[np.float64]:
    """An exponent (a float, or (B, 1) per run) as an array of the states' ``shape``, so that
    ``np.power(x, exponent)`` is numpy's ``pow`` for every batch size (module docstring)."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), shape))


def element_parameters(
    shape: tuple[int, ...], *values: float | NDArray[np.float64]
) -> NDArray[np.float64]:
    """The parameters of a compiled law step, one row per value, each entry the parameter of
    one element of the states: shape (len(values), prod(shape)), C-contiguous.

    A value is a float, per joint (n,), or per run (B, 1) or (B, n); it is broadcast to the
    states' ``shape`` ((n,) or (B, n)) and flattened, so the kernel indexes states and
    parameters alike (the kernels of :mod:`~tde_control.control.laws.fotsmc_pid` and
    :mod:`~tde_control.control.laws.fotsmc`)."""
    return np.array([np.broadcast_to(np.asarray(v, dtype=np.float64), shape).ravel()
                     for v in values])  # fmt: skip


class PreviousSample(NamedTuple):
    """The sample before a warm start: velocity q'(k-1) (rad/s) and the torque applied over
    step k-1 (N m). Lets a law that is switched in mid-run estimate Mhat from its first step."""

    qd: NDArray[np.float64]
    tau: NDArray[np.float64]


class ControlLaw(Protocol):
    """The interface shared by every law in :data:`tde_control.control.laws.LAWS`."""

    name: ClassVar[str]
    SPECS: ClassVar[tuple[ParamSpec, ...]]
    params: dict[str, Any]

    def reset(self, previous: PreviousSample | None = None) -> None:
        """Forget all state; the next :meth:`step` is step ``k = 0``.

        Without ``previous`` this is the cold start of DESIGN.md 3.3; with it (a law switched in
        mid-run) the TDE uses the real a(k-1) and tau(k-1) from the first step, so the torque
        does not jump by the whole TDE term.
        """
        ...

    def seed(self, errors: NDArray[np.float64]) -> None:
        """Rebuild the error-driven memories (fractional operators, integrals) from the past
        tracking errors ``errors`` (k, n), right after :meth:`reset`: the next :meth:`step` is
        then step k of a law that has been running since the first sample. Used when a law is
        switched in at runtime, so it starts with its steady-state memory."""
        ...

    def step(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        ref: Reference,
        tau_prev: NDArray[np.float64] | None = None,
        qdd_true: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Torque (N m, shape (n,) for n joints) for the measurement ``(q, qd)`` at ``t_k``.

        ``tau_prev`` is the torque actually applied over the previous period (the plant's
        JointState.effort); when ``None`` the law uses the torque it commanded itself.
        ``qdd_true`` is the plant acceleration, used only by ``accel_source = true``.
        """
        ...


class TdeEstimate(NamedTuple):
    """Output of :meth:`TdeFrontEnd.estimate` for step k."""

    mhat: NDArray[np.float64]  # Mlump(k-1), eq. 29
    zeta_hat: NDArray[np.float64]  # Mlump(k-1) - Mlump(k-2), eq. 31 (zero if second_tde off)
    accel_prev: NDArray[np.float64]  # a(k-1), the acceleration estimate paired with tau(k-1)
    tau_prev: NDArray[np.float64]  # tau(k-1) used by the TDE


def law_gain_limit(
    params: Mapping[str, Any], measurement: tuple[Transfer, Transfer], h: float, n_joints: int
) -> float | None:
    """The largest stable ``alpha / m`` of the TDE that a law's parameters ``params`` select
    (its ``accel_source`` and options, ``second_tde``), through a sensor's ``measurement``
    (:meth:`sim_plant.sensor.SensorSettings.transfer`; exact:
    :func:`~tde_control.control.lag.ideal_measurement`): the lag-free bound (2, 4/3) unless
    the lag lowers it. None for a law without a TDE, the oracle and a nonlinear estimator."""
    name = params.get("accel_source")
    if name is None or name == "true":
        return None
    transfer = make_accel_estimator(name, h, n_joints, **law_options(name, params)).transfer(h)
    if transfer is None:
        return None
    second = bool(params.get("second_tde", False))
    limit = reduced_gain_limit(acceleration_transfer(measurement, transfer), second)
    return tde_stability_bound(1.0, second) if limit is None else limit


def tde_lag_warning(params: Mapping[str, Any], h: float, n_joints: int) -> str | None:
    """:func:`~tde_control.control.lag.lag_warning` for the estimator and TDE that a law's
    parameters ``params`` select (None for a law without a TDE): what a node warns at start."""
    limit = law_gain_limit(params, ideal_measurement(h), h, n_joints)
    return lag_warning(limit, bool(params.get("second_tde", False)))


class TdeFrontEnd:
    """Acceleration estimate + TDE, with the bookkeeping of the previous torque.

    Implements the cold start of DESIGN.md 3.3: ``q'(-h) = q'(0)`` and ``tau(-h) = 0``, so
    ``Mlump(-1) = 0`` and ``Mhat(0) = 0``; ``zeta_hat`` is zero until two real past steps exist.
    A warm start (:class:`PreviousSample`) replaces q'(-h) and tau(-h) by measured values.

    The acceleration estimate is the one registered as ``accel_source``
    (:data:`~tde_control.control.differentiator.ACCEL_SOURCES`), unless ``accel_estimator``
    supplies another object of the
    :class:`~tde_control.control.differentiator.AccelerationEstimator` protocol (other SOED
    gains, a delayed or filtered estimate, an oracle): the extension point for estimators the
    registry does not name. The front end resets it at the first step.
    """

    def __init__(
        self,
        accel_source: str,
        alpha: NDArray[np.float64],
        second_tde: bool,
        h: float,
        accel_estimator: AccelerationEstimator | None = None,
        law_params: Mapping[str, Any] | None = None,
    ) -> None:
        n = np.shape(alpha)[-1]  # joints
        options = law_options(accel_source, law_params or {})
        self.accel = (
            make_accel_estimator(accel_source, h, n, **options)
            if accel_estimator is None
            else accel_estimator
        )
        self.tde = TimeDelayEstimator(alpha, second_tde=second_tde, n_joints=n)
        self._shape = self.tde.alpha.shape  # (n,), or (B, n) for a batch of runs
        self.reset()

    def reset(self, previous: PreviousSample | None = None) -> None:
        self.tde.reset()
        self._started = False
        self._previous = previous
        self._tau_last = np.zeros(self._shape)

    def estimate(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        tau_prev: NDArray[np.float64] | None,
        qdd_true: NDArray[np.float64] | None,
    ) -> TdeEstimate:
        """Mhat and zeta_hat for the measurement at ``t_k`` (eqs. 29 and 31)."""
        if not self._started:
            self._started = True
            if self._previous is None:
                self.accel.reset(q, qd)  # q'(-h) = q'(0)
                tau_used = np.zeros(self._shape)  # tau(-h) = 0: cold start
            else:
                self.accel.reset(q, np.asarray(self._previous.qd, float))
                tau_used = np.asarray(self._previous.tau, float)
        else:
            tau_used = self._tau_last if tau_prev is None else tau_prev
        accel_prev = self.accel.update(q, qd, qdd_true)
        mhat, zeta_hat = self.tde.update(accel_prev, tau_used)
        return TdeEstimate(mhat, zeta_hat, accel_prev, tau_used)

    def commanded(self, tau: NDArray[np.float64]) -> None:
        """Remember the torque commanded at this step (used when tau_prev is not known)."""
        self._tau_last = tau
