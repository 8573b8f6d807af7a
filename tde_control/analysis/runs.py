"""A recorded run as numpy arrays: every state paired with the reference it was answered with.

A **run** (:class:`Run`, :func:`load_run`) pairs every state of ``/joint_states`` with the
reference the controller published for it on ``/controller/reference``: by equal header stamp
(the controller stamps its reference with the state's stamp), else by linear interpolation of
the reference at the state stamps. Joints are mapped by name. Time
``t = (stamp - first stamp) / 1e9`` s; arrays are time-major (N, n_joints).

**Periods, not states**: sample k stands for the control period ``[t_k, t_k+1)``. The last state
of a recording only closes the last period (its command is never applied), so it is left out
unless ``include_last``; ``duration`` is the span of all states. A lock-step run of T s thus
gives the same T/h samples as ``tde sim`` and the same numbers to rounding.

``e = q - q_ref`` (rad); the torque is the **commanded** one (the reference's effort, as the
paper's figures plot it), or the state's measured/applied effort (``torque="measured"``).
Definitions: docs/analysis.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tde_control.bags.cdr import decode_joint_states, decode_messages, first_of_each_stamp
from tde_control.bags.errors import BagReadError, TopicNotFoundError
from tde_control.bags.info import bag_info, read_custom_data
from tde_control.bags.mcap_reader import read_raw_topics
from tde_control.errors import ConfigError

__all__ = ["Run", "load_run"]

_STAMP_MATCH_FRACTION = 0.5  # below this share of exact stamp pairs, interpolate instead


@dataclass(frozen=True)
class Run:
    """One recorded run as numpy arrays; row k is the sample at ``t[k]``.

    Attributes
    ----------
    label : str
        Name in tables and legends: the controller recorded in the bag's ``custom_data``
        (made unique by :func:`analyze_bags`).
    path : Path
        The bag.
    controller : str
        ``custom_data["controller"]``, or ``"unknown"``.
    custom_data : dict of str to str
        The bag's rosbag2 ``custom_data``.
    joints : tuple of str
        Column order of every (N, n) array.
    stamp_ns : ndarray, shape (N,)
        Header stamps of the states (int ns).
    t : ndarray, shape (N,)
        ``(stamp - stamp[0]) / 1e9`` (s).
    q, qd : ndarray, shape (N, n)
        Measured positions (rad) and velocities (rad/s).
    ref_q, ref_qd : ndarray, shape (N, n)
        Reference paired with each state.
    tau : ndarray, shape (N, n)
        Torque analysed (N m): commanded or measured, see ``tau_source``.
    effort : ndarray, shape (N, n)
        The states' own effort (our plant: torque applied over the previous period).
    duration : float
        Span of all states of the recording (s), the final one included.
    alignment : str
        ``"stamp"`` (exact pairs) or ``"interpolated"``.
    tau_source : str
        ``"commanded"`` (reference effort) or ``"measured"`` (state effort).
    unmatched : int
        States without a reference (not analysed).
    missing_at_start : int or None
        States the plant published before the first recorded one (from the plant's
        ``plant/status``, which carries its first stamp); None when the bag does not say.
    gaps : int
        States missing between recorded ones (stamp steps longer than 1.5 periods).
    cut_short : str
        How the plant's run was cut short ("stopped at t = X s of its planned Y s"), from its
        ``plant/status``: a planned duration, no ``finished``, and states ending before it;
        "" otherwise (or when the bag does not say).
    """

    label: str
    path: Path
    controller: str
    custom_data: dict[str, str]
    joints: tuple[str, ...]
    stamp_ns: NDArray[np.int64]
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    ref_q: NDArray[np.float64]
    ref_qd: NDArray[np.float64]
    tau: NDArray[np.float64]
    effort: NDArray[np.float64]
    duration: float
    alignment: str = "stamp"
    tau_source: str = "commanded"
    unmatched: int = 0
    missing_at_start: int | None = None
    gaps: int = 0
    cut_short: str = ""

    @property
    def complete(self) -> bool:
        """No state known to be missing (at the start or in gaps)."""
        return not self.missing_at_start and not self.gaps

    @property
    def error(self) -> NDArray[np.float64]:
        """Position tracking error ``q - ref_q`` (rad), shape (N, n)."""
        return self.q - self.ref_q

    def joint(self, name: str) -> dict[str, NDArray[np.float64]]:
        """1-D arrays (N,) of joint ``name``: ``q``, ``qd``, ``ref_q``, ``ref_qd``, ``error``,
        ``tau``, ``effort``."""
        if name not in self.joints:
            raise BagReadError(f"{self.path}: no joint {name!r}; joints: {', '.join(self.joints)}")
        j = self.joints.index(name)
        return {
            "q": self.q[:, j],
            "qd": self.qd[:, j],
            "ref_q": self.ref_q[:, j],
            "ref_qd": self.ref_qd[:, j],
            "error": self.q[:, j] - self.ref_q[:, j],
            "tau": self.tau[:, j],
            "effort": self.effort[:, j],
        }

    def __len__(self) -> int:
        return len(self.t)


LOOP_TOPICS = {
    "states": "joint_states",
    "reference": "controller/reference",
    "commands": "effort_controller/commands",
    "active_trajectory": "controller/active_trajectory",
    "plant_status": "plant/status",
}
"""The loop's topics relative to its namespace (the nodes' names)."""


def loop_topics(
    bag: str | Path, namespace: str | None = None, *, allow_truncated: bool = False
) -> dict[str, str]:
    """The loop's topics in ``bag`` (``states``, ``reference``, ``commands``,
    ``active_trajectory``: full names).

    ``namespace`` picks the loop (``/left``); without it, the root loop's (``/joint_states``)
    if the bag holds it, else the one namespace whose ``<ns>/joint_states`` it holds; a bag
    of several namespaced loops and none at the root is a ConfigError naming them.
    """
    if namespace is not None:
        ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    else:
        names = {t.name for t in bag_info(bag, allow_truncated=allow_truncated).topics}
        suffix = "/" + LOOP_TOPICS["states"]
        found = sorted(n[: -len(suffix)] for n in names if n.endswith(suffix))
        if "" in found or not found:
            ns = ""
        elif len(found) == 1:
            ns = found[0]
        else:
            raise ConfigError(
                f"{bag}: holds the loops of namespaces {', '.join(found)}; pick one (--namespace)"
            )
    return {key: f"{ns}/{name}" for key, name in LOOP_TOPICS.items()}


def load_run(
    bag: str | Path,
    *,
    states_topic: str | None = None,
    reference_topic: str | None = None,
    namespace: str | None = None,
    joints: Sequence[str] | None = None,
    torque: str = "auto",
    include_last: bool = False,
    allow_truncated: bool = False,
    label: str | None = None,
) -> Run:
    """Read a bag into a :class:`Run` (see the module docstring for the pairing rules).

    Parameters
    ----------
    states_topic, reference_topic, namespace : str, optional
        The topics of the loop; by default those of :func:`loop_topics` (``namespace``, or
        the bag's only loop).
    joints : sequence of str, optional
        Joint names to analyse, in this order; default: those of the first state.
    torque : {"auto", "commanded", "measured"}
        ``commanded`` = the reference's effort (the controller's command for that state);
        ``measured`` = the state's effort; ``auto`` = commanded when the reference carries
        efforts, else measured.
    include_last : bool
        Keep the final state (see "periods, not states").

    Raises
    ------
    BagReadError (and subclasses)
        Not a bag, a topic missing or of another type, joints missing, fewer than 2 samples.
    ConfigError
        An invalid ``torque``.
    """
    if torque not in ("auto", "commanded", "measured"):
        raise ConfigError(f"torque = {torque!r}: allowed values are auto, commanded, measured")
    path = Path(bag)
    if states_topic is None or reference_topic is None:
        topics = loop_topics(path, namespace, allow_truncated=allow_truncated)
        states_topic = states_topic or topics["states"]
        reference_topic = reference_topic or topics["reference"]
    raw = read_raw_topics(path, [states_topic, reference_topic], allow_truncated=allow_truncated)
    states = decode_joint_states(raw[states_topic], joints)
    refs = decode_joint_states(raw[reference_topic], states.joints)
    if len(states) < 2:
        raise BagReadError(f"{path}: {states_topic} has {len(states)} message(s); need >= 2")
    si = first_of_each_stamp(states.stamp_ns)
    ri = first_of_each_stamp(refs.stamp_ns)
    s_stamp, r_stamp = states.stamp_ns[si], refs.stamp_ns[ri]
    duration = float(s_stamp[-1] - s_stamp[0]) / 1e9
    _, ia, ib = np.intersect1d(s_stamp, r_stamp, assume_unique=True, return_indices=True)
    if len(ia) >= max(2, _STAMP_MATCH_FRACTION * len(s_stamp)):
        alignment = "stamp"
        sel = si[ia]
        ref_q, ref_qd, ref_eff = (getattr(refs, f)[ri[ib]] for f in ("position", "velocity",
                                                                     "effort"))  # fmt: skip
    else:
        alignment = "interpolated"
        inside = np.zeros(len(si), dtype=bool)
        if len(r_stamp):
            inside = (s_stamp >= r_stamp[0]) & (s_stamp <= r_stamp[-1])
        sel = si[inside]
        if len(r_stamp) < 2 or len(sel) < 2:
            raise BagReadError(
                f"{path}: {reference_topic} does not overlap {states_topic} in time "
                f"({len(r_stamp)} references, {len(sel)} states inside their span)"
            )
        x, xp = states.stamp_ns[sel].astype(float), r_stamp.astype(float)
        ref_q, ref_qd, ref_eff = (
            np.column_stack([np.interp(x, xp, col) for col in getattr(refs, f)[ri].T])
            for f in ("position", "velocity", "effort")
        )
    unmatched = len(si) - len(sel)
    if not include_last and len(sel) > 2 and sel[-1] == si[-1]:
        sel, ref_q, ref_qd, ref_eff = sel[:-1], ref_q[:-1], ref_qd[:-1], ref_eff[:-1]
    stamp = states.stamp_ns[sel]
    commanded_ok = bool(np.isfinite(ref_eff).any())
    if torque == "commanded" and not commanded_ok:
        raise BagReadError(f"{path}: {reference_topic} carries no effort (commanded torque)")
    use_commanded = torque == "commanded" or (torque == "auto" and commanded_ok)
    custom = read_custom_data(path)
    controller = custom.get("controller", "unknown")
    missing_at_start, gaps, cut_short = _missing_states(
        path, states_topic, s_stamp, allow_truncated
    )
    return Run(
        label=label or (controller if controller != "unknown" else path.name),
        path=path,
        controller=controller,
        custom_data=custom,
        joints=states.joints,
        stamp_ns=stamp,
        t=(stamp - stamp[0]) / 1e9,
        q=states.position[sel],
        qd=states.velocity[sel],
        ref_q=ref_q,
        ref_qd=ref_qd,
        tau=ref_eff if use_commanded else states.effort[sel],
        effort=states.effort[sel],
        duration=duration,
        alignment=alignment,
        tau_source="commanded" if use_commanded else "measured",
        unmatched=int(unmatched),
        missing_at_start=missing_at_start,
        gaps=gaps,
        cut_short=cut_short,
    )


def _missing_states(
    path: Path, states_topic: str, stamps: NDArray[np.int64], allow_truncated: bool
) -> tuple[int | None, int, str]:
    """(states missing before the first recorded one, states missing in gaps, how the run was
    cut short or ""): the period is the plant's (``plant/status`` beside ``states_topic``) or
    the median stamp step."""
    status_topic = states_topic.rsplit("/", 1)[0] + "/" + LOOP_TOPICS["plant_status"]
    first = period = None
    planned, finished = 0.0, False
    try:
        raw = read_raw_topics(path, [status_topic], allow_truncated=allow_truncated)
        for msg in decode_messages(raw[status_topic]):
            values = {kv.key: kv.value for kv in msg.values}
            finished = finished or msg.message == "finished"
            planned = float(values.get("duration_s", planned))
            if "first_stamp_ns" in values and int(values.get("period_ns", 0)) > 0:
                first, period = int(values["first_stamp_ns"]), int(values["period_ns"])
    except TopicNotFoundError:
        pass
    cut_short = ""
    if planned > 0 and not finished and first is not None and len(stamps):
        reached = (int(stamps[-1]) - first) / 1e9
        if reached < planned - 0.5 * (period or 0) / 1e9:
            cut_short = f"the plant stopped at t = {reached:.3f} s of its planned {planned:g} s"
    steps = np.diff(stamps)
    if period is None:
        period = int(np.median(steps)) if len(steps) else 0
    if period <= 0:
        return None, 0
    long = steps[steps > 1.5 * period]
    gaps = int(np.sum(np.rint(long / period) - 1)) if len(long) else 0
    missing = None if first is None else max(0, round((int(stamps[0]) - first) / period))
    return missing, gaps, cut_short
