"""A plain joint-space PD law: the trivial baseline of the loop benchmarks (not in the paper).

``tau = -Kp e - Kd e'`` with ``e = q - qd``. It has no model, no TDE and no fractional memory,
so a loop running it measures the cost of the ROS plumbing alone; beside FOTSMC-PID in the same
run it gives the share of the loop's time spent in the control law.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from tde_control.control.laws.base import POSITIVE, PreviousSample
from tde_control.control.parameters import ParamSpec, resolve_params
from tde_control.control.trajectory import Reference

__all__ = ["Pd"]

_POS = POSITIVE  # strictly positive


class Pd:
    """Joint-space PD control (benchmark baseline)."""

    name: ClassVar[str] = "pd"
    SPECS: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("Kp", "vector", "proportional gain", **_POS, unit="N m/rad"),
        ParamSpec("Kd", "vector", "derivative gain", **_POS, unit="N m s/rad"),
    )

    def __init__(
        self, params: Mapping[str, Any] | Sequence[Mapping[str, Any]], h: float = 1e-3
    ) -> None:
        self.params = resolve_params(self.name, self.SPECS, params)
        self.h = float(h)
        self._kp = np.array(self.params["Kp"])
        self._kd = np.array(self.params["Kd"])
        self.terms = None

    def reset(self, previous: PreviousSample | None = None) -> None:
        """Stateless: nothing to forget."""

    def seed(self, errors: NDArray[np.float64]) -> None:
        """Stateless: nothing to rebuild."""

    def step(
        self,
        q: NDArray[np.float64],
        qd: NDArray[np.float64],
        ref: Reference,
        tau_prev: NDArray[np.float64] | None = None,
        qdd_true: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        return -self._kp * (q - ref.q) - self._kd * (qd - ref.qd)
