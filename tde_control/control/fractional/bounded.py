"""Grünwald-Letnikov differintegral with bounded memory: exact recent weights and a sum of
exponentials for the tail, O(1) per step (docs/fractional_memory.md)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.control.fractional.weights import (
    OperatorState,
    checked_history,
    finite_real,
    gl_weights,
    h_power,
    integer_at_least,
)
from tde_control.errors import ConfigError

__all__ = ["BoundedGrunwaldLetnikov", "ExponentialSum", "gl_tail_exponentials"]

_DEFAULT_WINDOW = 256
_DEFAULT_BLOCK = 64
_DEFAULT_TOLERANCE = 1e-10
_DEFAULT_HORIZON = 2**31  # samples: 24.8 days at 1 kHz
_MIN_WINDOW = 32  # the asymptotic series of _log_abs_gl_weight needs j >= 32
_RATE_CUT = 40.0  # an exponential with rate * window > 40 weighs < e^-40 w_window: dropped
_FOLD_RUNS = 1024  # runs of a batch folded per matrix product (bounds the temporary)
_BERNOULLI = (1.0, -0.5, 1 / 6, 0.0, -1 / 30, 0.0, 1 / 42, 0.0, -1 / 30, 0.0, 5 / 66, 0.0)


def _bernoulli_polynomial(n: int, x: float) -> float:
    """Bernoulli polynomial ``B_n(x) = sum_k binom(n, k) B_k x^(n-k)`` (``n <= 11``)."""
    return sum(math.comb(n, k) * _BERNOULLI[k] * x ** (n - k) for k in range(n + 1))


def _log_abs_gl_weight(order: float, j: NDArray[np.float64]) -> NDArray[np.float64]:
    """``ln |w_j|`` of order ``order`` for ``j >= 32``, accurate to ~1e-15 even for huge ``j``.

    ``w_j = Gamma(j - r) / (Gamma(-r) Gamma(j + 1))``; the log-Gamma difference comes from the
    asymptotic series ``ln Gamma(z+a) - ln Gamma(z+b) = (a-b) ln z + sum_n (-1)^(n+1)
    (B_(n+1)(a) - B_(n+1)(b)) / (n (n+1) z^n)`` (DLMF 5.11.8) with ``z = j``, ``a = -r``,
    ``b = 1``, ten terms (the first neglected one is below 1e-17 for ``j >= 32``). It serves as
    the exact reference of the fit: the cumulative product of :func:`gl_weights` loses
    ``~j`` ulps, and ``math.lgamma`` differences lose ``~j ln j`` ulps.
    """
    a, b = -order, 1.0
    z = np.asarray(j, dtype=np.float64)
    result = (a - b) * np.log(z)
    for n in range(1, 11):
        coefficient = (_bernoulli_polynomial(n + 1, a) - _bernoulli_polynomial(n + 1, b)) / (
            n * (n + 1)
        )
        result = result + (-1) ** (n + 1) * coefficient / z**n
    return result - math.lgamma(-order)


def _gl_weight_sign(order: float) -> float:
    """Sign of ``w_j`` for ``j > order`` (the sign of ``Gamma(-order)``)."""
    return math.copysign(1.0, math.gamma(-order))


@dataclass(frozen=True, eq=False)
class ExponentialSum:
    """A sum of exponentials for the tail of the Grünwald-Letnikov weights.

    ``w_j ~ sum_m coefficients[m] exp(-rates[m] j)`` for ``window <= j <= horizon`` (``j`` in
    samples), built by :func:`gl_tail_exponentials`.

    Attributes
    ----------
    order : float
        Order ``r`` of the weights.
    window : int
        First index ``j`` the sum stands for (the operator keeps ``w_0 .. w_{window-1}``).
    horizon : int
        Last index ``j`` (samples) at which the error bound was verified.
    rates : numpy.ndarray of float64, shape (M,)
        Decay rates per sample, ascending; ``rates[0] = 0`` carries all slower exponentials.
    coefficients : numpy.ndarray of float64, shape (M,)
        The matching coefficients (dimensionless, the sign of ``w_j``).
    step : float
        Step of the trapezoidal rule in ``ln(rate)``.
    weight_error : float
        Max of ``|w~_j / w_j - 1|`` over the check grid (all ``j`` in
        ``[window, window + 256)`` and 1500 log-spaced ``j`` up to ``horizon``), ``w_j`` exact.
    difference_error : float
        The same for the differences ``w_j - w_{j-1}`` (``j > window``), i.e. for the weights of
        order ``r + 1`` that the backward difference of the operator applies.
    """

    order: float
    window: int
    horizon: int
    rates: NDArray[np.float64]
    coefficients: NDArray[np.float64]
    step: float
    weight_error: float
    difference_error: float

    def weights(self, j: ArrayLike) -> NDArray[np.float64]:
        """The approximate weights ``w~_j`` at indices ``j`` (any shape, ``j >= window``)."""
        index = np.asarray(j, dtype=np.float64)
        return np.exp(-np.multiply.outer(index, self.rates)) @ self.coefficients


def gl_tail_exponentials(
    order: float,
    window: int = _DEFAULT_WINDOW,
    tolerance: float = _DEFAULT_TOLERANCE,
    horizon: int = _DEFAULT_HORIZON,
) -> ExponentialSum:
    """Sum of exponentials for the GL weights ``w_j``, ``window <= j <= horizon``.

    Method (the exponential-sum approximation of a power-law kernel by the trapezoidal rule on
    a Laplace integral, as in McLean 2018, applied here to the exact GL weights rather than to
    their power-law asymptote ``j^(-r-1) / Gamma(-r)``). For ``-1 < r < 1``, Euler's Beta
    integral with ``u = e^-s`` writes every weight ``j >= 1`` as a Laplace transform in ``j``:

    .. math::

        w_j = \\frac{\\Gamma(j-r)}{\\Gamma(-r)\\Gamma(j+1)}
            = -\\frac{\\sin \\pi r}{\\pi} \\int_0^\\infty e^{-s j}\\, e^{r s}
              (1 - e^{-s})^{r}\\, ds .

    With ``s = e^x`` the integrand is smooth and decays doubly exponentially as ``x -> +inf``
    and like ``e^{(1+r) x}`` as ``x -> -inf``; the trapezoidal rule with step ``step`` in ``x``
    then converges geometrically (error ``~ exp(-pi^2 / step)``, the integrand being analytic in
    the strip ``|Im x| < pi/2``). Each node ``x_m`` gives one exponential: rate ``e^{x_m}`` per
    sample, coefficient ``step`` times the integrand. Nodes are kept on
    ``[ln lambda_min, ln(40 / window)]``: faster ones weigh less than ``e^-40`` at
    ``j >= window``; all slower ones are lumped into one rate-0 term with their exact
    (geometric-series) sum, which costs a relative error ``~(j lambda_min)^(2+r)``, so
    ``lambda_min = tolerance^(1/(2+r)) / horizon``. The step starts at
    ``pi^2 / (ln(1/tolerance) + 4)`` and shrinks by 10 % until both the weights and their
    differences (the weights of order ``r + 1``, which the backward difference applies) are
    within ``tolerance`` of the exact values (:func:`_log_abs_gl_weight`) on the check grid.
    Beyond ``horizon`` the error grows like ``tolerance (j / horizon)^(2+r)``.

    Parameters
    ----------
    order : float
        Order ``r``, ``-1 < r < 1`` (dimensionless). ``r = 0``, and any ``|r|`` whose whole tail
        is below half an ulp of the ``w_0`` term (``|r| (ln horizon + 1) < 2^-54``), gives an
        empty sum.
    window : int, optional
        First index represented (samples, ``>= 32``). Default 256.
    tolerance : float, optional
        Relative error allowed on every ``w_j`` and ``w_j - w_{j-1}`` (``1e-14 <= tol < 1e-2``).
        Default 1e-10.
    horizon : int, optional
        Largest ``j`` (samples, ``> window``) at which the tolerance is guaranteed.
        Default ``2**31`` (24.8 days at 1 kHz).

    Returns
    -------
    ExponentialSum
        Rates, coefficients (``M`` of each) and the verified errors. For the controllers' orders
        at the defaults, ``M`` is 90-130.

    Raises
    ------
    ConfigError
        If an argument is outside the ranges above, or no step meets the tolerance.

    References
    ----------
    W. McLean, "Exponential sum approximations for t^(-beta)", in *Contemporary Computational
    Mathematics -- A Celebration of the 80th Birthday of Ian Sloan*, Springer, 2018,
    pp. 911-930 (arXiv:1606.00123).
    """
    r = finite_real("order", order)
    if not -1.0 < r < 1.0:
        raise ConfigError(f"order must be in (-1, 1) for bounded memory, got {order!r}")
    n0 = integer_at_least("window", window, _MIN_WINDOW)
    tol = finite_real("tolerance", tolerance)
    if not 1e-14 <= tol < 1e-2:
        raise ConfigError(f"tolerance must be in [1e-14, 1e-2), got {tolerance!r}")
    j_max = integer_at_least("horizon", horizon, n0 + 1)
    empty = np.zeros(0, dtype=np.float64)
    # r = 0 is the identity (w_j = 0 for j >= 1). For a tiny r the whole tail, sum of |w_j| <
    # |r| (ln j_max + 1) relative to w_0 = 1, is below half an ulp of the w_0 term: at double
    # precision that is the identity too (and the fit would underflow).
    if abs(r) * (math.log(j_max) + 1.0) < 2.0**-54:
        return ExponentialSum(r, n0, j_max, empty, empty, 0.0, 0.0, 0.0)
    return _fit_exponentials(r, n0, tol, j_max)


@functools.lru_cache(maxsize=64)
def _fit_exponentials(r: float, n0: int, tol: float, j_max: int) -> ExponentialSum:
    """The fit of :func:`gl_tail_exponentials` (arguments validated), memoised.

    The results are immutable (frozen, read-only arrays), so every operator of the same
    configuration shares one fit (a few ms of construction each otherwise).
    """
    k_sign = -math.sin(math.pi * r) / math.pi
    x_low = math.log(tol ** (1.0 / (2.0 + r)) / j_max)
    x_high = math.log(_RATE_CUT / n0)
    grid = np.unique(
        np.concatenate(
            (
                np.arange(n0, n0 + 256, dtype=np.float64),
                np.round(np.geomspace(n0, j_max, 1500)),
            )
        )
    )
    grid = grid[grid <= j_max]
    exact = _gl_weight_sign(r) * np.exp(_log_abs_gl_weight(r, grid))
    later = grid[grid > n0]
    # w_j^(r+1) = w_j - w_(j-1) = -(1 + r) w_(j-1) / j (the weights' recurrence): computed from
    # order r, since 1 + r loses the digits of a tiny r (lgamma(-1 - r) near its pole).
    exact_diff = -_gl_weight_sign(r) * (1.0 + r) / later * np.exp(_log_abs_gl_weight(r, later - 1))
    step = math.pi**2 / (math.log(1.0 / tol) + 4.0)
    for _ in range(40):
        x = x_low + step * np.arange(math.ceil((x_high - x_low) / step) + 1)
        lam = np.exp(x)
        nodes = step * k_sign * np.exp(x + r * lam + r * np.log(-np.expm1(-lam)))
        # Nodes below x_low, x_low - step, x_low - 2 step, ...: for s -> 0 the integrand is
        # k_sign e^((1+r) x) (1 + O(s)), so their trapezoidal sum is a geometric series.
        lumped = step * k_sign * math.exp((1.0 + r) * (x_low - step))
        lumped /= -math.expm1(-(1.0 + r) * step)
        rates = np.concatenate(([0.0], lam))
        coefficients = np.concatenate(([lumped], nodes))
        decays = np.exp(-np.multiply.outer(grid, rates))
        weight_error = float(np.max(np.abs(decays @ coefficients / exact - 1.0)))
        diff = np.exp(-np.multiply.outer(later, rates)) @ (coefficients * -np.expm1(rates))
        difference_error = float(np.max(np.abs(diff / exact_diff - 1.0)))
        if weight_error <= tol and difference_error <= tol:
            rates.setflags(write=False)
            coefficients.setflags(write=False)
            return ExponentialSum(
                r, n0, j_max, rates, coefficients, step, weight_error, difference_error
            )
        step *= 0.9
    raise ConfigError(
        f"no exponential sum met tolerance={tol!r} for order={r!r}, window={n0!r}, "
        f"horizon={j_max!r}; use a larger tolerance"
    )


class BoundedGrunwaldLetnikov(OperatorState):
    """Grünwald-Letnikov differintegral at constant cost and memory per step.

    The operator, interface and results of :class:`GrunwaldLetnikov` (to the error stated
    below), ``J_k = h^-r sum_{j=0..k} w_j f_{k-j}``, evaluated as

    .. math::

        J_k = h^{-r} \\sum_{j=0}^{a-1} w_j f_{k-j}
            + h^{-r} \\sum_{m} c_m e^{-\\lambda_m a} H_m,
        \\qquad
        H_m = \\sum_{i < F} e^{-\\lambda_m (F - 1 - i)} f_i,

    where the ``a = k + 1 - F`` most recent samples (``N0 < a <= N0 + B`` once the run is
    longer than ``N0 + B``; ``N0 = window``, ``B = block``) are weighted exactly, and the
    ``F`` oldest ones through ``w_j ~ sum_m c_m exp(-lambda_m j)`` (:func:`gl_tail_exponentials`,
    valid for ``j >= N0``). Every ``B`` steps the ``B`` oldest exact samples are folded into
    the exponential histories, ``H_m <- e^{-lambda_m B} H_m + sum_{i<B} e^{-lambda_m (B-1-i)}
    f_{F+i}``: the recursion ``H <- e^-lambda H + f`` of one multiply-add per exponential and
    sample, applied a block at a time (one small matrix product, so its cost per step is
    ``1/B`` of a numpy call). This split of a fractional convolution into an exact local part
    and a recursively updated sum-of-exponentials history is the fast evaluation of Jiang,
    Zhang, Zhang & Zhang (2017), applied here to the GL sum (their local part is the L1 scheme
    of the Caputo derivative).

    Parameters
    ----------
    order : float or ndarray of shape (B,)
        Order ``r``, ``-1 < r < 1`` (dimensionless; ``r < 0`` is an integral). This covers every
        operator of the laws: ``g - 1`` of FOTSMC-PID, ``gamma`` and ``a`` of FOTSMC/AFONTSMC.
        B orders make B operators advanced together (the batched engine; samples and results
        of shape ``(B, n_channels)``, no :meth:`load`): runs whose sums have the same number
        of exponentials share stacked buffers, and each run is its own matrix-vector product
        (numpy's stacked ``matmul``) of the length one operator of its order uses, so its
        result does not depend on its batch-mates.
    h : float
        Sampling period in s (finite, > 0).
    n_channels : int, optional
        Number of channels (>= 1). Default 3.
    caputo : bool, optional
        Apply the operator to ``f - f(0)`` (as :class:`GrunwaldLetnikov`). Default False.
    window : int, optional
        Keyword only. ``N0``, the least number of most recent samples with exact weights
        (>= 32). Default 256.
    block : int, optional
        Keyword only. ``B``, the number of samples folded into the exponentials at once (>= 1).
        Default 64.
    tolerance : float, optional
        Keyword only. Relative error allowed on every tail weight ``w_j`` and difference
        ``w_j - w_{j-1}``, ``j >= N0`` (:func:`gl_tail_exponentials`). Default 1e-10.
    horizon : int, optional
        Keyword only. Number of samples up to which the tolerance holds. Default ``2**31``
        (24.8 days at 1 kHz); beyond it the error grows like ``(k / horizon)^(2+r)``.

    Raises
    ------
    ConfigError
        If an argument is outside the ranges above, or ``h ** -order`` overflows.

    Notes
    -----
    Error. With ``|w~_j - w_j| <= tol |w_j|`` for ``j >= N0``, the error of ``J_k`` is at most
    ``tol h^-r sum_{j>=a} |w_j| |f_{k-j}|``, i.e. ``tol`` times the tail part of the same
    operator applied to ``|f|``. :meth:`backward_difference` is a difference of two such sums
    whose split point ``a`` differs by one sample (or by ``B - 1`` across a fold); its error is
    bounded by ``tol`` times the tail of the operator of order ``r + 1`` applied to ``|f|``
    plus ``h^-(r+1) tol |w_a| |f_{k-a}|`` from the sample that changed side. Rounding: the
    block decay ``exp(-lambda B)`` carries half an ulp, so the histories drift by at most
    ``k / B`` ulps (6e-12 relative after an hour at 1 kHz). docs/fractional_memory.md gives
    the errors measured against full memory on the controllers' signals.

    Cost. A step is one matrix-vector product of length ``M + a <= M + N0 + B`` (the
    histories are stored in the same buffer as the exact samples, just before them, so one
    product gives both parts), whatever ``k``; every ``B``-th step adds the fold (an
    ``(M, B) x (B, n_channels)`` product and a copy of ``N0`` samples). Memory is fixed at
    construction (:attr:`nbytes`): the buffer ``(M + N0 + B, n_channels)``, the ``B`` weight
    rows ``(B, M + N0 + B)`` (one per phase ``a``) and the fold matrix ``(M, B)``.

    Determinism. The same inputs give bit-identical outputs, :meth:`reset` restores the state
    of a new operator exactly, and :meth:`load` gives the state stepping would, bit for bit
    (it performs the same folds on the same blocks).

    References
    ----------
    S. Jiang, J. Zhang, Q. Zhang, Z. Zhang, "Fast evaluation of the Caputo fractional
    derivative and its applications to fractional diffusion equations", *Commun. Comput.
    Phys.* 21(3), 650-678, 2017.

    Examples
    --------
    >>> full = GrunwaldLetnikov(-0.1, 1e-3, n_channels=1)
    >>> bounded = BoundedGrunwaldLetnikov(-0.1, 1e-3, n_channels=1)
    >>> for k in range(2000):
    ...     a, b = full.step([1.0]), bounded.step([1.0])
    >>> bool(abs(b[0] / a[0] - 1.0) < 1e-12)
    True
    """

    __slots__ = (
        "_batch",
        "_block",
        "_caputo",
        "_count",
        "_f0",
        "_folded",
        "_groups",
        "_h",
        "_k",
        "_length",
        "_n_channels",
        "_order",
        "_previous",
        "_shape",
        "_sums",
        "_value",
        "_window",
    )

    def __init__(
        self,
        order: float | NDArray[np.float64],
        h: float,
        n_channels: int = 3,
        caputo: bool = False,
        *,
        window: int = _DEFAULT_WINDOW,
        block: int = _DEFAULT_BLOCK,
        tolerance: float = _DEFAULT_TOLERANCE,
        horizon: int = _DEFAULT_HORIZON,
    ) -> None:
        self._set_operator(order, h, n_channels, caputo)
        b = integer_at_least("block", block, 1)
        orders = np.atleast_1d(self._order).tolist()
        self._sums = [gl_tail_exponentials(r, window, tolerance, horizon) for r in orders]
        scales = [h_power(self._h, r) for r in orders]
        n0 = self._sums[0].window
        self._window, self._block, self._length = n0, b, n0 + b
        by_size: dict[int, list[int]] = {}
        for i, fit in enumerate(self._sums):
            by_size.setdefault(fit.rates.size, []).append(i)
        self._groups = [
            _Group(
                [self._sums[i] for i in members], [scales[i] for i in members], n0, b,
                self._n_channels, None if self._batch is None else np.array(members),
            )
            for members in by_size.values()
        ]  # fmt: skip
        if len(self._groups) == 1 and self._groups[0].index is not None:
            self._groups[0].index = None  # every run in one group, in order: no gather
        self.reset()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(order={self._order!r}, h={self._h!r}, "
            f"n_channels={self._n_channels!r}, caputo={self._caputo!r}, "
            f"window={self._window!r}, block={self._block!r}, "
            f"n_exponentials={self.n_exponentials!r})"
        )

    @property
    def window(self) -> int:
        """``N0``: least number of most recent samples weighted exactly."""
        return self._window

    @property
    def block(self) -> int:
        """``B``: number of samples folded into the exponentials at once."""
        return self._block

    @property
    def n_exponentials(self) -> int | tuple[int, ...]:
        """``M``: number of exponentials carrying the older samples (per run for a batch)."""
        sizes = tuple(fit.rates.size for fit in self._sums)
        return sizes if self._batch is not None else sizes[0]

    @property
    def exponential_sum(self) -> ExponentialSum:
        """The fit of the tail weights, with its verified error bounds (one operator)."""
        self._single("exponential_sum")
        return self._sums[0]

    @property
    def nbytes(self) -> int:
        """Bytes held by the state and weight buffers; fixed at construction."""
        return sum(group.nbytes for group in self._groups)

    def reset(self) -> None:
        """Forget all samples (and, for ``caputo=True``, the captured ``f(0)``), exactly."""
        self._clear_samples()
        self._count = 0
        self._folded = False
        for group in self._groups:
            group.buffer.fill(0.0)

    def step(self, x: ArrayLike) -> NDArray[np.float64]:
        """Push the sample ``f_k`` and return ``J_k``, the GL approximation of ``D^r f(t_k)``.

        Parameters
        ----------
        x : array_like, shape (n_channels,) or, for a batch, (B, n_channels)
            The sample ``f(t_k)``, ``t_k = k h`` with ``k`` = :attr:`n_samples` before the call;
            every entry finite (one operator checks it).

        Returns
        -------
        numpy.ndarray of float64, shape (n_channels,) or (B, n_channels)
            ``J_k`` per channel, in ``U s^-r`` (a new array), within the error of the class
            notes of the full-memory sum.

        Raises
        ------
        ValueError
            If ``x`` is not numeric, has the wrong shape, or (one operator) has a non-finite
            entry. The sample is then not pushed and the state is unchanged.
        """
        sample = self._check_sample(x)
        if self._caputo:
            if self._k == 0:
                self._f0 = sample.copy()
            sample = sample - self._f0
        self._advance(sample)
        return self._value.copy()

    def load(self, samples: ArrayLike) -> None:
        """Replace the history by ``samples`` (shape ``(k, n_channels)``, time-major).

        Afterwards the state is bit-identical to that after pushing the k samples with
        :meth:`step` (``value`` is ``J_{k-1}``): the same folds are applied to the same blocks
        (O(k) work in ``k / B`` small matrix products, about 0.1 s per hour of samples at
        1 kHz), and only the last two results are evaluated. Used to start an operator mid-run
        with the memory it would have had (a law switched in at runtime); one operator only.
        """
        self._single("load")
        data = checked_history(samples, self._n_channels)
        self.reset()
        k = data.shape[0]
        if k == 0:
            return
        if self._caputo:
            self._f0 = data[0].copy()
            data = data - self._f0
        data = np.ascontiguousarray(data)
        fast = max(0, k - 2)  # reach the state after `fast` samples, then step the last ones
        length, b = self._length, self._block
        n_folds = 0 if fast <= length else 1 + (fast - length - 1) // b
        (group,) = self._groups
        for i in range(n_folds):
            group.fold(data[i * b : (i + 1) * b])
        folded = n_folds * b
        m = group.m
        group.buffer[m : m + fast - folded] = data[folded:fast]
        self._count = fast - folded
        self._folded = n_folds > 0
        self._k = fast
        for i in range(fast, k):
            self._advance(data[i])

    def _advance(self, sample: NDArray[np.float64]) -> None:
        """Push a checked (and, for Caputo, shifted) sample and evaluate ``J_k``."""
        a = self._count
        fold = a == self._length  # exact part full: its B oldest samples go to the exponentials
        if fold:
            self._folded = True
            a -= self._block
        a += 1
        self._count = a
        groups = self._groups
        if len(groups) == 1 and groups[0].index is None:
            result = groups[0].advance(sample, a, fold, self._folded)
        else:
            result = np.empty(self._shape)
            for group in groups:
                result[group.index] = group.advance(sample[group.index], a, fold, self._folded)
        self._k += 1
        self._previous = self._value
        self._value = result


class _Group:
    """The buffers of the runs of a :class:`BoundedGrunwaldLetnikov` whose exponential sums
    have the same size M: for one operator, the arrays of the class notes; for several, the
    same arrays with a leading axis G over those runs (their rows ``index`` of the batch)."""

    __slots__ = (
        "_arrays",
        "b",
        "batched",
        "block_decay",
        "buffer",
        "fold_powers",
        "index",
        "m",
        "n0",
        "views_exact",
        "views_folded",
    )

    def __init__(
        self,
        sums: list[ExponentialSum],
        scales: list[float],
        n0: int,
        b: int,
        n_channels: int,
        index: NDArray[np.intp] | None,
    ) -> None:
        self.index = index
        self.batched = index is not None
        length = n0 + b
        m = sums[0].rates.size
        self.m, self.n0, self.b = m, n0, b
        g = len(sums)
        # The weights depend on the order only: one set when every run of the group has the
        # same order (broadcast over the runs' buffers), else one per run.
        fits = sums[:1] if all(fit.order == sums[0].order for fit in sums) else sums
        w = len(fits)
        rates = np.array([fit.rates for fit in fits]).reshape(w, m)
        exact_reversed = np.empty((w, length))
        rows = np.zeros((w, b, m + length), dtype=np.float64)
        for i, (fit, scale) in enumerate(zip(fits, scales, strict=False)):
            exact = gl_weights(fit.order, length)
            exact *= scale
            exact_reversed[i] = exact[::-1]  # [L-1-j] = h^-r w_j
            # Row p (phase a = N0 + 1 + p): the tail weights h^-r c_m e^(-lambda_m a) of the
            # histories, then the exact weights of the a samples, oldest first.
            for p in range(b):
                a = n0 + 1 + p
                rows[i, p, :m] = scale * fit.coefficients * np.exp(-rates[i] * a)
                rows[i, p, m : m + a] = exact_reversed[i, length - a :]
        powers = np.exp(-rates[:, :, None] * np.arange(b - 1, -1, -1.0))
        decay = np.exp(-rates * b)[:, :, None]
        buffer = np.zeros((g, m + length, n_channels), dtype=np.float64)
        if not self.batched:  # one operator: the arrays without the leading axis
            exact_reversed, rows, powers, decay, buffer = (
                x[0] for x in (exact_reversed, rows, powers, decay, buffer)
            )
            exact_w, folded_w = exact_reversed, rows
        else:  # a (1, n) row per run, for the stacked matrix-vector products
            exact_w, folded_w = exact_reversed[:, None, :], rows[:, :, None, :]
        self.buffer, self.fold_powers, self.block_decay = buffer, powers, decay
        # (weights, samples) views for each count a of exact samples, so a step slices
        # nothing: before the first fold, index a: the exact weights and samples alone;
        # afterwards, index a - N0 - 1: the phase row, and the histories with the samples.
        self.views_exact = [
            (exact_w[..., length - a :], buffer[..., m : m + a, :]) for a in range(length + 1)
        ]
        self.views_folded = [
            (folded_w[:, a - n0 - 1, :, : m + a] if self.batched
             else folded_w[a - n0 - 1, : m + a], buffer[..., : m + a, :])
            for a in range(n0 + 1, length + 1)
        ]  # fmt: skip
        self._arrays = (buffer, exact_reversed, rows, powers, decay)

    @property
    def nbytes(self) -> int:
        """Bytes of the group's buffers (samples, histories, weights, fold matrices)."""
        return sum(a.nbytes for a in self._arrays)

    def fold(self, block: NDArray[np.float64]) -> None:
        """Fold ``block`` (the ``B`` oldest exact samples, oldest first) into the histories.

        A batch folds :data:`_FOLD_RUNS` runs at a time: the products are per run anyway, and
        the temporary stays small (10,000 runs at once would need ~30 MB)."""
        histories = self.buffer[..., : self.m, :]
        histories *= self.block_decay
        if not self.batched:
            histories += self.fold_powers @ block
            return
        for i in range(0, len(histories), _FOLD_RUNS):
            histories[i : i + _FOLD_RUNS] += self.fold_powers @ block[i : i + _FOLD_RUNS]

    def advance(
        self, sample: NDArray[np.float64], a: int, fold: bool, folded: bool
    ) -> NDArray[np.float64]:
        """Push ``sample`` as the ``a``-th exact sample (after a fold if ``fold``); ``J_k``."""
        buffer, m = self.buffer, self.m
        if fold:  # the B oldest exact samples go to the exponentials, the others move down
            b = self.b
            self.fold(buffer[..., m : m + b, :])
            # The others move down by B, a block of B samples at a time: source and target
            # then never overlap, so numpy needs no temporary copy of the whole window.
            for start in range(m, m + a - 1, b):
                stop = min(start + b, m + a - 1)
                buffer[..., start:stop, :] = buffer[..., start + b : stop + b, :]
        buffer[..., m + a - 1, :] = sample
        weights, samples = self.views_folded[a - self.n0 - 1] if folded else self.views_exact[a]
        if self.batched:
            return (weights @ samples)[:, 0, :]
        return weights @ samples
