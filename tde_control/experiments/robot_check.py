"""``tde robot check FILE``: what an arm asks of the TDE gain ``alpha``, before any run.

TDE needs one constant inertia estimate per joint (paper eq. 13) and nothing else about the
arm; the estimate must stay inside the stability bound of
:mod:`~tde_control.control.tde` (``alpha < 2 lambda_min`` for the plain TDE, ``(4/3)
lambda_min`` for the extrapolating one; for per-joint gains,
:func:`~tde_control.control.tde.tde_gain_margin`).
For a model file or a robot parameter file (or ``puma560``), over ``samples`` random
configurations within the joint ranges (seeded), :func:`check_robot` reports per joint:

- the diagonal of M(q), min and max (kg m^2), and the armature (reflected rotor inertia);
- the stable range of ``alpha`` for that joint alone, ``(0, 2 min M_jj)`` (plain TDE) and
  ``(0, (4/3) min M_jj)`` (extrapolating): the 1-DOF bound with the joint's smallest inertia;
- the largest gravity torque |G_j(q)| against the drive limit ``effort_limits``;

- the suggested ``alpha`` per joint: the gains :func:`~tde_control.control.tde.
  tde_gains_for_margin` gives the plain TDE for a whole-arm margin of
  :data:`SUGGESTED_MARGIN` over the sample (what ``tde robot init`` writes);

and, for a robot file's ``alpha`` (its controller's law), the margin of the whole matrix
(> 1 stable), and the same margin through the file's sensor (its plant section's ``sensor``
and keys) and the law's acceleration estimator (``accel_source``): the loop's lag lowers the
largest stable ``alpha / m`` from 2 (4/3 extrapolating) to
:func:`~tde_control.control.lag.tde_gain_limit` (issue 32; not computed for a nonlinear
estimator, SOED). **Errors** (``tde robot check`` exits 1): a margin <= 1 (either), an
``alpha`` outside its joint's stable range, gravity beyond a drive limit. **Warnings** (exit
0): a joint with (almost) no inertia, one without armature (its inertia then changes with the
configuration by the whole link inertia), a nonlinear estimator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_plant.plants import BUILTIN_MODEL, PlantModel, load_plant_model
from sim_plant.sensor import SENSOR_KEYS, sensor_settings
from tde_control.control.laws.base import law_gain_limit
from tde_control.control.parameters import read_controller_config
from tde_control.control.tde import tde_gain_margin, tde_gains_for_margin, tde_stability_bound
from tde_control.errors import ConfigError
from tde_control.experiments.robot_config import read_robot_config

__all__ = ["SUGGESTED_MARGIN", "RobotCheck", "check_robot", "format_robot_check", "mass_samples"]

_NO_INERTIA = 1e-6  # kg m^2: below this a joint's TDE gain has nothing to estimate
SUGGESTED_MARGIN = 2.0
"""The whole-arm TDE margin of the suggested gains: stable with a factor 2 to spare over the
sampled workspace (the inertia between samples, a payload, the model's errors)."""


@dataclass(frozen=True)
class RobotCheck:
    """The report of :func:`check_robot` (arrays per joint, in the joints' order)."""

    source: str
    joints: tuple[str, ...]
    samples: int
    m_diag_min: list[float]
    m_diag_max: list[float]
    armature: list[float]
    lambda_min: float
    alpha_max_plain: list[float]
    alpha_max_second: list[float]
    gravity_max: list[float]
    effort_limits: list[float] | None
    suggested_alpha: list[float]
    """Plain-TDE gains with a whole-arm margin of SUGGESTED_MARGIN (empty: a joint without
    inertia has none)."""
    alpha: dict[str, list[float]] = field(default_factory=dict)
    """The file's alpha per law that has one."""
    margins: dict[str, float] = field(default_factory=dict)
    """The whole-matrix TDE margin of each law's alpha (> 1 stable)."""
    sensing: dict[str, str] = field(default_factory=dict)
    """Per law: the sensor profile and estimator of the lag-aware margin."""
    gain_limits: dict[str, float | None] = field(default_factory=dict)
    """Per law: the largest stable alpha / m through the sensor and estimator (None: SOED)."""
    sensed_margins: dict[str, float | None] = field(default_factory=dict)
    """Per law: the whole-matrix margin with that limit (None: not computed)."""
    warnings: list[str] = field(default_factory=list)
    """What may hurt and does not decide (no armature, no inertia): exit 0."""
    errors: list[str] = field(default_factory=list)
    """What the arm or the file cannot do (margin <= 1, alpha outside its range, gravity beyond
    a drive limit): ``tde robot check`` exits 1."""

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _arm_of(path: str) -> tuple[PlantModel, dict[str, Any], dict[str, Any]]:
    """The arm of FILE and the plant and controller parameters of a robot file."""
    if path == BUILTIN_MODEL or Path(path).suffix.lower() in (".xml", ".urdf"):
        return load_plant_model(path), {}, {}
    if Path(path).suffix.lower() not in (".yaml", ".yml"):
        raise ConfigError(
            f"{path}: expected a model file (.xml, .urdf), a robot parameter file (.yaml) or "
            f"{BUILTIN_MODEL}"
        )
    robot = read_robot_config(path)
    return robot.plant_model(), robot.plant, robot.controller


def check_robot(path: str | Path, samples: int = 500, seed: int = 0) -> RobotCheck:
    """The report of the module docstring for the arm of ``path``."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"samples = {samples!r}: must be an integer >= 1")
    arm, plant, controller = _arm_of(str(path))
    mass, grav = mass_samples(arm, samples, seed)
    diag = np.diagonal(mass, axis1=1, axis2=2)
    d_min, d_max = diag.min(axis=0), diag.max(axis=0)
    armature = arm.armature()
    limits = plant.get("effort_limits")
    limits = None if not limits or all(v == 0 for v in limits) else [float(v) for v in limits]
    report = RobotCheck(
        source=str(path), joints=tuple(arm.joint_names), samples=samples,
        m_diag_min=d_min.tolist(), m_diag_max=d_max.tolist(), armature=armature.tolist(),
        lambda_min=float(np.linalg.eigvalsh(mass).min()),
        alpha_max_plain=[tde_stability_bound(m, False) for m in d_min],
        alpha_max_second=[tde_stability_bound(m, True) for m in d_min],
        gravity_max=np.abs(grav).max(axis=0).tolist(), effort_limits=limits,
        suggested_alpha=(tde_gains_for_margin(mass, SUGGESTED_MARGIN, False).tolist()
                         if np.all(d_min >= _NO_INERTIA) else []),
    )  # fmt: skip
    for j, name in enumerate(arm.joint_names):
        if d_min[j] < _NO_INERTIA:
            report.warnings.append(
                f"{name}: no inertia (min M_jj = {d_min[j]:.3g} kg m^2): the TDE cannot "
                "estimate it; give the joint a mass or an armature"
            )
        elif armature[j] == 0.0:
            report.warnings.append(
                f"{name}: no armature: its inertia is the links' alone and changes "
                f"{d_max[j] / d_min[j]:.3g}x over the workspace (real drives add the rotors' "
                "reflected inertia, Jm G^2)"
            )
        if limits is not None and report.gravity_max[j] > limits[j]:
            report.errors.append(
                f"{name}: gravity needs up to {report.gravity_max[j]:.3g} N m, beyond the drive "
                f"limit {limits[j]:.3g} N m: the arm cannot hold every configuration"
            )
    for law, section in controller.items():
        if isinstance(section, dict) and "alpha" in section:
            alpha = np.broadcast_to(np.asarray(section["alpha"], float), (arm.n_joints,))
            second = bool(section.get("second_tde", True))
            report.alpha[law] = alpha.tolist()
            report.margins[law] = tde_gain_margin(mass, alpha, second)
            bound = report.alpha_max_second if second else report.alpha_max_plain
            for j, name in enumerate(arm.joint_names):
                if not 0.0 < alpha[j] < bound[j]:
                    report.errors.append(
                        f"{law}.alpha of {name} = {alpha[j]:.3g} is outside its stable range "
                        f"(0, {bound[j]:.3g}) kg m^2"
                    )
            if report.margins[law] <= 1.0:
                report.errors.append(
                    f"{law}.alpha breaks the TDE stability bound of the whole arm (margin "
                    f"{report.margins[law]:.3g} <= 1): expect divergence"
                )
            _sensed(report, law, section, plant, mass, alpha, second, float(plant.get("period",
                    1e-3)))  # fmt: skip
    return report


def _sensed(report: RobotCheck, law: str, section: dict, plant: dict, mass, alpha, second: bool,
            h: float) -> None:  # fmt: skip
    """The lag-aware limit and margin of ``law`` through the file's sensor and the law's
    estimator (config/controllers.yaml's for what the section does not set)."""
    params = {**read_controller_config().get(law, {}), **section}
    name = params.get("accel_source", "backdiff")
    sensor = sensor_settings(plant.get("sensor"), {k: plant.get(k) for k in SENSOR_KEYS})
    limit = law_gain_limit({**params, "second_tde": second}, sensor.transfer(h), h, len(alpha))
    report.sensing[law] = f"sensor {plant.get('sensor', 'ideal')}" + (
        " with its keys" if any(k in plant for k in SENSOR_KEYS) else "") + f", {name}"  # fmt: skip
    report.gain_limits[law] = limit
    if limit is None:
        report.sensed_margins[law] = None
        report.warnings.append(f"{law}: accel_source {name} is not linear: the margin through "
                               "the sensor is not computed")  # fmt: skip
        return
    margin = tde_gain_margin(mass, alpha, second, limit) if limit > 0 else 0.0
    report.sensed_margins[law] = margin
    if margin <= 1.0 and report.margins[law] > 1.0:
        kind = "extrapolating TDE" if second else "TDE"
        report.errors.append(
            f"{law}: through {report.sensing[law]} the {kind} is stable for alpha / m < "
            f"{limit:.3g} only (margin {margin:.3g} <= 1): expect divergence"
            + (" (try second_tde: false)" if second else "")
        )


def mass_samples(arm: PlantModel, samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """M(q) (K, n, n) and G(q) (K, n) at ``samples`` configurations drawn uniformly (seeded)
    within the arm's joint ranges: the workspace sample of every margin here."""
    lo, hi = arm.joint_ranges().T
    qs = np.random.default_rng(seed).uniform(lo, hi, (samples, arm.n_joints))
    return np.array([arm.mass_matrix(q) for q in qs]), np.array([arm.gravity(q) for q in qs])


def _g3(x: float | None) -> str:
    """Three significant digits; "none" for a missing value."""
    return "none" if x is None or not np.isfinite(x) else f"{x:.3g}"


def format_robot_check(r: RobotCheck) -> str:
    """The report as a table, one line per joint, then margins, warnings and errors; three
    significant digits everywhere, "none" for a missing limit."""
    limits = r.effort_limits or [None] * len(r.joints)
    suggested = r.suggested_alpha or [None] * len(r.joints)
    w = max(5, *(len(name) for name in r.joints))
    columns = ("M_jj min", "M_jj max", "armature", "alpha<(plain)", "alpha<(2nd)",
               "suggested", "|G| max", "limit")  # fmt: skip
    lines = [
        f"{r.source}: {len(r.joints)} joints, {r.samples} random configurations within the "
        f"joint ranges; lambda_min(M) = {_g3(r.lambda_min)} kg m^2",
        f"{'joint':<{w}} " + " ".join(f"{c:>13}" for c in columns),
    ]
    for j, name in enumerate(r.joints):
        values = (r.m_diag_min[j], r.m_diag_max[j], r.armature[j], r.alpha_max_plain[j],
                  r.alpha_max_second[j], suggested[j], r.gravity_max[j], limits[j])  # fmt: skip
        lines.append(f"{name:<{w}} " + " ".join(f"{_g3(v):>13}" for v in values))
    if r.suggested_alpha:
        lines.append(
            f"suggested alpha: plain TDE (second_tde: false), whole-arm margin "
            f"{SUGGESTED_MARGIN:g} over the sample: [{', '.join(map(_g3, r.suggested_alpha))}]"
        )
    for law, alpha in r.alpha.items():
        lines.append(
            f"{law}.alpha = [{', '.join(map(_g3, alpha))}]: margin {_g3(r.margins[law])} "
            "(the TDE loop is stable over the sampled workspace when > 1)"
        )
        if law in r.sensing:
            limit = r.gain_limits[law]
            lines.append(
                f"  through {r.sensing[law]}: "
                + ("not computed (nonlinear estimator)" if limit is None else
                   f"stable for alpha / m < {_g3(limit)}, margin {_g3(r.sensed_margins[law])}")
            )  # fmt: skip
    lines += [f"warning: {w}" for w in r.warnings]
    lines += [f"error: {e}" for e in r.errors]
    return "\n".join(lines)
