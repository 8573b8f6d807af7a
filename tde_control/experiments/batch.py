"""The batched engine: B closed loops (plant + law + reference) advanced together, no ROS.

:func:`simulate_batch` runs B independent loops with a leading batch axis: the plant
(:class:`~sim_plant.batch.BatchSimulator`), the TDE front end, the differentiators, both
Grünwald-Letnikov memories and every law of :data:`~tde_control.control.laws.LAWS` take states
of shape (B, 3) and per-run parameters (gains, orders, friction, limits, payload, initial
state, noise, latency: :class:`LoopRun`). It is the one implementation of the in-process loop:
:func:`~tde_control.experiments.sim.simulate` is its B = 1 case.

Independence. Each run's arithmetic is element-wise, or its own matrix-vector product (the GL
sums, numpy's stacked ``matmul``), so run i of any batch is bit for bit the run alone (the
test draws 64 random settings over every law; docs/batch.md says where numpy could break it:
nowhere on the machines measured). A run that diverges is frozen (its plant stops, its
samples are no longer counted) and flagged, while the others go on.

Loop timing and sensing: as :mod:`tde_control.experiments.sim` describes (commands through a
FIFO of ``command_latency_steps``; what the law sees from :class:`~sim_plant.sensor.Sensor`:
encoder quantisation, differenced or filtered velocity, delay, and noise drawn per step from
the run's own generator seeded by ``noise_seed``, ``standard_normal(2 n)`` per step, drawn in
blocks of the same stream).

Memory. Without traces a batch keeps O(B) numbers (the running sums of
:class:`~tde_control.experiments.running_metrics.RunningMetrics`, the laws' states and the
bounded GL buffers, ~0.3 MB per run and operator); traces only for the runs in ``record``,
every ``decimate``-th sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.disturbance import make_disturbance
from sim_plant.friction import make_friction
from sim_plant.plants import BUILTIN_MODEL, PlantModel, load_plant_model
from sim_plant.puma560 import Puma560
from sim_plant.sensor import IDEAL, Sensor, SensorSettings
from sim_plant.simulator import as_joint_vector
from tde_control.compiled import COMPILE_AFTER_STEPS, compile_kernels, flat, jit
from tde_control.control.differentiator import AccelerationEstimator
from tde_control.control.joint_trajectory import TrajectoryCommand, commanded_reference
from tde_control.control.laws import is_model_based, law_class, make_law
from tde_control.control.laws.base import law_gain_limit
from tde_control.control.parameters import load_law_param_sets
from tde_control.control.tde import tde_gain_margin, tde_stability_bound
from tde_control.control.trajectory import trajectory_for_joints
from tde_control.errors import ConfigError, RunInterrupted
from tde_control.experiments.running_metrics import RunningMetrics

__all__ = ["DIVERGENCE_LIMIT", "BatchResult", "LoopRun", "SimResult", "simulate_batch"]

DIVERGENCE_LIMIT = math.pi
"""A run has diverged when any |e| exceeds this (rad) or the state or torque is not finite."""


@dataclass(frozen=True)
class SimResult:
    """Outcome of one closed loop. Arrays are time-major; row k is the sample at ``t[k]``.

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


@dataclass(frozen=True)
class LoopRun:
    """The settings of one loop that may differ from run to run within a batch.

    ``overrides`` are law parameters (over ``config/controllers.yaml``; the structural ones,
    bool and choice, must be equal across a batch); the others are those of
    :func:`~tde_control.experiments.sim.simulate` of the same names (``q0`` None: the
    plant's default, the paper's initial position on the PUMA 560).
    """

    overrides: Mapping[str, Any] = field(default_factory=dict)
    friction: str = "stribeck"
    friction_scale: float = 1.0
    friction_coefficients: Mapping[str, float] = field(default_factory=dict)
    payload: float = 0.0
    q0: ArrayLike | None = None
    effort_limits: ArrayLike | None = None
    noise_sd: tuple[float, float] = (0.0, 0.0)
    noise_seed: int = 0
    command_latency_steps: int = 0
    sensor: SensorSettings = IDEAL
    """Encoders, velocity source and delay (:mod:`sim_plant.sensor`; its noise is ``noise_sd``)."""

    def sensor_settings(self) -> SensorSettings:
        """The run's sensor with its noise."""
        return replace(self.sensor, noise_sd=_noise(self.noise_sd))


@dataclass(frozen=True)
class BatchResult:
    """Outcome of :func:`simulate_batch`: per-run metrics, and traces of the recorded runs.

    Attributes
    ----------
    metrics : dict of ndarray
        :meth:`RunningMetrics.result` (arrays of shape (B, 3) or (B,)); empty when
        ``metrics=False``.
    diverged_at : ndarray, shape (B,)
        Time (s) of divergence, NaN for runs that completed.
    messages : tuple of str
        Per run: ``"completed"`` or why it stopped.
    steps : ndarray of int, shape (B,)
        Samples per run (up to and including the diverging one).
    traces : dict of int to SimResult
        The runs of ``record`` (every ``decimate``-th sample).
    """

    metrics: dict[str, NDArray[Any]]
    diverged_at: NDArray[np.float64]
    messages: tuple[str, ...]
    steps: NDArray[np.int64]
    traces: dict[int, SimResult]


def tde_warnings(
    law_params: Mapping[str, Any], arm: PlantModel, sensor: SensorSettings = IDEAL, h: float = 1e-3
) -> list[str]:
    """Warn when the TDE gain breaks alpha < 2 lambda_min (or 4/3 with the second TDE), or the
    lower bound that the sensor's and the estimator's lag leave (:mod:`tde_control.control.lag`)."""
    if "alpha" not in law_params or "second_tde" not in law_params:
        return []
    lag_free = _lag_free_warnings(law_params, arm)
    if lag_free:
        return lag_free
    second = bool(law_params["second_tde"])
    limit = law_gain_limit(law_params, sensor.transfer(h), h, arm.n_joints)
    if limit is None or limit >= tde_stability_bound(1.0, second) * (1.0 - 1e-6):
        return []  # (nonlinear, or the lag leaves the lag-free bound, checked above)
    alpha = np.broadcast_to(np.asarray(law_params["alpha"], float), (arm.n_joints,))
    margin = tde_gain_margin(arm.mass_matrix_samples(), alpha, second, limit) if limit else 0.0
    if margin > 1.0:
        return []
    kind = "extrapolating (second) TDE" if second else "TDE"
    return [
        f"through this sensor and accel_source {law_params['accel_source']} the {kind} is stable "
        f"for alpha < {limit:.3g} lambda_min only (margin {margin:.3g}, tde robot check): "
        "expect divergence"
    ]


def _lag_free_warnings(law_params: Mapping[str, Any], arm: PlantModel) -> list[str]:
    kind = "extrapolating (second) TDE" if law_params["second_tde"] else "TDE"
    gains = law_params["alpha"]
    if len(set(gains)) > 1:  # per-joint gains: the margin over the arm's inertia samples
        margin = tde_gain_margin(arm.mass_matrix_samples(), gains, law_params["second_tde"])
        if margin > 1.0:
            return []
        return [
            f"alpha = {list(gains)} breaks the {kind} stability bound of this plant in part of "
            f"its workspace (stable everywhere only scaled by less than {margin:.4g}, "
            "tde robot check): expect divergence where the arm goes there"
        ]
    lam_min = arm.lambda_min()
    bound = tde_stability_bound(lam_min, law_params["second_tde"])
    alpha = max(gains)
    if alpha < bound:
        return []
    return [
        f"alpha = {alpha:g} breaks the {kind} stability bound {bound:.4g} of this plant "
        f"(lambda_min(M) = {lam_min:.4g} kg m^2): expect divergence"
    ]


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


def _limits(value: ArrayLike | None, n: int) -> NDArray[np.float64]:
    """Per-joint drive limits (N m, > 0), ``inf`` for none."""
    if value is None:
        return np.full(n, math.inf)
    limits = as_joint_vector(value, n, "effort_limits")
    if np.any(limits <= 0.0):
        raise ConfigError(f"effort_limits = {value!r}: must be > 0 (N m)")
    return limits


class _Latency:
    """Per-run command FIFOs of ``command_latency_steps`` (zeros until that many were sent)."""

    def __init__(self, steps: NDArray[np.int64], n: int) -> None:
        self.steps = steps
        self.size = int(steps.max()) + 1
        self.ring = np.zeros((self.size, len(steps), n))
        self.rows = np.arange(len(steps))

    def delay(self, k: int, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Push the commands of step k; return those applied over step k."""
        if self.size == 1:
            return tau
        self.ring[k % self.size] = tau
        out = self.ring[(k - self.steps) % self.size, self.rows]
        return np.where((k >= self.steps)[:, None], out, 0.0)


def simulate_batch(
    runs: Sequence[LoopRun],
    controller: str = "fotsmc_pid",
    duration: float = 20.0,
    *,
    h: float = 1e-3,
    config: str | None = None,
    disturbance: str = "zero",
    trajectory: str = "paper",
    trajectory_params: Mapping[str, Any] | None = None,
    commanded: TrajectoryCommand | Sequence[TrajectoryCommand] | None = None,
    model: str | PlantModel = BUILTIN_MODEL,
    motor_inertia: bool = True,
    feed_applied_torque: bool = True,
    accel_estimator: AccelerationEstimator | None = None,
    record: Sequence[int] = (),
    decimate: int = 1,
    metrics: bool = True,
    skip: tuple[float, ...] = (1.0, 2.0),
) -> BatchResult:
    """Run ``len(runs)`` closed loops of ``controller`` together for ``duration`` s.

    The shared arguments are those of :func:`~tde_control.experiments.sim.simulate`; the
    per-run ones are the fields of each :class:`LoopRun`. ``record`` lists the runs whose
    traces are kept (every ``decimate``-th sample), ``metrics`` keeps the running metrics of
    every run (:class:`~tde_control.experiments.running_metrics.RunningMetrics`, windows
    ``skip``). ``model`` is the plant (:func:`~sim_plant.plants.load_plant_model`: the name
    ``puma560`` or a model file, or a loaded :class:`~sim_plant.plants.PlantModel` with its
    joints chosen); its number of joints n sets the shape of every vector. ``commanded``: one
    or more trajectories (:func:`~tde_control.control.joint_trajectory.read_trajectory_file`)
    that replace ``trajectory`` from their start times on, as the controller node follows
    received ones (:func:`~tde_control.control.joint_trajectory.commanded_reference`).

    Raises
    ------
    ConfigError
        A bad setting of any run (the message names it), or structural law parameters that
        differ within the batch.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(f"duration = {duration!r}: must be > 0 (s)")
    runs = list(runs)
    if not runs:
        raise ConfigError("a batch needs at least one run")
    b = len(runs)
    if b * round(duration / h) >= COMPILE_AFTER_STEPS:
        compile_kernels()  # (a shorter run costs less as Python than loading the compiled code)
    arm = (
        load_plant_model(model, h=h, motor_inertia=motor_inertia)
        if isinstance(model, str)
        else model
    )
    nj = arm.n_joints
    latency = _Latency(np.array([_count("command_latency_steps", r.command_latency_steps)
                                 for r in runs]), nj)  # fmt: skip
    sensor = Sensor([r.sensor_settings() for r in runs], [r.noise_seed for r in runs], nj, h)
    decimate = _count("decimate", decimate) or 1
    recorded = sorted({int(i) for i in record})
    if any(not 0 <= i < b for i in recorded):
        raise ConfigError(f"record = {list(record)!r}: run indices must be in [0, {b})")
    law = make_law(controller, h, [dict(r.overrides) for r in runs], config,
                   accel_estimator=accel_estimator, n_joints=nj,
                   nominal_model=arm.nominal() if is_model_based(law_class(controller))
                   else None)  # fmt: skip
    limits = np.array([_limits(r.effort_limits, nj) for r in runs])
    plant = arm.batch(
        b,
        [make_friction(r.friction, r.friction_scale, **dict(r.friction_coefficients))
         for r in runs],
        payload=[Puma560(payload=r.payload).payload for r in runs],
        effort_limits=limits,
        q0=np.array([arm.default_q0 if r.q0 is None else as_joint_vector(r.q0, nj, "q0")
                     for r in runs]),
        disturbance=make_disturbance(disturbance, n_joints=nj),
        h=h,
        oracle_acceleration=law.params.get("accel_source") == "true",
    )  # fmt: skip
    starts = plant.q  # hold without a position holds the initial one (the same in every run)
    traj = trajectory_for_joints(
        trajectory, dict(trajectory_params or {}), nj,
        first_position=starts[0] if np.all(starts == starts[0]) else None,
    )  # fmt: skip
    if commanded is not None:
        traj = commanded_reference(traj, commanded, arm.joint_names)
    h_ns = round(h * 1e9)
    if h_ns < 1 or abs(h_ns - h * 1e9) > 1e-6:
        raise ConfigError(f"h = {h!r}: must be a whole number of nanoseconds")
    n = round(duration / h)
    running = (
        RunningMetrics(b, duration, skip=skip, effort_limits=limits, n_joints=nj)
        if metrics
        else None
    )
    kept = (n + decimate - 1) // decimate
    trace = {  # per recorded run, (kept, R, n); the reference is the same for every run
        name: np.full((kept, len(recorded), nj), np.nan)
        for name in ("q", "qd", "tau_cmd", "tau_applied")
    }
    reference = {name: np.empty((kept, nj)) for name in ("ref_q", "ref_qd", "ref_qdd")}
    t_trace = np.empty(kept)
    active = np.ones(b, dtype=bool)
    diverged_at = np.full(b, np.nan)
    steps = np.full(b, n, dtype=np.int64)
    messages = ["completed"] * b
    tau_prev = np.zeros((b, nj))
    accel_prev = np.zeros((b, nj))
    take = None if recorded == list(range(b)) else recorded  # None: every run
    everyone = True  # no run has stopped yet
    nobody = np.zeros(b, dtype=bool)
    k = 0  # (the step an interrupt lands in)
    try:
        with np.errstate(all="ignore"):  # a diverging run may overflow; it is flagged below
            for k in range(n):
                t = k * h_ns / 1e9
                ref = traj.evaluate(t)
                q, qd = plant.state()
                q_seen, qd_seen = sensor.measure(k, q, qd)
                tau = law.step(
                    q_seen, qd_seen, ref, tau_prev if feed_applied_torque else None, accel_prev
                )
                if everyone and _sound(q, ref.q, tau, DIVERGENCE_LIMIT):
                    going, far, blown = active, nobody, nobody  # all on and sound: the common case
                else:
                    far = active & (np.abs(q - ref.q).max(axis=1) > DIVERGENCE_LIMIT)
                    blown = active & ~far & ~np.isfinite(tau).all(axis=1)
                    going = active & ~far & ~blown
                applied = plant.step(latency.delay(k, tau), t, going)
                stopped = plant.diverged if far is nobody else far | blown | plant.diverged
                any_stopped = np.count_nonzero(stopped) > 0  # (cheaper than .any() on B = 1)
                tau_applied = (
                    np.where(stopped[:, None], np.nan, applied) if any_stopped else applied
                )
                if running is not None:
                    running.update(t, q - ref.q, tau, tau_applied, active)
                if recorded and k % decimate == 0:
                    row = k // decimate
                    t_trace[row] = t
                    for name, value in (("q", q), ("qd", qd), ("tau_cmd", tau),
                                        ("tau_applied", tau_applied)):  # fmt: skip
                        trace[name][row] = value if take is None else value[take]
                    reference["ref_q"][row], reference["ref_qd"][row] = ref.q, ref.qd
                    reference["ref_qdd"][row] = ref.qdd
                if any_stopped:
                    for i in np.flatnonzero(stopped):
                        messages[i] = _divergence_message(far[i], blown[i], plant, i, t, h, applied)
                    diverged_at[stopped] = t
                    steps[stopped] = k + 1
                    active = active & ~stopped
                    everyone = False
                    if not active.any():
                        break
                tau_prev = applied
                accel_prev = plant.acceleration
    except KeyboardInterrupt:
        # Ctrl-C: say how far the run got (tde sim prints it and exits 130)
        raise RunInterrupted(k * h_ns / 1e9, duration) from None
    result = running.result(diverged_at) if running is not None else {}
    params = load_law_param_sets(
        controller, law_class(controller).SPECS, [runs[i].overrides for i in recorded], config,
        nj,
    )  # fmt: skip
    shared = {
        "controller": controller, "duration": duration, "h": h, "disturbance": disturbance,
        "trajectory": trajectory, "motor_inertia": motor_inertia, "arm": arm,
        "trajectory_params": dict(trajectory_params or {}),
        "commanded": None if commanded is None else [
            c.as_dict() for c in ([commanded] if isinstance(commanded, TrajectoryCommand)
                                  else commanded)
        ],
        "feed_applied_torque": feed_applied_torque,
        "accel_estimator": None if accel_estimator is None else accel_estimator.name,
    }  # fmt: skip
    traces = {}
    for j, i in enumerate(recorded):
        rows = (int(steps[i]) + decimate - 1) // decimate
        columns = {name: np.ascontiguousarray(value[:rows, j]) for name, value in trace.items()}
        columns.update({name: value[:rows].copy() for name, value in reference.items()})
        traces[i] = _trace_result(
            runs[i], params[j], shared, t_trace[:rows].copy(), columns, int(steps[i]),
            decimate, messages[i], float(diverged_at[i]),
        )  # fmt: skip
    return BatchResult(result, diverged_at, tuple(messages), steps, traces)


@jit
def _sound(q, ref_q, tau, limit):  # type: ignore[no-untyped-def]
    """Whether every error ``|q - ref_q| <= limit`` (a NaN error is not) and every torque is
    finite: the check of the common step, ``np.abs(q - ref_q).max() <= limit and
    np.isfinite(tau).all()`` in one call (``q`` (B, n) or (n,), ``ref_q`` (n,))."""
    q_f, tau_f = flat(q), flat(tau)
    n = ref_q.size
    for i in range(q_f.size):
        if not abs(q_f[i] - ref_q[i % n]) <= limit:
            return False
    for i in range(tau_f.size):  # noqa: SIM110 (a loop: what numba compiles)
        if not math.isfinite(tau_f[i]):
            return False
    return True


def _divergence_message(
    far: bool, blown: bool, plant: Any, i: int, t: float, h: float, applied: Any
) -> str:
    """The reason a run stopped, worded as the single-run loop has always worded it."""
    if far:
        return f"diverged: |e| > {DIVERGENCE_LIMIT:.4g} rad at t = {t:.3f} s"
    if blown:
        return f"diverged: non-finite torque at t = {t:.3f} s"
    return (
        f"diverged: plant state became non-finite at t = {t + h:.6f} s "
        f"(last finite q = {plant.q[i].tolist()}, qd = {plant.qd[i].tolist()}, "
        f"tau = {applied[i].tolist()})"
    )


def _sensor_dict(sensor: SensorSettings) -> dict[str, Any]:
    """A run's sensor as its settings record it (the keys of a robot file's plant section)."""
    r = sensor.encoder_resolution
    return {
        "encoder_resolution": list(r) if isinstance(r, tuple) else r,
        "velocity_source": sensor.velocity_source,
        "velocity_cutoff_hz": sensor.velocity_cutoff_hz,
        "sensor_delay_steps": sensor.delay_steps,
    }


def _trace_result(
    run: LoopRun,
    params: dict[str, Any],
    shared: dict[str, Any],
    t: NDArray[np.float64],
    columns: dict[str, NDArray[np.float64]],
    steps: int,
    decimate: int,
    message: str,
    diverged_at: float,
) -> SimResult:
    """A recorded run (its traces ``columns``, law parameters ``params``, the batch's
    ``shared`` settings) as a :class:`SimResult`."""
    sd_q, sd_qd = _noise(run.noise_sd)
    limits = run.effort_limits
    arm = shared["arm"]
    q0 = arm.default_q0 if run.q0 is None else run.q0
    settings: dict[str, Any] = {
        "controller": shared["controller"],
        "friction": run.friction,
        "duration": shared["duration"],
        "h": shared["h"],
        "steps": steps,
        "disturbance": shared["disturbance"],
        "trajectory": shared["trajectory"],
        "q0": list(np.asarray(q0, float)),
        "effort_limits": None if limits is None else list(np.asarray(limits, float)),
        "motor_inertia": shared["motor_inertia"],
        "payload": run.payload,
        "friction_scale": run.friction_scale,
        "friction_coefficients": dict(run.friction_coefficients),
        "noise_sd": [sd_q, sd_qd],
        "noise_seed": run.noise_seed,
        "command_latency_steps": int(run.command_latency_steps),
        **({} if run.sensor == IDEAL else {"sensor": _sensor_dict(run.sensor)}),
        "feed_applied_torque": shared["feed_applied_torque"],
        "accel_estimator": shared["accel_estimator"],
        "law_params": {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()},
    }
    if decimate > 1:
        settings["decimate"] = decimate
    if arm.name != BUILTIN_MODEL:  # the PUMA's settings stay as they were before model files
        settings["model"] = str(arm.path)
        settings["joints"] = list(arm.joint_names)
        settings["integrator"] = arm.integrator
    if shared["commanded"] is not None:
        settings["commanded_trajectory"] = shared["commanded"]
    if shared["trajectory_params"]:
        settings["trajectory_params"] = {
            k: list(v) if isinstance(v, list | tuple) else v
            for k, v in shared["trajectory_params"].items()
        }
    return SimResult(
        t=t, **columns,
        success=not math.isfinite(diverged_at), message=message,
        diverged_at=None if not math.isfinite(diverged_at) else float(diverged_at),
        settings=settings,
        warnings=tuple(tde_warnings(params, arm, run.sensor_settings(), shared["h"])),
    )  # fmt: skip
