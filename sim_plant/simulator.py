"""Fixed-step RK4 simulation of the plant of paper eq. 10 with zero-order-hold torque.

The paper's section 6 integrates with a Runge-Kutta solver at a fixed 1 ms step; here one call of
:meth:`Simulator.step` advances the state by ``h`` with the torque held constant over the step
(DESIGN.md section 2). Optional per-joint effort limits model saturating drives: the torque that
is actually applied (clipped) is what the simulator reports, as a real drive's JointState.effort
would. A state that becomes non-finite raises :class:`~tde_control.errors.PlantDivergedError`
instead of propagating NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.disturbance import Disturbance, ZeroDisturbance
from sim_plant.friction import (
    Friction,
    NoFriction,
    require_uniform,
    stribeck_coefficients,
    stribeck_joint_torque,
)
from sim_plant.puma560 import Puma560, forward_acceleration
from tde_control.compiled import jit
from tde_control.errors import ConfigError, PlantDivergedError

__all__ = ["PAPER_INITIAL_POSITION", "PlantState", "Simulator", "as_joint_vector", "rk4_step"]

# Paper section 6: q1(0) = q3(0) = 0.1 rad, q2(0) = 0.05 rad, at rest.
PAPER_INITIAL_POSITION: tuple[float, float, float] = (0.1, 0.05, 0.1)


def as_joint_vector(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    """``value`` (scalar or length-n) as a finite float vector of shape (n,), or ConfigError."""
    try:
        arr = np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name} = {value!r}: expected a number or {n} numbers") from err
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} = {value!r}: must be finite")
    return arr


Joints = tuple[float, float, float]


@jit
def _plant_acceleration(
    q2: float, q3: float, v1: float, v2: float, v3: float, u: Joints,
    motor: Joints, m: float, friction: tuple[float, float, float, float, float],
) -> Joints:  # fmt: skip
    """Paper eq. 10, ``M^-1 (u - F(q') - C q' - G)`` with ``u = tau - tau_d`` and Stribeck
    coefficients ``friction`` (zero levels: no friction)."""
    b0, b1, b2, psi1, psi2 = friction
    return forward_acceleration(
        q2, q3, v1, v2, v3,
        u[0] - stribeck_joint_torque(v1, b0, b1, b2, psi1, psi2),
        u[1] - stribeck_joint_torque(v2, b0, b1, b2, psi1, psi2),
        u[2] - stribeck_joint_torque(v3, b0, b1, b2, psi1, psi2),
        motor, m,
    )  # fmt: skip


@jit
def rk4_step(
    q: Joints, qd: Joints, u0: Joints, um: Joints, u1: Joints, h: float,
    motor: Joints, m: float, friction: tuple[float, float, float, float, float],
) -> tuple[Joints, Joints, Joints]:  # fmt: skip
    """One classic RK4 step of ``h`` of the PUMA 560 on (q, q'): the new q, q' and the first
    stage's q'' (compiled, :mod:`tde_control.compiled`).

    ``u0, um, u1`` are the generalised force at the stage times t, t + h/2 and t + h (the held
    torque minus the disturbance), ``motor`` the drive inertias, ``m`` the payload (kg) and
    ``friction`` the Stribeck coefficients (b0, b1, b2, psi1, psi2) of every joint. The
    integrator of :class:`Simulator` and, run by run, of
    :class:`~sim_plant.batch.BatchSimulator`.
    """
    hh = 0.5 * h
    q1, q2, q3 = q
    v1, v2, v3 = qd
    a = _plant_acceleration(q2, q3, v1, v2, v3, u0, motor, m, friction)
    bv = (v1 + hh * a[0], v2 + hh * a[1], v3 + hh * a[2])
    b = _plant_acceleration(q2 + hh * v2, q3 + hh * v3, bv[0], bv[1], bv[2], um, motor, m,
                            friction)  # fmt: skip
    cv = (v1 + hh * b[0], v2 + hh * b[1], v3 + hh * b[2])
    c = _plant_acceleration(q2 + hh * bv[1], q3 + hh * bv[2], cv[0], cv[1], cv[2], um, motor,
                            m, friction)  # fmt: skip
    dv = (v1 + h * c[0], v2 + h * c[1], v3 + h * c[2])
    d = _plant_acceleration(q2 + h * cv[1], q3 + h * cv[2], dv[0], dv[1], dv[2], u1, motor, m,
                            friction)  # fmt: skip
    h6 = h / 6.0
    q_new = (
        q1 + h6 * (v1 + 2.0 * (bv[0] + cv[0]) + dv[0]),
        q2 + h6 * (v2 + 2.0 * (bv[1] + cv[1]) + dv[1]),
        q3 + h6 * (v3 + 2.0 * (bv[2] + cv[2]) + dv[2]),
    )
    qd_new = (
        v1 + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
        v2 + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
        v3 + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
    )
    return q_new, qd_new, a


@dataclass(frozen=True)
class PlantState:
    """Plant state at time ``t`` (s): joint positions ``q`` (rad) and velocities ``qd`` (rad/s)."""

    t: float
    q: NDArray[np.float64]
    qd: NDArray[np.float64]


@dataclass
class Simulator:
    """RK4 plant simulator, step ``h``, zero-order-hold torque, optional effort limits.

    Parameters
    ----------
    model : Puma560
        Rigid-body dynamics (M, C, G).
    friction : Friction
        Joint friction ``F(q')``; the paper's Case 1 is :class:`NoFriction`, Case 2 Stribeck.
    disturbance : Disturbance
        External torque ``tau_d(t)``.
    h : float
        Integration step (s), > 0.
    effort_limits : array_like or None
        Per-joint limit (N m) on |tau|; commands beyond it are clipped. ``None``: unlimited.
    q0, qd0 : array_like
        Initial state; defaults to the paper's (0.1, 0.05, 0.1) rad at rest.
    """

    model: Puma560 = field(default_factory=Puma560)
    friction: Friction = field(default_factory=NoFriction)
    disturbance: Disturbance = field(default_factory=ZeroDisturbance)
    h: float = 1e-3
    effort_limits: ArrayLike | None = None
    q0: ArrayLike = PAPER_INITIAL_POSITION
    qd0: ArrayLike = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        n = self.model.n_joints
        require_uniform(self.friction)
        self._friction = tuple(float(c) for c in stribeck_coefficients(self.friction))
        if not (math.isfinite(self.h) and self.h > 0.0):
            raise ConfigError(f"h = {self.h!r}: the integration step must be > 0 (s)")
        self._h_ns = round(self.h * 1e9)
        if self._h_ns < 1 or abs(self._h_ns - self.h * 1e9) > 1e-6:
            raise ConfigError(f"h = {self.h!r}: must be a whole number of nanoseconds")
        if self.effort_limits is not None:
            limits = as_joint_vector(self.effort_limits, n, "effort_limits")
            if np.any(limits <= 0.0):
                raise ConfigError(f"effort_limits = {self.effort_limits!r}: must be > 0 (N m)")
            self._limits: list[float] | None = limits.tolist()
        else:
            self._limits = None
        self.reset(self.q0, self.qd0)
        # Load the compiled step now (~0.3 s, once per process: numba links the cached kernels
        # on their first call), not in the first period of a 1 kHz loop. The result is unused.
        rk4_step(self._q, self._qd, self._q, self._q, self._q, self.h, self.model.motor,
                 self.model.payload, self._friction)  # fmt: skip

    def reset(self, q0: ArrayLike, qd0: ArrayLike, t0: float = 0.0) -> None:
        """Put the plant at ``(q0, qd0)`` at time ``t0``; clear the applied torque and counters."""
        n = self.model.n_joints
        # State as tuples of floats: the integrator works on floats (see step()).
        self._q = tuple(as_joint_vector(q0, n, "q0").tolist())
        self._qd = tuple(as_joint_vector(qd0, n, "qd0").tolist())
        self._k = 0
        self._t0 = float(t0)
        self._applied: tuple[float, ...] = (0.0,) * n
        self._accel: tuple[float, ...] = (0.0,) * n
        self.saturated_steps = 0

    @property
    def t(self) -> float:
        """Current time (s): ``t0 + (k h_ns) / 1e9`` with ``h_ns`` the step in integer ns.

        Computed from the step count (no accumulated rounding) and in the same way as a ROS
        node computes elapsed time from integer-nanosecond stamps, so both see the same floats.
        """
        return self._t0 + self._k * self._h_ns / 1e9

    @property
    def state(self) -> PlantState:
        """A copy of the current state."""
        return PlantState(self.t, np.array(self._q), np.array(self._qd))

    @property
    def applied_torque(self) -> NDArray[np.float64]:
        """Torque applied over the last step (after saturation), N m."""
        return np.array(self._applied)

    @property
    def acceleration(self) -> NDArray[np.float64]:
        """Plant acceleration at the start of the last step under the applied torque (oracle)."""
        return np.array(self._accel)

    def step(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Advance one step of ``h`` holding ``tau`` (N m); return the torque actually applied.

        Classic RK4 on (q, q') (:func:`rk4_step`, compiled): the plant's 1 kHz path.

        Raises
        ------
        ValueError
            ``tau`` has the wrong shape or is not finite (nothing is applied).
        PlantDivergedError
            The new state is not finite (the state is left at the last finite value).
        """
        cmd = np.asarray(tau, dtype=float)
        if cmd.shape != (3,):
            raise ValueError(f"torque command must be 3 finite numbers, got {tau!r}")
        u = tuple(cmd.tolist())
        if not (math.isfinite(u[0]) and math.isfinite(u[1]) and math.isfinite(u[2])):
            raise ValueError(f"torque command must be 3 finite numbers, got {tau!r}")
        if self._limits is not None:
            clipped = tuple(min(max(x, -lim), lim) for x, lim in zip(u, self._limits, strict=True))
            if clipped != u:
                self.saturated_steps += 1
                u = clipped
        h = self.h
        t = self.t
        if self.disturbance.name == "zero":
            u0 = um = u1 = u
        else:  # torque minus disturbance at the three distinct stage times of RK4
            u0, um, u1 = (
                tuple(x - d for x, d in zip(u, self.disturbance.torque(ts).tolist(), strict=True))
                for ts in (t, t + 0.5 * h, t + h)
            )
        q_new, qd_new, a = rk4_step(
            self._q, self._qd, u0, um, u1, h, self.model.motor, self.model.payload,
            self._friction,
        )  # fmt: skip
        if not all(map(math.isfinite, q_new + qd_new)):
            raise PlantDivergedError(
                f"plant state became non-finite at t = {t + h:.6f} s "
                f"(last finite q = {list(self._q)}, qd = {list(self._qd)}, tau = {list(u)})",
                t=t + h,
            )
        self._q, self._qd = q_new, qd_new
        self._applied = u
        self._accel = a
        self._k += 1
        return np.array(u)
