"""The plants behind one small interface, chosen by the ``model`` setting.

``model = "puma560"`` (the default) is the built-in 3-DOF PUMA 560 of Armstrong, Khatib and
Burdick (:class:`PumaArm`: :class:`~sim_plant.batch.BatchSimulator` on
:class:`~sim_plant.puma560.Puma560`, exactly as before model files existed); any other value
is an MJCF or URDF file (:class:`~sim_plant.mujoco_plant.MujocoModel`). Both are a
:class:`PlantModel`: joint names, a default initial position, the smallest eigenvalue of
M(q) (the TDE stability bound), a nominal rigid model for model-based laws, and ``batch(...)``
that builds the B-run plant the batched engine and the plant node step (``state``, ``q``,
``qd``, ``acceleration``, ``step(tau, t, active)``, ``diverged``, ``saturated``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_plant.batch import BatchSimulator
from sim_plant.disturbance import Disturbance
from sim_plant.friction import Friction
from sim_plant.model_files import INTEGRATOR_NAMES, PACKAGE_PREFIX, resolve_model_path
from sim_plant.puma560 import AKB_MOTOR_INERTIA, MASS_MATRIX_EIGENVALUE_BOUNDS, Puma560
from sim_plant.simulator import PAPER_INITIAL_POSITION
from tde_control.errors import ConfigError

__all__ = [
    "BUILTIN_MODEL",
    "INTEGRATOR_NAMES",
    "PACKAGE_PREFIX",
    "PUMA_JOINTS",
    "PlantModel",
    "PumaArm",
    "load_plant_model",
    "resolve_model_path",
]

BUILTIN_MODEL = "puma560"
"""MuJoCo's integrators by the names its MJCF ``option/@integrator`` uses (a model file's)."""
PUMA_JOINTS = ("joint1", "joint2", "joint3")


class PlantModel(Protocol):
    """An arm the engine and the plant node can simulate (module docstring)."""

    name: str
    joint_names: tuple[str, ...]
    n_joints: int

    @property
    def default_q0(self) -> NDArray[np.float64]: ...

    def lambda_min(self) -> float: ...

    def mass_matrix_samples(self) -> NDArray[np.float64]: ...

    def joint_ranges(self) -> NDArray[np.float64]: ...

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]: ...

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]: ...

    def armature(self) -> NDArray[np.float64]: ...

    def nominal(self) -> Any: ...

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
    ) -> Any: ...


@dataclass(frozen=True)
class PumaArm:
    """The built-in 3-DOF PUMA 560 (AKB model, optional motor inertia) as a
    :class:`PlantModel`; ``joint_names`` may rename its joints (the node's ``joints``)."""

    motor_inertia: bool = True
    joint_names: tuple[str, ...] = PUMA_JOINTS
    name: str = field(default=BUILTIN_MODEL, init=False)
    n_joints: int = field(default=3, init=False)

    def __post_init__(self) -> None:
        names = tuple(self.joint_names)
        if len(names) != 3 or len(set(names)) != 3:
            raise ConfigError(
                f"joints = {list(names)!r}: the built-in PUMA 560 has 3 joints (3 distinct names)"
            )
        object.__setattr__(self, "joint_names", names)

    @property
    def default_q0(self) -> NDArray[np.float64]:
        """The paper's initial position (0.1, 0.05, 0.1) rad."""
        return np.array(PAPER_INITIAL_POSITION)

    def lambda_min(self) -> float:
        """min over q of the smallest eigenvalue of M(q) (with motor inertia: the bound of
        :data:`~sim_plant.puma560.MASS_MATRIX_EIGENVALUE_BOUNDS`; without, on a grid of q2, q3)."""
        if self.motor_inertia:
            return MASS_MATRIX_EIGENVALUE_BOUNDS[0]
        return float(np.linalg.eigvalsh(self.mass_matrix_samples()).min())

    def mass_matrix_samples(self) -> NDArray[np.float64]:
        """M(q) on a 61 x 61 grid of q2, q3 over [-pi, pi] (M does not depend on q1), (K, 3, 3)."""
        model = Puma560(motor_inertia=self.motor_inertia)
        grid = np.linspace(-math.pi, math.pi, 61)
        return np.array([model.mass_matrix((0.0, a, b)) for a in grid for b in grid])

    def joint_ranges(self) -> NDArray[np.float64]:
        """(3, 2): [-pi, pi] for every joint (the AKB model states no joint limits)."""
        return np.tile([-math.pi, math.pi], (3, 1))

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        return Puma560(motor_inertia=self.motor_inertia).mass_matrix(q)

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """G(q) (N m): what the motors supply to hold the arm still."""
        return Puma560().gravity(q)

    def armature(self) -> NDArray[np.float64]:
        """The motor inertias on the diagonal of M (AKB 1986 table 5), zero without them."""
        return np.array(AKB_MOTOR_INERTIA if self.motor_inertia else (0.0, 0.0, 0.0))

    def nominal(self) -> Puma560:
        """The rigid model with motor inertia, without friction (AFONTSMC's ``M0, C0, G0``)."""
        return Puma560()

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
    ) -> BatchSimulator:
        """:class:`~sim_plant.batch.BatchSimulator` of B runs (it always knows q'')."""
        return BatchSimulator(
            runs, frictions, payload=payload, effort_limits=effort_limits,
            q0=self.default_q0 if q0 is None else q0, motor_inertia=self.motor_inertia,
            disturbance=disturbance, h=1e-3 if h is None else h,
        )  # fmt: skip


def load_plant_model(
    model: str = BUILTIN_MODEL,
    joints: Sequence[str] | None = None,
    *,
    h: float = 1e-3,
    integrator: str = "RK4",
    use_model_actuators: bool = False,
    motor_inertia: bool = True,
) -> PlantModel:
    """The plant named by ``model``: ``puma560`` or a model file (module docstring).

    ``joints``: the controlled joints (for the PUMA, names for its three joints; for a file,
    which of its hinge and slide joints, default all). ``integrator`` and
    ``use_model_actuators`` apply to files; ``motor_inertia`` to the PUMA only.
    """
    if integrator not in INTEGRATOR_NAMES:
        raise ConfigError(
            f"integrator = {integrator!r}: allowed values are {', '.join(INTEGRATOR_NAMES)}"
        )
    if model == BUILTIN_MODEL:
        if integrator != "RK4" or use_model_actuators:
            raise ConfigError(
                "integrator and use_model_actuators apply to a model file; the built-in "
                "puma560 integrates with its own RK4 and has no actuators"
            )
        return PumaArm(motor_inertia, PUMA_JOINTS if joints is None else tuple(joints))
    if not motor_inertia:
        raise ConfigError(
            "motor_inertia = false applies to the built-in puma560; a model file's motor "
            "inertia is its armature"
        )
    from sim_plant.mujoco_plant import MujocoModel  # (MuJoCo loaded for a file only: 0.15 s)

    return MujocoModel(
        model, joints, h=h, integrator=integrator, use_model_actuators=use_model_actuators
    )
