"""Tracking and torque metrics of a run, and the comparison table of several runs.

The numbers of the paper's Tables 2-3 (RMS position error per joint), computed from recorded
runs instead of an in-process simulation, plus what a controls engineer checks next: maximum
error, settling time, torque level and chattering. Definitions (``docs/analysis.md``):

Metrics per joint (:func:`compute_metrics`): ``rms`` (whole run), ``rms_second_half``
(``t >= duration / 2``), ``rms_after_1s``, ``rms_after_2s`` (the windows of
docs/paper_reproduction.md), ``rms_window`` (``start <= t < end``, if a window is given),
``max_abs_error``, ``settling_time`` (first t after which ``|e| <= band`` for the rest of the
run; None if it never stays inside), ``rms_torque``, ``peak_torque`` (max |tau|),
``chattering_index`` (mean ``|tau_k - tau_(k-1)|`` over ``t_k >= chatter_from``, N m per
sample, as docs/afontsmc.md section 3) and ``torque_reversals`` (sign changes of the torque
increment with both increments above 1 N m, over the same span).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.analysis.runs import Run
from tde_control.errors import ConfigError

__all__ = [
    "CHATTER_WARN_FRACTION",
    "CHATTER_WARN_NO_LIMIT",
    "DEFAULT_BAND",
    "METRICS",
    "RunMetrics",
    "analyze_run",
    "chattering_index",
    "chattering_warnings",
    "compute_metrics",
    "format_table",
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
        out["chattering_index"] = chattering_index(t, tau, chatter_from)
        ds = np.diff(tau, axis=0)[t[1:] >= chatter_from]
        big = np.abs(ds) > _REVERSAL_THRESHOLD
        flips = (ds[1:] * ds[:-1] < 0) & big[1:] & big[:-1]
        out["torque_reversals"] = flips.sum(axis=0).astype(float)
    return out


def chattering_index(
    t: NDArray[np.float64], tau: NDArray[np.float64], chatter_from: float = 1.0
) -> NDArray[np.float64]:
    """Per joint, the mean ``|tau_k - tau_(k-1)|`` over ``t_k >= chatter_from`` (N m per
    sample; non-finite differences ignored, NaN without one)."""
    with np.errstate(invalid="ignore"):
        ds = np.diff(np.asarray(tau, dtype=float), axis=0)[np.asarray(t)[1:] >= chatter_from]
        ok = np.isfinite(ds)
        return np.where(
            ok.any(axis=0),
            np.where(ok, np.abs(ds), 0.0).sum(axis=0) / np.maximum(ok.sum(axis=0), 1),
            np.nan,
        )


CHATTER_WARN_FRACTION = 0.01
"""A chattering index above this fraction of a joint's drive limit per sample is warned of."""
CHATTER_WARN_NO_LIMIT = 1.0
"""N m per sample: the threshold of a joint without a drive limit."""


def chattering_warnings(
    joints: Sequence[str],
    index: ArrayLike,
    effort_limits: Sequence[float] | None = None,
    second_tde: bool | None = None,
    since: float = 1.0,
    sensed: bool = False,
) -> list[str]:
    """One line per joint whose chattering index is above 1 % of its drive limit per sample
    (1 N m without a limit), naming it and the likely causes (``second_tde``: the law's; the
    extrapolating TDE is named only when it is on; ``sensed``: the run's sensor is not ideal,
    named first)."""
    index = np.asarray(index, dtype=float)
    causes = ["a switching gain K too high", "alpha near its stable bound (tde robot check "
              "suggests one per joint)"]  # fmt: skip
    if sensed:
        causes.insert(0, "the sensor: the TDE differentiates a velocity differenced from "
                         "quantised positions (docs/sensing.md)")  # fmt: skip
    if second_tde:
        causes.insert(0, "the extrapolating TDE on a light or strongly coupled joint (try "
                         "second_tde: false)")  # fmt: skip
    cause = "likely " + ", or ".join(causes)
    lines = []
    for j, name in enumerate(joints):
        limit = float(effort_limits[j]) if effort_limits and effort_limits[j] > 0 else 0.0
        threshold = CHATTER_WARN_FRACTION * limit if limit else CHATTER_WARN_NO_LIMIT
        if np.isfinite(index[j]) and index[j] > threshold:
            bound = (f"1 % of its {limit:.3g} N m drive limit" if limit
                     else "no drive limit")  # fmt: skip
            lines.append(
                f"{name}: the command chatters, {index[j]:.3g} N m per sample after {since:g} s "
                f"(over {threshold:.3g}: {bound}); {cause}"
            )
    return lines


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
    missing_at_start: int | None = None
    gaps: int = 0
    cut_short: str = ""

    @property
    def incomplete(self) -> str:
        """What the recording lacks, in words ("" when nothing is known to be missing)."""
        parts = []
        if self.missing_at_start:
            parts.append(f"{self.missing_at_start} states missing at the start (the recording "
                         "began after the plant)")  # fmt: skip
        if self.gaps:
            parts.append(f"{self.gaps} states missing in gaps")
        return "; ".join(parts)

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
            "completeness": {
                "complete": not self.incomplete,
                "missing_at_start": self.missing_at_start,  # None: the bag does not say
                "missing_in_gaps": self.gaps,
                "cut_short": self.cut_short,  # "" when the run reached its planned duration
            },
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
        missing_at_start=run.missing_at_start,
        cut_short=run.cut_short,
        gaps=run.gaps,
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
        ("rms_after_2s", "RMS position error (rad), t >= 2 s (the paper's tables)", True),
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
    lines: list[str] = [
        f"**Cut short** ({r.label}): {r.cut_short} (interrupted: no `finished` status); its "
        "metrics cover the part that ran.\n"
        for r in results if r.cut_short
    ]  # fmt: skip
    lines += [
        f"**Incomplete recording** ({r.label}: {r.incomplete}): its metrics cover what was "
        "recorded only; a plant started before the recorder matched loses its first states "
        "(plant `wait_for_subscribers:=2`, docs/recording.md).\n"
        for r in results if r.incomplete
    ]  # fmt: skip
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
                                      else "")
        + (f", INCOMPLETE: {r.incomplete}" if r.incomplete else "")
        + (f", CUT SHORT: {r.cut_short}" if r.cut_short else "") + ")"
        for r in results
    ]  # fmt: skip
    return "\n".join([*lines, "Runs:", "", *notes]) + "\n"
