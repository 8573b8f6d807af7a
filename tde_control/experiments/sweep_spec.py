"""The specification of a sweep: which runs, with which settings (issue 13, item 4).

A spec is a YAML mapping::

    controller: fotsmc_pid          # a name of LAWS
    duration: 20.0                  # s per run
    robot: config/robots/puma560_6dof.yaml   # optional: the arm (default the built-in PUMA)
    set:                            # fixed settings of every run
      second_tde: false
      effort_limits: [97.6, 186.4, 89.4]
    grid:                           # name: list of values; the runs are their cartesian product
      payload: [0.0, 1.25, 2.5]
      friction_scale: [0.5, 1.0, 2.0]
    random:                         # n draws per grid point (n = 1 without ``random``)
      n: 100
      seed: 1
      noise_sd_q: {uniform: [0.0, 1.0e-4]}
      K: {loguniform: [10.0, 100.0]}   # a per-joint gain: one draw, on every joint

Names are the parameters of the controller's law (``config/controllers.yaml``; a per-joint one
takes a number or one per joint) and the plant and loop settings of :data:`PLANT_SETTINGS`.
``robot`` names a robot parameter file (:mod:`~tde_control.experiments.robot_config`, a path
or ``package://tde_control/...``): its plant model, joints and reference are every run's, its
plant settings and its law parameters the defaults under ``set``. Run ``i``
(in the order: grid points in the order of the keys, the last key fastest, then the ``n`` draws)
draws its random values, and its measurement-noise seed, from ``numpy.random.default_rng((seed,
i))`` alone, so a run's settings do not depend on the batch it is computed in, nor on the
machine. Every run's settings are validated when the spec is read (law parameters against the
law's schema), so a bad spec fails at once, naming the key and why, before anything runs.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sim_plant.sensor import SENSOR_KEYS, sensor_settings
from tde_control.control.laws import law_class
from tde_control.control.parameters import load_law_params, validate_params
from tde_control.errors import ConfigError
from tde_control.experiments.batch import LoopRun
from tde_control.experiments.robot_config import read_robot_config

__all__ = [
    "DISTRIBUTIONS",
    "PLANT_SETTINGS",
    "SpecRobot",
    "SweepRun",
    "SweepSpec",
    "check_plant_setting",
    "finite_number",
    "load_sweep_spec",
    "read_spec_document",
    "spec_robot",
]

PLANT_SETTINGS: dict[str, str] = {
    "friction": "none or stribeck",
    "friction_scale": "multiplies the Stribeck levels b0, b1, b2 (>= 0)",
    **{f"friction_{c}": f"eq. 11's {c}" for c in ("b0", "b1", "b2", "psi1", "psi2")},
    "payload": "point mass at the wrist centre (kg, >= 0)",
    "effort_limits": "drive limits (N m), one number per joint",
    "q0": "initial position (rad), one number per joint",
    "noise_sd_q": "measurement noise on q, standard deviation (rad)",
    "noise_sd_qd": "measurement noise on q', standard deviation (rad/s)",
    "command_latency_steps": "commands applied this many steps late (integer >= 0)",
    "sensor": "a sensor profile of config/sensors.yaml (ideal, encoder_1e-4, ...)",
    "encoder_resolution": "encoder rad per count at the joint (> 0), one number or one per joint",
    "velocity_source": "the measured velocity: true, difference or filtered",
    "velocity_cutoff_hz": "the filtered velocity's low-pass cutoff (Hz)",
    "sensor_delay_steps": "measurements seen this many steps late (integer >= 0)",
}
"""The plant and loop settings a spec may name, beside the law's parameters."""

DISTRIBUTIONS = ("uniform", "normal", "loguniform")
_VECTORS = ("effort_limits", "q0")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its index, the values of the varied names, and every setting."""

    index: int
    varied: dict[str, Any]
    settings: dict[str, Any]
    noise_seed: int

    def simulate_kwargs(self, controller: str, duration: float) -> dict[str, Any]:
        """The arguments of :func:`~tde_control.experiments.sim.simulate` for this run."""
        s = dict(self.settings)
        plant = {k: s.pop(k) for k in list(s) if k in PLANT_SETTINGS}
        coefficients = {
            k.removeprefix("friction_"): plant.pop(k)
            for k in list(plant)
            if k.startswith("friction_") and k != "friction_scale"
        }
        kwargs: dict[str, Any] = {
            "controller": controller,
            "duration": duration,
            "overrides": s,
            "friction": plant.pop("friction", "stribeck"),
            "friction_scale": plant.pop("friction_scale", 1.0),
            "friction_coefficients": coefficients,
            "payload": plant.pop("payload", 0.0),
            "noise_sd": (plant.pop("noise_sd_q", 0.0), plant.pop("noise_sd_qd", 0.0)),
            "noise_seed": self.noise_seed,
            "command_latency_steps": plant.pop("command_latency_steps", 0),
        }
        sensor = {k: plant.pop(k) for k in ("sensor", *SENSOR_KEYS) if k in plant}
        if sensor:
            kwargs["sensor"] = sensor_settings(sensor.pop("sensor", None), sensor)
        if "effort_limits" in plant:
            kwargs["effort_limits"] = plant.pop("effort_limits")
        if "q0" in plant:
            kwargs["q0"] = plant.pop("q0")
        return kwargs

    def loop_run(self) -> LoopRun:
        """This run as one run of a batch of the batched engine."""
        kwargs = self.simulate_kwargs("", 0.0)
        return LoopRun(**{k: v for k, v in kwargs.items() if k not in ("controller", "duration")})


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec and its runs (:func:`load_sweep_spec`)."""

    controller: str
    duration: float
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    random: dict[str, tuple[str, float, float]]
    n_random: int
    seed: int
    runs: tuple[SweepRun, ...] = field(repr=False)
    source: dict[str, Any] = field(default_factory=dict, repr=False)
    loop: dict[str, Any] = field(default_factory=dict)
    """The arm and reference every run shares (``robot``; empty: the built-in PUMA 560 and
    the paper's reference): ``RobotConfig.loop_settings``."""
    n_joints: int = 3

    @property
    def varied(self) -> list[str]:
        """The names that differ between runs: grid keys, then random ones."""
        return [*self.grid, *self.random]


def _fail(key: str, why: str, spec: str = "sweep spec") -> ConfigError:
    return ConfigError(f"{spec}: {key}: {why}")


def finite_number(key: str, value: Any, spec: str = "sweep spec") -> float:
    """``value`` as a float, or the ConfigError ``"<spec>: <key>: ... is not a finite number"``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(key, f"{value!r} is not a finite number", spec)
    return float(value)


def _distribution(key: str, value: Any) -> tuple[str, float, float]:
    if not isinstance(value, Mapping) or len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
        raise _fail(key, f"{value!r}: need one of {{uniform | normal | loguniform: [a, b]}}")
    kind, args = next(iter(value.items()))
    if not isinstance(args, list | tuple) or len(args) != 2:
        raise _fail(key, f"{kind} needs two numbers, got {args!r}")
    a, b = (finite_number(key, x) for x in args)
    if kind == "normal" and b < 0:
        raise _fail(key, f"normal: the standard deviation {b:g} is negative")
    if kind != "normal" and not a < b:
        raise _fail(key, f"{kind}: need low < high, got [{a:g}, {b:g}]")
    if kind == "loguniform" and a <= 0:
        raise _fail(key, f"loguniform: need low > 0, got {a:g}")
    return kind, a, b


def _draw(rng: np.random.Generator, dist: tuple[str, float, float]) -> float:
    kind, a, b = dist
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "normal":
        return float(rng.normal(a, b))
    return float(math.exp(rng.uniform(math.log(a), math.log(b))))


def check_plant_setting(
    key: str, name: str, value: Any, spec: str = "sweep spec", n_joints: int = 3
) -> Any:
    """The value of the plant or loop setting ``name`` (of :data:`PLANT_SETTINGS`),
    normalised, or the ConfigError naming ``spec`` and ``key`` (where it was found); vectors
    have ``n_joints`` numbers."""
    if name == "friction":
        if value not in ("none", "stribeck"):
            raise _fail(key, f"{value!r}: allowed values are none, stribeck", spec)
        return value
    if name in _VECTORS:
        scalar = isinstance(value, int | float) and name == "effort_limits"
        items = [value] * n_joints if scalar else value
        if not isinstance(items, list | tuple) or len(items) != n_joints:
            raise _fail(key, f"{value!r}: need {n_joints} numbers (one per joint)", spec)
        numbers = [finite_number(key, x, spec) for x in items]
        if name == "effort_limits" and any(x <= 0 for x in numbers):
            raise _fail(key, f"{value!r}: drive limits must be > 0 (N m)", spec)
        return numbers
    if name in ("command_latency_steps", "sensor_delay_steps"):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise _fail(key, f"{value!r}: need an integer >= 0", spec)
        return value
    if name in ("sensor", "velocity_source", "encoder_resolution", "velocity_cutoff_hz"):
        try:  # the sensor module's own check, for n_joints at the engine's 1 ms period
            setting = {} if name == "sensor" else {name: value}
            if name == "velocity_cutoff_hz":
                setting["velocity_source"] = "filtered"
            sensor_settings(value if name == "sensor" else None, setting).check(n_joints, 1e-3)
        except ConfigError as err:
            raise _fail(key, str(err), spec) from None
        return list(value) if isinstance(value, list | tuple) else value
    if name.startswith("friction_") and name != "friction_scale" and isinstance(value, list):
        return [check_plant_setting(key, name, v, spec, n_joints) for v in value]
    x = finite_number(key, value, spec)
    if x < 0 or (name in ("friction_psi1", "friction_psi2") and x == 0):
        raise _fail(key, f"{value!r}: must be {'> 0' if 'psi' in name else '>= 0'}", spec)
    return x


def _check_name(key: str, name: str, law: str, law_names: set[str]) -> None:
    if name not in law_names and name not in PLANT_SETTINGS:
        raise _fail(
            key,
            f"unknown name {name!r}; {law} parameters: {', '.join(sorted(law_names))}; plant "
            f"and loop settings: {', '.join(PLANT_SETTINGS)}",
        )


def read_spec_document(source: str | Path | Mapping[str, Any], what: str, keys: str) -> dict:
    """The mapping of a spec given as a YAML file or as a mapping, or the one-line ConfigError
    (``"<what> FILE: cannot read ..."``, ``"... not valid YAML"``, ``"<what>: must be a mapping
    (<keys>)"``)."""
    if isinstance(source, Mapping):
        doc: Any = dict(source)
    else:
        try:
            doc = yaml.safe_load(Path(source).read_text())
        except OSError as err:
            raise ConfigError(f"{what} {source}: cannot read ({err.strerror or err})") from err
        except yaml.YAMLError as err:
            raise ConfigError(f"{what} {source}: not valid YAML ({err})") from err
    if not isinstance(doc, dict):
        raise ConfigError(f"{what}: must be a mapping ({keys})")
    return doc


def load_sweep_spec(source: str | Path | Mapping[str, Any]) -> SweepSpec:
    """Read, validate and expand a spec (a YAML file or its mapping) into its runs.

    Raises
    ------
    ConfigError
        One line naming the key and why: a missing or unknown top-level key, an unknown name, a
        value outside the law's schema, a malformed distribution.
    """
    keys = "controller, duration, robot, set, grid, random"
    doc = read_spec_document(source, "sweep spec", keys)
    unknown = sorted(set(doc) - set(keys.split(", ")))
    if unknown:
        raise _fail(unknown[0], f"unknown key; valid: {keys}")
    if "controller" not in doc:
        raise _fail("controller", "missing")
    law = doc["controller"]
    try:
        cls = law_class(law)
    except ConfigError as err:
        raise _fail("controller", str(err)) from None
    duration = finite_number("duration", doc.get("duration", 20.0))
    if duration <= 0:
        raise _fail("duration", f"{duration:g} s: must be > 0")
    law_names = {s.name for s in cls.SPECS}
    sections = {}
    for section in ("set", "grid", "random"):
        value = doc.get(section) or {}
        if not isinstance(value, dict):
            raise _fail(section, f"must be a mapping of names, got {type(value).__name__}")
        sections[section] = value
    robot = spec_robot(doc.get("robot"))
    n = robot.n_joints if robot is not None else 3
    fixed = {**(robot.settings if robot is not None else {}), **sections["set"]}
    for name in fixed:
        _check_name(f"set.{name}", name, law, law_names)
    grid: dict[str, list[Any]] = {}
    for name, values in sections["grid"].items():
        _check_name(f"grid.{name}", name, law, law_names)
        if not isinstance(values, list) or not values:
            raise _fail(f"grid.{name}", f"{values!r}: need a non-empty list of values")
        grid[name] = list(values)
    rand = dict(sections["random"])
    n_random, seed = 1, 0
    random: dict[str, tuple[str, float, float]] = {}
    if rand:
        n_random, seed = rand.pop("n", None), rand.pop("seed", 0)
        if isinstance(n_random, bool) or not isinstance(n_random, int) or n_random < 1:
            raise _fail("random.n", f"{n_random!r}: need an integer >= 1")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _fail("random.seed", f"{seed!r}: need an integer >= 0")
        for name, dist in rand.items():
            _check_name(f"random.{name}", name, law, law_names)
            if name in grid or name in fixed:
                raise _fail(f"random.{name}", "also in set or grid")
            random[name] = _distribution(f"random.{name}", dist)
    both = sorted(set(grid) & set(fixed))
    if both:
        raise _fail(f"grid.{both[0]}", "also in set")
    law_defaults = robot.law_params(law) if robot is not None else {}
    runs = _expand(law, cls.SPECS, fixed, grid, random, n_random, seed, law_defaults, n)
    return SweepSpec(
        law, duration, fixed, grid, random, n_random, seed, runs, dict(doc),
        loop=robot.loop if robot is not None else {}, n_joints=n,
    )  # fmt: skip


@dataclass(frozen=True)
class SpecRobot:
    """The arm of a spec's ``robot`` file: what its runs share, their default plant settings
    and law parameters, its number of joints."""

    loop: dict[str, Any]
    settings: dict[str, Any]
    controller: dict[str, Any]
    n_joints: int

    def law_params(self, law: str) -> dict[str, Any]:
        return dict(self.controller.get(law) or {})


def spec_robot(value: Any, spec: str = "sweep spec") -> SpecRobot | None:
    """The spec's ``robot`` entry read (:func:`read_robot_config`), None without one; its
    errors name the key."""
    if value is None:
        return None
    if not isinstance(value, str):
        raise _fail("robot", f"{value!r}: need the path of a robot parameter file", spec)
    try:
        robot = read_robot_config(value)
        arm = robot.plant_model()
    except ConfigError as err:
        raise _fail("robot", str(err), spec) from None
    return SpecRobot(robot.loop_settings(), robot.sweep_settings(), robot.controller, arm.n_joints)


def _expand(
    law: str,
    specs: Sequence[Any],
    fixed: dict[str, Any],
    grid: dict[str, list[Any]],
    random: dict[str, tuple[str, float, float]],
    n_random: int,
    seed: int,
    law_defaults: Mapping[str, Any],
    n_joints: int,
) -> tuple[SweepRun, ...]:
    law_names = {s.name for s in specs}
    defaults = load_law_params(law, tuple(specs), law_defaults, n_joints=n_joints)
    runs = []
    points = itertools.product(*grid.values()) if grid else [()]
    index = 0
    for point in points:
        for _ in range(n_random):
            rng = np.random.default_rng((seed, index))
            varied = dict(zip(grid, point, strict=True))
            varied.update({name: _draw(rng, dist) for name, dist in random.items()})
            noise_seed = int(rng.integers(2**63 - 1))
            settings = {**fixed, **varied}
            for name, value in settings.items():
                where = f"{'grid' if name in grid else 'random' if name in random else 'set'}"
                key = f"{where}.{name}"
                if name in PLANT_SETTINGS:
                    settings[name] = check_plant_setting(key, name, value, n_joints=n_joints)
            overrides = {k: v for k, v in settings.items() if k in law_names}
            settings = {**{k: v for k, v in law_defaults.items() if k not in settings}, **settings}
            try:
                validate_params(law, tuple(specs), {**defaults, **overrides}, n_joints)
            except ConfigError as err:  # it names the parameter and its allowed values
                raise _fail(f"run {index}", str(err)) from None
            runs.append(SweepRun(index, varied, settings, noise_seed))
            index += 1
    return tuple(runs)
