"""Joint friction models: the Stribeck law of paper eq. 11, and none.

``F(v) = [b0 + b1 exp(-psi1 |v|) + b2 (1 - exp(-psi2 |v|))] sgn(v)`` per joint, with
``sgn(0) = 0`` (the literal formula; DESIGN.md section 2). b0 is the Coulomb level, b0 + b1 the
static (break-away) level approached as v -> 0+, b0 + b2 the level at high speed: the b2 term
saturates, it is not linear viscous friction. The paper's Case 2 values are the defaults.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.compiled import jit, kernels_compiled, numba_module
from tde_control.control.registry import build
from tde_control.errors import ConfigError

__all__ = [
    "FRICTION_MODELS",
    "Friction",
    "NoFriction",
    "StribeckFriction",
    "make_friction",
    "require_uniform",
    "stribeck_coefficients",
    "stribeck_joint_torque",
    "stribeck_torque",
]


def _stribeck(v: float, b0: float, b1: float, b2: float, psi1: float, psi2: float) -> float:
    """Eq. 11 at velocity ``v`` of one joint; ``sgn(0) = 0`` (the literal eq. 11)."""
    if v == 0.0:
        return 0.0
    speed = abs(v)
    level = b0 + b1 * math.exp(-psi1 * speed) + b2 * (1.0 - math.exp(-psi2 * speed))
    return math.copysign(level, v)


stribeck_joint_torque = jit(_stribeck)
"""Eq. 11 of one joint on floats (the compiled kernel the RK4 steps call)."""


@functools.cache
def _stribeck_ufunc() -> Any:
    """The compiled ufunc of eq. 11, built on first use (building it costs ~0.4 s: not at
    import)."""
    signature = "float64(float64, float64, float64, float64, float64, float64)"
    return numba_module().vectorize([signature], cache=True)(_stribeck)


_stribeck_python = np.vectorize(_stribeck, otypes=[np.float64])


def stribeck_torque(
    v: ArrayLike, b0: ArrayLike, b1: ArrayLike, b2: ArrayLike, psi1: ArrayLike, psi2: ArrayLike
) -> Any:
    """Eq. 11 element-wise: the ufunc of the same source as :func:`stribeck_joint_torque`
    (arrays broadcast together: joint vectors with per-joint or per-run coefficients);
    compiled once the kernels are (:func:`~tde_control.compiled.compile_kernels`)."""
    if kernels_compiled():
        return _stribeck_ufunc()(v, b0, b1, b2, psi1, psi2)
    out = _stribeck_python(v, b0, b1, b2, psi1, psi2)
    return out[()] if out.ndim == 0 else out


def stribeck_coefficients(friction: Friction) -> tuple[Any, ...]:
    """``(b0, b1, b2, psi1, psi2)`` of a model of :data:`FRICTION_MODELS`: no friction is
    Stribeck with zero levels (the torque is then zero, of either sign: it changes nothing it
    is subtracted from but a zero), which lets the batched engine mix both in one batch."""
    if isinstance(friction, StribeckFriction):
        return friction.coefficients()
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
    b0, b1, b2 : float or tuple of float
        Coulomb level, static excess and saturating speed-dependent level (N m), all >= 0.
    psi1, psi2 : float or tuple of float
        Decay rates of the Stribeck and speed terms (s/rad), > 0.

    Each coefficient is one number (every joint) or one per joint (:attr:`per_joint`; for
    an arm of a model file: the MuJoCo plant evaluates eq. 11 on joint vectors).
    """

    b0: float | tuple[float, ...] = 22.0
    b1: float | tuple[float, ...] = 1.0
    b2: float | tuple[float, ...] = 0.96
    psi1: float | tuple[float, ...] = 55.0
    psi2: float | tuple[float, ...] = 50.0
    name: str = "stribeck"

    def __post_init__(self) -> None:
        for field in ("b0", "b1", "b2", "psi1", "psi2"):
            value = getattr(self, field)
            items = value if isinstance(value, list | tuple | np.ndarray) else [value]
            try:
                numbers = [float(x) for x in items]
            except (TypeError, ValueError):
                raise ConfigError(f"friction.{field} = {value!r}: must be numbers") from None
            low_ok = (lambda x: x >= 0.0) if field.startswith("b") else (lambda x: x > 0.0)
            if not numbers or not all(math.isfinite(x) and low_ok(x) for x in numbers):
                bound = ">= 0" if field.startswith("b") else "> 0"
                raise ConfigError(f"friction.{field} = {value!r}: must be finite and {bound}")
            if isinstance(value, list | tuple | np.ndarray):
                object.__setattr__(self, field, tuple(numbers))
        lengths = {len(v) for v in self.coefficients() if isinstance(v, tuple)}
        if len(lengths) > 1:
            raise ConfigError(f"friction: per-joint coefficients of different lengths {lengths}")

    def coefficients(self) -> tuple[Any, ...]:
        """``(b0, b1, b2, psi1, psi2)`` as given (numbers or per-joint tuples)."""
        return self.b0, self.b1, self.b2, self.psi1, self.psi2

    @property
    def per_joint(self) -> int | None:
        """The number of joints of per-joint coefficients, None when every one is a number."""
        lengths = [len(v) for v in self.coefficients() if isinstance(v, tuple)]
        return lengths[0] if lengths else None

    def torque(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        v = np.asarray(qd, float)
        if self.per_joint is None:
            return np.array([self.joint_torque(float(x)) for x in v])
        return stribeck_torque(v, *(np.asarray(c, float) for c in self.coefficients()))

    def joint_torque(self, v: float) -> float:
        if self.per_joint is not None:
            raise ConfigError("friction: per-joint coefficients have no single-joint torque")
        return stribeck_joint_torque(float(v), self.b0, self.b1, self.b2, self.psi1, self.psi2)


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
            **{
                b: scale * np.asarray(params.get(b, getattr(defaults, b)), dtype=float)
                for b in ("b0", "b1", "b2")
            },
        }
        params = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in params.items()}
    return build("friction", FRICTION_MODELS, name, params)


def require_uniform(friction: Friction) -> None:
    """ConfigError for per-joint coefficients (the built-in PUMA 560's plants take one value
    per coefficient, the paper's Case 2 on every joint; a model file's arm takes either)."""
    if getattr(friction, "per_joint", None) is not None:
        raise ConfigError(
            "friction: per-joint Stribeck coefficients apply to a model file's arm; the "
            "built-in PUMA 560 takes one value each (the paper's Case 2 on every joint)"
        )
