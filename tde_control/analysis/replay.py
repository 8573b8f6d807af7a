"""Offline controller replay: run a control law on the states recorded in a bag, without ROS.

The controller node computes, for each state it answers (DESIGN.md section 4,
``tde_control/nodes/controller.py``): ``t = (stamp - stamp of the first state) / 1e9``,
``ref = trajectory.evaluate(t)``, ``tau_prev`` = the state's effort when it holds one finite
value per joint (else None), ``tau = law.step(q, qd, ref, tau_prev)``. :func:`replay` does
exactly that on the recorded states, with the same law class, the parameters recorded in the
bag's ``custom_data`` (``<law>.<name>`` values, parsed as YAML) on top of
``config/controllers.yaml``, and the same trajectory and period. So on a bag recorded with that
law and those settings the replayed torques equal the recorded commands (the reference's
effort) to rounding — bit for bit in practice: the determinism check. With another law or other
gains it shows what that law would have commanded on the same states (open loop: the states
stay those of the recorded run).

What is replayed: the states the controller answered (those with a reference of the same
stamp), in stamp order, repeated stamps once (the node answers a re-sent state with its previous
command without stepping the law). Without a reference topic, the states are paired in order
with the ``/effort_controller/commands`` messages, which carry no stamp.

Commanded trajectories: the controller publishes every trajectory it starts to follow on
``~/active_trajectory``, stamped with the state time it started at (the recorder records it);
replay starts each at the first state at or after its stamp, planned from the reference's
desired state there, as the node does (docs/trajectories.md), so a bag with received
trajectories replays bit for bit too.

Not reproduced: a law or a gain changed while recording (``custom_data`` holds the final
parameters) and states the node rejected (wrong names, non-finite values; they are skipped
here too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from tde_control.analysis.runs import loop_topics
from tde_control.bags.cdr import (
    JointSeries,
    decode_float64_arrays,
    decode_joint_states,
    decode_messages,
    first_of_each_stamp,
)
from tde_control.bags.errors import BagReadError, TopicNotFoundError
from tde_control.bags.info import read_custom_data
from tde_control.bags.mcap_reader import read_raw_topics
from tde_control.control.joint_trajectory import (
    ReferenceSchedule,
    TrajectoryCommand,
    command_from_message,
)
from tde_control.control.laws import law_class, make_law
from tde_control.control.trajectory import trajectory_for_joints
from tde_control.errors import ConfigError

__all__ = [
    "DEFAULT_TOLERANCE",
    "ReplayResult",
    "format_replay",
    "recorded_law_params",
    "replay",
]

DEFAULT_TOLERANCE = 1e-9
"""N m: the largest |replayed - recorded| torque still called 'agree to rounding'."""

_DEFAULT_JOINTS = ("joint1", "joint2", "joint3")


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay`. Arrays are time-major, columns in ``joints`` order.

    Attributes
    ----------
    controller, recorded_controller : str
        The law replayed, and the one recorded in the bag (``"unknown"`` if none).
    params : dict
        The complete, validated parameters of the replayed law.
    params_source : dict of str to str
        Per parameter: ``bag``, ``override`` or ``config``.
    t : ndarray, shape (N,)
        Reference time of each replayed state (s).
    tau_replayed, tau_recorded : ndarray, shape (N, n)
        Torque the law commands now / the command recorded for the same state (N m).
    reference_max_diff : float
        Max |recorded reference position - trajectory| (rad), NaN without a reference.
    """

    bag: Path
    controller: str
    recorded_controller: str
    params: dict[str, Any]
    params_source: dict[str, str]
    trajectory: str
    period: float
    joints: tuple[str, ...]
    stamp_ns: NDArray[np.int64]
    t: NDArray[np.float64]
    tau_replayed: NDArray[np.float64]
    tau_recorded: NDArray[np.float64]
    recorded_from: str
    tolerance: float = DEFAULT_TOLERANCE
    reference_max_diff: float = math.nan
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def diff(self) -> NDArray[np.float64]:
        """``tau_replayed - tau_recorded`` (N m), shape (N, n)."""
        return self.tau_replayed - self.tau_recorded

    @property
    def max_abs_diff(self) -> dict[str, float]:
        """Largest |difference| per joint (N m); NaN if no finite pair."""
        d = np.abs(self.diff)
        return {
            j: float(np.nanmax(d[:, i])) if np.isfinite(d[:, i]).any() else math.nan
            for i, j in enumerate(self.joints)
        }

    @property
    def time_of_max(self) -> dict[str, float]:
        """Time (s) of the largest difference per joint."""
        d = np.where(np.isfinite(self.diff), np.abs(self.diff), -1.0)
        return {j: float(self.t[int(np.argmax(d[:, i]))]) if len(self.t) else math.nan
                for i, j in enumerate(self.joints)}  # fmt: skip

    @property
    def rms_diff(self) -> dict[str, float]:
        """RMS difference per joint (N m)."""
        d = self.diff
        return {j: float(np.sqrt(np.nanmean(d[:, i] ** 2))) if len(d) else math.nan
                for i, j in enumerate(self.joints)}  # fmt: skip

    @property
    def agree(self) -> bool:
        """Every pair finite and within :attr:`tolerance`."""
        return bool(
            len(self.t) > 0
            and np.all(np.isfinite(self.diff))
            and np.max(np.abs(self.diff)) <= self.tolerance
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-sample arrays)."""

        def clean(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {
            "bag": str(self.bag),
            "controller": self.controller,
            "recorded_controller": self.recorded_controller,
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()},
            "params_source": self.params_source,
            "trajectory": self.trajectory,
            "period": self.period,
            "states": len(self.t),
            "recorded_from": self.recorded_from,
            "tolerance": self.tolerance,
            "agree": self.agree,
            "max_abs_diff": {k: clean(v) for k, v in self.max_abs_diff.items()},
            "time_of_max": {k: clean(v) for k, v in self.time_of_max.items()},
            "rms_diff": {k: clean(v) for k, v in self.rms_diff.items()},
            "reference_max_diff": clean(self.reference_max_diff),
            "warnings": list(self.warnings),
        }


def recorded_law_params(
    custom_data: Mapping[str, str], law: str
) -> tuple[dict[str, Any], list[str]]:
    """The parameters of ``law`` recorded in ``custom_data`` (``<law>.<name>`` keys, values
    parsed with ``yaml.safe_load``), and warnings for entries this version does not know."""
    names = {s.name for s in law_class(law).SPECS}
    params: dict[str, Any] = {}
    warnings = []
    prefix = law + "."
    for key, text in custom_data.items():
        if not key.startswith(prefix):
            continue
        name = key[len(prefix) :]
        if name not in names:
            warnings.append(f"custom_data {key} = {text!r}: not a parameter of {law} here; ignored")
            continue
        try:
            params[name] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise BagReadError(f"custom_data {key} = {text!r} is not valid YAML") from err
    return params, warnings


def replay(
    bag: str | Path,
    controller: str | None = None,
    *,
    overrides: Mapping[str, Any] | None = None,
    config: str | Path | None = None,
    trajectory: str = "paper",
    trajectory_params: Mapping[str, Any] | None = None,
    period: float = 1e-3,
    joints: Sequence[str] | None = None,
    states_topic: str | None = None,
    reference_topic: str | None = None,
    commands_topic: str | None = None,
    namespace: str | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    allow_truncated: bool = False,
) -> ReplayResult:
    """Re-run ``controller`` (default: the law recorded in the bag) on the recorded states.

    Parameters
    ----------
    overrides : mapping, optional
        Law parameters replacing the recorded ones (``{"K1": [50.0, 50.0, 50.0]}``).
    config : path, optional
        Parameter file for the parameters the bag does not record.
    trajectory, trajectory_params, period : str, mapping, float
        The controller node's ``trajectory``, its per-joint values (``<trajectory>.<name>``;
        ``hold`` without a position holds the first recorded one) and ``period`` (not in
        ``custom_data``).
    joints : sequence of str, optional
        The controller's joint order; default: the names of the recorded reference, else
        ``joint1..3``.
    tolerance : float
        N m, for :attr:`ReplayResult.agree`.

    Raises
    ------
    ConfigError
        Unknown law, invalid parameters or options, or no law recorded and none given.
    BagReadError (and subclasses)
        The bag, a topic, or the pairing of states and recorded commands.
    """
    if not (math.isfinite(period) and period > 0):
        raise ConfigError(f"period = {period!r}: must be > 0 (s)")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ConfigError(f"tolerance = {tolerance!r}: must be >= 0 (N m)")
    path = Path(bag)
    custom = read_custom_data(path)
    recorded_controller = custom.get("controller", "unknown")
    name = controller or recorded_controller
    if name == "unknown":
        raise ConfigError(
            f"{path}: the bag records no controller (custom_data 'controller'); pass one"
        )
    law_class(name)  # a clear ConfigError for an unknown law, before reading the bag
    recorded, warnings = recorded_law_params(custom, name)
    merged = {**recorded, **dict(overrides or {})}

    topics = loop_topics(path, namespace, allow_truncated=allow_truncated)
    states_topic = states_topic or topics["states"]
    reference_topic = reference_topic or topics["reference"]
    commands_topic = commands_topic or topics["commands"]
    try:
        raw = read_raw_topics(path, [states_topic, reference_topic],
                              allow_truncated=allow_truncated)  # fmt: skip
        has_reference = True
    except TopicNotFoundError:
        raw = read_raw_topics(path, [states_topic, commands_topic],
                              allow_truncated=allow_truncated)  # fmt: skip
        has_reference = False
    if joints is None and has_reference:
        refs = decode_joint_states(raw[reference_topic])
        joints = refs.joints
    joints = tuple(joints or _DEFAULT_JOINTS)
    if not joints or len(set(joints)) != len(joints):
        raise ConfigError(f"joints = {list(joints)!r}: the laws need distinct joint names")
    law = make_law(name, period, merged, config, n_joints=len(joints))
    source = {
        k: "override" if k in (overrides or {}) else "bag" if k in recorded else "config"
        for k in law.params
    }
    states = decode_joint_states(raw[states_topic], joints)
    traj = ReferenceSchedule(trajectory_for_joints(
        trajectory, dict(trajectory_params or {}), len(joints),
        first_position=states.position[0] if len(states.position) else None,
    ))  # fmt: skip
    followed = _followed_trajectories(path, topics["active_trajectory"], joints, allow_truncated)
    if has_reference:
        refs = decode_joint_states(raw[reference_topic], joints)
        sel, recorded_tau, ref_q = _pair_by_stamp(path, states, refs, reference_topic)
        recorded_from = f"{reference_topic} effort"
    else:
        sel, recorded_tau = _pair_by_order(path, states, raw, commands_topic, len(joints))
        ref_q = None
        recorded_from = f"{commands_topic} (paired by order)"
        warnings.append(f"no {reference_topic}: recorded commands paired with states by order")

    q_all, qd_all, eff_all = states.position, states.velocity, states.effort
    n = len(joints)
    t = np.zeros(len(sel))
    tau = np.full((len(sel), n), np.nan)
    desired = np.full((len(sel), n), np.nan)
    t0: int | None = None
    skipped = 0
    for row, k in enumerate(sel):
        q, qd = np.array(q_all[k]), np.array(qd_all[k])
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            skipped += 1  # the node rejects such a state: no step, no command
            continue
        effort = np.array(eff_all[k])
        tau_prev = effort if np.all(np.isfinite(effort)) else None
        stamp = int(states.stamp_ns[k])
        if t0 is None:
            t0 = stamp
            law.reset()
        while followed and stamp >= followed[0][1]:  # as the node starts them
            command, start_ns = followed.pop(0)
            traj.replace(traj.planned(command, joints, (start_ns - t0) / 1e9))
        t[row] = (stamp - t0) / 1e9
        ref = traj.evaluate(t[row])
        desired[row] = ref.q
        tau[row] = law.step(q, qd, ref, tau_prev)
    if skipped:
        warnings.append(f"{skipped} state(s) with non-finite position/velocity skipped")
    ref_diff = math.nan
    if ref_q is not None and len(sel):
        d = np.abs(ref_q - desired)
        ref_diff = float(np.nanmax(d)) if np.isfinite(d).any() else math.nan
        if ref_diff > 1e-9:
            warnings.append(
                f"the recorded reference differs from trajectory {trajectory!r} by up to "
                f"{ref_diff:.3g} rad: recorded with another trajectory or period?"
            )
    return ReplayResult(
        bag=path,
        controller=name,
        recorded_controller=recorded_controller,
        params=dict(law.params),
        params_source=source,
        trajectory=trajectory,
        period=period,
        joints=joints,
        stamp_ns=states.stamp_ns[sel],
        t=t,
        tau_replayed=tau,
        tau_recorded=recorded_tau,
        recorded_from=recorded_from,
        tolerance=tolerance,
        reference_max_diff=ref_diff,
        warnings=tuple(warnings),
    )


def _followed_trajectories(
    path: Path, topic: str, joints: Sequence[str], allow_truncated: bool
) -> list[tuple[TrajectoryCommand, int]]:
    """The trajectories the controller followed (``~/active_trajectory``): each command and
    the stamp (ns) it started at, in order; none when the bag does not hold the topic."""
    try:
        raw = read_raw_topics(path, [topic], allow_truncated=allow_truncated)[topic]
    except TopicNotFoundError:
        return []
    out = []
    for msg in decode_messages(raw):
        command, stamp_ns = command_from_message(msg, joints, allow_partial=True)
        out.append((command, stamp_ns or 0))
    return out


def _pair_by_stamp(
    path: Path, states: JointSeries, refs: JointSeries, topic: str
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
    si, ri = first_of_each_stamp(states.stamp_ns), first_of_each_stamp(refs.stamp_ns)
    _, ia, ib = np.intersect1d(states.stamp_ns[si], refs.stamp_ns[ri], assume_unique=True,
                               return_indices=True)  # fmt: skip
    if len(ia) == 0:
        raise BagReadError(
            f"{path}: no state has a reference with the same stamp on {topic}; was the "
            "reference recorded by this project's controller?"
        )
    return si[ia], refs.effort[ri[ib]], refs.position[ri[ib]]


def _pair_by_order(
    path: Path, states: JointSeries, raw: Mapping[str, Any], topic: str, n: int
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    commands = decode_float64_arrays(raw[topic])
    sel = first_of_each_stamp(states.stamp_ns)
    if len(commands) != len(sel) or (len(commands) and commands.data.shape[1] != n):
        raise BagReadError(
            f"{path}: {len(sel)} states but {len(commands)} commands on {topic} (of "
            f"{commands.data.shape[1] if len(commands) else 0} values): cannot pair them"
        )
    return sel, commands.data


def format_replay(result: ReplayResult) -> str:
    """The report of ``tde replay``: the largest difference per joint and the verdict."""
    r = result
    lines = [
        f"replay of {r.controller} on {r.bag} (recorded controller: {r.recorded_controller})",
        f"  {len(r.t)} states, trajectory {r.trajectory}, period {r.period:g} s, "
        f"compared with {r.recorded_from}",
        "  parameters: "
        + ", ".join(
            f"{src} {sum(1 for s in r.params_source.values() if s == src)}"
            for src in ("bag", "override", "config")
            if any(s == src for s in r.params_source.values())
        ),
        "",
        f"  {'joint':<10} {'max |tau_replay - tau_rec| (N m)':>34} {'at t (s)':>10} "
        f"{'RMS diff (N m)':>15}",
    ]
    mx, at, rms = r.max_abs_diff, r.time_of_max, r.rms_diff
    for j in r.joints:
        lines.append(f"  {j:<10} {mx[j]:>34.3e} {at[j]:>10.3f} {rms[j]:>15.3e}")
    lines.append("")
    worst = max(mx.values()) if mx else math.nan
    if r.agree:
        lines.append(
            f"agree to rounding: max |diff| {worst:.3g} N m <= {r.tolerance:g} N m — the "
            "recorded commands are reproduced offline"
        )
    else:
        lines.append(
            f"differ: max |diff| {worst:.3g} N m > {r.tolerance:g} N m — "
            + ("the law or its settings differ from the recording" if
               r.controller != r.recorded_controller or "override" in r.params_source.values()
               else "not reproduced with the recorded settings (see the warnings)")
        )  # fmt: skip
    lines += [f"warning: {w}" for w in r.warnings]
    return "\n".join(lines)
