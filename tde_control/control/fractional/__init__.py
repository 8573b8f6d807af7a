"""Fractional operators: online Riemann-Liouville differintegrals by Grünwald-Letnikov.

The controllers (DESIGN.md 3.3-3.5) need fractional integrals and derivatives of their error
signals, evaluated once per control step ``k`` at ``t_k = k h``. The operator is the
Riemann-Liouville (RL) differintegral with lower terminal ``b = 0`` of paper eqs. 4-5,

.. math::

    I^{v} z(t) = \\frac{1}{\\Gamma(v)} \\int_0^t \\frac{z(\\tau)}{(t-\\tau)^{1-v}}\\,d\\tau,
    \\qquad
    D^{r} z(t) = \\frac{d^{m}}{dt^{m}} I^{m-r} z(t), \\quad m-1 < r < m,

written here with one signed order ``r`` (``r < 0``: the integral ``I^{-r}``; ``r > 0``: the
derivative ``D^r``), and approximated by the Grünwald-Letnikov (GL) sum with full memory
(DESIGN.md 3.1):

.. math::

    D^{r} f(t_k) \\approx J_k = h^{-r} \\sum_{j=0}^{k} w_j f_{k-j}, \\qquad
    w_0 = 1,\\quad w_j = w_{j-1} \\left(1 - \\frac{r+1}{j}\\right).

RL rather than Caputo is the default because paper eq. 23 is the time derivative of eq. 22.
The GL weights of order ``r + 1`` are those of order ``r`` convolved with ``(1, -1)``, so the
backward difference ``(J_k - J_{k-1}) / h`` of one GL sequence *is* the GL sum of order
``r + 1``: the controllers keep one sequence for ``I^{1-g} S`` and read ``D^g S`` from it, which
keeps eq. 30 exact in discrete time (DESIGN.md 3.1). GL is first-order accurate in ``h``.

Two memories are offered, selected by name through :data:`FRACTIONAL_MEMORIES` (the laws'
``fractional_memory`` parameter):

``full`` -- :class:`GrunwaldLetnikov`, the reference. It costs O(k) per step: at 1 kHz the
matrix-vector product touches ``8 (n_channels + 1) k`` bytes (640 kB after 20 s for three
channels), which bounds the step cost by memory bandwidth, and the memory grows with the run.

``bounded`` -- :class:`BoundedGrunwaldLetnikov`, constant cost (about 5 us) and memory
(0.28 MB) per step: the exact weights for the 256-319 most recent samples, and a sum of ~100
exponentials for the weights of all older samples, each exponential carried by the recursion
``H <- exp(-lambda) H + f`` (the sum-of-exponentials / fast-convolution approach;
:func:`gl_tail_exponentials` gives the fit and its error control, docs/fractional_memory.md the
measurements: within 1e-11 of full memory's scale over 60 s of the paper runs).

Plain truncation ("short memory") is not offered: integral terms never forget a non-zero mean,
so it is inaccurate here (DESIGN.md 3.1).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from tde_control.control.fractional.bounded import (
    BoundedGrunwaldLetnikov,
    ExponentialSum,
    gl_tail_exponentials,
)
from tde_control.control.fractional.full import DEFAULT_CAPACITY, GrunwaldLetnikov
from tde_control.control.fractional.weights import gl_weights
from tde_control.errors import ConfigError

__all__ = [
    "FRACTIONAL_MEMORIES",
    "BoundedGrunwaldLetnikov",
    "ExponentialSum",
    "FractionalOperator",
    "GrunwaldLetnikov",
    "fractional_operator",
    "gl_tail_exponentials",
    "gl_weights",
]

FractionalOperator = GrunwaldLetnikov | BoundedGrunwaldLetnikov

FRACTIONAL_MEMORIES: Mapping[str, type[GrunwaldLetnikov] | type[BoundedGrunwaldLetnikov]] = (
    MappingProxyType({"full": GrunwaldLetnikov, "bounded": BoundedGrunwaldLetnikov})
)
"""The operator class of each ``fractional_memory`` name (full memory is the reference)."""


def fractional_operator(
    memory: str,
    order: float,
    h: float,
    n_channels: int = 3,
    caputo: bool = False,
    *,
    initial_capacity: int = DEFAULT_CAPACITY,
) -> FractionalOperator:
    """Build the GL operator of memory ``memory`` (a name of :data:`FRACTIONAL_MEMORIES`).

    ``initial_capacity`` is the preallocation of full memory; bounded memory has a fixed size
    and ignores it. The other arguments are those of both classes.

    Raises
    ------
    ConfigError
        If ``memory`` is not a registered name (the message lists them), or an argument is
        invalid for the class.
    """
    if memory == "full":
        return GrunwaldLetnikov(order, h, n_channels, caputo, initial_capacity=initial_capacity)
    if memory == "bounded":
        return BoundedGrunwaldLetnikov(order, h, n_channels, caputo)
    raise ConfigError(
        f"fractional memory {memory!r} is unknown; valid: {', '.join(FRACTIONAL_MEMORIES)}"
    )
