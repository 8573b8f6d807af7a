"""In-process closed loop: plant + control law + reference at a fixed period (no ROS).

:func:`simulate` runs the same core objects the ROS nodes use, in one process, and returns a
:class:`SimResult` with time-major arrays (N, n) and the settings used: it is the batched
engine (:mod:`tde_control.experiments.batch`) with one run. Deterministic: the same
arguments give bit-identical results. :func:`tracking_metrics` computes the figures of the
paper's Tables 2-3 (RMS position error per joint) over the whole run and over windows.

Loop timing (docs/conventions.md): at step k (``t_k = k h``) the law receives the measured
state, the reference at ``t_k``, the torque the plant actually applied over step k-1 and, for
``accel_source = true`` only, the plant's acceleration at the start of step k-1. Its torque is
held over ``[t_k, t_k+1)``, or, with ``command_latency_steps = N``, over step k + N: a FIFO of N
commands between law and plant, zeros until N have been sent, exactly as the plant node's
``command_latency_steps`` (the applied torque fed back is then the delayed one). The law
sees the state through the run's sensor (``sensor``, :mod:`sim_plant.sensor`: encoder
quantisation, differenced or filtered velocity, delay), never the plant or the recorded states;
measurement noise (``noise_sd = (sd_q, sd_qd)``) is part of it: each step draws
``standard_normal(2 n)`` (q then q') from ``numpy.random.default_rng(noise_seed)``, and nothing
when both deviations are zero.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.plants import BUILTIN_MODEL, PlantModel
from sim_plant.sensor import IDEAL, SensorSettings, sensor_profile
from tde_control.analysis.metrics import chattering_index
from tde_control.control.differentiator import AccelerationEstimator
from tde_control.control.joint_trajectory import TrajectoryCommand
from tde_control.experiments.batch import DIVERGENCE_LIMIT, LoopRun, SimResult, simulate_batch

__all__ = [
    "DIVERGENCE_LIMIT",
    "SimResult",
    "json_safe",
    "rms_windows",
    "simulate",
    "tracking_metrics",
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
    trajectory_params: Mapping[str, Any] | None = None,
    commanded: TrajectoryCommand | Sequence[TrajectoryCommand] | None = None,
    model: str | PlantModel = BUILTIN_MODEL,
    q0: ArrayLike | None = None,
    effort_limits: ArrayLike | None = None,
    motor_inertia: bool = True,
    payload: float = 0.0,
    friction_scale: float = 1.0,
    friction_coefficients: Mapping[str, float] | None = None,
    noise_sd: tuple[float, float] = (0.0, 0.0),
    noise_seed: int = 0,
    command_latency_steps: int = 0,
    sensor: str | SensorSettings | None = None,
    feed_applied_torque: bool = True,
    accel_estimator: AccelerationEstimator | None = None,
) -> SimResult:
    """Run ``controller`` on the simulated PUMA 560 (paper section 6), or on the arm of a
    model file, for ``duration`` s.

    The batched engine with one run (:func:`~tde_control.experiments.batch.simulate_batch`),
    its traces kept.

    Parameters
    ----------
    controller : str
        A name of :data:`tde_control.control.laws.LAWS`.
    friction : str
        ``"none"`` (paper Case 1) or ``"stribeck"`` (Case 2, eq. 11).
    duration : float
        Simulated seconds (> 0); ``round(duration / h)`` steps.
    trajectory, trajectory_params : str, mapping
        The reference (:data:`~tde_control.control.trajectory.TRAJECTORIES`) and its values
        (``hold``: ``position``; ``sinusoid``: ``amplitude``, ``omega``, ``phase``,
        ``offset``; one per joint).
    commanded : TrajectoryCommand or sequence of them, optional
        Trajectory files' commands
        (:func:`~tde_control.control.joint_trajectory.read_trajectory_file`): ``trajectory``
        until its start time (default t = 0), then the command, as the controller node follows
        a received trajectory (docs/trajectories.md).
    model : str or PlantModel
        ``puma560`` (the built-in AKB model, default), an MJCF or URDF file, or a loaded
        :class:`~sim_plant.plants.PlantModel` (:func:`~sim_plant.plants.load_plant_model`).
    q0 : array_like, optional
        Initial position; default the plant's (the paper's (0.1, 0.05, 0.1) rad on the PUMA,
        ``qpos0`` of a model file).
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
    sensor : str or SensorSettings, optional
        What the law measures (:mod:`sim_plant.sensor`): a profile of ``config/sensors.yaml``
        (``encoder_1e-4``, ...) or the settings; default the plant's true state. Its Gaussian
        noise is ``noise_sd``.
    feed_applied_torque : bool
        Give the law the torque the plant applied (True) rather than let it use its own command.
    accel_estimator : AccelerationEstimator, optional
        An acceleration estimator for the law's TDE in place of the one its ``accel_source``
        names (:func:`~tde_control.control.laws.make_law`); recorded in ``settings`` by its
        ``name``. It sees the batch's arrays, of shape (1, 3).
    """
    run = LoopRun(
        overrides=dict(overrides or {}),
        friction=friction,
        friction_scale=friction_scale,
        friction_coefficients=dict(friction_coefficients or {}),
        payload=payload,
        q0=q0,
        effort_limits=effort_limits,
        noise_sd=noise_sd,
        noise_seed=noise_seed,
        command_latency_steps=command_latency_steps,
        sensor=sensor_profile(sensor) if isinstance(sensor, str) else sensor or IDEAL,
    )
    result = simulate_batch(
        [run], controller, duration, h=h, config=config, disturbance=disturbance,
        trajectory=trajectory, trajectory_params=trajectory_params, commanded=commanded,
        model=model, motor_inertia=motor_inertia,
        feed_applied_torque=feed_applied_torque, accel_estimator=accel_estimator,
        record=(0,), metrics=False,
    )  # fmt: skip
    return result.traces[0]


def _rms(x: NDArray[np.float64]) -> list[float]:
    return (
        [float(v) for v in np.sqrt(np.mean(x**2, axis=0))] if len(x) else [math.nan] * x.shape[-1]
    )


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
    ``chattering_after_1s`` (per joint, N m per sample: ``tde analyze``'s chattering index of
    the commanded torque), ``diverged`` (bool) and ``diverged_at``.
    """
    duration = result.settings.get("duration", float(result.t[-1]) if len(result.t) else 0.0)
    out = rms_windows(result.t, result.error, duration, skip)
    finite_cmd = np.where(np.isfinite(result.tau_cmd), np.abs(result.tau_cmd), np.nan)
    out["peak_torque"] = [float(v) for v in np.nanmax(finite_cmd, axis=0)]
    out["peak_applied"] = [float(v) for v in np.nanmax(np.abs(result.tau_applied), axis=0)]
    out["chattering_after_1s"] = [float(v) for v in chattering_index(result.t, result.tau_cmd)]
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
