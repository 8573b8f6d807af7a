"""What both Grünwald-Letnikov memories share: the weights, argument checks and the read-only
operator interface (:class:`OperatorState`). Package-internal helpers; the public API is
:mod:`tde_control.control.fractional`."""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.errors import ConfigError

__all__ = [
    "OperatorState",
    "checked_history",
    "checked_sample",
    "finite_real",
    "gl_weights",
    "h_power",
    "integer_at_least",
]


def finite_real(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise ConfigError unless it is a finite real number."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise ConfigError(f"{name} must be a finite real number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise ConfigError(f"{name} must be a finite real number, got {value!r}")
    return result


def integer_at_least(name: str, value: object, minimum: int) -> int:
    """Return ``value`` as an int, or raise ConfigError unless it is an integer >= ``minimum``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Integral) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def checked_sample(x: ArrayLike, shape: tuple[int]) -> NDArray[np.float64]:
    """``x`` as a float64 array of ``shape`` with finite entries, or ValueError."""
    try:
        sample = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"sample must be numeric with shape {shape}: {err}") from err
    if sample.shape != shape:
        raise ValueError(f"sample must have shape {shape}, got shape {sample.shape}")
    if not all(map(math.isfinite, sample.tolist())):
        raise ValueError(f"sample must be finite, got {sample.tolist()}")
    return sample


def checked_history(samples: ArrayLike, n_channels: int) -> NDArray[np.float64]:
    """``samples`` as a finite float64 array of shape ``(k, n_channels)``, or ValueError."""
    data = np.asarray(samples, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != n_channels:
        raise ValueError(f"samples must have shape (k, {n_channels}), got {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("samples must be finite")
    return data


def h_power(h: float, order: float) -> float:
    """``h ** -order``, or ConfigError if it is not a finite non-zero float."""
    try:
        scale = h ** (-order)
    except OverflowError:
        scale = math.inf
    if not math.isfinite(scale) or scale == 0.0:
        raise ConfigError(f"h ** -order is not representable for h={h!r}, order={order!r}")
    return scale


def gl_weights(order: float, n: int) -> NDArray[np.float64]:
    """Grünwald-Letnikov weights ``w_0 .. w_{n-1}`` of a given order.

    ``w_0 = 1`` and ``w_j = w_{j-1} (1 - (order + 1) / j)``, i.e. ``w_j = (-1)^j binom(order, j)``
    (DESIGN.md 3.1). For a non-negative integer ``order`` all weights beyond ``w_order`` are zero
    (``order = 1`` gives the backward difference ``1, -1``); ``order = -1`` gives all ones.

    Parameters
    ----------
    order : float
        Differintegration order ``r`` (dimensionless, finite; ``r < 0`` is an integral).
    n : int
        Number of weights, ``n >= 0``.

    Returns
    -------
    numpy.ndarray of float64, shape (n,)
        The weights ``w_0 .. w_{n-1}`` (dimensionless; the GL sum multiplies them by ``h^-r``).

    Raises
    ------
    ConfigError
        If ``order`` is not a finite real number or ``n`` is not an integer ``>= 0``.

    Examples
    --------
    >>> gl_weights(-0.5, 4)
    array([1.    , 0.5   , 0.375 , 0.3125])
    """
    r = finite_real("order", order)
    count = integer_at_least("n", n, 0)
    weights = np.empty(count, dtype=np.float64)
    if count == 0:
        return weights
    weights[0] = 1.0
    # cumprod multiplies left to right, i.e. exactly the recursion w_j = w_{j-1} * factor_j.
    np.cumprod(1.0 - (r + 1.0) / np.arange(1.0, count), out=weights[1:])
    return weights


class OperatorState:
    """The read-only interface both Grünwald-Letnikov evaluations share (slots in subclasses)."""

    __slots__ = ()
    _order: float | NDArray[np.float64]
    _batch: int | None
    _shape: tuple[int, ...]
    _h: float
    _n_channels: int
    _caputo: bool
    _k: int
    _value: NDArray[np.float64]
    _previous: NDArray[np.float64]
    _f0: NDArray[np.float64]

    def _set_operator(self, order: object, h: object, n_channels: object, caputo: object) -> None:
        """Check and set the arguments both evaluations take (ConfigError names the bad one).

        ``order`` is a number (one operator), or an array of B orders, shape (B,) or (B, 1): B
        operators advanced together (the batched engine), whose samples and results have
        shape (B, n_channels) and whose arithmetic is per run, independent of the others.
        """
        if isinstance(order, np.ndarray) and order.ndim > 0:
            orders = np.array(order, dtype=np.float64).reshape(len(order), -1)
            if orders.shape[1] != 1 or len(orders) == 0 or not np.all(np.isfinite(orders)):
                raise ConfigError(
                    f"order must be a finite real number or B of them, shape (B,) or (B, 1), "
                    f"got {order!r}"
                )
            self._order = orders[:, 0]
            self._batch = len(orders)
        else:
            self._order = finite_real("order", order)
            self._batch = None
        self._h = finite_real("h", h)
        if self._h <= 0.0:
            raise ConfigError(f"h must be a finite real number > 0 (seconds), got {h!r}")
        self._n_channels = integer_at_least("n_channels", n_channels, 1)
        if not isinstance(caputo, bool | np.bool_):
            raise ConfigError(f"caputo must be a bool, got {caputo!r}")
        self._caputo = bool(caputo)
        c = self._n_channels
        self._shape = (c,) if self._batch is None else (self._batch, c)

    def _check_sample(self, x: ArrayLike) -> NDArray[np.float64]:
        """A step's sample as an array of the operator's shape. One operator also checks that
        it is finite (ValueError); a batch does not: a run that diverged may carry NaN, which
        stays in its own rows, and the batched engine flags and freezes it."""
        if self._batch is None:
            return checked_sample(x, self._shape)
        sample = np.asarray(x, dtype=np.float64)
        if sample.shape != self._shape:
            raise ValueError(f"sample must have shape {self._shape}, got shape {sample.shape}")
        return sample

    def _single(self, what: str) -> None:
        """ConfigError unless this is one operator (``what`` needs a single run)."""
        if self._batch is not None:
            raise ConfigError(f"{what} is defined for one operator, not a batch of {self._batch}")

    def _clear_samples(self) -> None:
        """No sample yet: ``k = 0``, zero value, previous value and captured ``f(0)``."""
        self._k = 0
        self._value = np.zeros(self._shape, dtype=np.float64)
        self._previous = np.zeros(self._shape, dtype=np.float64)
        self._f0 = np.zeros(self._shape, dtype=np.float64)

    @property
    def order(self) -> float | NDArray[np.float64]:
        """Order ``r`` of the operator (dimensionless; negative for an integral); shape (B,)
        for a batch."""
        return self._order.copy() if self._batch is not None else self._order

    @property
    def batch_size(self) -> int | None:
        """Number B of operators advanced together, or None for one operator."""
        return self._batch

    @property
    def h(self) -> float:
        """Sampling period in s."""
        return self._h

    @property
    def n_channels(self) -> int:
        """Number of channels of every sample."""
        return self._n_channels

    @property
    def caputo(self) -> bool:
        """True if the operator is applied to ``f - f(0)`` (Caputo variant)."""
        return self._caputo

    @property
    def n_samples(self) -> int:
        """Number of samples pushed since construction or the last :meth:`reset`."""
        return self._k

    @property
    def value(self) -> NDArray[np.float64]:
        """Last result ``J_k``, shape ``(n_channels,)`` (a batch: ``(B, n_channels)``), in
        ``U s^-r``; zeros before any step."""
        return self._value.copy()

    def backward_difference(self) -> NDArray[np.float64]:
        """Return ``(J_k - J_{k-1}) / h``, the GL sum of order ``order + 1`` at ``t_k``.

        ``J_{-1} = 0``, so after the first step this is ``J_0 / h``; before any step it is zero.

        Returns
        -------
        numpy.ndarray of float64, shape (n_channels,)
            Approximation of ``D^{r+1} f(t_k)`` per channel, in ``U s^-(r+1)``.
        """
        return (self._value - self._previous) / self._h
