"""External disturbance torques ``tau_d(t)`` of paper eq. 10: zero (default), sinusoid, step.

Each model is a frozen dataclass with ``torque(t) -> (n,)`` in N m; amplitudes are per joint
(a scalar applies to every joint). The paper's simulations use no disturbance.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from tde_control.control.registry import build
from tde_control.errors import ConfigError

__all__ = [
    "DISTURBANCES",
    "Disturbance",
    "SinusoidalDisturbance",
    "StepDisturbance",
    "ZeroDisturbance",
    "make_disturbance",
]


class Disturbance(Protocol):
    """An external torque acting on the joints as a function of time."""

    name: str

    def torque(self, t: float) -> NDArray[np.float64]:
        """Disturbance torque (N m) at time ``t`` (s), shape (n,)."""
        ...


def _amplitude(value: object, n: int) -> tuple[float, ...]:
    arr = np.broadcast_to(np.asarray(value, float), (n,))
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"disturbance amplitude = {value!r}: must be finite")
    return tuple(float(a) for a in arr)


@dataclass(frozen=True)
class ZeroDisturbance:
    """No disturbance (the paper's setting, and the default)."""

    n_joints: int = 3
    name: str = "zero"

    def torque(self, t: float) -> NDArray[np.float64]:
        return np.zeros(self.n_joints)


@dataclass(frozen=True)
class SinusoidalDisturbance:
    """``tau_d = A sin(2 pi f t + phase)`` per joint."""

    amplitude: tuple[float, ...] = (2.0, 2.0, 2.0)
    frequency: float = 0.5
    phase: float = 0.0
    n_joints: int = 3
    name: str = field(default="sinusoid", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _amplitude(self.amplitude, self.n_joints))
        if not (math.isfinite(self.frequency) and self.frequency > 0.0):
            raise ConfigError(f"disturbance frequency = {self.frequency!r}: must be > 0 (Hz)")

    def torque(self, t: float) -> NDArray[np.float64]:
        s = math.sin(2.0 * math.pi * self.frequency * t + self.phase)
        return np.array(self.amplitude) * s


@dataclass(frozen=True)
class StepDisturbance:
    """``tau_d = A`` for ``t >= t_step``, zero before."""

    amplitude: tuple[float, ...] = (5.0, 5.0, 5.0)
    t_step: float = 5.0
    n_joints: int = 3
    name: str = field(default="step", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _amplitude(self.amplitude, self.n_joints))
        if not (math.isfinite(self.t_step) and self.t_step >= 0.0):
            raise ConfigError(f"disturbance t_step = {self.t_step!r}: must be >= 0 (s)")

    def torque(self, t: float) -> NDArray[np.float64]:
        return np.array(self.amplitude) if t >= self.t_step else np.zeros(self.n_joints)


DISTURBANCES: Mapping[str, type] = MappingProxyType(
    {
        "zero": ZeroDisturbance,
        "sinusoid": SinusoidalDisturbance,
        "step": StepDisturbance,
    }
)


def make_disturbance(name: str, **params: object) -> Disturbance:
    """Build a disturbance preset by name (``zero``, ``sinusoid``, ``step``)."""
    return build("disturbance", DISTURBANCES, name, params)
