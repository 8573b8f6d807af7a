"""A MuJoCo plant for any arm written as MJCF or URDF: B runs of one ``MjModel``.

:class:`MujocoModel` loads a model file (MuJoCo's own MJCF and URDF parsers), picks the
controlled joints (hinge and slide joints, by name; default every one in model order), sets the
timestep to the control period and the integrator (RK4 unless another is named), and disables
the file's own actuators unless asked to keep them: a position or velocity servo in a file
would fight the controller. :class:`MujocoPlant` advances B ``MjData`` of that model, each run
on its own (so run i of a batch is bit for bit the run alone); the plant node is its B = 1 case
(one implementation).

One step (DESIGN.md section 6): the command, clipped to the drive limits, is written to
``qfrc_applied`` at the joints' DoFs and held over ``mj_step`` (MuJoCo never overwrites
``qfrc_applied``; RK4 holds it over its four stages). The file's damping, ``frictionloss`` and
``armature`` act as written. ``friction = stribeck`` adds paper eq. 11 at the step's starting
velocity, held over the step like the command: MuJoCo's RK4 takes no Python force callback per
stage, so the friction is a zero-order hold here where the AKB plant
(:class:`~sim_plant.simulator.Simulator`) evaluates it at every RK4 stage (the difference is
measured in docs/robots.md). Joints not controlled stay passive. A run whose state becomes
non-finite, or that MuJoCo flags with a bad acceleration (MuJoCo would then silently reset
it), is restored to its last finite state and flagged in :attr:`MujocoPlant.diverged`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.batch import per_run
from sim_plant.disturbance import Disturbance
from sim_plant.friction import Friction, stribeck_coefficients, stribeck_torque
from sim_plant.model_files import PACKAGE_PREFIX, resolve_model_path
from sim_plant.simulator import PlantState
from tde_control.errors import ConfigError, PlantDivergedError

__all__ = [
    "INTEGRATORS",
    "PACKAGE_PREFIX",
    "MujocoModel",
    "MujocoPlant",
    "MujocoSimulator",
    "resolve_model_path",
]

INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
"""MuJoCo's integrators by the names its MJCF ``option/@integrator`` uses
(:data:`~sim_plant.model_files.INTEGRATOR_NAMES`, which the plant's parameter checks without
importing MuJoCo)."""

_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_CONTROLLABLE = (_HINGE, int(mujoco.mjtJoint.mjJNT_SLIDE))
_BAD = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


_LOG = logging.getLogger("sim_plant.mujoco")


def _log_warning(message: str) -> None:
    _LOG.warning(" ".join(message.split()))


# MuJoCo's warnings (an unstable state, ...) to the logger instead of a MUJOCO_LOG.TXT in the
# working directory; the plant reports the divergence itself.
mujoco.set_mju_user_warning(_log_warning)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class MujocoModel:
    """An arm from an MJCF (``.xml``) or URDF (``.urdf``) file, ready for control.

    Parameters
    ----------
    path : str or Path
        The model file (:func:`resolve_model_path`).
    joints : sequence of str, optional
        The controlled joints in command order (hinge or slide, distinct); default every hinge
        and slide joint of the model, in model order.
    h : float
        Control period = MuJoCo timestep (s).
    integrator : str
        One of :data:`INTEGRATORS` (default RK4).
    use_model_actuators : bool
        Keep the file's actuators (default False: disabled).
    """

    def __init__(
        self,
        path: str | Path,
        joints: Sequence[str] | None = None,
        *,
        h: float = 1e-3,
        integrator: str = "RK4",
        use_model_actuators: bool = False,
    ) -> None:
        file = resolve_model_path(path)
        if file.suffix.lower() not in (".xml", ".urdf"):
            raise ConfigError(
                f"model = {str(path)!r}: expected an MJCF (.xml) or URDF (.urdf) file"
            )
        if not file.is_file():
            raise ConfigError(f"model = {str(path)!r}: no such file ({file})")
        if integrator not in INTEGRATORS:
            raise ConfigError(
                f"integrator = {integrator!r}: allowed values are {', '.join(INTEGRATORS)}"
            )
        if not (math.isfinite(h) and h > 0.0):
            raise ConfigError(f"period = {h!r}: must be > 0 (s)")
        try:
            model = mujoco.MjModel.from_xml_path(str(file))
        except ValueError as err:
            raise ConfigError(f"model {file}: {_one_line(str(err))}") from None
        self.path = file
        self.h = float(h)
        self.name = file.stem
        self.model = model
        model.opt.timestep = float(h)
        model.opt.integrator = INTEGRATORS[integrator]
        self.integrator = integrator
        self.use_model_actuators = bool(use_model_actuators)
        if not self.use_model_actuators:
            model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        names = [model.joint(i).name for i in range(model.njnt)]
        controllable = [n for i, n in enumerate(names) if int(model.jnt_type[i]) in _CONTROLLABLE]
        chosen = list(controllable if joints is None else joints)
        if not chosen:
            raise ConfigError(f"model {file}: no hinge or slide joint to control")
        if len(set(chosen)) != len(chosen):
            dup = sorted({j for j in chosen if chosen.count(j) > 1})
            raise ConfigError(f"joints = {chosen!r}: duplicated name(s) {', '.join(dup)}")
        for j in chosen:
            if j not in names:
                raise ConfigError(
                    f"joints: {j!r} is not a joint of {file.name} "
                    f"(its hinge and slide joints: {', '.join(controllable) or 'none'})"
                )
            if j not in controllable:
                raise ConfigError(
                    f"joints: {j!r} of {file.name} is not a hinge or slide joint (one DoF)"
                )
        ids = [names.index(j) for j in chosen]
        self.joint_names: tuple[str, ...] = tuple(chosen)
        self.n_joints = len(chosen)
        self.qpos_adr = np.array([model.jnt_qposadr[i] for i in ids], dtype=np.intp)
        self.dof_adr = np.array([model.jnt_dofadr[i] for i in ids], dtype=np.intp)
        self.hinge = np.array([int(model.jnt_type[i]) == _HINGE for i in ids])
        self.limited = np.array([bool(model.jnt_limited[i]) for i in ids])
        self.ranges = np.array([model.jnt_range[i] for i in ids], dtype=float)
        self._data = mujoco.MjData(model)  # scratch data of the model-level queries

    @property
    def default_q0(self) -> NDArray[np.float64]:
        """The joints' reference configuration ``qpos0`` (the file's ``ref``, else zero)."""
        return self.model.qpos0[self.qpos_adr].copy()

    def joint_ranges(self) -> NDArray[np.float64]:
        """(n, 2) position ranges: the file's range of a limited joint, else [-pi, pi] for a
        hinge and [-1, 1] m for a slide (the span ``tde robot check`` samples)."""
        out = np.where(self.hinge[:, None], [-math.pi, math.pi], [-1.0, 1.0])
        return np.where(self.limited[:, None], self.ranges, out)

    def _at(self, q: ArrayLike, qd: ArrayLike | None = None) -> mujoco.MjData:
        d = self._data
        d.qpos[:] = self.model.qpos0
        d.qvel[:] = 0.0
        d.qpos[self.qpos_adr] = np.asarray(q, float)
        if qd is not None:
            d.qvel[self.dof_adr] = np.asarray(qd, float)
        mujoco.mj_forward(self.model, d)
        return d

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q) of the controlled joints (armature included), shape (n, n); the other joints
        at ``qpos0``."""
        d = self._at(q)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, d, full)
        return full[np.ix_(self.dof_adr, self.dof_adr)]

    def bias(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """``C(q, q') q' + G(q)`` at the controlled joints (MuJoCo's ``qfrc_bias``)."""
        return self._at(q, qd).qfrc_bias[self.dof_adr].copy()

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """G(q) at the controlled joints: the torque that holds the arm still at ``q``."""
        return self.bias(q, np.zeros(self.n_joints))

    def armature(self) -> NDArray[np.float64]:
        """The file's ``armature`` (reflected rotor inertia) of the controlled joints."""
        return self.model.dof_armature[self.dof_adr].copy()

    def inverse_dynamics(
        self, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The rigid model's ``M(q) q'' + C q' + G`` (armature included; no damping, friction
        or actuators): the nominal model of a model-based law, for (n,) or (B, n) vectors."""
        q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
        if q.ndim == 1:
            d = self._at(q, qd)
            d.qacc[:] = 0.0
            d.qacc[self.dof_adr] = qdd
            out = np.zeros(self.model.nv)
            mujoco.mj_rne(self.model, d, 1, out)
            return out[self.dof_adr] + self.model.dof_armature[self.dof_adr] * qdd
        return np.stack(
            [self.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)]
        )

    def mass_matrix_samples(self, samples: int = 200, seed: int = 0) -> NDArray[np.float64]:
        """M(q) at ``samples`` random configurations within :meth:`joint_ranges` (seeded),
        shape (samples, n, n)."""
        lo, hi = self.joint_ranges().T
        rng = np.random.default_rng(seed)
        return np.array([self.mass_matrix(rng.uniform(lo, hi)) for _ in range(samples)])

    def lambda_min(self, samples: int = 200, seed: int = 0) -> float:
        """Smallest eigenvalue of M(q) over :meth:`mass_matrix_samples` (the TDE stability
        bound, :func:`~tde_control.control.tde.tde_stability_bound`)."""
        return float(np.linalg.eigvalsh(self.mass_matrix_samples(samples, seed)).min())

    def nominal(self) -> MujocoModel:
        """The nominal model of a model-based law: this model's rigid dynamics
        (:meth:`inverse_dynamics`)."""
        return self

    def batch(
        self,
        runs: int,
        frictions: Sequence[Friction],
        *,
        payload: ArrayLike = 0.0,
        effort_limits: ArrayLike = math.inf,
        q0: ArrayLike | None = None,
        disturbance: Disturbance | None = None,
        h: float | None = None,
        oracle_acceleration: bool = False,
    ) -> MujocoPlant:
        """B runs of this model (:class:`MujocoPlant`). A payload belongs in the model file
        (a variant with the mass on the last link) and a disturbance is not modelled: both are
        refused here (:meth:`check_loop_settings`)."""
        self.check_loop_settings(payload, disturbance, h)
        return MujocoPlant(
            self, runs, frictions, effort_limits=effort_limits,
            q0=self.default_q0 if q0 is None else q0, oracle_acceleration=oracle_acceleration,
        )  # fmt: skip

    def check_loop_settings(
        self,
        payload: ArrayLike = 0.0,
        disturbance: Disturbance | None = None,
        h: float | None = None,
    ) -> None:
        """ConfigError for the settings a model file does not take: a payload (it belongs in
        the file: a variant with the mass added to its last body), a disturbance other than
        zero, a step ``h`` other than the model's timestep."""
        if np.any(np.asarray(payload, float) != 0.0):
            raise ConfigError(
                f"payload = {np.asarray(payload).tolist()!r}: a MuJoCo model takes its payload "
                "in the file (a variant with the mass added to its last body)"
            )
        if disturbance is not None and disturbance.name != "zero":
            raise ConfigError(f"disturbance = {disturbance.name!r}: a MuJoCo model takes 'zero'")
        if h is not None and h != self.model.opt.timestep:
            raise ConfigError(f"h = {h!r}: the model was loaded with period {self.h!r}")


class MujocoPlant:
    """B runs of one :class:`MujocoModel`, zero-order-hold torque, per-run settings.

    The interface of :class:`~sim_plant.batch.BatchSimulator` (``state``, ``q``, ``qd``,
    ``acceleration``, ``step(tau, t, active)``, ``diverged``, ``saturated``), for any number
    of joints n. ``oracle_acceleration``: compute the acceleration at the start of each step
    (one more ``mj_forward`` per step; only ``accel_source = true`` needs it), else
    :attr:`acceleration` is NaN.
    """

    def __init__(
        self,
        arm: MujocoModel,
        runs: int,
        frictions: Sequence[Friction],
        *,
        effort_limits: ArrayLike = math.inf,
        q0: ArrayLike = 0.0,
        qd0: ArrayLike = 0.0,
        oracle_acceleration: bool = False,
    ) -> None:
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise ConfigError(f"runs = {runs!r}: must be an integer >= 1")
        if len(frictions) != runs:
            raise ConfigError(f"{len(frictions)} friction models for {runs} runs")
        n = arm.n_joints
        self.arm, self.runs, self.n_joints = arm, runs, n
        self.joint_names = arm.joint_names
        self.h = float(arm.model.opt.timestep)
        limits = per_run(effort_limits, runs, "effort_limits", n)
        if np.any(~(limits > 0.0)):
            raise ConfigError(f"effort_limits = {limits.tolist()!r}: must be > 0 (N m)")
        self._limits = limits
        start_q, start_qd = per_run(q0, runs, "q0", n), per_run(qd0, runs, "qd0", n)
        if not (np.all(np.isfinite(start_q)) and np.all(np.isfinite(start_qd))):
            raise ConfigError("q0, qd0: must be finite")
        self._friction = []
        for f in frictions:
            c = tuple(np.asarray(x, dtype=float) for x in stribeck_coefficients(f))
            if any(x.ndim == 1 and x.shape != (n,) for x in c):
                raise ConfigError(
                    f"friction: per-joint coefficients for {n} joints expected, got "
                    f"{[x.tolist() for x in c]}"
                )
            self._friction.append(None if not np.any(np.stack(np.broadcast_arrays(*c[:3]))) else c)
        self._oracle = bool(oracle_acceleration)
        model = arm.model
        self._data = []
        for i in range(runs):
            d = mujoco.MjData(model)
            d.qpos[arm.qpos_adr] = start_q[i]
            d.qvel[arm.dof_adr] = start_qd[i]
            mujoco.mj_forward(model, d)
            self._data.append(d)
        self._q, self._qd = start_q, start_qd
        self._accel = np.full((runs, n), np.nan)
        self._none = np.zeros(runs, dtype=bool)
        self._none.setflags(write=False)
        self.diverged = self._none
        """Runs whose state became non-finite in the last :meth:`step` (restored)."""
        self.saturated = self._none
        """Runs whose command was clipped on some joint in the last :meth:`step`."""

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(q, q')`` of the controlled joints, each of shape (B, n), new arrays."""
        return self._q.copy(), self._qd.copy()

    @property
    def q(self) -> NDArray[np.float64]:
        return self._q.copy()

    @property
    def qd(self) -> NDArray[np.float64]:
        return self._qd.copy()

    @property
    def acceleration(self) -> NDArray[np.float64]:
        """q'' at the start of the last step under the applied torque (``oracle_acceleration``
        only; NaN otherwise)."""
        return self._accel.copy()

    def data(self, run: int = 0) -> mujoco.MjData:
        """The ``MjData`` of one run (read it, do not step it)."""
        return self._data[run]

    def step(
        self, tau: ArrayLike, t: float, active: NDArray[np.bool_] | None = None
    ) -> NDArray[np.float64]:
        """Advance the runs in ``active`` (default all) by one timestep holding ``tau`` (N m,
        shape (B, n)); return the torque applied (clipped to the limits). ``t`` is the time at
        the start of the step (kept in ``MjData.time``)."""
        cmd = np.asarray(tau, dtype=float)
        if cmd.shape != (self.runs, self.n_joints):
            raise ValueError(
                f"torque command must have shape ({self.runs}, {self.n_joints}), got {cmd.shape}"
            )
        applied = np.minimum(np.maximum(cmd, -self._limits), self._limits)
        self.saturated = np.any(cmd != applied, axis=1)
        if active is not None:
            self.saturated &= active
        diverged = np.zeros(self.runs, dtype=bool)
        arm, model = self.arm, self.arm.model
        qadr, dadr = arm.qpos_adr, arm.dof_adr
        for i, d in enumerate(self._data):
            if active is not None and not active[i]:
                continue
            force = applied[i]
            coeff = self._friction[i]
            if coeff is not None:
                force = force - stribeck_torque(d.qvel[dadr], *coeff)
            d.qfrc_applied[dadr] = force
            if self._oracle:
                mujoco.mj_forward(model, d)
                accel = d.qacc[dadr].copy()
            qpos, qvel, act = d.qpos.copy(), d.qvel.copy(), d.act.copy()
            bad = [d.warning[w].number for w in _BAD]
            d.time = t
            mujoco.mj_step(model, d)
            q, qd = d.qpos[qadr], d.qvel[dadr]
            if [d.warning[w].number for w in _BAD] != bad or not (
                np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
            ):
                d.qpos[:], d.qvel[:], d.act[:] = qpos, qvel, act
                mujoco.mj_forward(model, d)
                diverged[i] = True
                continue
            self._q[i], self._qd[i] = q, qd
            if self._oracle:
                self._accel[i] = accel
        self.diverged = diverged if diverged.any() else self._none
        return applied


class MujocoSimulator:
    """One run of a :class:`MujocoModel` with the interface of
    :class:`~sim_plant.simulator.Simulator` (the plant node's): ``state``, ``applied_torque``,
    ``step(tau)`` raising :class:`~tde_control.errors.PlantDivergedError`. It is
    :class:`MujocoPlant` with B = 1: the same physics as the batched engine's."""

    def __init__(
        self,
        arm: MujocoModel,
        friction: Friction,
        *,
        effort_limits: ArrayLike | None = None,
        q0: ArrayLike | None = None,
        qd0: ArrayLike = 0.0,
    ) -> None:
        self.arm = arm
        self.h = arm.h
        self._h_ns = round(self.h * 1e9)
        self._plant = MujocoPlant(
            arm, 1, [friction], effort_limits=math.inf if effort_limits is None else effort_limits,
            q0=arm.default_q0 if q0 is None else q0, qd0=qd0,
        )  # fmt: skip
        self._k = 0
        self._applied = np.zeros(arm.n_joints)
        self.saturated_steps = 0

    @property
    def t(self) -> float:
        """Current time (s), from the step count in integer nanoseconds (as the Simulator)."""
        return self._k * self._h_ns / 1e9

    @property
    def state(self) -> PlantState:
        q, qd = self._plant.state()
        return PlantState(self.t, q[0], qd[0])

    @property
    def applied_torque(self) -> NDArray[np.float64]:
        """Torque applied over the last step (after saturation), N m."""
        return self._applied.copy()

    def step(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Advance one step holding ``tau``; return the torque applied (ValueError for a bad
        command, PlantDivergedError for a state that became non-finite)."""
        n = self.arm.n_joints
        cmd = np.asarray(tau, dtype=float)
        if cmd.shape != (n,) or not np.all(np.isfinite(cmd)):
            raise ValueError(f"torque command must be {n} finite numbers, got {tau!r}")
        applied = self._plant.step(cmd[None], self.t)[0]
        if self._plant.diverged[0]:
            q, qd = self._plant.state()
            raise PlantDivergedError(
                f"plant state became non-finite at t = {self.t + self.h:.6f} s "
                f"(last finite q = {q[0].tolist()}, qd = {qd[0].tolist()}, "
                f"tau = {applied.tolist()})",
                t=self.t + self.h,
            )
        self.saturated_steps += int(self._plant.saturated[0])
        self._applied = applied
        self._k += 1
        return applied.copy()
