"""The controller node's parameters: declared with their descriptors (values read at configure).

``joints``, ``period``, ``trajectory`` (and each preset's values), ``executor``, the safety and
fault parameters, the trajectory inputs' (:mod:`tde_control.nodes.trajectory.parameters`),
``controller`` and ``<law>.<name>`` for every parameter of every law (defaults:
``config/controllers.yaml``). docs/parameters.md lists them (``python -m tde_control.docgen``).
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from tde_control.control.joint_trajectory import DEFAULT_MAX_JOINT_SPEED
from tde_control.control.laws import LAWS
from tde_control.control.parameters import DEFAULT_N_JOINTS, read_controller_config
from tde_control.control.trajectory import TRAJECTORIES, TRAJECTORY_PARAMETERS
from tde_control.errors import ConfigError
from tde_control.nodes.common import EXECUTORS, descriptor, spec_descriptor
from tde_control.nodes.trajectory import declare_trajectory_parameters

__all__ = ["JOINTS", "ON_FAULT", "declare_controller_parameters"]

JOINTS = ["joint1", "joint2", "joint3"]
ON_FAULT = ("hold", "zero")


def declare_controller_parameters(node: Any) -> tuple[list[str], str]:
    """Declare every parameter of the controller on ``node``; its joints and executor name
    (ConfigError for bad ones: they are needed before configure)."""
    defaults = read_controller_config()
    node.declare_parameter(
        "joints", JOINTS,
        descriptor("joint names, in the order of the command",
                   ParameterType.PARAMETER_STRING_ARRAY, read_only=True),
    )  # fmt: skip
    joints = list(node.get_parameter("joints").value)
    if not joints or len(set(joints)) != len(joints):
        raise ConfigError(f"joints = {joints!r}: allowed values are one or more distinct names")
    n = len(joints)
    node.declare_parameter(
        "period", 0.001,
        descriptor("control period = TDE delay psi (s)", ParameterType.PARAMETER_DOUBLE,
                   read_only=True, low=1e-5, high=0.1),
    )  # fmt: skip
    node.declare_parameter(
        "trajectory", "paper",
        descriptor("reference trajectory until a commanded one arrives (hold: the first "
                   "measured position)", ParameterType.PARAMETER_STRING, read_only=True,
                   constraints="one of " + ", ".join(TRAJECTORIES)),
    )  # fmt: skip
    for traj, keys in TRAJECTORY_PARAMETERS.items():
        for key, default in keys.items():
            node.declare_parameter(
                f"{traj}.{key}", Parameter.Type.DOUBLE_ARRAY,
                descriptor(
                    f"trajectory {traj}: {key}, one value per joint; unset: "
                    + ("the first measured position" if default is None
                       else f"{default:g} on every joint"),
                    ParameterType.PARAMETER_DOUBLE_ARRAY, read_only=True),
            )  # fmt: skip
    node.declare_parameter(
        "executor", "events",
        descriptor("rclpy executor", ParameterType.PARAMETER_STRING, read_only=True,
                   constraints="one of " + ", ".join(EXECUTORS)),
    )  # fmt: skip
    safety = {
        "autostart": (True, descriptor(
            "configure and activate at start (false: wait for ~/change_state)",
            ParameterType.PARAMETER_BOOL, read_only=True)),
        "runtime_changes": (True, descriptor(
            "accept parameter changes while active (false: only while inactive or "
            "unconfigured, docs/deployment.md)", ParameterType.PARAMETER_BOOL,
            read_only=True)),
        "effort_limits": (Parameter.Type.DOUBLE_ARRAY, descriptor(
            "per-joint |command| limit (N m); unset or all 0 = unlimited",
            ParameterType.PARAMETER_DOUBLE_ARRAY, read_only=True)),
        "on_fault": ("hold", descriptor(
            "command while states are invalid or missing: hold the last valid command for "
            "fault_hold_time, then zero; or zero at once", ParameterType.PARAMETER_STRING,
            read_only=True, constraints="one of " + ", ".join(ON_FAULT))),
        "fault_hold_time": (0.1, descriptor(
            "how long on_fault=hold repeats the last valid command (s)",
            ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=10.0)),
        "state_timeout": (0.5, descriptor(
            "no valid state for this long (wall clock) -> on_fault (s); 0 disables",
            ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=60.0)),
        "max_joint_speed": (DEFAULT_MAX_JOINT_SPEED, descriptor(
            "states implying a faster joint motion than this, and trajectories with a "
            "faster segment, are rejected (rad/s)",
            ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.1, high=1e6)),
        "exclusive_inputs": (True, descriptor(
            "more than one publisher on /joint_states is a fault (on_fault) until only one "
            "is left", ParameterType.PARAMETER_BOOL, read_only=True)),
        "switch_history": (600.0, descriptor(
            "tracking-error history kept to seed a law switched in or re-initialised (s; "
            "8 bytes a joint and sample, allocated at start-up); older samples are dropped",
            ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.001, high=86400.0)),
    }  # fmt: skip
    for name, (default, desc) in safety.items():
        node.declare_parameter(name, default, desc)
    declare_trajectory_parameters(node, joints)
    node.declare_parameter(
        "controller", str(defaults.get("controller", "fotsmc_pid")),
        descriptor("control law", ParameterType.PARAMETER_STRING,
                   constraints="one of " + ", ".join(LAWS)),
    )  # fmt: skip
    for law, cls in LAWS.items():
        section = defaults.get(law, {})
        for spec in cls.SPECS:
            # config/controllers.yaml's vectors are the 3-joint PUMA's: for another arm
            # every vector of the law in use must be given (a params file, -p).
            default = section.get(spec.name)
            if spec.kind == "vector" and n != DEFAULT_N_JOINTS:
                default = Parameter.Type.DOUBLE_ARRAY
            elif isinstance(default, tuple):
                default = list(default)
            node.declare_parameter(f"{law}.{spec.name}", default, spec_descriptor(spec, n))
    executor_name = node.get_parameter("executor").value
    if executor_name not in EXECUTORS:
        raise ConfigError(
            f"executor = {executor_name!r}: allowed values are {', '.join(EXECUTORS)}"
        )
    return joints, executor_name
