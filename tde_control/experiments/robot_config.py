"""A robot parameter file: the plant and controller settings of one arm, for every entry point.

``config/robots/<name>.yaml`` is one ROS 2 parameter file with a ``plant`` and a ``controller``
section (``/**/<node>: ros__parameters: ...``: the wildcard applies in any namespace; a plain
``<node>:`` key only in the root one): both nodes read it with ``--ros-args --params-file``,
and :func:`read_robot_config` reads the same file for the in-process runs (``tde sim``,
``tde demo``, sweeps and tunings), so an arm is described once. A ``tde tune`` result
(``tuned.yaml``) and ``config/controllers.yaml`` are such files with a controller section only.

In process, the plant section's physics and loop settings apply (``model``, ``joints``,
``integrator``, ``use_model_actuators``, ``friction`` and its coefficients, ``payload``,
``effort_limits``, ``initial_position``, noise, ``command_latency_steps``, ``disturbance``,
``period``); the node-only ones (``mode``, ``duration``, handshake and timeouts, executor) are
accepted and ignored. The controller section gives the law (``controller``), its parameters,
``joints`` (which must be the plant's, in the plant's order: in process the command order is
the plant's) and the reference (``trajectory`` and its ``<trajectory>.<name>`` values). A key
that neither node declares is refused with the closest declared name (a misspelling is not
silently ignored).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sim_plant.plants import BUILTIN_MODEL, PlantModel, load_plant_model, resolve_model_path
from sim_plant.sensor import SENSOR_KEYS, sensor_settings
from tde_control.control.laws import LAWS
from tde_control.control.parameters import node_key
from tde_control.control.trajectory import TRAJECTORY_PARAMETERS
from tde_control.errors import ConfigError

__all__ = [
    "PLANT_KEYS",
    "RobotConfig",
    "load_loop_model",
    "plant_parameters",
    "read_robot_config",
]

_STRIBECK = ("b0", "b1", "b2", "psi1", "psi2")
PLANT_KEYS: dict[str, bool] = {
    # name: used in process (True) or by the node only (False)
    "model": True, "joints": True, "integrator": True, "use_model_actuators": True,
    "period": True, "friction": True, "friction_scale": True,
    **{f"friction_{k}": True for k in _STRIBECK},
    "disturbance": True, "initial_position": True, "initial_velocity": True, "payload": True,
    "effort_limits": True, "noise_sd": True, "noise_seed": True, "command_latency_steps": True,
    "sensor": True, **{k: True for k in SENSOR_KEYS},
    "mode": False, "duration": False, "wait_for_subscribers": False, "command_timeout": False,
    "resend_timeout": False, "exclusive_inputs": False, "executor": False,
}  # fmt: skip
"""The plant node's parameters a robot file may set."""
_CONTROLLER_KEYS = {
    "joints", "controller", "trajectory", "period", "executor", "effort_limits", "on_fault",
    "fault_hold_time", "state_timeout", "max_joint_speed", "exclusive_inputs", "switch_history",
    "autostart", "runtime_changes", "allow_partial_joints_goal", "position_limits",
    "trajectory_file", "constraints", "action_monitor_rate", "state_publish_rate",
    "cancel_stop_time", "action_result_timeout", "cpu_affinity", "realtime_priority",
}  # fmt: skip


def _closest(key: str, known: set[str] | list[str]) -> str:
    match = difflib.get_close_matches(key, list(known), n=1)
    return f" (did you mean {match[0]!r}?)" if match else ""


@dataclass(frozen=True)
class RobotConfig:
    """The ``plant`` and ``controller`` parameters of a robot file (either may be empty)."""

    path: Path
    plant: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)

    @property
    def law(self) -> str | None:
        """The ``controller`` entry: the law the file runs, or None."""
        return self.controller.get("controller")

    def law_params(self, law: str) -> dict[str, Any]:
        """The file's parameters of ``law`` (to overlay config/controllers.yaml)."""
        return dict(self.controller.get(law) or {})

    @property
    def trajectory(self) -> tuple[str | None, dict[str, Any]]:
        """The reference the file names, and its per-joint values."""
        name = self.controller.get("trajectory")
        values = dict(self.controller.get(name) or {}) if name else {}
        return name, values

    def plant_model(self, h: float = 1e-3) -> PlantModel:
        """The arm of the plant section (the built-in PUMA 560 when it names none)."""
        arm = load_loop_model(self.loop_settings(), float(self.plant.get("period", h)))
        joints = self.controller.get("joints")
        if joints is not None and list(joints) != list(arm.joint_names):
            raise ConfigError(
                f"{self.path}: controller joints {list(joints)} differ from the plant's "
                f"{list(arm.joint_names)} (in process the command order is the plant's)"
            )
        return arm

    def simulate_kwargs(self, h: float = 1e-3) -> dict[str, Any]:
        """The settings of :func:`~tde_control.experiments.sim.simulate` this file gives (the
        plant model loaded, the law and reference included when named)."""
        p = self.plant
        out: dict[str, Any] = {"model": self.plant_model(h)}
        if "period" in p:
            out["h"] = float(p["period"])
        if "friction" in p:
            out["friction"] = p["friction"]
        coefficients = {k: p[f"friction_{k}"] for k in _STRIBECK if f"friction_{k}" in p}
        if coefficients:
            out["friction_coefficients"] = coefficients
        for key, name in (
            ("friction_scale", "friction_scale"), ("payload", "payload"),
            ("disturbance", "disturbance"), ("noise_seed", "noise_seed"),
            ("command_latency_steps", "command_latency_steps"),
        ):  # fmt: skip
            if key in p:
                out[name] = p[key]
        if "initial_position" in p:
            out["q0"] = list(p["initial_position"])
        if p.get("effort_limits") and any(v != 0 for v in p["effort_limits"]):
            out["effort_limits"] = list(p["effort_limits"])
        if "noise_sd" in p:
            out["noise_sd"] = tuple(p["noise_sd"])
        if "sensor" in p or any(k in p for k in SENSOR_KEYS):
            try:
                out["sensor"] = sensor_settings(p.get("sensor"), {k: p.get(k) for k in SENSOR_KEYS})
            except ConfigError as err:
                raise ConfigError(f"{self.path}: {err}") from None
        name, values = self.trajectory
        if name is not None:
            out["trajectory"] = name
            out["trajectory_params"] = values
        return out

    def loop_settings(self) -> dict[str, Any]:
        """What every run of a sweep or tuning on this arm shares, as plain data (a Dask task
        carries it and loads the model itself, :func:`load_loop_model`): the plant model and
        its options, and the reference."""
        p = self.plant
        name, values = self.trajectory
        out: dict[str, Any] = {
            "model": p.get("model", BUILTIN_MODEL),
            "joints": None if p.get("joints") is None else list(p["joints"]),
            "integrator": p.get("integrator", "RK4"),
            "use_model_actuators": bool(p.get("use_model_actuators", False)),
        }
        if name is not None:
            out["trajectory"] = name
            out["trajectory_params"] = values
        return out

    def sweep_settings(self) -> dict[str, Any]:
        """The plant section as the plant and loop settings of a sweep or tuning scenario
        (:data:`~tde_control.experiments.sweep_spec.PLANT_SETTINGS` names)."""
        p = self.plant
        out = {
            k: p[k]
            for k in ("friction", "friction_scale", "payload", "command_latency_steps",
                      *(f"friction_{c}" for c in _STRIBECK), "sensor", *SENSOR_KEYS)
            if k in p
        }  # fmt: skip
        if p.get("effort_limits") and any(v != 0 for v in p["effort_limits"]):
            out["effort_limits"] = list(p["effort_limits"])
        if "initial_position" in p:
            out["q0"] = list(p["initial_position"])
        if "noise_sd" in p:
            out["noise_sd_q"], out["noise_sd_qd"] = (float(v) for v in p["noise_sd"])
        return out


def plant_parameters(settings: Mapping[str, Any], noise_seed: int | None = None) -> dict:
    """Sweep or scenario settings (:data:`~tde_control.experiments.sweep_spec.PLANT_SETTINGS`
    names) as the plant node's parameters (the inverse of :meth:`RobotConfig.sweep_settings`);
    floats keep their decimal point in YAML."""
    out: dict[str, Any] = {}
    for key, value in settings.items():
        if key == "q0":
            out["initial_position"] = [float(v) for v in value]
        elif key in ("noise_sd_q", "noise_sd_qd"):
            sd = out.setdefault("noise_sd", [0.0, 0.0])
            sd[key == "noise_sd_qd"] = float(value)
        elif key in ("friction", "command_latency_steps", "sensor", "velocity_source",
                     "sensor_delay_steps"):  # fmt: skip
            out[key] = value
        elif isinstance(value, list | tuple):
            out[key] = [float(v) for v in value]
        else:
            out[key] = float(value)
    if noise_seed is not None and "noise_sd" in out:
        out["noise_seed"] = int(noise_seed)
    return out


def load_loop_model(loop: Mapping[str, Any], h: float = 1e-3) -> PlantModel:
    """The plant model of :meth:`RobotConfig.loop_settings` (the built-in PUMA without one)."""
    return load_plant_model(
        loop.get("model", BUILTIN_MODEL), loop.get("joints"), h=h,
        integrator=loop.get("integrator", "RK4"),
        use_model_actuators=bool(loop.get("use_model_actuators", False)),
    )  # fmt: skip


def _section(doc: Any, node: str, file: Path) -> dict[str, Any]:
    key = node_key(doc, node)
    if key is None:
        return {}
    try:
        params = doc[key]["ros__parameters"]
    except (TypeError, KeyError):
        raise ConfigError(f"{file}: expected '{node}: ros__parameters: ...'") from None
    if not isinstance(params, dict):
        raise ConfigError(f"{file}: {node} ros__parameters must be a mapping")
    return params


def read_robot_config(path: str | Path) -> RobotConfig:
    """Read and check a robot parameter file (module docstring); ConfigError names a file
    that cannot be read, a section that is not a node's parameters, an unknown key (with the
    closest declared one) and a trajectory value that is not a list."""
    file = resolve_model_path(path) if str(path).startswith("package://") else Path(path)
    try:
        doc = yaml.safe_load(file.read_text())
    except OSError as err:
        raise ConfigError(f"cannot read parameter file {file}: {err.strerror}") from None
    except yaml.YAMLError as err:
        detail = " ".join(str(err).split())
        raise ConfigError(f"parameter file {file} is not valid YAML: {detail}") from None
    if node_key(doc, "plant") is None and node_key(doc, "controller") is None:
        keys = ", ".join(map(str, doc)) if isinstance(doc, dict) else "none"
        raise ConfigError(
            f"{file}: expected a 'plant' and/or 'controller' section (plant, /plant or "
            f"/**/plant; its keys: {keys}): in process no other applies"
        )
    plant = _section(doc, "plant", file)
    controller = _section(doc, "controller", file)
    for key in plant:
        if key not in PLANT_KEYS:
            raise ConfigError(
                f"{file}: plant.{key} is not a parameter of the plant{_closest(key, PLANT_KEYS)}"
            )
    known = _CONTROLLER_KEYS | set(LAWS) | set(TRAJECTORY_PARAMETERS)
    for key, value in controller.items():
        if key not in known:
            raise ConfigError(
                f"{file}: controller.{key} is not a parameter of the controller"
                f"{_closest(key, known)}"
            )
        if key in TRAJECTORY_PARAMETERS and isinstance(value, Mapping):
            for name in value:
                if name not in TRAJECTORY_PARAMETERS[key]:
                    raise ConfigError(
                        f"{file}: controller.{key}.{name} is not a parameter of trajectory "
                        f"{key!r}{_closest(name, list(TRAJECTORY_PARAMETERS[key]))}"
                    )
        if key in LAWS and isinstance(value, Mapping):
            names = {s.name for s in LAWS[key].SPECS}
            for name in value:
                if name not in names:
                    raise ConfigError(
                        f"{file}: controller.{key}.{name} is not a parameter of {key}"
                        f"{_closest(name, names)}"
                    )
    return RobotConfig(file, plant, controller)
