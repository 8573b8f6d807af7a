"""``tde robot init MODEL --out NAME.yaml``: a robot parameter file and its tuning spec from an
MJCF or URDF file (docs/robots.md, "Bring your own arm").

:func:`init_robot` reads the model with MuJoCo and writes, as text with a comment on every
number saying where it came from:

- ``NAME.yaml``, a robot parameter file (``/**/plant``, ``/**/controller``): the joints (every
  hinge and slide joint in model order, or ``joints``; the others named in a comment), the drive
  limits from the model (an MJCF actuator's ``forcerange``, a motor's ``ctrlrange`` x ``gear``,
  a joint's ``actuatorfrcrange``; URDF ``<limit effort>``; set only when every joint has one),
  ``position_limits`` from the joint ranges, the initial position from the keyframe ``home``
  (else the first keyframe, else ``qpos0`` clipped into the ranges) held as the reference (a
  sinusoid inside the ranges as a commented alternative), and FOTSMC-PID with the plain TDE
  and per-joint ``alpha`` with a whole-arm TDE margin of 2 over the workspace sample
  (:func:`~tde_control.control.tde.tde_gains_for_margin`, what ``tde robot check`` suggests),
  Table 1's other gains;
  FOTSMC with the same TDE and Table 1's gains, and the PD baseline with
  ``Kp = max(M_jj,max w^2, g_j,max / PD_SAG)`` and ``Kd = 2 sqrt(Kp M_jj,max)`` (critically
  damped on each joint's largest inertia, w = :data:`PD_OMEGA`; no gravity compensation in the
  law, so Kp bounds the sag at rest);
- ``NAME_tune.yaml`` (FOTSMC-PID), ``NAME_tune_fotsmc.yaml`` and ``NAME_tune_pd.yaml``, ``tde
  tune`` specs on that file: per-joint log-uniform bounds for ``alpha`` around the generated
  values inside each joint's stable range (PD: for Kp and Kd around theirs), the shipped
  specs' ranges (``config/tuning/<law>.yaml``) for the other gains, the arm's drive limits (the
  robot file's), the margin constraint.

Refused, with one line: a missing or invalid model (MuJoCo's message), no hinge or slide joint,
a free joint (a floating base), a ``joints`` name that is not the model's (the closest name),
a URDF link that moves with a controlled joint and has no ``<inertial>``, ``out`` in a missing
directory, an existing file without ``force``. Gravity beyond a drive limit is a note.
"""

from __future__ import annotations

import difflib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import yaml
from numpy.typing import NDArray

from sim_plant.plants import PlantModel, load_plant_model, resolve_model_path
from tde_control.control.parameters import read_controller_config
from tde_control.control.tde import tde_gain_margin, tde_gains_for_margin
from tde_control.errors import ConfigError
from tde_control.experiments.robot_check import SUGGESTED_MARGIN, mass_samples
from tde_control.share import package_share

__all__ = ["RobotInit", "init_robot", "write_robot_init"]

_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
SAMPLES = 500  # workspace configurations of the margin (tde robot check's, seed 0)
UNLIMITED_HINGE = 2.0 * math.pi  # rad: position_limits of a hinge without a range
UNLIMITED_SLIDE = 1.0  # m: of a slide without a range
SINUSOID_OMEGA = 0.7  # rad/s of the commented alternative reference
CONTACT_SEARCH = 3000  # configurations tried for a contact-free start
CONTACT_FORCE = 1e-5  # N m: a start where a constraint pushes a dof harder is moved
NARROW_RANGE = 0.2  # rad: a hinge range narrower than this is noted (degrees read as radians?)
ALPHA_SPAN = 4.0  # the tuning's alpha bounds: the generated value / and x this, inside the range
PD_OMEGA = 20.0  # rad/s: the PD's natural frequency on each joint's largest inertia
PD_SAG = 0.01  # rad: the PD's Kp at least the joint's largest gravity torque / this
PD_SPAN = 100.0  # the PD tuning's bounds: the generated gains / and x this
#: The laws whose sections tde robot init writes, and the suffix of each one's tuning spec
#: (NAME_tune.yaml is FOTSMC-PID's, the method of the paper).
TUNE_SUFFIX = {"fotsmc_pid": "_tune", "fotsmc": "_tune_fotsmc", "pd": "_tune_pd"}


@dataclass(frozen=True)
class RobotInit:
    """What :func:`init_robot` made: the two files' text and what it says of the model."""

    robot_text: str
    tune_texts: dict[str, str]  # law -> its tuning spec (TUNE_SUFFIX)
    joints: tuple[str, ...]
    left_out: tuple[str, ...]
    effort_limits: list[float] | None
    limit_sources: list[str]
    initial_position: list[float]
    initial_source: str
    alpha: list[float]
    margin: float
    pd_gains: tuple[list[float], list[float]]  # Kp, Kd
    notes: list[str] = field(default_factory=list)


def _g(x: float) -> str:
    """A number as the files write it: four significant digits, a decimal point always."""
    text = f"{x:.4g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _vector(values) -> str:
    return "[" + ", ".join(_g(float(v)) for v in values) + "]"


def _load(path: str | Path) -> tuple[Path, mujoco.MjModel]:
    file = resolve_model_path(path)
    if file.suffix.lower() not in (".xml", ".urdf"):
        raise ConfigError(f"model {str(path)!r}: expected an MJCF (.xml) or URDF (.urdf) file")
    if not file.is_file():
        raise ConfigError(f"model {str(path)!r}: no such file ({file})")
    try:
        return file, mujoco.MjModel.from_xml_path(str(file))
    except ValueError as err:
        raise ConfigError(f"model {file}: {' '.join(str(err).split())}") from None


def _choose_joints(file: Path, m: mujoco.MjModel, joints) -> tuple[list[str], list[str]]:
    """The joints to control and the hinge/slide joints left out (ConfigError for a free
    joint, none to control, or an unknown name with the closest one)."""
    names = [m.joint(i).name for i in range(m.njnt)]
    for i, name in enumerate(names):
        if int(m.jnt_type[i]) == _FREE:
            raise ConfigError(
                f"model {file}: joint {name or i!r} is a free joint (a floating base): "
                "tde_control controls fixed-base arms"
            )
    movable = [n for i, n in enumerate(names) if int(m.jnt_type[i]) not in (_FREE, _BALL)]
    if not movable:
        raise ConfigError(f"model {file}: no hinge or slide joint to control")
    if joints is None:
        return movable, []
    for j in joints:
        if j not in movable:
            close = difflib.get_close_matches(j, movable, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"--joints: {j!r} is not a hinge or slide joint of {file.name}{hint} (its "
                f"joints: {', '.join(movable)})"
            )
    return list(joints), [n for n in movable if n not in joints]


def _urdf_root(file: Path) -> ET.Element:
    """The URDF, parsed; ConfigError for a file that is not XML and for a link that a moving
    (not ``fixed``) joint moves without ``<inertial>`` (no inertia: no TDE gain; checked before
    MuJoCo loads the file, whose message names no joint)."""
    try:
        root = ET.parse(file).getroot()
    except ET.ParseError as err:
        raise ConfigError(f"model {file}: not XML ({err})") from None
    links = {link.get("name"): link for link in root.iter("link")}
    children: dict[str, list[str]] = {}
    above: dict[str, str] = {}  # link -> the joint whose child it is
    for j in root.iter("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append(child.get("link"))
            above[child.get("link")] = j.get("name")
    for joint in root.iter("joint"):
        child = joint.find("child")
        if joint.get("type") == "fixed" or child is None:
            continue
        stack = [child.get("link")]
        while stack:
            link = stack.pop()
            if link in links and links[link].find("inertial") is None:
                raise ConfigError(
                    f"model {file}: link {link!r} (moved by joint {above[link]!r}) has no "
                    "<inertial>: no inertia, no TDE gain; give it a mass and inertia"
                )
            stack += children.get(link, [])
    return root


def _urdf_efforts(root: ET.Element, joints: list[str]) -> dict[str, float]:
    """A URDF's ``<limit effort>`` (> 0) per joint of ``joints`` that has one."""
    by_name = {j.get("name"): j for j in root.iter("joint")}
    efforts = {}
    for name in joints:
        limit = by_name[name].find("limit") if name in by_name else None
        if limit is not None and float(limit.get("effort") or 0) > 0:
            efforts[name] = float(limit.get("effort"))
    return efforts


def _mjcf_limits(m: mujoco.MjModel, ids: list[int]) -> dict[int, tuple[float, str]]:
    """(limit N m, source) per joint id from the model's actuators and joints."""
    found: dict[int, tuple[float, str]] = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        jid = int(m.actuator_trnid[a, 0])
        if jid not in ids or jid in found:
            continue
        name = repr(m.actuator(a).name) if m.actuator(a).name else f"#{a}"
        if m.actuator_forcelimited[a]:
            lo, hi = m.actuator_forcerange[a]
            found[jid] = (max(abs(lo), abs(hi)), f"actuator {name} forcerange")
        elif (m.actuator_ctrllimited[a] and int(m.actuator_gaintype[a]) == 0
              and int(m.actuator_biastype[a]) == 0):  # fmt: skip
            lo, hi = m.actuator_ctrlrange[a]
            gear = abs(float(m.actuator_gear[a, 0]))
            found[jid] = (max(abs(lo), abs(hi)) * gear, f"motor {name} ctrlrange x gear")
    for jid in ids:
        if jid not in found and m.jnt_actfrclimited[jid]:
            lo, hi = m.jnt_actfrcrange[jid]
            found[jid] = (max(abs(lo), abs(hi)), "joint actuatorfrcrange")
    return found


def _initial_position(m: mujoco.MjModel, arm: PlantModel) -> tuple[NDArray, str]:
    names = [m.key(k).name for k in range(m.nkey)]
    if m.nkey:
        k = names.index("home") if "home" in names else 0
        label = "the keyframe 'home'" if names[k] == "home" else (
            f"the first keyframe {names[k]!r}" if names[k] else "the first keyframe")  # fmt: skip
        return m.key_qpos[k][arm.qpos_adr].copy(), label
    lo, hi = arm.joint_ranges().T
    return np.clip(arm.default_q0, lo, hi), "qpos0 (no keyframe), clipped into the ranges"


def _acting_contacts(m: mujoco.MjModel, d: mujoco.MjData, arm: PlantModel, q: NDArray) -> list[str]:
    """What pushes the arm at rest at ``q`` (the other joints at qpos0): the contacts when a
    constraint force on a controlled joint exceeds CONTACT_FORCE (a model's margin can make a
    plane push from 10 cm away, as the Jaco fixture's ground does), else nothing."""
    d.qpos[:] = m.qpos0
    d.qpos[arm.qpos_adr] = q
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    if np.abs(d.qfrc_constraint[arm.dof_adr]).max(initial=0.0) <= CONTACT_FORCE:
        return []
    pairs = []
    for c in d.contact[: d.ncon]:
        a, b = (m.geom(g).name or f"geom {g}" for g in (c.geom1, c.geom2))
        pairs.append(f"{a}-{b} ({c.dist * 100:.2g} cm)")
    return pairs or ["a joint limit"]


def _contact_free(
    m: mujoco.MjModel, arm: PlantModel, q0: NDArray, notes: list[str]
) -> tuple[NDArray, str]:
    """``q0``, or when a contact or a joint limit pushes the arm there (a start in contact
    makes the plant push bodies apart with large forces, and a link resting on the ground
    blocks its joint while the law winds up), the first configuration of a seeded search
    around it, widening within the ranges, where nothing does (said in ``notes``)."""
    d = mujoco.MjData(m)
    pairs = _acting_contacts(m, d, arm, q0)
    if not pairs:
        return q0, ""
    lo, hi = arm.joint_ranges().T
    rng = np.random.default_rng(0)
    shown = ", ".join(pairs[:3]) + (", ..." if len(pairs) > 3 else "")
    for k in range(CONTACT_SEARCH):
        q = np.clip(q0 + rng.normal(0.0, 0.02 + 3.0 * k / CONTACT_SEARCH, len(q0)), lo, hi)
        if not _acting_contacts(m, d, arm, q):
            notes.append(
                f"contacts push the arm at the model's start ({shown}): starting where none "
                f"does instead (a seeded search around it, {k + 1} tries)"
            )
            return q, "; moved where no contact pushes the arm (tde robot init's search)"
    notes.append(
        f"contacts push the arm at the model's start ({shown}) and no configuration without "
        f"was found within the ranges in {CONTACT_SEARCH} tries: the run starts in contact "
        "(check the joint ranges and the collision geometry)"
    )
    return q0, "; in contact"


def init_robot(model: str | Path, joints=None, robot_path: str = "NAME.yaml") -> RobotInit:
    """The robot file and tuning spec of ``model`` (module docstring); ``robot_path`` is how the
    spec names the robot file."""
    file = resolve_model_path(model)
    urdf = file.suffix.lower() == ".urdf"
    urdf_root = _urdf_root(file) if urdf and file.is_file() else None
    file, m = _load(model)
    chosen, left_out = _choose_joints(file, m, None if joints is None else list(joints))
    efforts_urdf = _urdf_efforts(urdf_root, chosen) if urdf_root is not None else {}
    arm = load_plant_model(str(file), chosen)
    ids = [[m.joint(i).name for i in range(m.njnt)].index(j) for j in chosen]
    notes: list[str] = []
    if urdf:
        limits = [efforts_urdf.get(j) for j in chosen]
        sources = ["URDF <limit effort>" if v is not None else "none" for v in limits]
    else:
        found = _mjcf_limits(m, ids)
        limits = [found[i][0] if i in found else None for i in ids]
        sources = [found[i][1] if i in found else "none" for i in ids]
    missing = [j for j, v in zip(chosen, limits, strict=True) if v is None]
    effort_limits = None if missing else [float(v) for v in limits]
    if missing:
        notes.append(
            f"no drive limit found for {', '.join(missing)}: effort_limits not set (the plant "
            "applies any command); add them from the arm's data sheet"
        )
    mass, grav = mass_samples(arm, SAMPLES, 0)
    d_min = np.diagonal(mass, axis1=1, axis2=2).min(axis=0)
    light = [j for j, v in zip(chosen, d_min, strict=True) if v < 1e-6]
    if light:
        raise ConfigError(
            f"model {file}: {', '.join(light)} {'has' if len(light) == 1 else 'have'} no inertia "
            "(min M_jj < 1e-6 kg m^2): no TDE gain; give the joints an armature or leave them "
            "out (--joints)"
        )
    alpha = tde_gains_for_margin(mass, SUGGESTED_MARGIN, False)
    margin = tde_gain_margin(mass, alpha, False)
    gravity_max = np.abs(grav).max(axis=0)
    if effort_limits is not None:
        for j, name in enumerate(chosen):
            if gravity_max[j] > effort_limits[j]:
                notes.append(
                    f"{name}: gravity needs up to {gravity_max[j]:.3g} N m, beyond its drive "
                    f"limit {effort_limits[j]:.3g} N m: the arm cannot hold every configuration"
                )
    q0, q0_source = _initial_position(m, arm)
    q0, moved = _contact_free(m, arm, q0, notes)
    q0_source += moved
    ranges = arm.joint_ranges()
    for j, name in enumerate(chosen):
        width = ranges[j][1] - ranges[j][0]
        if arm.hinge[j] and arm.limited[j] and width < NARROW_RANGE:
            notes.append(
                f"{name}: its range is {ranges[j][0]:.3g} to {ranges[j][1]:.3g} rad "
                f"({math.degrees(width):.3g} deg wide): if the file gives radians, MuJoCo read "
                'them as degrees (add <compiler angle="radian"/>)'
            )
    bounds = [2.0 * v for v in d_min]  # plain TDE, each joint alone (tde robot check)
    d_max = np.diagonal(mass, axis1=1, axis2=2).max(axis=0)
    kp = np.maximum(d_max * PD_OMEGA**2, gravity_max / PD_SAG)
    kd = 2.0 * np.sqrt(kp * d_max)
    robot_text = _robot_text(file, arm, chosen, left_out, effort_limits, sources, q0, q0_source,
                             ranges, alpha, margin, bounds, (kp, kd))  # fmt: skip
    limited = effort_limits is not None
    tune_texts = {
        law: _tune_text(law, robot_path, alpha, bounds, (kp, kd), limited) for law in TUNE_SUFFIX
    }
    return RobotInit(robot_text, tune_texts, tuple(chosen), tuple(left_out), effort_limits,
                     sources, q0.tolist(), q0_source, alpha.tolist(), margin,
                     (kp.tolist(), kd.tolist()), notes)  # fmt: skip


def _robot_text(
    file, arm, chosen, left_out, effort_limits, sources, q0, q0_source, ranges, alpha, margin,
    bounds, pd,
) -> str:  # fmt: skip
    gains = read_controller_config()
    n = len(chosen)
    names = "[" + ", ".join(chosen) + "]"
    limited = arm.limited
    pos_limits = []
    for j in range(n):
        if limited[j]:
            pos_limits.append((ranges[j][0], ranges[j][1], "the model's range"))
        else:
            wide = UNLIMITED_HINGE if arm.hinge[j] else UNLIMITED_SLIDE
            why = ("no range in the model: +-2 pi here, widen it if the joint turns further"
                   if arm.hinge[j] else "no range in the model: +-1 m here")  # fmt: skip
            pos_limits.append((-wide, wide, why))
    half = np.array([(hi - lo) / 2 for lo, hi, _ in pos_limits])
    amplitude = np.minimum(0.25 * half, 0.5)
    lows = np.array([lo for lo, _, _ in pos_limits])
    highs = np.array([hi for _, hi, _ in pos_limits])
    offset = np.clip(q0, lows + amplitude, highs - amplitude)
    lines = [
        f"# {file.stem}: a robot parameter file written by `tde robot init` from {file}.",
        "# Every number says where it came from; check it against the arm before a real run.",
        "#   tde robot check THIS.yaml ; tde sim --params-file THIS.yaml ; "
        "tde demo --params-file THIS.yaml",
    ]
    if left_out:
        lines.append(f"# Joints of the model left out (held by the plant at qpos0, passive): "
                     f"{', '.join(left_out)}")  # fmt: skip
    lines += [
        "/**/plant:",
        "  ros__parameters:",
        f"    model: {file}",
        f"    joints: {names}",
    ]
    if effort_limits is not None:
        lines.append(f"    effort_limits: {_vector(effort_limits)}   # N m, from the model:")
    else:
        lines.append("    # effort_limits: not set: no drive limit in the model for every joint:")
    lines += [f"    #   {j}: {src}" for j, src in zip(chosen, sources, strict=True)]
    lines += [
        f"    initial_position: {_vector(q0)}   # rad (m for a slide): {q0_source}",
        "    friction: none                 # the model's own damping and frictionloss apply",
        "/**/controller:",
        "  ros__parameters:",
        f"    joints: {names}",
        "    # a commanded trajectory point outside these is rejected (rad, lower and upper per "
        "joint):",
        "    position_limits: ["
        + ", ".join(f"{_g(lo)}, {_g(hi)}" for lo, hi, _ in pos_limits)
        + "]",
    ]
    lines += [f"    #   {j}: {why}" for j, (_, _, why) in zip(chosen, pos_limits, strict=True)]
    lines += [
        "    controller: fotsmc_pid",
        "    trajectory: hold               # the initial position held",
        "    hold:",
        f"      position: {_vector(q0)}",
        "    # A motion inside the ranges instead (trajectory: sinusoid):",
        "    # sinusoid:",
        f"    #   amplitude: {_vector(amplitude)}   # a quarter of each range's half-width, "
        "at most 0.5",
        f"    #   omega: {_vector([SINUSOID_OMEGA] * n)}",
        f"    #   phase: {_vector([0.0] * n)}",
        f"    #   offset: {_vector(offset)}   # the initial position, kept amplitude inside",
        *_tde_section(
            "fotsmc_pid",
            gains["fotsmc_pid"],
            ("K", "Kp", "Ki", "Kd", "K1"),
            alpha,
            margin,
            bounds,
            n,
        ),
        "      integral_init: surface   # S(0) = 0: no start-up kick",
        *_tde_section("fotsmc", gains["fotsmc"], ("K", "K1"), alpha, margin, bounds, n),
        "    pd:                            # the baseline; no gravity compensation",
        f"      Kp: {_vector(pd[0])}   # N m/rad: max(largest M_jj x {PD_OMEGA:g}^2, largest "
        f"gravity torque / {PD_SAG:g} rad)",
        f"      Kd: {_vector(pd[1])}   # N m s/rad: 2 sqrt(Kp M_jj), critically damped on the "
        "largest inertia",
    ]
    return "\n".join(lines) + "\n"


def _tde_section(law, gains, vectors, alpha, margin, bounds, n) -> list[str]:
    """The lines of a TDE law's section: the plain TDE, the generated ``alpha``, the other
    gains of config/controllers.yaml (Table 1's) on every joint."""
    lines = [
        f"    {law}:",
        "      second_tde: false   # the plain TDE: the extrapolating one chatters on light or "
        "coupled joints",
        f"      alpha: {_vector(alpha)}   # kg m^2: each joint's smallest inertia over "
        f"{SAMPLES} configurations, scaled to a whole-arm TDE margin of {margin:.3g} (tde robot "
        f"check; each joint's own bound {_vector(bounds)})",
    ]
    for key in vectors:
        lines.append(f"      {key}: {_vector([gains[key][0]] * n)}   # Table 1 "
                     "(config/controllers.yaml), every joint")  # fmt: skip
    for key in ("gamma", "lam", "phi"):
        lines.append(f"      {key}: {_g(float(gains[key]))}   # config/controllers.yaml")
    lines.append("      accel_source: backdiff   # config/controllers.yaml (the paper's SOED "
                 "destabilises the TDE)")  # fmt: skip
    return lines


def _shipped_spec(law: str) -> dict:
    """config/tuning/<law>.yaml: its ``set`` and ``free`` blocks are the generated spec's."""
    return yaml.safe_load((package_share() / "config" / "tuning" / f"{law}.yaml").read_text())


def _range(bounds: list) -> str:
    """A shipped spec's bounds shared by the joints (its ``per_joint`` flag dropped: one
    variable a gain keeps a first tuning of an unknown arm small)."""
    return "[" + ", ".join(str(v) for v in bounds if v != "per_joint") + "]"


def _scalar(value) -> str:
    """A YAML scalar as the shipped files write it (``false``, not Python's ``False``)."""
    return str(value).lower() if isinstance(value, bool) else str(value)


def _per_joint(rows: list[tuple[float, float]]) -> str:
    return "    per_joint: [" + ", ".join(f"[{_g(lo)}, {_g(hi)}]" for lo, hi in rows) + "]"


def _tune_text(law: str, robot_path: str, alpha, bounds, pd, limited: bool) -> str:
    shipped = _shipped_spec(law)
    free: list[str] = []
    if law == "pd":
        for name, values in zip(("Kp", "Kd"), pd, strict=True):
            free += [f"  {name}:                # per joint: the generated value / and x "
                     f"{PD_SPAN:g}", _per_joint([(v / PD_SPAN, v * PD_SPAN) for v in values]),
                     "    log: true"]  # fmt: skip
    else:
        rows = [(a / ALPHA_SPAN, max(min(a * ALPHA_SPAN, 0.9 * b), a * 1.01))
                for a, b in zip(alpha, bounds, strict=True)]  # fmt: skip
        free += ["  alpha:                # per joint: the generated value / and x 4, inside its "
                 "own stable range", _per_joint(rows), "    log: true"]  # fmt: skip
    generated = {"Kp", "Kd"} if law == "pd" else {"alpha"}
    free += [f"  {k}: {_range(v)}" for k, v in shipped["free"].items() if k not in generated]
    lines = [
        f"# A tuning of {law} on {robot_path}, written by `tde robot init` (docs/tuning.md).",
        f"#   tde tune THIS.yaml --out runs/tune_{Path(robot_path).stem}_{law}",
        "# Its runs: the robot file's arm, joints, reference, drive limits and start; the other",
        f"# gains' ranges and the fixed settings are config/tuning/{law}.yaml's.",
        f"controller: {law}",
        "duration: 10.0",
        f"robot: {robot_path}",
    ]
    if shipped.get("set"):
        lines += ["set:", *[f"  {k}: {_scalar(v)}" for k, v in shipped["set"].items()]]
    lines += [
        "free:",
        *free,
        "scenarios:",
        "  - {name: no_friction, friction: none}   # the robot file's plant settings",
        "cost: worst",
        "metric: rms_sum",
        "constraints:",
        f"  torque_within_limits: {'true' if limited else 'false'}"
        + ("" if limited else "   # no drive limits in the robot file"),
        "  chattering_index_max: 0.5",
    ]
    if law != "pd":
        lines.append("  tde_margin: 1.0        # stable over the whole workspace, not only along "
                     "the runs")  # fmt: skip
    lines += ["sampler: cmaes", "population: 32", "trials: 960", "seed: 0"]
    return "\n".join(lines) + "\n"


def write_robot_init(
    model: str | Path, out: str | Path, joints=None, force: bool = False
) -> tuple[RobotInit, Path, dict[str, Path]]:
    """:func:`init_robot` into ``out`` (NAME.yaml) and the tuning specs beside it
    (NAME_tune.yaml for FOTSMC-PID, NAME_tune_fotsmc.yaml, NAME_tune_pd.yaml: the paths by
    law)."""
    out = Path(out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise ConfigError(f"--out {out}: expected NAME.yaml")
    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: no directory {out.parent}")
    tunes = {law: out.with_name(f"{out.stem}{suffix}.yaml") for law, suffix in TUNE_SUFFIX.items()}
    for path in (out, *tunes.values()):
        if path.exists() and not force:
            raise ConfigError(f"{path} exists: --force overwrites it")
    result = init_robot(model, joints, robot_path=str(out))
    out.write_text(result.robot_text)
    for law, path in tunes.items():
        path.write_text(result.tune_texts[law])
    return result, out, tunes
