"""An in-process run written as a bag, exactly as the ROS loop would have recorded it.

:func:`write_sim_bag` turns a :class:`~tde_control.experiments.sim.SimResult` into a bag in the
recorder's layout (``/joint_states``, ``/controller/reference``, ``/effort_controller/commands``;
:func:`~tde_control.bags.loop_bag.write_loop_bag`): state k carries as effort the torque the
plant applied over step k-1, the reference carries the command, and ``custom_data`` holds the
controller and its parameters as the recorder writes them, so ``tde analyze`` and ``tde replay``
read it like a recorded run (replay reproduces its commands bit for bit).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tde_control.bags.loop_bag import write_loop_bag
from tde_control.bags.metadata import format_custom_data_value
from tde_control.experiments.sim import SimResult

__all__ = ["JOINT_NAMES", "write_sim_bag"]

JOINT_NAMES = ("joint1", "joint2", "joint3")
"""The plant node's joint names (DESIGN.md section 4)."""


def write_sim_bag(
    result: SimResult,
    path: str | Path,
    *,
    t0_ns: int = 1_700_000_000_000_000_000,
    custom_data: Mapping[str, str] | None = None,
    **options: Any,
) -> Path:
    """Write ``result`` as the bag ``path``; returns the path.

    Stamps are ``round(t * 1e9)`` ns, log times ``t0_ns`` + stamp (as
    :func:`~tde_control.bags.loop_bag.write_loop_bag`). ``custom_data`` entries are added to
    (or replace) the controller and its ``<law>.<name>`` parameters; ``options`` go to
    ``write_loop_bag`` (``commands=False``, ``reference=False``).
    """
    controller = str(result.settings["controller"])
    custom = {"controller": controller}
    custom.update(
        {
            f"{controller}.{name}": format_custom_data_value(value)
            for name, value in result.settings["law_params"].items()
        }
    )
    custom.update(custom_data or {})
    effort = np.vstack((np.zeros((1, result.q.shape[1])), result.tau_applied[:-1]))
    stamps = np.round(result.t * 1e9).astype(np.int64)
    return write_loop_bag(
        path,
        stamps,
        JOINT_NAMES,
        result.q,
        result.qd,
        effort,
        result.ref_q,
        result.ref_qd,
        result.tau_cmd,
        custom_data=custom,
        t0_ns=t0_ns,
        **options,
    )
