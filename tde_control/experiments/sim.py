"""In-process closed loop: plant + control law + reference at a fixed period (no ROS).

:func:`simulate` runs the same core objects the ROS nodes use, in one process, and returns a
:class:`SimResult` with time-major arrays (N, 3) and the settings used. Deterministic: the same
arguments give bit-identical results. :func:`tracking_metrics` computes the figures of the
paper's Tables 2-3 (RMS position error per joint) over the whole run and over windows.

Loop timing (docs/conventions.md): at step k (``t_k = k h``) the law receives the measured
state, the reference at ``t_k``, the torque the plant actually applied over step k-1 and, for
``accel_source = true`` only, the plant's acceleration at the start of step k-1. Its torque is
held over ``[t_k, t_k+1)``, or, with ``command_latency_steps = N``, over step k + N: a FIFO of N
commands between law and plant, zeros until N have been sent, exactly as the plant node's
``command_latency_steps`` (the applied torque fed back is then the delayed one). Measurement
noise (``noise_sd = (sd_q, sd_qd)``) is added to what the law sees, never to the plant or the
recorded states: each step draws ``standard_normal(6)`` (q then q') from
``numpy.random.default_rng(noise_seed)``, and nothing when both deviations are zero.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.disturbance import make_disturbance
from sim_plant.friction import make_friction
from sim_plant.puma560 import MASS_MATRIX_EIGENVALUE_BOUNDS, Puma560
from sim_plant.simulator import PAPER_INITIAL_POSITION, Simulator
from tde_control.control.differentiator import AccelerationEstimator
from tde_control.control.laws import make_law
from tde_control.control.tde import tde_stability_bound
from tde_control.control.trajectory import make_trajectory
from tde_control.errors import ConfigError, PlantDivergedError

__all__ = [
    "DIVERGENCE_LIMIT",
    "SimResult",
    "json_safe",
    "rms_windows",
    "simulate",
    "tracking_metrics",
]

DIVERGENCE_LIMIT = math.pi
"""A run has diverged when any |e| exceeds this (rad) or the state or torque is not finite."""


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`simulate`. Arrays are time-major; row k is the sample at ``t[k]``.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s) at which the law was called.
    q, qd : ndarray, shape (N, 3)
        Measured positions (rad) and velocities (rad/s).
    ref_q, ref_qd, ref_qdd : ndarray, shape (N, 3)
        Reference at ``t``.
    tau_cmd, tau_applied : ndarray, shape (N, 3)
        Torque commanded at ``t[k]`` and applied over ``[t[k], t[k] + h)`` (after saturation).
    success : bool
        False if the run diverged.
    message : str
        Why it stopped early, or ``"completed"``.
    diverged_at : float or None
        Time (s) of divergence.
    settings : dict
        Everything needed to reproduce the run (law parameters included).
    warnings : tuple of str
        E.g. the TDE gain breaking the stability bound of this plant.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    ref_q: NDArray[np.float64]
    ref_qd: NDArray[np.float64]
    ref_qdd: NDArray[np.float64]
    tau_cmd: NDArray[np.float64]
    tau_applied: NDArray[np.float64]
    success: bool
    message: str
    diverged_at: float | None
    settings: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def error(self) -> NDArray[np.float64]:
        """Position tracking error ``q - q_ref`` (rad), shape (N, 3)."""
        return self.q - self.ref_q


def _tde_warnings(law_params: Mapping[str, Any], model: Puma560) -> list[str]:
    """Warn when the TDE gain breaks alpha < 2 lambda_min (or 4/3 with the second TDE)."""
    if "alpha" not in law_params or "second_tde" not in law_params:
        return []
    if model.motor_inertia:
        lam_min = MASS_MATRIX_EIGENVALUE_BOUNDS[0]
    else:
        grid = np.linspace(-math.pi, math.pi, 61)
        lam_min = min(
            float(np.linalg.eigvalsh(model.mass_matrix((0.0, a, b))).min())
            for a in grid
            for b in grid
        )
    bound = tde_stability_bound(lam_min, law_params["second_tde"])
    alpha = max(law_params["alpha"])
    if alpha < bound:
        return []
    kind = "extrapolating (second) TDE" if law_params["second_tde"] else "TDE"
    return [
        f"alpha = {alpha:g} breaks the {kind} stability bound {bound:.4g} of this plant "
        f"(lambda_min(M) = {lam_min:.4g} kg m^2): expect divergence"
    ]


def simulate(
    controller: str = "fotsmc_pid",
    friction: str = "stribeck",
    duration: float = 20.0,
    *,
    h: float = 1e-3,
    overrides: Mapping[str, Any] | None = None,
    config: str | None = None,
    disturbance: str = "zero",
    trajectory: str = "paper",
    q0: ArrayLike = PAPER_INITIAL_POSITION,
    effort_limits: ArrayLike | None = None,
    motor_inertia: bool = True,
    payload: float = 0.0,
    friction_scale: float = 1.0,
    friction_coefficients: Mapping[str, float] | None = None,
    noise_sd: tuple[float, float] = (0.0, 0.0),
    noise_seed: int = 0,
    command_latency_steps: int = 0,
    feed_applied_torque: bool = True,
    accel_estimator: AccelerationEstimator | None = None,
) -> SimResult:
    """Run ``controller`` on the simulated PUMA 560 for ``duration`` s (paper section 6).

    Parameters
    ----------
    controller : str
        A name of :data:`tde_control.control.laws.LAWS`.
    friction : str
        ``"none"`` (paper Case 1) or ``"stribeck"`` (Case 2, eq. 11).
    duration : float
        Simulated seconds (> 0); ``round(duration / h)`` steps.
    overrides : mapping, optional
        Law parameters replacing those of ``config/controllers.yaml``.
    effort_limits : array_like, optional
        Per-joint drive limits (N m); ``None`` = unlimited as in the paper.
    payload : float
        Point mass at the wrist centre (kg, default 0; the PUMA 560's rated payload is 2.5),
        unknown to the laws (:class:`~sim_plant.puma560.Puma560`).
    friction_scale : float
        Stribeck only: multiplies the torque levels b0, b1, b2 of eq. 11 (>= 0; default 1).
    friction_coefficients : mapping, optional
        Stribeck only: any of eq. 11's ``b0, b1, b2, psi1, psi2`` in place of Case 2's (the
        scale then applies to the b's given here).
    noise_sd : (float, float)
        Standard deviations of the measurement noise on q (rad) and q' (rad/s), seen by the law
        only; ``noise_seed`` seeds it (module docstring).
    command_latency_steps : int
        Commands applied this many steps late (>= 0), as the plant node's parameter.
    feed_applied_torque : bool
        Give the law the torque the plant applied (True) rather than let it use its own command.
    accel_estimator : AccelerationEstimator, optional
        An acceleration estimator for the law's TDE in place of the one its ``accel_source``
        names (:func:`~tde_control.control.laws.make_law`); recorded in ``settings`` by its
        ``name``.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration = {duration!r}: must be > 0 (s)")
    latency = _count("command_latency_steps", command_latency_steps)
    sd_q, sd_qd = _noise(noise_sd)
    law = make_law(controller, h, overrides, config, accel_estimator=accel_estimator)
    model = Puma560(motor_inertia=motor_inertia, payload=payload)
    traj = make_trajectory(trajectory)
    plant = Simulator(
        model=model,
        friction=make_friction(friction, friction_scale, **dict(friction_coefficients or {})),
        disturbance=make_disturbance(disturbance),
        h=h,
        effort_limits=effort_limits,
        q0=q0,
    )
    n = round(duration / h)
    shape = (n, 3)
    t = np.empty(n)
    q, qd = np.empty(shape), np.empty(shape)
    ref_q, ref_qd, ref_qdd = np.empty(shape), np.empty(shape), np.empty(shape)
    tau_cmd, tau_applied = np.empty(shape), np.empty(shape)
    tau_prev = np.zeros(3)
    accel_prev = np.zeros(3)
    fifo: deque[NDArray[np.float64]] = deque(np.zeros(3) for _ in range(latency))
    rng = np.random.default_rng(noise_seed) if sd_q or sd_qd else None
    message, diverged_at, done = "completed", None, n
    for k in range(n):
        st = plant.state
        ref = traj.evaluate(st.t)
        q_seen, qd_seen = st.q, st.qd
        if rng is not None:
            z = rng.standard_normal(6)
            q_seen, qd_seen = st.q + sd_q * z[:3], st.qd + sd_qd * z[3:]
        tau = law.step(q_seen, qd_seen, ref, tau_prev if feed_applied_torque else None, accel_prev)
        t[k], q[k], qd[k] = st.t, st.q, st.qd
        ref_q[k], ref_qd[k], ref_qdd[k] = ref.q, ref.qd, ref.qdd
        tau_cmd[k] = tau
        if np.abs(st.q - ref.q).max() > DIVERGENCE_LIMIT:
            message = f"diverged: |e| > {DIVERGENCE_LIMIT:.4g} rad at t = {st.t:.3f} s"
        elif not np.all(np.isfinite(tau)):
            message = f"diverged: non-finite torque at t = {st.t:.3f} s"
        else:
            if latency:
                fifo.append(tau)
                tau = fifo.popleft()
            try:
                tau_prev = plant.step(tau)
            except PlantDivergedError as err:
                message = f"diverged: {err}"
            else:
                tau_applied[k] = tau_prev
                accel_prev = plant.acceleration
                continue
        tau_applied[k] = np.nan
        diverged_at, done = st.t, k + 1
        break
    settings = {
        "controller": controller,
        "friction": friction,
        "duration": duration,
        "h": h,
        "steps": done,
        "disturbance": disturbance,
        "trajectory": trajectory,
        "q0": list(np.asarray(q0, float)),
        "effort_limits": None if effort_limits is None else list(np.asarray(effort_limits, float)),
        "motor_inertia": motor_inertia,
        "payload": payload,
        "friction_scale": friction_scale,
        "friction_coefficients": dict(friction_coefficients or {}),
        "noise_sd": [sd_q, sd_qd],
        "noise_seed": noise_seed,
        "command_latency_steps": latency,
        "feed_applied_torque": feed_applied_torque,
        "accel_estimator": None if accel_estimator is None else accel_estimator.name,
        "law_params": {k: list(v) if isinstance(v, tuple) else v for k, v in law.params.items()},
    }
    return SimResult(
        t=t[:done], q=q[:done], qd=qd[:done],
        ref_q=ref_q[:done], ref_qd=ref_qd[:done], ref_qdd=ref_qdd[:done],
        tau_cmd=tau_cmd[:done], tau_applied=tau_applied[:done],
        success=diverged_at is None, message=message, diverged_at=diverged_at,
        settings=settings, warnings=tuple(_tde_warnings(law.params, model)),
    )  # fmt: skip


def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"{name} = {value!r}: must be an integer >= 0")
    return int(value)


def _noise(noise_sd: Any) -> tuple[float, float]:
    try:
        sd_q, sd_qd = (float(v) for v in noise_sd)
    except (TypeError, ValueError):
        raise ConfigError(
            f"noise_sd = {noise_sd!r}: must be two standard deviations (q in rad, q' in rad/s)"
        ) from None
    if not all(math.isfinite(v) and v >= 0.0 for v in (sd_q, sd_qd)):
        raise ConfigError(f"noise_sd = {noise_sd!r}: standard deviations must be finite, >= 0")
    return sd_q, sd_qd


def _rms(x: NDArray[np.float64]) -> list[float]:
    return [float(v) for v in np.sqrt(np.mean(x**2, axis=0))] if len(x) else [math.nan] * 3


def rms_windows(
    t: NDArray[np.float64],
    e: NDArray[np.float64],
    duration: float,
    skip: tuple[float, ...] = (1.0, 2.0),
) -> dict[str, Any]:
    """RMS per joint of the error ``e`` (N, 3) sampled at ``t`` (s, from 0) over the windows of
    Tables 2-3: ``rms`` (whole run), ``rms_second_half`` (``t >= duration / 2``),
    ``rms_after_<s>s`` (``t >= s``) and ``rms_sum`` (sum over joints of ``rms``)."""
    out: dict[str, Any] = {"rms": _rms(e), "rms_second_half": _rms(e[t >= 0.5 * duration])}
    for s in skip:
        out[f"rms_after_{s:g}s"] = _rms(e[t >= s])
    out["rms_sum"] = float(sum(out["rms"]))
    return out


def tracking_metrics(result: SimResult, skip: tuple[float, ...] = (1.0, 2.0)) -> dict[str, Any]:
    """RMS position error per joint (rad) over the run and windows, peak torque, divergence.

    Keys: ``rms`` (whole run), ``rms_second_half`` (``t >= duration / 2``), ``rms_after_<s>s``
    for each ``skip`` (``t >= s``), ``rms_sum`` (sum over joints of ``rms``, as the tables'
    last column), ``peak_torque`` (max |commanded torque| per joint, N m), ``peak_applied``,
    ``diverged`` (bool) and ``diverged_at``.
    """
    duration = result.settings.get("duration", float(result.t[-1]) if len(result.t) else 0.0)
    out = rms_windows(result.t, result.error, duration, skip)
    finite_cmd = np.where(np.isfinite(result.tau_cmd), np.abs(result.tau_cmd), np.nan)
    out["peak_torque"] = [float(v) for v in np.nanmax(finite_cmd, axis=0)]
    out["peak_applied"] = [float(v) for v in np.nanmax(np.abs(result.tau_applied), axis=0)]
    out["diverged"] = not result.success
    out["diverged_at"] = result.diverged_at
    return out


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN/inf floats replaced by None (standard JSON), tuples as lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj
