"""Acceleration estimators that feed the time delay estimation (DESIGN.md section 3.2).

The TDE of paper eq. 29 needs the joint acceleration, which a real robot does not measure. Every
estimator here is called once per control step ``k`` (``t_k = k h``) with the measurement
``(q_k, q'_k)`` and returns ``a(k-1)``, the acceleration over the previous step that pairs with
the torque ``tau(k-1)`` applied over that step (DESIGN.md section 3.3).

Estimators, selected by name through :data:`ACCEL_SOURCES` / :func:`make_accel_estimator`:

``"backdiff"`` (:class:`BackwardDifference`, the project default)
    ``a(k-1) = (q'_k - q'_{k-1}) / h``, the classic TDC choice. It is *exactly* the mean of
    ``q''`` over ``[t_{k-1}, t_k]``, i.e. exactly what a torque held constant over that step
    produced, so it adds no delay to the TDE.
``"soed"`` (:class:`Soed`)
    Levant's second-order exact differentiator of paper eq. 33, corrected as in DESIGN.md 3.2,
    integrated by explicit Euler at ``h``; optionally the first-order Levant differentiator run
    on ``q'`` (``signal="velocity"``). DESIGN.md 3.7 reports that with the paper's gains it
    destabilises the TDE loop; it is kept for reproduction and for measuring variants.
``"filtered"`` (:class:`FilteredBackwardDifference`, issue 32)
    The backward difference through a first-order low-pass of ``accel_cutoff_hz``: quieter
    under quantised encoders, at the price of lag (``tde robot check`` computes the stable
    TDE gain with it, :mod:`tde_control.control.lag`).
``"true"`` (:class:`PlantAcceleration`)
    The plant acceleration handed over by the in-process simulator: an oracle for simulation
    and debugging only, never available on a real robot.

All arrays are joint vectors of shape ``(n_joints,)`` in SI units (rad, rad/s, rad/s^2), or
batches of them, shape ``(B, n_joints)``, for B loops advanced together (the batched engine of
:mod:`tde_control.experiments.batch`): the shape given to ``reset`` is the shape of every later
call, and the arithmetic is element-wise, so each run's result does not depend on the others.
The ``update`` methods do not validate their inputs (they run at 1 kHz inside a 40 us budget);
``reset`` and the constructors do.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.control.lag import Transfer, lowpass, lowpass_gain, multiply
from tde_control.errors import ConfigError

__all__ = [
    "ACCEL_SOURCES",
    "AccelerationEstimator",
    "BackwardDifference",
    "FilteredBackwardDifference",
    "PlantAcceleration",
    "Soed",
    "law_options",
    "make_accel_estimator",
]

_SOED_SIGNALS: tuple[str, ...] = ("position", "velocity")


@runtime_checkable
class AccelerationEstimator(Protocol):
    """Common interface of the acceleration estimators (selected by ``name``)."""

    name: str

    def reset(self, q0: NDArray[np.float64], qd0: NDArray[np.float64]) -> None:
        """Restart from the measured state ``(q_0, q'_0)``, each of shape ``(n_joints,)``."""
        ...

    def update(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        true_accel: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Process the measurement at ``t_k`` and return ``a(k-1)``.

        Called once per control step ``k`` (first call: ``k = 0``, right after :meth:`reset`
        with the same state). Returns ``a(k-1)``: the acceleration estimate that pairs with
        ``tau(k-1)`` in the TDE, shape ``(n_joints,)``, a new array owned by the caller.
        ``true_accel`` is the plant acceleration, used only by the ``"true"`` oracle.
        """
        ...

    def transfer(self, h: float) -> tuple[Transfer | None, Transfer | None] | None:
        """The estimate as transfers of the second difference of the positions and of the
        first difference of the velocity it reads (:mod:`tde_control.control.lag`; None for a
        signal it does not read), or None when it is not linear (SOED) or reads no
        measurement (the oracle): the lag-aware TDE bound then is not computed."""
        ...


# --------------------------------------------------------------------------------------------
# Validation helpers (construction and reset only, never inside update)


def _positive(name: str, value: Any) -> float:
    """Return ``value`` as a float after checking it is finite and > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name!r} = {value!r} is invalid: must be a finite number > 0") from err
    if isinstance(value, bool) or not math.isfinite(number) or number <= 0.0:
        raise ConfigError(f"{name!r} = {value!r} is invalid: must be a finite number > 0")
    return number


def _joint_count(value: Any) -> int:
    """Return ``value`` as an int after checking it is an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ConfigError(f"'n_joints' = {value!r} is invalid: must be an integer >= 1")
    return int(value)


def _joint_vector(name: str, value: ArrayLike, n_joints: int) -> NDArray[np.float64]:
    """``value`` as a finite float array of shape ``(n_joints,)``, or ``(B, n_joints)`` for B
    runs advanced together (the batched engine); a new array."""
    message = (
        f"{name!r} = {value!r} is invalid: must be a finite vector of shape ({n_joints},) "
        f"or a batch of them, shape (B, {n_joints})"
    )
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ConfigError(message) from err
    if array.ndim not in (1, 2) or array.shape[-1] != n_joints or not np.all(np.isfinite(array)):
        raise ConfigError(message)
    return array


# --------------------------------------------------------------------------------------------
# Estimators


class BackwardDifference:
    """Backward difference of the measured velocity, ``a(k-1) = (q'_k - q'_{k-1}) / h``.

    Because ``q'_k - q'_{k-1}`` is the integral of ``q''`` over ``[t_{k-1}, t_k]``, the result
    is exactly the mean acceleration over step ``k-1``: the quantity a torque held constant over
    that step produced (zero-order hold), hence the natural partner of ``tau(k-1)`` in eq. 29.
    Its error with respect to the instantaneous ``q''(t_{k-1/2})`` is ``O(h^2)``, with respect to
    ``q''(t_k)`` it is ``O(h)``. Measurement noise of standard deviation ``sigma`` on ``q'``
    becomes noise of standard deviation ``sqrt(2) sigma / h`` on the estimate.

    Cold start (DESIGN.md 3.3): ``q'_{-1} = q'_0``, so the first call returns zeros.

    Parameters
    ----------
    h : float
        Control period in s (> 0).
    n_joints : int, optional
        Number of joints (default 3).

    Examples
    --------
    >>> import numpy as np
    >>> est = BackwardDifference(h=0.001, n_joints=1)
    >>> est.reset(np.zeros(1), np.zeros(1))
    >>> est.update(np.zeros(1), np.zeros(1))
    array([0.])
    >>> est.update(np.zeros(1), np.array([0.002]))
    array([2.])
    """

    name: str = "backdiff"

    def __init__(self, h: float, n_joints: int = 3) -> None:
        self.h = _positive("h", h)
        self.n_joints = _joint_count(n_joints)
        self._inv_h = 1.0 / self.h
        self._qd_prev = np.zeros(self.n_joints)

    def reset(self, q0: NDArray[np.float64], qd0: NDArray[np.float64]) -> None:
        """Restart with ``q'_{-1} = q'_0`` (``q0`` is checked and otherwise unused)."""
        _joint_vector("q0", q0, self.n_joints)
        self._qd_prev = _joint_vector("qd0", qd0, self.n_joints)

    def update(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        true_accel: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Return ``(q'_k - q'_{k-1}) / h``, shape ``(n_joints,)``; ``q``, ``true_accel`` unused."""
        accel = qd - self._qd_prev
        accel *= self._inv_h
        self._qd_prev[:] = qd
        return accel

    def transfer(self, h: float) -> tuple[Transfer | None, Transfer | None]:
        """``a_hat = dv / h``: the velocity's first difference, nothing of the positions."""
        return None, (np.array([1.0 / h]), np.ones(1))


class FilteredBackwardDifference:
    """The backward difference through a first-order low-pass of cutoff ``f_c``::

        d_k = (q'_k - q'_k-1) / h ;  a_k = a_k-1 + g (d_k - a_k-1),  g = 1 - exp(-2 pi f_c h)

    from ``a_-1 = 0`` (the first call returns zeros, as the backward difference's). A constant
    ``d`` is reached as ``d (1 - (1 - g)^(k+1))``; the lag at low frequency is ``(1 - g) / g``
    samples (30 Hz at 1 kHz: 4.8). Noise of standard deviation ``s`` on ``d`` leaves
    ``s sqrt(g / (2 - g))``. ``cutoff_hz`` may be one value, or (B, 1) per run of a batch; it
    must lie below the Nyquist rate ``1 / (2 h)``.

    Parameters
    ----------
    h : float
        Control period in s (> 0).
    n_joints : int, optional
        Number of joints (default 3).
    cutoff_hz : float or array, optional
        The low-pass cutoff in Hz (law parameter ``accel_cutoff_hz``), default 100.
    """

    name: str = "filtered"
    LAW_OPTIONS: ClassVar[Mapping[str, str]] = MappingProxyType({"accel_cutoff_hz": "cutoff_hz"})
    """The law parameters this estimator reads, and the constructor option of each."""

    def __init__(self, h: float, n_joints: int = 3, cutoff_hz: float | ArrayLike = 100.0) -> None:
        self.h = _positive("h", h)
        self.n_joints = _joint_count(n_joints)
        fc = np.asarray(cutoff_hz, dtype=float)
        nyquist = 0.5 / self.h
        if not np.all(np.isfinite(fc) & (fc > 0.0) & (fc < nyquist)):
            raise ConfigError(
                f"'accel_cutoff_hz' = {cutoff_hz!r} is invalid: must be in (0, {nyquist:g}) Hz, "
                f"below the Nyquist rate of the {self.h:g} s period"
            )
        self.cutoff_hz = fc
        self._gain = lowpass_gain(fc, self.h)
        self._diff = BackwardDifference(h, n_joints)
        self._accel = np.zeros(self.n_joints)

    def reset(self, q0: NDArray[np.float64], qd0: NDArray[np.float64]) -> None:
        """Restart with ``q'_-1 = q'_0`` and ``a_-1 = 0``."""
        self._diff.reset(q0, qd0)
        self._accel = np.zeros(np.shape(qd0))

    def update(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        true_accel: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The filtered backward difference at ``t_k``, a new array."""
        d = self._diff.update(q, qd)
        self._accel = self._accel + self._gain * (d - self._accel)
        return self._accel.copy()

    def transfer(self, h: float) -> tuple[Transfer | None, Transfer | None]:
        """``a_hat = g / (1 - (1 - g) x) dv / h`` (one cutoff: the first run's)."""
        return None, multiply((np.array([1.0 / h]), np.ones(1)),
                              lowpass(float(np.ravel(self._gain)[0])))  # fmt: skip


class Soed:
    """Levant's exact differentiator of paper eq. 33 (corrected, DESIGN.md 3.2), Euler at ``h``.

    ``signal="position"`` (the paper's SOED, second order, input ``q``)::

        v1  = -d1 |y1 - q|^(2/3) sgn(y1 - q) + y2 ;   y1' = v1
        v2  = -d2 |y2 - v1|^(1/2) sgn(y2 - v1) + y3 ;  y2' = v2
        y3' = -d3 sgn(y3 - v2)

    The paper prints the last line as ``y3' = -d3 sgn(y3 - q'')``, which would need the unknown
    ``q''``; DESIGN.md 3.2 corrects it to Levant's recursive form above. Since
    ``y3 - v2 = d2 |y2 - v1|^(1/2) sgn(y2 - v1)``, ``sgn(y3 - v2) = sgn(y2 - v1)`` exactly; the
    code uses the latter, which cannot lose the sign to cancellation. The state starts at
    ``(y1, y2, y3) = (q_0, q'_0, 0)``.

    ``signal="velocity"`` (first-order Levant differentiator, input ``q'``)::

        v   = -d1 |z1 - q'|^(1/2) sgn(z1 - q') + z2 ;  z1' = v
        z2' = -d2 sgn(z2 - v)        (= -d2 sgn(z1 - q'))

    with ``(z1, z2) = (q'_0, 0)`` at reset; ``d3`` is unused. One differentiation order less
    than the paper's variant: the velocity is measured on a robot, so there is no reason to
    reconstruct it from ``q``.

    Which value is returned: the acceleration state (``y3``, resp. ``z2``) *after* the Euler
    update that consumed the measurement at ``t_k``. The reason is causality in the TDE loop:
    the post-update value depends on ``q_k`` (resp. ``q'_k``), which already carries the plant's
    response to ``tau(k-1)``, as the backward difference does. The pre-update state is a
    function of the samples up to ``t_{k-1}`` only, i.e. of the torques up to ``tau(k-2)``:
    pairing it with ``tau(k-1)`` adds one sample of delay to the TDE loop, and DESIGN.md 3.7
    reports (``test/test_tde.py`` verifies it on a 1-DOF plant) that one extra sample of
    acceleration delay destabilises the extrapolating TDE at every ``alpha``. Accuracy alone
    barely decides (measured, not asserted): on the cosines of ``test/test_differentiator.py``
    with Levant-scaled gains (``L = 100``) both values have the same rms error within
    0.015 rad/s^2, dominated by the Euler chattering band; the post-update value has the smaller
    maximum error on every joint.

    Gain scaling (Levant 2003, recursive form): with ``L`` a bound on ``|q'''|``, position input
    ``d1 = 2 L^(1/3)``, ``d2 = 1.5 L^(1/2)``, ``d3 = 1.1 L``; velocity input ``d1 = 1.5 L^(1/2)``,
    ``d2 = 1.1 L``. The acceleration state moves by exactly ``0`` or ``+-h d_last`` per step
    (``d_last`` is ``d3``, resp. ``d2``), so it slews at most ``d_last`` rad/s^3, and the explicit
    Euler scheme chatters in a band of a few ``h d_last`` (measured: maximum error 1.7-2.9
    ``h L`` after the transient). Noise of size ``eps`` on the input adds an error of order
    ``L^(2/3) eps^(1/3)`` (position) or ``L^(1/2) eps^(1/2)`` (velocity).

    The paper's gains ``(20, 5, 5)`` are not so scaled (``d1 = 20`` belongs to ``L ~ 1000``,
    ``d3 = 5`` to ``L ~ 4.5``). Measured at ``h = 1 ms`` on ``q = 0.2 sin(0.7 t)``, whose
    ``|q'''| <= 0.07`` is far below ``d3``, the estimate does not track: its rms error is close to
    the rms of ``q''`` itself (ratio 0.89), whereas ``(3.3, 3.2, 5)`` (Levant-scaled for
    ``d3 = 5``) tracks with an rms error of 8 % of it (position input). This, and the slew limit
    of ``d3 = 5 rad/s^3`` against a start-up that needs hundreds of rad/s^2 within milliseconds,
    is consistent with DESIGN.md 3.7's finding that ``soed`` with the paper's gains destabilises
    the TDE loop.

    Parameters
    ----------
    h : float
        Control period in s (> 0).
    n_joints : int, optional
        Number of joints (default 3).
    d1, d2, d3 : float, optional
        Differentiator gains (> 0), paper values ``20, 5, 5``.
    signal : {"position", "velocity"}, optional
        Input of the differentiator: ``q`` (paper eq. 33, default) or ``q'``.
    """

    name: str = "soed"

    def __init__(
        self,
        h: float,
        n_joints: int = 3,
        d1: float = 20.0,
        d2: float = 5.0,
        d3: float = 5.0,
        signal: str = "position",
    ) -> None:
        self.h = _positive("h", h)
        self.n_joints = _joint_count(n_joints)
        self.d1 = _positive("d1", d1)
        self.d2 = _positive("d2", d2)
        self.d3 = _positive("d3", d3)
        if signal not in _SOED_SIGNALS:
            raise ConfigError(
                f"'signal' = {signal!r} is invalid: must be one of {', '.join(_SOED_SIGNALS)}"
            )
        self.signal = signal
        self._y1 = np.zeros(self.n_joints)
        self._y2 = np.zeros(self.n_joints)
        self._y3 = np.zeros(self.n_joints)

    def reset(self, q0: NDArray[np.float64], qd0: NDArray[np.float64]) -> None:
        """Restart from ``(y1, y2, y3) = (q_0, q'_0, 0)`` (velocity: ``(z1, z2) = (q'_0, 0)``)."""
        q_start = _joint_vector("q0", q0, self.n_joints)
        qd_start = _joint_vector("qd0", qd0, self.n_joints)
        self._y1 = q_start if self.signal == "position" else np.zeros_like(q_start)
        self._y2 = qd_start
        self._y3 = np.zeros_like(qd_start)

    def update(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        true_accel: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """One Euler step with the sample at ``t_k``; return the updated acceleration state.

        Element-wise numpy (any batch shape); ``sgn(e)`` is ``numpy.sign``, so the last state
        moves by exactly ``0`` or ``+-h d_last``."""
        h = self.h
        if self.signal == "position":
            e1 = self._y1 - q
            v1 = self._y2 - self.d1 * np.copysign(np.abs(e1) ** (2.0 / 3.0), e1)
            e2 = self._y2 - v1
            v2 = self._y3 - self.d2 * np.copysign(np.sqrt(np.abs(e2)), e2)
            self._y1 = self._y1 + h * v1
            self._y2 = self._y2 + h * v2
            self._y3 = self._y3 - h * self.d3 * np.sign(e2)
        else:
            e1 = self._y2 - qd
            v1 = self._y3 - self.d1 * np.copysign(np.sqrt(np.abs(e1)), e1)
            self._y2 = self._y2 + h * v1
            self._y3 = self._y3 - h * self.d2 * np.sign(e1)
        return self._y3.copy()

    def transfer(self, h: float) -> None:
        """None: a sliding-mode differentiator is not linear (no lag-aware bound)."""
        return None


class PlantAcceleration:
    """Oracle: return the plant acceleration ``true_accel`` handed over by the simulator.

    For simulation and debugging only; a real robot never provides it. What ``true_accel`` means
    (instantaneous or mean over step ``k-1``) is the caller's convention.

    Parameters
    ----------
    n_joints : int, optional
        Number of joints (default 3).
    """

    name: str = "true"

    def __init__(self, n_joints: int = 3) -> None:
        self.n_joints = _joint_count(n_joints)

    def reset(self, q0: NDArray[np.float64], qd0: NDArray[np.float64]) -> None:
        """Check the shapes of the initial state; the oracle has no state."""
        _joint_vector("q0", q0, self.n_joints)
        _joint_vector("qd0", qd0, self.n_joints)

    def update(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        true_accel: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Return a copy of ``true_accel``.

        Raises
        ------
        ConfigError
            If ``true_accel`` is None (no simulator provides it).
        """
        if true_accel is None:
            raise ConfigError(
                "accel_source 'true' needs the plant acceleration, which only the in-process "
                "simulator provides; use 'backdiff' or 'soed'"
            )
        return np.array(true_accel, dtype=np.float64)

    def transfer(self, h: float) -> None:
        """None: the oracle reads no measurement."""
        return None


ACCEL_SOURCES: Mapping[str, type[AccelerationEstimator]] = MappingProxyType(
    {
        "soed": Soed,
        "backdiff": BackwardDifference,
        "filtered": FilteredBackwardDifference,
        "true": PlantAcceleration,
    }
)
"""Read-only registry of the acceleration estimators by ``accel_source`` name."""


def make_accel_estimator(
    name: str, h: float, n_joints: int = 3, **options: Any
) -> AccelerationEstimator:
    """Build the acceleration estimator registered as ``name``.

    Parameters
    ----------
    name : str
        One of ``ACCEL_SOURCES``: ``"soed"``, ``"backdiff"``, ``"true"``.
    h : float
        Control period in s (> 0; checked for every name, unused by ``"true"``).
    n_joints : int, optional
        Number of joints (default 3).
    **options
        Keyword arguments of the estimator's class beyond ``h`` and ``n_joints``
        (``"soed"``: ``d1``, ``d2``, ``d3``, ``signal``; ``"filtered"``: ``cutoff_hz``).

    Returns
    -------
    AccelerationEstimator
        A new estimator; call ``reset`` before the first ``update``.

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the valid ones), an option the estimator does
        not take, or an invalid parameter value.

    Examples
    --------
    >>> make_accel_estimator("soed", 0.001, d3=50.0).name
    'soed'
    """
    try:
        cls = ACCEL_SOURCES[name]
    except (KeyError, TypeError) as err:
        raise ConfigError(
            f"'accel_source' = {name!r} is invalid: must be one of {', '.join(ACCEL_SOURCES)}"
        ) from err
    h = _positive("h", h)
    parameters = inspect.signature(cls).parameters
    allowed = [p for p in parameters if p not in ("h", "n_joints")]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ConfigError(
            f"accel_source {name!r} has no option {', '.join(map(repr, unknown))}: "
            f"valid options are {', '.join(allowed) if allowed else 'none'}"
        )
    kwargs: dict[str, Any] = {"n_joints": n_joints, **options}
    if "h" in parameters:
        kwargs["h"] = h
    return cls(**kwargs)


def law_options(name: str, law_params: Mapping[str, Any]) -> dict[str, Any]:
    """The constructor options of estimator ``name`` taken from a law's parameters (its
    ``LAW_OPTIONS``: ``accel_cutoff_hz`` -> ``cutoff_hz`` for ``filtered``; none for others)."""
    cls = ACCEL_SOURCES.get(name)
    mapping = getattr(cls, "LAW_OPTIONS", {})
    return {option: law_params[param] for param, option in mapping.items() if param in law_params}
