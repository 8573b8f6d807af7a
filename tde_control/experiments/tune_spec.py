"""The specification of a tuning: which law, which free parameters, scenarios, cost, budget
(issue 15, item 1).

A spec is a YAML mapping (``config/tuning/`` has the committed ones)::

    controller: fotsmc_pid          # a name of LAWS
    duration: 20.0                  # s per run
    robot: config/robots/puma560_6dof.yaml   # optional: the arm (default the built-in PUMA)
    set:                            # fixed law parameters, over config/controllers.yaml
      second_tde: false
    free:                           # name: [low, high] or [low, high, log] (positive gains),
      K: [1.0, 1000.0, log, per_joint]   # + per_joint: one value per joint, else one shared
      phi: [0.01, 10.0, log]
      alpha:                        # per joint, bounds of its own (joint order):
        per_joint: [[0.05, 0.5], [0.1, 1.0], [0.01, 0.1]]
        log: true
    scenarios:                      # plant and loop settings of a sweep (PLANT_SETTINGS)
      - {name: stribeck, friction: stribeck, effort_limits: [97.6, 186.4, 89.4]}
    report_scenarios: []            # evaluated for the report only, not in the cost
    cost: worst                     # worst | mean over the scenarios of ``metric``
    metric: rms_sum                 # rms_sum | rms_second_half_sum | rms_after_1s_sum | ...
    constraints:
      torque_within_limits: true    # commanded |tau| <= effort_limits for t >= 0.5 s
      chattering_index_max: 0.5     # N m (mean |tau_k - tau_(k-1)|, t >= 1 s); null: none
      tde_margin: 1.0               # the whole-arm TDE margin over the workspace >= this
    sampler: cmaes                  # cmaes (default) | tpe
    population: 32                  # trials per generation: one batched evaluation
    trials: 1000
    seed: 1

No divergence is always required. A free parameter must be a ``float`` or ``vector`` of the
law's schema with bounds inside the schema's range (``log`` needs ``low > 0``); a ``vector``
is one value on every joint unless ``per_joint``; a mapping ``{per_joint: [[low, high], ...],
log: true|false}`` gives each joint bounds of its own (an arm whose joints' inertias differ
70x cannot share one ``alpha`` range). ``constraints.tde_margin`` (default 1, for a law with
``alpha``; ``null``: none) makes a trial whose gains break the TDE stability bound anywhere in
the arm's workspace (:func:`~tde_control.control.tde.tde_gain_margin` over the 500 configurations
``tde robot check`` samples, with the trial's ``second_tde``) infeasible, not only along the
tuned trajectory. The structural parameters (bool, choice)
are fixed under ``set``. The starting point is the law's configuration (``config/
controllers.yaml`` with ``set``), clipped into the bounds. ``robot`` names a robot parameter
file (as in a sweep spec): its arm, joints and reference are every run's, its plant settings
the defaults of each scenario and its law parameters the configuration under ``set``.
Everything is validated when the spec is read, so a bad spec fails at once with one line
naming the key and why.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tde_control.control.laws import law_class
from tde_control.control.parameters import STRUCTURAL_KINDS, ParamSpec, load_law_params
from tde_control.control.tde import tde_gain_margin
from tde_control.errors import ConfigError
from tde_control.experiments.robot_check import mass_samples
from tde_control.experiments.robot_config import load_loop_model
from tde_control.experiments.running_metrics import LATE_FROM
from tde_control.experiments.sweep_spec import (
    PLANT_SETTINGS,
    SpecRobot,
    SweepRun,
    check_plant_setting,
    finite_number,
    read_spec_document,
    spec_robot,
)

__all__ = [
    "CHATTERING_INDEX_MAX",
    "COSTS",
    "METRICS",
    "SAMPLERS",
    "TDE_MARGIN_MIN",
    "FreeParam",
    "Scenario",
    "TuneSpec",
    "load_tune_spec",
]

COSTS = ("worst", "mean")
"""How the scenarios' values of the metric make the cost."""

METRICS = ("rms_sum", "rms_second_half_sum", "rms_after_1s_sum", "rms_after_2s_sum")
"""Metrics a cost may use (sums over the joints of RMS tracking errors, rad)."""

SAMPLERS = ("cmaes", "tpe")
"""Optuna samplers a spec may choose (CMA-ES, the default, or TPE)."""

_WINDOW_STARTS = {"rms_after_1s_sum": 1.0, "rms_after_2s_sum": 2.0}  # s; the others start at 0
_CHATTER_FROM = 1.0  # s: the chattering index counts t >= 1 s (RunningMetrics' chatter_from)

_KEYS = (
    "controller", "duration", "robot", "set", "free", "scenarios", "report_scenarios", "cost",
    "metric", "constraints", "sampler", "population", "trials", "seed",
)  # fmt: skip
_CONSTRAINTS = ("torque_within_limits", "chattering_index_max", "tde_margin")
TDE_MARGIN_MIN = 1.0
"""Default of ``constraints.tde_margin``: stable over the sampled workspace."""
MARGIN_SAMPLES = 500  # configurations of the margin (tde robot check's default, seed 0)
CHATTERING_INDEX_MAX = 0.5
"""Default bound (N m) of the chattering index (mean |tau_k - tau_(k-1)| over t >= 1 s): about
five times what the paper's gains give under Stribeck friction (0.105 N m), a tenth of a
percent of the drive limits per step; ``null`` in a spec removes it."""
_FLAGS = ("log", "per_joint")


@dataclass(frozen=True)
class FreeParam:
    """One free law parameter: its bounds, log scale, and whether each joint has its own."""

    name: str
    low: float
    high: float
    log: bool
    per_joint: bool
    vector: bool
    n_joints: int = 3
    joint_bounds: tuple[tuple[float, float], ...] | None = None
    """Per-joint (low, high) of a ``per_joint`` parameter given them; None: ``low``, ``high``."""

    def bounds(self) -> list[tuple[float, float]]:
        """(low, high) of each optimiser variable (:attr:`trial_names`)."""
        if self.joint_bounds is not None:
            return list(self.joint_bounds)
        return [(self.low, self.high)] * len(self.trial_names)

    @property
    def trial_names(self) -> tuple[str, ...]:
        """The names of the optimiser's variables: ``K`` or ``K.joint1`` .. ``K.joint<n>``."""
        if self.per_joint:
            return tuple(f"{self.name}.joint{j}" for j in range(1, self.n_joints + 1))
        return (self.name,)

    def value(self, trial: Mapping[str, float]) -> float | list[float]:
        """The law parameter's value from the optimiser's variables ``trial``."""
        if self.per_joint:
            return [float(trial[n]) for n in self.trial_names]
        x = float(trial[self.name])
        return [x] * self.n_joints if self.vector else x

    def start(self, config_value: Any) -> dict[str, float]:
        """The optimiser's variables of ``config_value`` (the law's configuration), clipped into
        the bounds; a shared vector starts at the (geometric, for ``log``) mean of its joints."""
        values = np.atleast_1d(np.asarray(config_value, dtype=float))
        if not self.per_joint and np.ptp(values) > 0:
            values = np.array([np.exp(np.log(values).mean()) if self.log else values.mean()])
        elif not self.per_joint:
            values = values[:1]
        low, high = np.array(self.bounds()).T
        clipped = np.clip(values, low, high)
        return {n: float(v) for n, v in zip(self.trial_names, clipped, strict=True)}


@dataclass(frozen=True)
class Scenario:
    """A named set of plant and loop settings (those of a sweep) and its noise seed."""

    name: str
    settings: dict[str, Any]
    noise_seed: int

    def sweep_run(self, index: int, law_params: Mapping[str, Any]) -> SweepRun:
        """Run ``index`` of an evaluation: this scenario with the law parameters ``law_params``."""
        return SweepRun(index, {}, {**law_params, **self.settings}, self.noise_seed)


@dataclass(frozen=True)
class TuneSpec:
    """A validated tuning spec (:func:`load_tune_spec`)."""

    controller: str
    duration: float
    fixed: dict[str, Any]
    free: tuple[FreeParam, ...]
    scenarios: tuple[Scenario, ...]
    report_scenarios: tuple[Scenario, ...]
    cost: str
    metric: str
    torque_within_limits: bool
    chattering_index_max: float | None
    sampler: str
    population: int
    trials: int
    seed: int
    source: dict[str, Any] = field(default_factory=dict, repr=False)
    loop: dict[str, Any] = field(default_factory=dict)
    """The arm and reference every run shares (``robot``; empty: the built-in PUMA 560)."""
    n_joints: int = 3
    tde_margin_min: float | None = None
    """``constraints.tde_margin``: the least whole-arm TDE margin of a feasible trial."""
    mass_matrices: Any = field(default=None, repr=False, compare=False)
    """M(q) (K, n, n) at the arm's workspace sample (when ``tde_margin_min`` is set)."""

    def tde_margin(self, trial: Mapping[str, float]) -> float | None:
        """The whole-arm TDE margin of a trial's ``alpha`` (and ``second_tde``) over the
        workspace sample; None for a law without ``alpha``."""
        if self.mass_matrices is None:
            return None
        params = load_law_params(
            self.controller, law_class(self.controller).SPECS, self.law_params(trial),
            n_joints=self.n_joints,
        )  # fmt: skip
        alpha = np.broadcast_to(np.asarray(params["alpha"], dtype=float), (self.n_joints,))
        return tde_gain_margin(self.mass_matrices, alpha, bool(params.get("second_tde", False)))

    @property
    def trial_names(self) -> tuple[str, ...]:
        """Every optimiser variable, in the spec's order."""
        return tuple(n for p in self.free for n in p.trial_names)

    def law_params(self, trial: Mapping[str, float]) -> dict[str, Any]:
        """The law parameters of a trial: ``set`` and the free values (over the config)."""
        return {**self.fixed, **{p.name: p.value(trial) for p in self.free}}

    def start(self) -> dict[str, float]:
        """The starting point: the law's configuration (with ``set``), clipped into the bounds."""
        config = load_law_params(
            self.controller, law_class(self.controller).SPECS, self.fixed,
            n_joints=self.n_joints,
        )  # fmt: skip
        point: dict[str, float] = {}
        for p in self.free:
            point.update(p.start(config[p.name]))
        return point


def _fail(key: str, why: str) -> ConfigError:
    return ConfigError(f"tuning spec: {key}: {why}")


def _number(key: str, value: Any) -> float:
    return finite_number(key, value, "tuning spec")


def _integer(key: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _fail(key, f"{value!r}: need an integer >= {low}")
    return value


def _check_bounds(key: str, spec: ParamSpec, low: float, high: float, log: bool) -> None:
    if not low < high:
        raise _fail(key, f"bounds [{low:g}, {high:g}] are reversed or empty: need low < high")
    if not (spec.contains(low) and spec.contains(high)):
        raise _fail(key, f"bounds [{low:g}, {high:g}] leave the schema's range {spec.allowed()}")
    if log and low <= 0:
        raise _fail(key, f"log scale needs low > 0, got {low:g}")


def _per_joint_param(key: str, spec: ParamSpec, value: dict, n_joints: int) -> FreeParam:
    """``{per_joint: [[low, high], ...], log: bool}``: bounds of each joint's own."""
    bad = sorted(set(value) - {"per_joint", "log"})
    if bad:
        raise _fail(f"{key}.{bad[0]}", "unknown; valid: per_joint, log")
    if spec.kind != "vector":
        raise _fail(key, "per_joint applies to per-joint (vector) parameters only")
    rows = value.get("per_joint")
    if not isinstance(rows, list) or len(rows) != n_joints:
        raise _fail(f"{key}.per_joint", f"need {n_joints} [low, high] pairs (one per joint, in "
                    "joint order)")  # fmt: skip
    log = value.get("log", False)
    if not isinstance(log, bool):
        raise _fail(f"{key}.log", f"{log!r}: need true or false")
    bounds = []
    for j, row in enumerate(rows):
        where = f"{key}.per_joint[{j}]"
        if not isinstance(row, list | tuple) or len(row) != 2:
            raise _fail(where, f"{row!r}: need [low, high]")
        low, high = _number(where, row[0]), _number(where, row[1])
        _check_bounds(where, spec, low, high, log)
        bounds.append((low, high))
    lows, highs = zip(*bounds, strict=True)
    return FreeParam(spec.name, min(lows), max(highs), log, True, True, n_joints, tuple(bounds))


def _free_param(key: str, spec: ParamSpec, value: Any, n_joints: int) -> FreeParam:
    if spec.kind in STRUCTURAL_KINDS:
        raise _fail(key, f"a {spec.kind} parameter chooses the law's structure: fix it under set")
    if isinstance(value, dict):
        return _per_joint_param(key, spec, value, n_joints)
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise _fail(key, f"{value!r}: need [low, high] with optional flags {', '.join(_FLAGS)}, "
                    "or {per_joint: [[low, high], ...], log: true|false}")  # fmt: skip
    low, high = _number(key, value[0]), _number(key, value[1])
    flags = list(value[2:])
    bad = [f for f in flags if f not in _FLAGS]
    if bad or len(set(flags)) != len(flags):
        raise _fail(key, f"flags {flags!r}: allowed are {', '.join(_FLAGS)}, each once")
    _check_bounds(key, spec, low, high, "log" in flags)
    if "per_joint" in flags and spec.kind != "vector":
        raise _fail(key, "per_joint applies to per-joint (vector) parameters only")
    return FreeParam(spec.name, low, high, "log" in flags, "per_joint" in flags,
                     spec.kind == "vector", n_joints)  # fmt: skip


def _scenarios(
    key: str, value: Any, seed: int, required: bool, robot: SpecRobot | None
) -> tuple[Scenario, ...]:
    if value is None and not required:
        return ()
    if not isinstance(value, list) or (required and not value):
        raise _fail(key, "need a non-empty list of scenarios (mappings of plant settings)")
    out = []
    for i, item in enumerate(value):
        where = f"{key}[{i}]"
        if not isinstance(item, dict):
            raise _fail(where, f"{item!r}: need a mapping of plant and loop settings")
        item = dict(item)
        name = str(item.pop("name", f"scenario{i}"))
        noise_seed = item.pop("noise_seed", None)
        settings: dict[str, Any] = {}
        n = 3 if robot is None else robot.n_joints
        for setting, v in {**(robot.settings if robot is not None else {}), **item}.items():
            if setting not in PLANT_SETTINGS:
                raise _fail(
                    f"{where}.{setting}",
                    f"unknown setting; valid: name, noise_seed, {', '.join(PLANT_SETTINGS)}",
                )
            settings[setting] = check_plant_setting(
                f"{where}.{setting}", setting, v, "tuning spec", n
            )
        if noise_seed is None:
            noise_seed = int(np.random.default_rng((seed, i)).integers(2**63 - 1))
        out.append(Scenario(name, settings, _integer(f"{where}.noise_seed", noise_seed, 0)))
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise _fail(key, f"scenario names must differ, got {names}")
    return tuple(out)


def load_tune_spec(source: str | Path | Mapping[str, Any]) -> TuneSpec:
    """Read and validate a tuning spec (a YAML file or its mapping).

    Raises
    ------
    ConfigError
        One line naming the key and why: an unknown key, parameter or setting, bounds reversed
        or outside the schema's range, an empty free set, a bad cost, constraint or budget.
    """
    doc = read_spec_document(source, "tuning spec", "controller, free, scenarios, ...")
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise _fail(unknown[0], f"unknown key; valid: {', '.join(_KEYS)}")
    if "controller" not in doc:
        raise _fail("controller", "missing")
    law = doc["controller"]
    try:
        cls = law_class(law)
    except ConfigError as err:
        raise _fail("controller", str(err)) from None
    specs = {s.name: s for s in cls.SPECS}
    duration = _number("duration", doc.get("duration", 20.0))
    if duration <= 0:
        raise _fail("duration", f"{duration:g} s: must be > 0")
    robot = spec_robot(doc.get("robot"), "tuning spec")
    n = 3 if robot is None else robot.n_joints
    fixed = doc.get("set") or {}
    if not isinstance(fixed, dict):
        raise _fail("set", "must be a mapping of law parameters")
    for name in fixed:
        if name not in specs:
            raise _fail(f"set.{name}", f"unknown {law} parameter; valid: {', '.join(specs)}")
    # The robot's law parameters are the configuration under set (the free ones: the start).
    fixed = {**(robot.law_params(law) if robot is not None else {}), **fixed}
    try:
        load_law_params(law, cls.SPECS, fixed, n_joints=n)
    except ConfigError as err:
        raise _fail("set", str(err)) from None
    free_doc = doc.get("free")
    if not isinstance(free_doc, dict) or not free_doc:
        raise _fail("free", "need a non-empty mapping name: [low, high, (log), (per_joint)]")
    free = []
    for name, value in free_doc.items():
        if name not in specs:
            raise _fail(f"free.{name}", f"unknown {law} parameter; valid: {', '.join(specs)}")
        if name in (doc.get("set") or {}):
            raise _fail(f"free.{name}", "also under set")
        free.append(_free_param(f"free.{name}", specs[name], value, n))
    seed = _integer("seed", doc.get("seed", 0), 0)
    scenarios = _scenarios("scenarios", doc.get("scenarios"), seed, True, robot)
    report = _scenarios("report_scenarios", doc.get("report_scenarios"), seed + 1, False, robot)
    twice = sorted({s.name for s in scenarios} & {s.name for s in report})
    if twice:
        raise _fail("report_scenarios", f"{twice[0]!r} is also the name of a tuning scenario")
    cost = doc.get("cost", "worst")
    if cost not in COSTS:
        raise _fail("cost", f"{cost!r}: allowed values are {', '.join(COSTS)}")
    metric = doc.get("metric", "rms_sum")
    if metric not in METRICS:
        raise _fail("metric", f"{metric!r}: allowed values are {', '.join(METRICS)}")
    if duration <= _WINDOW_STARTS.get(metric, 0.0):
        raise _fail("metric", f"{metric} starts at t = {_WINDOW_STARTS[metric]:g} s: the "
                    f"runs ({duration:g} s) end before")  # fmt: skip
    constraints = doc.get("constraints") or {}
    if not isinstance(constraints, dict):
        raise _fail("constraints", f"must be a mapping with {', '.join(_CONSTRAINTS)}")
    bad = sorted(set(constraints) - set(_CONSTRAINTS))
    if bad:
        raise _fail(f"constraints.{bad[0]}", f"unknown; valid: {', '.join(_CONSTRAINTS)}")
    torque = constraints.get("torque_within_limits", True)
    if not isinstance(torque, bool):
        raise _fail("constraints.torque_within_limits", f"{torque!r}: need true or false")
    chatter = constraints.get("chattering_index_max", CHATTERING_INDEX_MAX)
    if chatter is not None:
        chatter = _number("constraints.chattering_index_max", chatter)
        if chatter <= 0:
            raise _fail("constraints.chattering_index_max", f"{chatter:g}: must be > 0 (N m)")
    if torque and duration <= LATE_FROM:
        raise _fail("constraints.torque_within_limits", f"counts t >= {LATE_FROM:g} s: the runs "
                    f"({duration:g} s) end before (set it false, or run longer)")  # fmt: skip
    if chatter is not None and duration <= _CHATTER_FROM:
        raise _fail("constraints.chattering_index_max", f"counts t >= {_CHATTER_FROM:g} s: the "
                    f"runs ({duration:g} s) end before")  # fmt: skip
    margin = constraints.get("tde_margin", TDE_MARGIN_MIN if "alpha" in specs else None)
    mass = None
    if margin is not None:
        margin = _number("constraints.tde_margin", margin)
        if margin <= 0:
            raise _fail("constraints.tde_margin", f"{margin:g}: must be > 0")
        if "alpha" not in specs:
            raise _fail("constraints.tde_margin", f"{law} has no TDE gain alpha")
        mass, _ = mass_samples(load_loop_model(robot.loop if robot is not None else {}),
                               MARGIN_SAMPLES, 0)  # fmt: skip
    sampler = doc.get("sampler", "cmaes")
    if sampler not in SAMPLERS:
        raise _fail("sampler", f"{sampler!r}: allowed values are {', '.join(SAMPLERS)}")
    population = _integer("population", doc.get("population", 16), 2)
    trials = _integer("trials", doc.get("trials", 10 * population), 1)
    return TuneSpec(
        law, duration, dict(fixed), tuple(free), scenarios, report, cost, metric, torque,
        chatter, sampler, population, trials, seed, dict(doc),
        loop=robot.loop if robot is not None else {}, n_joints=n, tde_margin_min=margin,
        mass_matrices=mass,
    )  # fmt: skip
