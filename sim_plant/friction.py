"""Joint friction models: the Stribeck law of paper eq. 11, and none.

``F(v) = [b0 + b1 exp(-psi1 |v|) + b2 (1 - exp(-psi2 |v|))] sgn(v)`` per joint, with
``sgn(0) = 0`` (the literal formula; DESIGN.md section 2). b0 is the Coulomb level, b0 + b1 the
static (break-away) level approached as v -> 0+, b0 + b2 the level at high speed: the b2 term
saturates, it is not linear viscous friction. The paper's Case 2 values are the defaults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from tde_control.control.registry import build
from tde_control.errors import ConfigError

__all__ = [
    "FRICTION_MODELS",
    "Friction",
    "NoFriction",
    "StribeckFriction",
    "make_friction",
    "stribeck_coefficients",
    "stribeck_torque",
]

Column = float | NDArray[np.float64]


def stribeck_torque(
    v: Column, b0: Column, b1: Column, b2: Column, psi1: Column, psi2: Column
) -> Column:
    """Eq. 11 at velocity ``v``: a float (``math``, one joint), or an array of B runs with
    per-run coefficients (numpy's ufuncs, the same bits); ``sgn(0) = 0``."""
    if isinstance(v, np.ndarray):
        speed = np.abs(v)
        level = b0 + b1 * np.exp(-psi1 * speed) + b2 * (1.0 - np.exp(-psi2 * speed))
        return np.where(v == 0.0, 0.0, np.copysign(level, v))
    # Scalar math: several times cheaper than numpy ufuncs on 3 elements, and the integrator
    # calls it four times per RK4 step.
    if v == 0.0:
        return 0.0  # sgn(0) = 0: the literal eq. 11
    speed = abs(v)
    level = b0 + b1 * math.exp(-psi1 * speed) + b2 * (1.0 - math.exp(-psi2 * speed))
    return math.copysign(level, v)


def stribeck_coefficients(friction: Friction) -> tuple[float, float, float, float, float]:
    """``(b0, b1, b2, psi1, psi2)`` of a model of :data:`FRICTION_MODELS`: no friction is
    Stribeck with zero levels (the torque is then zero, of either sign: it changes nothing it
    is subtracted from but a zero), which lets the batched engine mix both in one batch."""
    if isinstance(friction, StribeckFriction):
        return friction.b0, friction.b1, friction.b2, friction.psi1, friction.psi2
    if isinstance(friction, NoFriction):
        return 0.0, 0.0, 0.0, 1.0, 1.0
    raise ConfigError(f"friction {friction.name!r}: no Stribeck coefficients for the batch")


class Friction(Protocol):
    """A friction torque law ``F(q')`` (N m), evaluated per joint."""

    name: str

    def torque(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        """Friction torque opposing the joint velocities ``qd`` (rad/s), shape (n,)."""
        ...

    def joint_torque(self, v: float) -> float:
        """Friction torque of one joint at velocity ``v`` (the float kernel of ``torque``)."""
        ...


@dataclass(frozen=True)
class NoFriction:
    """Frictionless joints (paper Case 1)."""

    name: str = "none"

    def torque(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros_like(np.asarray(qd, float))

    def joint_torque(self, v: float) -> float:
        return 0.0


@dataclass(frozen=True)
class StribeckFriction:
    """Stribeck friction of paper eq. 11, same parameters on every joint (paper Case 2).

    Parameters
    ----------
    b0, b1, b2 : float
        Coulomb level, static excess and saturating speed-dependent level (N m), all >= 0.
    psi1, psi2 : float
        Decay rates of the Stribeck and speed terms (s/rad), > 0.
    """

    b0: float = 22.0
    b1: float = 1.0
    b2: float = 0.96
    psi1: float = 55.0
    psi2: float = 50.0
    name: str = "stribeck"

    def __post_init__(self) -> None:
        for field in ("b0", "b1", "b2"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"friction.{field} = {value!r}: must be finite and >= 0")
        for field in ("psi1", "psi2"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"friction.{field} = {value!r}: must be finite and > 0")

    def torque(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([self.joint_torque(float(v)) for v in np.asarray(qd, float)])

    def joint_torque(self, v: float) -> float:
        return stribeck_torque(v, self.b0, self.b1, self.b2, self.psi1, self.psi2)


FRICTION_MODELS: Mapping[str, type] = MappingProxyType(
    {"none": NoFriction, "stribeck": StribeckFriction}
)


def make_friction(name: str, scale: float = 1.0, **params: float) -> NoFriction | StribeckFriction:
    """Build a friction model by name (``"none"`` or ``"stribeck"``) with optional parameters.

    ``scale`` (>= 0) multiplies the torque levels b0, b1, b2 of a Stribeck model, those of
    ``params`` or the defaults (Case 2): one knob for "more or less friction" in robustness
    studies. ``scale = 1`` leaves every value as it is; only 1 is valid for ``"none"``.
    """
    if (
        isinstance(scale, bool)
        or not isinstance(scale, int | float)
        or not (math.isfinite(scale) and scale >= 0.0)
    ):
        raise ConfigError(f"friction scale = {scale!r}: must be finite and >= 0")
    if scale != 1.0:
        if name != "stribeck":
            raise ConfigError(f"friction = {name!r}: a friction scale applies to stribeck only")
        defaults = StribeckFriction()
        params = {
            **params,
            **{b: scale * params.get(b, getattr(defaults, b)) for b in ("b0", "b1", "b2")},
        }
    return build("friction", FRICTION_MODELS, name, params)
