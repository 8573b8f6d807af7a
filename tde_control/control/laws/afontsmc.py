"""AFONTSMC — a RECONSTRUCTION of the paper's comparison law (ref. [31]; DESIGN.md 3.5).

The paper gives only Table 1 (k1 = 50, k2 = 10, K = 10, alpha = 0.1) and no equation. This is
*not* the published law of ref. [31]: it is a model-based adaptive fractional-order
nonsingular terminal sliding mode control built from those gains, with the nominal model
``M0, C0, G0`` = the rigid PUMA 560 model (with motor inertia, without friction). Adopted
reconstruction (docs/afontsmc.md gives the measurements behind every choice)::

    s     = e' + k1 D^a[e] + k2 D^a[sig(e, gm)]                        (RL, lower terminal 0)
    tau   = M0(q) (qd'' - k1 Dc^(1+a)[e] - k2 Dc^(1+a)[sig(e, gm)] - khat tanh(s/phi))
            + C0(q, q') q' + G0(q)
    khat' = K |s|,  khat(0) = 0  (per joint; explicit Euler at h)

with ``a`` = the parameter ``order`` (Table 1's "alpha", a fractional order, not a TDE gain),
``gm = 1.5`` and ``phi = 1`` (neither is in Table 1). Two departures from the literal
DESIGN.md 3.5 (``gm = 0.5``, Riemann-Liouville everywhere), both measured:

- ``gm = 1.5`` (a nonsingular exponent, as in NTSM's ``1 < p/q < 2``): with ``gm < 1`` the
  torque contains ``D^(1+a)[sig(e, gm)]``, whose integer part ``gm |e|^(gm-1) e'`` is singular
  at ``e = 0`` — the singularity that *nonsingular* TSM exists to avoid. It made the torque
  switch sign every other sample with kN m amplitude (DESIGN.md 3.7).
- ``Dc^(1+a)`` in the torque is the backward difference of the GL sum of ``x - x(0)`` (the
  "Caputo" memory, ``fractional_torque = caputo``), while the surface ``s`` keeps the
  Riemann-Liouville operator (``fractional = rl``). The two differ by the initial-condition
  term ``x(0) t^-a / Gamma(1 - a)`` of the RL operator; its derivative ``~ t^(-1-a)`` produced
  start-up torques of 1e5 N m. Here that term stays in ``s`` only, so the adaptive switching
  term removes ``e(0)`` (a Caputo *surface* would not: ``e = e(0), e' = 0`` satisfies it,
  DESIGN.md 3.7) and the torque stays within the PUMA 560's drive limits.

``fractional``, ``fractional_torque`` and ``gm`` select the other variants (``gm = 0.5``, ``rl``,
``rl`` is the literal DESIGN.md 3.5 law).

Discretisation (DESIGN.md 3.1): one 6-channel Grünwald-Letnikov sequence of order ``a`` on
``x - x(0)``, ``x = (e, sig(e, gm))``, gives ``Dc^a`` and (backward difference) ``Dc^(1+a)``;
the RL values add ``x(0) c_k`` with ``c_k = h^-a sum_{j<=k} w_j`` (the GL sum of a constant,
kept by an O(1) recursion), so both definitions cost one matrix-vector product per step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from sim_plant.puma560 import Puma560
from tde_control.control.fractional import fractional_operator
from tde_control.control.laws.base import (
    FRACTIONAL_MEMORY_SPEC,
    POSITIVE,
    PreviousSample,
    state_exponent,
)
from tde_control.control.parameters import DEFAULT_N_JOINTS, ParamSpec, resolve_params
from tde_control.control.trajectory import Reference
from tde_control.errors import ConfigError

__all__ = ["Afontsmc", "AfontsmcTerms", "NominalModel"]

_POS = POSITIVE  # strictly positive

_DEFINITIONS = ("rl", "caputo")


class NominalModel(Protocol):
    """The nominal rigid-body model of a model-based law: ``M0(q) v + C0(q, q') q' + G0(q)``
    for joint vectors of shape (n,) or (B, n) (the extension point for arms other than the
    built-in PUMA 560: :meth:`sim_plant.mujoco_plant.MujocoModel.nominal`)."""

    def inverse_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...


class AfontsmcTerms(NamedTuple):
    """The intermediate quantities of the last step (joint vectors, shape (n,))."""

    e: NDArray[np.float64]  # q - qd (rad)
    ed: NDArray[np.float64]  # q' - qd' (rad/s)
    s: NDArray[np.float64]  # sliding variable (rad/s)
    khat: NDArray[np.float64]  # adaptive gain used at this step (rad/s^2)


class Afontsmc:
    """Adaptive fractional-order nonsingular TSMC, model-based (RECONSTRUCTION, see module).

    Parameters
    ----------
    params : mapping
        A complete parameter set (see :attr:`SPECS`; defaults in ``config/controllers.yaml``).
    h : float
        Control period (s); the fractional memories are counted in samples of ``h``.

    Raises
    ------
    ConfigError
        If a parameter is missing, unknown or out of range (the message names it).
    """

    name: ClassVar[str] = "afontsmc"
    SPECS: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("k1", "vector", "gain of D^a e in the surface (Table 1)", **_POS, unit="s^(a-1)"),
        ParamSpec(
            "k2", "vector", "gain of D^a sig(e, gm) in the surface (Table 1)", **_POS,
            unit="rad^(1-gm) s^(a-1)",
        ),
        ParamSpec("K", "vector", "adaptation rate, khat' = K |s| (Table 1)", **_POS, unit="s^-2"),
        ParamSpec("order", "float", "fractional order a (Table 1 'alpha')", 0.0, 1.0),
        ParamSpec(
            "gm", "float",
            "exponent of sig(e, gm), not in Table 1; >= 1 keeps the torque nonsingular",
            0.0, 2.0,
        ),
        ParamSpec("phi", "float", "tanh width replacing sgn, not in Table 1", **_POS, unit="rad/s"),
        ParamSpec(
            "fractional", "choice",
            "definition of D^a in the surface s; caputo leaves e(0) on the surface",
            choices=_DEFINITIONS,
        ),
        ParamSpec(
            "fractional_torque", "choice",
            "definition of D^(1+a) in the torque; rl adds the t^(-1-a) start-up term of e(0)",
            choices=_DEFINITIONS,
        ),
        FRACTIONAL_MEMORY_SPEC,
    )  # fmt: skip

    def __init__(
        self,
        params: Mapping[str, Any] | Sequence[Mapping[str, Any]],
        h: float = 1e-3,
        *,
        nominal_model: NominalModel | None = None,
    ) -> None:
        self.params = resolve_params(self.name, self.SPECS, params)
        p = self.params
        self.h = float(h)
        self._k1 = np.array(p["k1"])
        self._k2 = np.array(p["k2"])
        self._rate = np.array(p["K"])
        self._order = p["order"]
        self._gm = state_exponent(p["gm"], self._k1.shape)
        self._inv_phi = 1.0 / p["phi"]
        self._rl_surface = p["fractional"] == "rl"
        self._rl_torque = p["fractional_torque"] == "rl"
        self._scale = self.h ** (-self._order)  # h^-a of the GL sum
        n = self._k1.shape[-1]
        if nominal_model is None and n != DEFAULT_N_JOINTS:
            raise ConfigError(
                f"afontsmc is model-based: an arm of {n} joints needs its nominal model "
                "(the plant's rigid model; the built-in one is the 3-joint PUMA 560)"
            )
        self._n = n
        self._model = Puma560() if nominal_model is None else nominal_model  # rigid, no friction
        # Its first call loads compiled code (~0.3 s for the PUMA 560's kernels): here, not in
        # the controller's first period.
        zero = np.zeros(n)
        self._model.inverse_dynamics(zero, zero, zero)
        # One 2n-channel GL sequence of order a on x - x(0), x = (e, sig(e, gm)).
        self._gl = fractional_operator(
            p["fractional_memory"], self._order, self.h, 2 * n, caputo=True,
            initial_capacity=32_768,
        )  # fmt: skip
        self.terms: AfontsmcTerms | None = None
        self.reset()

    def reset(self, previous: PreviousSample | None = None) -> None:
        """Forget all state; the next :meth:`step` is ``k = 0``.

        ``previous`` is accepted for the common interface and not needed: the law is
        model-based (no TDE), so its first torque does not depend on the past sample.
        """
        self._gl.reset()
        shape = self._k1.shape  # (n,), or (B, n) for a batch of runs
        self._khat = np.zeros(shape)
        self._x0 = np.zeros((*shape[:-1], 2 * self._n))
        self._k = 0
        self._w = 1.0  # GL weight w_k of order a
        self._const = 0.0  # c_k = h^-a sum_{j<=k} w_j: GL sum of the constant 1
        self.terms = None

    def seed(self, errors: NDArray[np.float64]) -> None:
        """No-op: the adaptive gain khat integrates |s| over the whole past, which cannot be
        rebuilt cheaply from errors alone; switched in mid-run, the law starts its memories
        (Caputo-type in the torque terms: no start-up spike) and its adaptation afresh. Being
        model-based, it needs no TDE warm-up."""

    def step(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        ref: Reference,
        tau_prev: NDArray[np.float64] | None = None,
        qdd_true: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Torque (N m, shape (n,)) at ``t_k``; ``tau_prev`` and ``qdd_true`` are not used."""
        e = q - ref.q
        ed = qd - ref.qd
        x = np.concatenate((e, np.sign(e) * np.power(np.abs(e), self._gm)), axis=-1)
        k = self._k
        if k == 0:
            self._x0 = x
        else:
            self._w *= 1.0 - (self._order + 1.0) / k
        self._const += self._scale * self._w
        d_a = self._gl.step(x)  # D^a[x - x(0)]
        d_1a = self._gl.backward_difference()  # D^(1+a)[x - x(0)]
        if self._rl_surface:
            d_a = d_a + self._x0 * self._const
        if self._rl_torque:
            d_1a = d_1a + self._x0 * (self._scale * self._w / self.h)
        n = self._n
        s = ed + self._k1 * d_a[..., :n] + self._k2 * d_a[..., n:]
        v = (
            ref.qdd
            - self._k1 * d_1a[..., :n]
            - self._k2 * d_1a[..., n:]
            - self._khat * np.tanh(s * self._inv_phi)
        )
        tau = self._model.inverse_dynamics(q, qd, v)
        self.terms = AfontsmcTerms(e, ed, s, self._khat)
        self._khat = self._khat + self.h * self._rate * np.abs(s)
        self._k = k + 1
        return tau
