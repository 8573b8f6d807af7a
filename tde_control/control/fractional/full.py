"""Grünwald-Letnikov differintegral with full memory: the reference, O(k) per step."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.control.fractional.weights import (
    OperatorState,
    checked_history,
    gl_weights,
    h_power,
    integer_at_least,
)

__all__ = ["DEFAULT_CAPACITY", "GrunwaldLetnikov"]

DEFAULT_CAPACITY = 1024
"""Initial preallocation of the sample history (samples); it doubles when full."""


class GrunwaldLetnikov(OperatorState):
    """Online Riemann-Liouville differintegral of a vector signal, by Grünwald-Letnikov.

    Operator of order ``order`` with lower terminal 0 (paper eqs. 4-5, DESIGN.md 3.1): for
    ``order < 0`` the integral ``I^{-order}``, for ``order > 0`` the derivative ``D^{order}``,
    for ``order = 0`` the identity. Each :meth:`step` pushes the sample ``f_k = f(k h)`` and
    returns the GL sum with full memory ``J_k = h^-r sum_{j=0..k} w_j f_{k-j}``, evaluated
    independently on each channel. If ``f`` is in unit ``U``, ``J_k`` is in ``U s^-r``.

    Parameters
    ----------
    order : float or ndarray of shape (B,)
        Order ``r`` (dimensionless, finite). B orders make B operators advanced together (the
        batched engine): samples and results then have shape ``(B, n_channels)``, each run is
        its own matrix-vector product (numpy's stacked ``matmul``), independent of the others,
        and :meth:`load` is not available.
    h : float
        Sampling period in s (finite, > 0); sample ``k`` is taken at ``t_k = k h``.
    n_channels : int, optional
        Number of channels (>= 1); every sample has shape ``(n_channels,)``. Default 3 (joints).
    caputo : bool, optional
        If True, the operator is applied to ``f(t) - f(0)``, where ``f(0)`` is the first sample
        pushed after construction or :meth:`reset`. For ``0 < order < 1`` this is the Caputo
        derivative, the "fractional definition" variant the controllers expose. Default False
        (RL, required by paper eq. 23; DESIGN.md 3.7 explains why the sliding surfaces of
        FOTSMC/AFONTSMC must stay RL).
    initial_capacity : int, optional
        Keyword only. Number of samples preallocated (>= 1). When more samples arrive, the
        capacity doubles (history copied, weights recomputed: a one-off O(capacity) cost in that
        step). Give the run length (e.g. ``20001`` for 20 s at 1 kHz) to keep every step of a
        real-time loop allocation-free. Default 1024.

    Raises
    ------
    ConfigError
        If an argument is outside the ranges above, or ``h ** -order`` overflows.

    Notes
    -----
    The history is stored channel-major, shape ``(n_channels, capacity)``, and the weights,
    pre-multiplied by ``h^-r``, are stored reversed (``wrev[capacity - 1 - j] = h^-r w_j``).
    Since ``sum_j w_j f_{k-j} = sum_i f_i w_{k-i}``, the window needed at step ``k`` is the
    contiguous slice ``wrev[capacity - 1 - k:]`` and a step is one matrix-vector product
    ``history[:, :k+1] @ wrev[capacity-1-k:]``: O(n_channels k) flops, no Python loop over the
    history. Memory is ``8 (n_channels + 1) capacity`` bytes.

    :meth:`backward_difference` returns ``(J_k - J_{k-1}) / h`` with ``J_{-1} = 0``, which equals
    the GL sum of order ``order + 1`` exactly (up to rounding); the controllers take ``D^g S``
    from the sequence ``I^{1-g} S`` and ``D^{1+gamma}`` from ``D^gamma`` this way
    (DESIGN.md 3.1, 3.3-3.5).

    Examples
    --------
    The integral of order 1 is the right-rectangle sum ``h sum_{i<=k} f_i``; its backward
    difference is the GL sum of order 0, i.e. the signal itself:

    >>> op = GrunwaldLetnikov(order=-1.0, h=0.5, n_channels=1)
    >>> op.step([2.0])
    array([1.])
    >>> op.step([2.0])
    array([2.])
    >>> op.backward_difference()
    array([2.])
    >>> op.n_samples
    2
    """

    __slots__ = (
        "_batch",
        "_capacity",
        "_caputo",
        "_f0",
        "_h",
        "_history",
        "_k",
        "_n_channels",
        "_order",
        "_previous",
        "_scale",
        "_shape",
        "_value",
        "_weights_reversed",
    )

    def __init__(
        self,
        order: float,
        h: float,
        n_channels: int = 3,
        caputo: bool = False,
        *,
        initial_capacity: int = DEFAULT_CAPACITY,
    ) -> None:
        self._set_operator(order, h, n_channels, caputo)
        capacity = integer_at_least("initial_capacity", initial_capacity, 1)
        orders = np.atleast_1d(self._order)
        self._scale = [h_power(self._h, float(r)) for r in orders]
        self._capacity = 0
        self._k = 0
        self._history = np.zeros((*self._shape, 0), dtype=np.float64)
        self._weights_reversed = np.zeros(0, dtype=np.float64)
        self._grow(capacity)
        self.reset()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(order={self._order!r}, h={self._h!r}, "
            f"n_channels={self._n_channels!r}, caputo={self._caputo!r})"
        )

    @property
    def capacity(self) -> int:
        """Number of samples the preallocated buffers hold before they grow."""
        return self._capacity

    @property
    def nbytes(self) -> int:
        """Bytes held by the history and weight buffers (grows with the capacity)."""
        return self._history.nbytes + self._weights_reversed.nbytes

    def reset(self) -> None:
        """Forget all samples (and, for ``caputo=True``, the captured ``f(0)``).

        The buffers are kept, so a reset never shrinks the capacity.
        """
        self._clear_samples()

    def step(self, x: ArrayLike) -> NDArray[np.float64]:
        """Push the sample ``f_k`` and return ``J_k``, the GL approximation of ``D^r f(t_k)``.

        Parameters
        ----------
        x : array_like, shape (n_channels,)
            The sample ``f(t_k)``, ``t_k = k h`` with ``k`` = :attr:`n_samples` before the call;
            every entry finite.

        Returns
        -------
        numpy.ndarray of float64, shape (n_channels,)
            ``J_k = h^-r sum_{j=0..k} w_j f_{k-j}`` per channel, in ``U s^-r`` (a new array).

        Raises
        ------
        ValueError
            If ``x`` is not numeric, has the wrong shape, or has a non-finite entry. The sample
            is then not pushed and the state is unchanged.
        """
        sample = self._check_sample(x)
        k = self._k
        if k == self._capacity:
            self._grow(2 * self._capacity)
        if self._caputo:
            if k == 0:
                self._f0 = sample.copy()
            np.subtract(sample, self._f0, out=self._history[..., k])
        else:
            self._history[..., k] = sample
        count = k + 1
        weights = self._weights_reversed[..., self._capacity - count :]
        if self._batch is None:
            result = self._history[:, :count] @ weights
        else:  # one matrix-vector product per run (numpy's stacked matmul)
            result = (self._history[..., :count] @ weights[..., None])[..., 0]
        self._k = count
        self._previous = self._value
        self._value = result
        return result.copy()

    def load(self, samples: ArrayLike) -> None:
        """Replace the history by ``samples`` (shape ``(k, n_channels)``, time-major) at once.

        Afterwards the state is exactly as if the k samples had been pushed with :meth:`step`
        (``value`` is ``J_{k-1}``), at the cost of one sum instead of k. Used to start an
        operator mid-run with the memory it would have had (a law switched in at runtime).
        """
        self._single("load")
        data = checked_history(samples, self._n_channels)
        self.reset()
        k = data.shape[0]
        if k == 0:
            return
        while self._capacity < k:
            self._grow(2 * self._capacity)
        if self._caputo:
            self._f0 = data[0].copy()
            data = data - self._f0
        self._history[:, :k] = data.T
        tail = self._weights_reversed[self._capacity - k :]
        self._value = self._history[:, :k] @ tail
        if k > 1:
            self._previous = self._history[:, : k - 1] @ tail[1:]
        self._k = k

    def _grow(self, capacity: int) -> None:
        """Reallocate the history and the reversed, scaled weights for ``capacity`` samples."""
        history = np.zeros((*self._shape, capacity), dtype=np.float64)
        history[..., : self._k] = self._history[..., : self._k]
        orders = np.atleast_1d(self._order)
        if self._batch is not None and np.all(orders == orders[0]):
            orders = orders[:1]  # one order: one row of weights, broadcast over the runs
        rows = []
        for r, scale in zip(orders, self._scale, strict=False):
            weights = gl_weights(float(r), capacity)
            weights *= scale
            rows.append(weights[::-1])
        self._history = history
        self._weights_reversed = np.ascontiguousarray(rows[0] if self._batch is None else rows)
        self._capacity = capacity
