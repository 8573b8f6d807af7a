"""Bag analysis without ROS: tracking and torque metrics, comparison tables, paper-style figures.

The numbers of the paper's Tables 2-3 (RMS position error per joint), computed from recorded
runs instead of an in-process simulation, plus what a controls engineer checks next: maximum
error, settling time, torque level and chattering. Definitions (``docs/analysis.md``):

- a **run** (:class:`Run`, :func:`load_run`) pairs every state of ``/joint_states`` with the
  reference the controller published for it on ``/controller/reference`` — by equal header
  stamp (the controller stamps its reference with the state's stamp), else by linear
  interpolation of the reference at the state stamps. Joints are mapped by name. Time
  ``t = (stamp - first stamp) / 1e9`` s; arrays are time-major (N, n_joints).
- **periods, not states**: sample k stands for the control period ``[t_k, t_k+1)``. The last
  state of a recording only closes the last period (its command is never applied), so it is
  left out unless ``include_last``; ``duration`` is the span of all states. A lock-step run of
  T s thus gives the same T/h samples as ``tde sim`` and the same numbers to rounding.
- ``e = q - q_ref`` (rad); the torque is the **commanded** one (the reference's effort, as the
  paper's figures plot it), or the state's measured/applied effort (``torque="measured"``).

Metrics per joint (:func:`compute_metrics`): ``rms`` (whole run), ``rms_second_half``
(``t >= duration / 2``), ``rms_after_1s``, ``rms_after_2s`` (the windows of
docs/paper_reproduction.md), ``rms_window`` (``start <= t < end``, if a window is given),
``max_abs_error``, ``settling_time`` (first t after which ``|e| <= band`` for the rest of the
run; None if it never stays inside), ``rms_torque``, ``peak_torque`` (max |tau|),
``chattering_index`` (mean ``|tau_k - tau_(k-1)|`` over ``t_k >= chatter_from``, N m per
sample, as docs/afontsmc.md section 3) and ``torque_reversals`` (sign changes of the torque
increment with both increments above 1 N m, over the same span).

Imports neither rclpy nor any message package; matplotlib only when figures are drawn.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tde_control import __version__
from tde_control.bag import (
    BagReadError,
    decode_joint_states,
    first_of_each_stamp,
    read_custom_data,
    read_raw_topics,
)
from tde_control.errors import ConfigError, TdeControlError

__all__ = [
    "DEFAULT_BAND",
    "METRICS",
    "AnalysisResult",
    "OutputError",
    "Run",
    "RunMetrics",
    "analyze_bags",
    "analyze_run",
    "compute_metrics",
    "default_output_dir",
    "format_table",
    "load_run",
    "plot_runs",
    "write_outputs",
]

DEFAULT_BAND = 0.01
"""Settling band (rad): the paper's RMS errors are 0.003-0.006 rad, so 0.01 rad is 'on track'."""

METRICS = (
    "rms",
    "rms_second_half",
    "rms_after_1s",
    "rms_after_2s",
    "rms_window",
    "max_abs_error",
    "settling_time",
    "rms_torque",
    "peak_torque",
    "chattering_index",
    "torque_reversals",
)
"""The per-joint keys of :func:`compute_metrics`, in the order of ``metrics.csv``."""

_REVERSAL_THRESHOLD = 1.0  # N m, docs/afontsmc.md section 3
_STAMP_MATCH_FRACTION = 0.5  # below this share of exact stamp pairs, interpolate instead


class OutputError(TdeControlError, OSError):
    """The output directory or one of its files cannot be written."""


# --------------------------------------------------------------------------------------------
# Loading a run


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


def load_run(
    bag: str | Path,
    *,
    states_topic: str = "/joint_states",
    reference_topic: str = "/controller/reference",
    joints: Sequence[str] | None = None,
    torque: str = "auto",
    include_last: bool = False,
    allow_truncated: bool = False,
    label: str | None = None,
) -> Run:
    """Read a bag into a :class:`Run` (see the module docstring for the pairing rules).

    Parameters
    ----------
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
    )


# --------------------------------------------------------------------------------------------
# Metrics


def _rms(x: NDArray[np.float64]) -> NDArray[np.float64]:
    if len(x) == 0:
        return np.full(x.shape[1], np.nan)
    return np.sqrt(np.mean(x**2, axis=0))


def compute_metrics(
    t: NDArray[np.float64],
    e: NDArray[np.float64],
    tau: NDArray[np.float64],
    duration: float | None = None,
    *,
    window: tuple[float, float] | None = None,
    band: float = DEFAULT_BAND,
    chatter_from: float = 1.0,
) -> dict[str, NDArray[np.float64]]:
    """The metrics of the module docstring, per joint: ``{name: ndarray (n,)}``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s) from the start of the run.
    e : ndarray, shape (N, n)
        Position error (rad).
    tau : ndarray, shape (N, n)
        Torque (N m); NaN entries are ignored.
    duration : float, optional
        Run length (s) defining the second half; default ``t[-1] - t[0]``.
    window : (float, float), optional
        ``start <= t < end`` (s) for ``rms_window`` (NaN without a window).
    band : float
        Settling band (rad), > 0.
    chatter_from : float
        Start (s) of the span of ``chattering_index`` and ``torque_reversals``.

    NaN marks a metric with no sample (e.g. an empty window) and a settling time that is never
    reached.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if e.ndim != 2 or e.shape[0] != t.shape[0] or tau.shape != e.shape:
        raise ConfigError(
            f"compute_metrics: t {t.shape}, e {e.shape}, tau {tau.shape}: need (N,), (N, n), (N, n)"
        )
    if not (math.isfinite(band) and band > 0):
        raise ConfigError(f"band = {band!r}: must be > 0 (rad)")
    if window is not None and not (window[0] < window[1]):
        raise ConfigError(f"window = {window!r}: need start < end (s)")
    n = e.shape[1]
    if duration is None:
        duration = float(t[-1] - t[0]) if len(t) else 0.0
    out: dict[str, NDArray[np.float64]] = {
        "rms": _rms(e),
        "rms_second_half": _rms(e[t >= 0.5 * duration]),
        "rms_after_1s": _rms(e[t >= 1.0]),
        "rms_after_2s": _rms(e[t >= 2.0]),
        "rms_window": (
            _rms(e[(t >= window[0]) & (t < window[1])])
            if window is not None
            else np.full(n, np.nan)
        ),
    }
    absolute = np.abs(e)
    out["max_abs_error"] = absolute.max(axis=0) if len(t) else np.full(n, np.nan)
    settle = np.full(n, np.nan)
    for j in range(n):
        outside = np.nonzero(~(absolute[:, j] <= band))[0]
        if len(outside) == 0:
            settle[j] = 0.0
        elif outside[-1] + 1 < len(t):
            settle[j] = t[outside[-1] + 1]
    out["settling_time"] = settle
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(tau)
        has = finite.any(axis=0)
        tau0 = np.where(finite, tau, 0.0)
        count = finite.sum(axis=0)
        out["rms_torque"] = np.where(
            has, np.sqrt((tau0**2).sum(axis=0) / np.maximum(count, 1)), np.nan
        )
        out["peak_torque"] = np.where(has, np.abs(tau0).max(axis=0), np.nan)
        d = np.diff(tau, axis=0)
        span = t[1:] >= chatter_from
        ds = d[span]
        ok = np.isfinite(ds)
        out["chattering_index"] = np.where(
            ok.any(axis=0),
            np.where(ok, np.abs(ds), 0.0).sum(axis=0) / np.maximum(ok.sum(axis=0), 1),
            np.nan,
        )
        big = np.abs(ds) > _REVERSAL_THRESHOLD
        flips = (ds[1:] * ds[:-1] < 0) & big[1:] & big[:-1]
        out["torque_reversals"] = flips.sum(axis=0).astype(float)
    return out


@dataclass(frozen=True)
class RunMetrics:
    """The metrics of one run: ``joints[name][metric]`` (float, NaN if undefined)."""

    label: str
    path: Path
    controller: str
    duration: float
    samples: int
    alignment: str
    tau_source: str
    unmatched: int
    joints: dict[str, dict[str, float]]
    settings: dict[str, Any] = field(default_factory=dict)

    def column(self, metric: str) -> list[float]:
        """``metric`` for every joint, in joint order."""
        return [self.joints[j][metric] for j in self.joints]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN -> None)."""
        rms = self.column("rms")
        return {
            "path": str(self.path),
            "controller": self.controller,
            "duration_s": self.duration,
            "samples": self.samples,
            "alignment": self.alignment,
            "torque_source": self.tau_source,
            "states_without_reference": self.unmatched,
            "rms_sum": _json_float(sum(rms)),
            "joints": {
                j: {k: _json_float(v) for k, v in m.items()} for j, m in self.joints.items()
            },
        }


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def analyze_run(
    run: Run,
    *,
    window: tuple[float, float] | None = None,
    band: float = DEFAULT_BAND,
    chatter_from: float = 1.0,
) -> RunMetrics:
    """:func:`compute_metrics` of a :class:`Run`, keyed by joint name."""
    m = compute_metrics(
        run.t, run.error, run.tau, run.duration, window=window, band=band,
        chatter_from=chatter_from,
    )  # fmt: skip
    joints = {name: {k: float(m[k][j]) for k in METRICS} for j, name in enumerate(run.joints)}
    return RunMetrics(
        label=run.label,
        path=run.path,
        controller=run.controller,
        duration=run.duration,
        samples=len(run),
        alignment=run.alignment,
        tau_source=run.tau_source,
        unmatched=run.unmatched,
        joints=joints,
        settings={"window": window, "band": band, "chatter_from": chatter_from},
    )


# --------------------------------------------------------------------------------------------
# Tables


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def format_table(results: Sequence[RunMetrics]) -> str:
    """Markdown comparison tables in the layout of the paper's Tables 2-3: one row per run
    (labelled by controller), one column per joint, and the sum for the RMS errors."""
    if not results:
        return ""
    joints = list(results[0].joints)
    first = results[0].settings
    window = first.get("window")
    band = first.get("band", DEFAULT_BAND)
    chatter = first.get("chatter_from", 1.0)
    durations = sorted({f"{r.duration:g}" for r in results})
    sections = [
        ("rms", f"RMS position error (rad), whole run ({', '.join(durations)} s)", True),
        ("rms_second_half", "RMS position error (rad), second half (t >= duration / 2)", True),
    ]
    if window is not None:
        sections.append(
            ("rms_window", f"RMS position error (rad), window {window[0]:g} <= t < "
                           f"{window[1]:g} s", True)
        )  # fmt: skip
    sections += [
        ("max_abs_error", "Max |error| (rad)", False),
        ("settling_time", f"Settling time to |e| <= {band:g} rad (s; n/a = not settled)", False),
        ("rms_torque", "RMS torque (N m)", False),
        ("peak_torque", "Peak |torque| (N m)", False),
        (
            "chattering_index",
            f"Chattering index, mean |tau_k - tau_(k-1)| for t >= {chatter:g} s (N m per sample)",
            False,
        ),
    ]
    lines: list[str] = []
    for key, title, with_sum in sections:
        head = ["controller", *joints] + (["sum"] if with_sum else [])
        lines += [f"### {title}", "", "| " + " | ".join(head) + " |",
                  "|---|" + "---:|" * (len(head) - 1)]  # fmt: skip
        for r in results:
            values = [r.joints[j][key] for j in joints]
            cells = [_fmt(v) for v in values]
            if with_sum:
                cells.append(_fmt(sum(values)))
            lines.append(f"| {r.label} | " + " | ".join(cells) + " |")
        lines.append("")
    notes = [
        f"- {r.label}: {r.path} ({r.samples} samples, {r.duration:g} s, {r.tau_source} torque, "
        f"{r.alignment} alignment" + (f", {r.unmatched} states without reference" if r.unmatched
                                      else "") + ")"
        for r in results
    ]  # fmt: skip
    return "\n".join([*lines, "Runs:", "", *notes]) + "\n"


# --------------------------------------------------------------------------------------------
# Figures (paper style: one row per joint, the runs overlaid)

_LAW_STYLE = {"fotsmc_pid": ("C3", "-"), "fotsmc": ("C0", "--"), "afontsmc": ("C2", "-.")}
_FIGURES = {
    "tracking": ("position (rad)", "Position tracking"),
    "error": ("tracking error (rad)", "Tracking error"),
    "torque": ("torque (N m)", "Control torque"),
}


_PLOT_BUCKETS = 2000  # min/max pairs per curve: ~2.5 per pixel column of an 800 px figure


def _envelope(
    t: NDArray[np.float64], y: NDArray[np.float64], buckets: int = _PLOT_BUCKETS
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The minimum and maximum of each of ``buckets`` consecutive slices of ``y``, in time
    order: at the figure's resolution the same picture as every sample (peaks included), at
    a fraction of the drawing cost."""
    n = len(y)
    if n <= 4 * buckets:
        return t, y
    k = -(-n // buckets)
    pad = buckets * k - n
    lo = np.concatenate((np.where(np.isnan(y), np.inf, y), np.full(pad, np.inf)))
    hi = np.concatenate((np.where(np.isnan(y), -np.inf, y), np.full(pad, -np.inf)))
    base = np.arange(buckets) * k
    idx = np.concatenate((base + lo.reshape(buckets, k).argmin(axis=1),
                          base + hi.reshape(buckets, k).argmax(axis=1)))  # fmt: skip
    idx = np.unique(np.minimum(idx, n - 1))
    return t[idx], y[idx]


def _styles(runs: Sequence[Run]) -> list[tuple[str, str]]:
    """The paper's colours for the first run of each of its laws, distinct ones for the rest."""
    out, used = [], set()
    for i, run in enumerate(runs):
        if run.controller in _LAW_STYLE and run.controller not in used:
            used.add(run.controller)
            out.append(_LAW_STYLE[run.controller])
        else:
            out.append((f"C{(i + 4) % 10}", ("-", "--", "-.", ":")[i % 4]))
    return out


def plot_runs(kind: str, runs: Sequence[Run], path: Path) -> Path:
    """Draw ``kind`` (``tracking``, ``error``, ``torque``) of ``runs`` into the PNG ``path``.

    Torque axes are clipped to 1.3 x the largest 99th percentile of |tau| (start-up spikes of
    the RL operators would flatten every curve, DESIGN.md 3.7); the legend states each peak.
    """
    if kind not in _FIGURES:
        raise ConfigError(f"figure kind {kind!r}: allowed values are {', '.join(_FIGURES)}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # the Agg backend is chosen before pyplot is imported

    ylabel, title = _FIGURES[kind]
    joints = runs[0].joints
    height = 2.8 * len(joints) + 0.6
    fig, axes = plt.subplots(
        len(joints), 1, figsize=(8.0, height), sharex=True, squeeze=False
    )  # fmt: skip
    # A fixed layout: constrained_layout would double the drawing time of each figure.
    fig.subplots_adjust(left=0.1, right=0.98, top=1 - 0.45 / height, bottom=0.45 / height,
                        hspace=0.25)  # fmt: skip
    styles = _styles(runs)
    for j, (name, ax) in enumerate(zip(joints, axes[:, 0], strict=True)):
        if kind == "tracking":
            ref = runs[0].joint(name)
            ax.plot(*_envelope(runs[0].t, ref["ref_q"]), color="k", lw=1.0, ls=":",
                    label="desired")  # fmt: skip
        bulk = []
        for i, run in enumerate(runs):
            color, ls = styles[i]
            series = run.joint(name)
            y = {"tracking": series["q"], "error": series["error"], "torque": series["tau"]}[kind]
            label = run.label
            if kind == "torque" and np.isfinite(y).any():
                label = f"{label} (peak {np.nanmax(np.abs(y)):.3g})"
                bulk.append(float(np.nanpercentile(np.abs(y), 99.0)))
            ax.plot(*_envelope(run.t, y), color=color, ls=ls, lw=1.0, label=label)
        if kind == "torque" and bulk and max(bulk) > 0:
            lim = 1.3 * max(bulk)
            ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{name}: {ylabel}", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
        ax.set_title(f"({chr(ord('a') + j % 26)})", fontsize=9, loc="left")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{title}: " + ", ".join(r.label for r in runs), fontsize=10)
    fig.savefig(path, dpi=100, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# Several bags: one comparison


@dataclass(frozen=True)
class AnalysisResult:
    """Outcome of :func:`analyze_bags`: the runs, their metrics, the Markdown table and the
    files written (empty without an output directory)."""

    runs: tuple[Run, ...]
    metrics: tuple[RunMetrics, ...]
    table: str
    files: tuple[Path, ...] = ()
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The content of ``metrics.json``."""
        return {
            "tde_control_version": __version__,
            "settings": self.settings,
            "bags": {m.label: m.to_dict() for m in self.metrics},
        }


def default_output_dir(bag: str | Path) -> Path:
    """``analysis/`` beside the bag: ``<dir>/../analysis`` for a bag directory ``<dir>``, and
    for an ``.mcap`` file, beside its bag directory (or beside the file if it is alone)."""
    path = Path(bag)
    if path.is_file() and (
        path.name == "metadata.yaml" or (path.parent / "metadata.yaml").exists()
    ):
        path = path.parent
    return path.absolute().parent / "analysis"


def _unique_labels(runs: list[Run]) -> list[Run]:
    from dataclasses import replace

    counts: dict[str, int] = {}
    for r in runs:
        counts[r.label] = counts.get(r.label, 0) + 1
    out, seen = [], set()
    for r in runs:
        label = r.label if counts[r.label] == 1 else f"{r.label} ({r.path.name})"
        base, i = label, 2
        while label in seen:
            label, i = f"{base} #{i}", i + 1
        seen.add(label)
        out.append(replace(r, label=label))
    return out


def analyze_bags(
    bags: Sequence[str | Path],
    *,
    out: str | Path | None = None,
    figures: bool = True,
    states_topic: str = "/joint_states",
    reference_topic: str = "/controller/reference",
    joints: Sequence[str] | None = None,
    window: tuple[float, float] | None = None,
    band: float = DEFAULT_BAND,
    chatter_from: float = 1.0,
    torque: str = "auto",
    include_last: bool = False,
    allow_truncated: bool = False,
) -> AnalysisResult:
    """Load every bag, compute its metrics, build one comparison table; with ``out``, write
    ``metrics.json``, ``metrics.csv``, ``table.md`` and (``figures``) ``tracking.png``,
    ``error.png``, ``torque.png`` there.

    Every bag must have the joints of the first (mapped by name). Options as in
    :func:`load_run` and :func:`compute_metrics`.
    """
    if not bags:
        raise ConfigError("analyze: no bag given")
    runs: list[Run] = []
    for bag in bags:
        run = load_run(
            bag, states_topic=states_topic, reference_topic=reference_topic,
            joints=joints if joints is not None else (runs[0].joints if runs else None),
            torque=torque, include_last=include_last, allow_truncated=allow_truncated,
        )  # fmt: skip
        runs.append(run)
    runs = _unique_labels(runs)
    metrics = tuple(
        analyze_run(r, window=window, band=band, chatter_from=chatter_from) for r in runs
    )
    settings = {
        "states_topic": states_topic,
        "reference_topic": reference_topic,
        "window": list(window) if window is not None else None,
        "band": band,
        "chatter_from": chatter_from,
        "torque": torque,
        "include_last": include_last,
    }
    result = AnalysisResult(tuple(runs), metrics, format_table(metrics), (), settings)
    if out is None:
        return result
    files = write_outputs(result, Path(out), figures=figures)
    return AnalysisResult(result.runs, metrics, result.table, tuple(files), settings)


def write_outputs(result: AnalysisResult, out: Path, *, figures: bool = True) -> list[Path]:
    """Write ``metrics.json``, ``metrics.csv``, ``table.md`` (and the figures) into ``out``."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        files = [out / "metrics.json", out / "metrics.csv", out / "table.md"]
        files[0].write_text(json.dumps(result.to_dict(), indent=2, allow_nan=False) + "\n")
        with open(files[1], "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["label", "bag", "controller", "joint", *METRICS])
            for m in result.metrics:
                for joint, values in m.joints.items():
                    writer.writerow(
                        [m.label, str(m.path), m.controller, joint]
                        + ["" if not math.isfinite(values[k]) else repr(values[k]) for k in METRICS]
                    )
        files[2].write_text(_table_document(result))
        if figures:
            for kind in _FIGURES:
                files.append(plot_runs(kind, result.runs, out / f"{kind}.png"))
    except OSError as err:
        raise OutputError(f"cannot write the analysis into {out}: {err.strerror or err}") from err
    return files


def _table_document(result: AnalysisResult) -> str:
    return (
        "# Bag analysis\n\nGenerated by `tde analyze` (tde_control "
        f"{__version__}); definitions in docs/analysis.md.\n\n{result.table}"
    )
