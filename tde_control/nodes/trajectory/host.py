"""What the trajectory inputs need of the node that follows them (the controller node).

A :class:`typing.Protocol`, so that the inputs depend on this and the controller node on
them, not both on each other: the node passes itself.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from tde_control.control.joint_trajectory import ReferenceSchedule
from tde_control.control.trajectory import Reference

__all__ = ["LastState", "TrajectoryHost"]


class LastState(Protocol):
    """The last state the host answered: its stamp, measurement, reference and command."""

    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    ref: Reference
    tau: np.ndarray


class TrajectoryHost(Protocol):
    """A node that follows a :class:`~tde_control.control.joint_trajectory.ReferenceSchedule`
    in reference time (s since ``t0_ns``) of states ``h`` s apart."""

    joints: list[str]
    n_joints: int
    h: float
    max_speed: float
    schedule: ReferenceSchedule | None
    active: bool
    lifecycle_state: str

    @property
    def last_stamp_ns(self) -> int | None: ...

    @property
    def t0_ns(self) -> int | None: ...

    @property
    def last_state(self) -> LastState | None: ...

    def get_logger(self) -> Any: ...

    def get_parameter(self, name: str) -> Any: ...

    def declare_parameter(self, name: str, value: Any, descriptor: Any) -> Any: ...

    def create_publisher(self, *args: Any, **kwargs: Any) -> Any: ...

    def create_subscription(self, *args: Any, **kwargs: Any) -> Any: ...

    def create_timer(self, *args: Any, **kwargs: Any) -> Any: ...

    def destroy_subscription(self, subscription: Any) -> Any: ...

    def destroy_timer(self, timer: Any) -> Any: ...
