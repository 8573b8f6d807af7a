"""B plants of paper eq. 10 advanced together: the plant of the batched engine.

:class:`BatchSimulator` is :class:`~sim_plant.simulator.Simulator` for B independent runs that
may differ in payload, friction coefficients, effort limits and initial state. A compiled loop
over the runs (:mod:`tde_control.compiled`, issue 22) advances each with the single plant's own
RK4 step (:func:`~sim_plant.simulator.rk4_step`, the same model kernels), so every run's
arithmetic is its own: run i of a batch gives the bits of the same run alone.

A run whose state becomes non-finite is not advanced any more (its last finite state is kept)
and flagged in :attr:`BatchSimulator.diverged`; the others go on. Runs can also be frozen by
the caller (``step(tau, active)``), as the loop does with a run whose error diverged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.disturbance import Disturbance, ZeroDisturbance
from sim_plant.friction import Friction, require_uniform, stribeck_coefficients
from sim_plant.puma560 import Puma560
from sim_plant.simulator import rk4_step
from tde_control.compiled import jit
from tde_control.errors import ConfigError

__all__ = ["BatchSimulator", "per_run"]


def per_run(value: ArrayLike, runs: int, name: str, width: int) -> NDArray[np.float64]:
    """``value`` broadcast to (runs, width) (a scalar, one row, or one row per run)."""
    try:
        given = np.asarray(value, dtype=float)
        if width == 1 and given.ndim == 1:
            given = given[:, None]  # one number per run
        arr = np.array(np.broadcast_to(given, (runs, width)))
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"{name} = {value!r}: expected a number, {width} numbers or one row per run"
        ) from err
    return arr


class BatchSimulator:
    """RK4 plants of B runs, step ``h``, zero-order-hold torque, per-run settings.

    Parameters
    ----------
    runs : int
        Number of runs B (>= 1).
    frictions : sequence of Friction
        One friction model per run (:data:`~sim_plant.friction.FRICTION_MODELS`; no friction
        and Stribeck may be mixed).
    payload : array_like
        Point mass at the wrist centre per run (kg, >= 0), or one for all.
    effort_limits : array_like
        Drive limits (N m, > 0) per run and joint, ``inf`` for none; shape (B, 3), (3,) or one
        number.
    q0, qd0 : array_like
        Initial state, (B, 3) or (3,).
    motor_inertia : bool
        As :class:`~sim_plant.puma560.Puma560` (one value for the batch).
    disturbance : Disturbance
        External torque, a function of time only (one for the batch).
    h : float
        Integration step (s), > 0.
    """

    def __init__(
        self,
        runs: int,
        frictions: Sequence[Friction],
        *,
        payload: ArrayLike = 0.0,
        effort_limits: ArrayLike = math.inf,
        q0: ArrayLike = (0.0, 0.0, 0.0),
        qd0: ArrayLike = (0.0, 0.0, 0.0),
        motor_inertia: bool = True,
        disturbance: Disturbance | None = None,
        h: float = 1e-3,
    ) -> None:
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise ConfigError(f"runs = {runs!r}: must be an integer >= 1")
        if len(frictions) != runs:
            raise ConfigError(f"{len(frictions)} friction models for {runs} runs")
        if not (math.isfinite(h) and h > 0.0):
            raise ConfigError(f"h = {h!r}: the integration step must be > 0 (s)")
        self.runs, self.h = runs, float(h)
        self.model = Puma560(motor_inertia=motor_inertia)
        self.disturbance = disturbance or ZeroDisturbance()
        mass = per_run(payload, runs, "payload", 1)[:, 0]
        if not np.all(np.isfinite(mass) & (mass >= 0.0)):
            raise ConfigError(f"payload = {payload!r}: must be finite masses >= 0 (kg)")
        limits = per_run(effort_limits, runs, "effort_limits", 3)
        if np.any(~(limits > 0.0)):
            raise ConfigError(f"effort_limits = {effort_limits!r}: must be > 0 (N m)")
        for f in frictions:
            require_uniform(f)
        coefficients = np.array([stribeck_coefficients(f) for f in frictions])  # (B, 5)
        start_q = per_run(q0, runs, "q0", 3)
        start_qd = per_run(qd0, runs, "qd0", 3)
        if not (np.all(np.isfinite(start_q)) and np.all(np.isfinite(start_qd))):
            raise ConfigError("q0, qd0: must be finite")
        self._limits = np.ascontiguousarray(limits)  # (B, 3)
        self._payload = np.ascontiguousarray(mass, dtype=float)
        self._friction = np.ascontiguousarray(coefficients, dtype=float)  # (B, 5)
        self._state = np.ascontiguousarray(np.vstack((start_q.T, start_qd.T)))  # (6, B)
        self._no_disturbance = np.zeros((3, 3))
        self._flags = (np.zeros(runs, dtype=bool), np.zeros(runs, dtype=bool))  # scratch
        self._accel = np.zeros((runs, 3))
        self._all, self._none = np.ones(runs, dtype=bool), np.zeros(runs, dtype=bool)
        self._all.setflags(write=False)
        self._none.setflags(write=False)
        self.diverged = self._none
        """Runs whose state became non-finite in the last :meth:`step` (kept at its last
        finite value)."""
        self.saturated = self._none
        """Runs whose command was clipped on some joint in the last :meth:`step`."""

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(q, q')`` (rad, rad/s), each of shape (B, 3), new arrays."""
        return self._state[:3].T.copy(), self._state[3:].T.copy()

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions (rad), shape (B, 3), a new array."""
        return self._state[:3].T.copy()

    @property
    def qd(self) -> NDArray[np.float64]:
        """Joint velocities (rad/s), shape (B, 3), a new array."""
        return self._state[3:].T.copy()

    @property
    def acceleration(self) -> NDArray[np.float64]:
        """Acceleration at the start of the last step under the applied torque (oracle)."""
        return self._accel.copy()

    def _stages(self, t: float) -> NDArray[np.float64]:
        """The disturbance torque at RK4's stage times t, t + h/2, t + h, shape (3, 3)."""
        if self.disturbance.name == "zero":
            return self._no_disturbance
        h = self.h
        return np.array([self.disturbance.torque(ts) for ts in (t, t + 0.5 * h, t + h)])

    def step(
        self, tau: ArrayLike, t: float, active: NDArray[np.bool_] | None = None
    ) -> NDArray[np.float64]:
        """Advance the runs in ``active`` (default all) by ``h`` from time ``t`` holding ``tau``
        (N m, shape (B, 3), finite for the active runs); return the torque applied (clipped to
        the limits). The other runs keep their state; so do those that diverge in this step
        (:attr:`diverged`)."""
        cmd = np.ascontiguousarray(tau, dtype=float)
        if cmd.shape != (self.runs, 3):
            raise ValueError(f"torque command must have shape ({self.runs}, 3), got {cmd.shape}")
        on = self._all if active is None else np.ascontiguousarray(active, dtype=bool)
        applied = np.empty_like(cmd)
        saturated, diverged = self._flags
        any_saturated, any_diverged = _step_runs(
            self._state, self._accel, cmd, on, self._stages(t), self.h, self.model.motor,
            self._payload, self._friction, self._limits, applied, saturated, diverged,
        )  # fmt: skip
        # New flag arrays only when a flag is set (the common step allocates none).
        self.saturated = saturated.copy() if any_saturated else self._none
        self.diverged = diverged.copy() if any_diverged else self._none
        return applied


@jit
def _step_runs(
    state: NDArray[np.float64], accel: NDArray[np.float64], cmd: NDArray[np.float64],
    on: NDArray[np.bool_], stages: NDArray[np.float64], h: float,
    motor: tuple[float, float, float], payload: NDArray[np.float64],
    friction: NDArray[np.float64], limits: NDArray[np.float64],
    applied: NDArray[np.float64], saturated: NDArray[np.bool_], diverged: NDArray[np.bool_],
) -> tuple[bool, bool]:  # fmt: skip
    """:meth:`BatchSimulator.step`, run by run: clip each command to its limits (``applied``,
    ``saturated``), and advance each active run with :func:`~sim_plant.simulator.rk4_step`
    (``state`` (6, B) and ``accel`` (B, 3) in place), unless its new state is not finite
    (``diverged``). Returns whether any run saturated, whether any diverged."""
    saturated[:] = False
    diverged[:] = False
    for i in range(cmd.shape[0]):
        c0 = min(max(cmd[i, 0], -limits[i, 0]), limits[i, 0])
        c1 = min(max(cmd[i, 1], -limits[i, 1]), limits[i, 1])
        c2 = min(max(cmd[i, 2], -limits[i, 2]), limits[i, 2])
        applied[i, 0], applied[i, 1], applied[i, 2] = c0, c1, c2
        if not on[i]:
            continue
        saturated[i] = c0 != cmd[i, 0] or c1 != cmd[i, 1] or c2 != cmd[i, 2]
        u0 = (c0 - stages[0, 0], c1 - stages[0, 1], c2 - stages[0, 2])
        um = (c0 - stages[1, 0], c1 - stages[1, 1], c2 - stages[1, 2])
        u1 = (c0 - stages[2, 0], c1 - stages[2, 1], c2 - stages[2, 2])
        f = friction[i]
        q_new, qd_new, a = rk4_step(
            (state[0, i], state[1, i], state[2, i]), (state[3, i], state[4, i], state[5, i]),
            u0, um, u1, h, motor, payload[i], (f[0], f[1], f[2], f[3], f[4]),
        )  # fmt: skip
        new = (q_new[0], q_new[1], q_new[2], qd_new[0], qd_new[1], qd_new[2])
        finite = True
        for x in new:
            finite = finite and math.isfinite(x)
        if not finite:
            diverged[i] = True
            continue
        for j in range(6):
            state[j, i] = new[j]
        accel[i, 0], accel[i, 1], accel[i, 2] = a[0], a[1], a[2]
    return saturated.any(), diverged.any()
