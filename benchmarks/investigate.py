"""Measurements behind docs/investigations.md: ``python benchmarks/investigate.py <section>``.

Sections (each prints Markdown tables; ``all`` runs them in order):

``windows``    RMS windows of the three laws x two friction cases against the paper's Tables 2-3.
``soed``       Can a sliding-mode differentiator feed the TDE? Gains, input, second TDE, delay.
``collapse``   Which FOTSMC variant could produce the paper's Table 3 collapse under friction?
``spikes``     FOTSMC start-up torque spikes and joint-1 ringing, and what removes them.
``recommend``  Sweep of the open choices of FOTSMC-PID; recommended configuration vs literal.

Options: ``--jobs N`` worker processes (default 2); ``--max-duration S`` caps every closed-loop
run at ``S`` seconds (a quick look, and the regression test of ``test/test_investigate.py``; the
headings then overstate the run lengths). Run lengths are stated in every table heading: 20 s
where a number is compared with the paper, 5 s or 10 s for sweeps.

A case's ``hook`` names another acceleration estimator for the law's TDE (SOED with other
gains or input, an artificially delayed backward difference, a friction-blind oracle): built by
:func:`accel_estimator` and handed to ``simulate(accel_estimator=...)``, the public extension
point of the TDE front end. The delayed and friction-blind estimators are defined here, as
objects of the library's ``AccelerationEstimator`` protocol. Only public names of the library
are used (test/test_architecture.py checks it).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sim_plant.friction import make_friction  # noqa: E402
from sim_plant.puma560 import MASS_MATRIX_EIGENVALUE_BOUNDS, Puma560  # noqa: E402
from tde_control.control.differentiator import (  # noqa: E402
    AccelerationEstimator,
    Soed,
    make_accel_estimator,
)
from tde_control.control.laws import law_class  # noqa: E402
from tde_control.control.parameters import load_law_params  # noqa: E402
from tde_control.control.trajectory import make_trajectory  # noqa: E402
from tde_control.experiments.paper import PAPER_TABLES  # noqa: E402
from tde_control.experiments.sim import simulate, tracking_metrics  # noqa: E402

H = 1e-3
PUMA_LIMITS = (97.6, 186.4, 89.4)  # N m, AKB 1986 maximum joint torques, joints 1-3
RING_TOL = 1.0  # N m: |second difference of tau| above this counts as ringing
SETTLE_TOL = 0.01  # rad
LAWS = ("fotsmc_pid", "fotsmc", "afontsmc")
FRICTIONS = ("none", "stribeck")
PAPER = PAPER_TABLES  # DESIGN.md 3.6: paper Tables 2 (none) and 3 (stribeck), rad
MAX_DURATION: float | None = None  # --max-duration: cap on every closed-loop run (s)
WINDOWS = (  # key of the summary, description
    ("rms", "whole run"),
    ("rms_first_5s", "0-5 s"),
    ("rms_first_10s", "0-10 s"),
    ("rms_after_1s", "t >= 1 s"),
    ("rms_after_2s", "t >= 2 s"),
    ("rms_second_half", "second half"),
)


# ---------------------------------------------------------------------------------------------
# One run, its prototype hooks and its summary


@dataclass(frozen=True)
class Case:
    """One closed-loop run: the arguments of ``simulate`` plus an optional prototype hook."""

    label: str
    controller: str = "fotsmc_pid"
    friction: str = "none"
    duration: float = 20.0
    overrides: tuple[tuple[str, Any], ...] = ()
    effort_limits: tuple[float, ...] | None = None
    motor_inertia: bool = True
    feed_applied_torque: bool = True
    hook: tuple[Any, ...] = ()
    tag: tuple[Any, ...] = field(default=(), compare=False)


def case(label: str, overrides: dict[str, Any] | None = None, **kw: Any) -> Case:
    """A :class:`Case` with ``overrides`` given as a dict."""
    return Case(label, overrides=tuple(sorted((overrides or {}).items())), **kw)


class DelayedAcceleration:
    """Wrap an acceleration estimator and hand its output to the TDE ``n`` samples late."""

    name = "delayed"

    def __init__(self, inner: Any, n: int) -> None:
        self.inner, self.n = inner, n
        self._buf: deque[np.ndarray] = deque()

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        self.inner.reset(q0, qd0)
        self._buf = deque(np.zeros(np.shape(q0)) for _ in range(self.n))

    def update(self, q: np.ndarray, qd: np.ndarray, true_accel: Any = None) -> np.ndarray:
        self._buf.append(self.inner.update(q, qd, true_accel))
        return self._buf.popleft()


class FrictionBlindAcceleration:
    """Oracle: the acceleration the plant would have had without friction, ``a + M^-1 F(q')``.

    Fed to the TDE it makes the estimate ``Mhat`` exclude friction, so friction is left to the
    robust term alone (a diagnostic of "what if the TDE did not absorb friction").
    """

    name = "friction_blind"

    def __init__(self, inner: Any, friction: str, motor_inertia: bool) -> None:
        self.inner = inner
        self.friction = make_friction(friction)
        self.model = Puma560(motor_inertia=motor_inertia)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        self.inner.reset(q0, qd0)
        self._prev = None

    def update(self, q: np.ndarray, qd: np.ndarray, true_accel: Any = None) -> np.ndarray:
        a = self.inner.update(q, qd, true_accel)
        if self._prev is not None:
            qp, qdp = self._prev
            rows = zip(np.atleast_2d(qp), np.atleast_2d(qdp), strict=True)  # (B, 3) in a batch
            a = a + np.reshape(
                [
                    np.linalg.solve(self.model.mass_matrix(p), self.friction.torque(v))
                    for p, v in rows
                ],
                np.shape(a),
            )
        self._prev = (q.copy(), qd.copy())
        return a


def accel_estimator(c: Case) -> AccelerationEstimator | None:
    """The acceleration estimator that ``c.hook`` names for the law's TDE (None: the law's own).

    Passed to ``simulate(accel_estimator=...)``, the public extension point of the TDE front
    end. ``delay`` and ``friction_blind`` wrap the estimator the law's ``accel_source`` names.
    """
    if not c.hook:
        return None
    kind = c.hook[0]
    if kind == "soed":
        _, d1, d2, d3, signal = c.hook
        return Soed(H, 3, d1=d1, d2=d2, d3=d3, signal=signal)
    cls = law_class(c.controller)
    source = load_law_params(c.controller, cls.SPECS, dict(c.overrides))["accel_source"]
    inner = make_accel_estimator(source, H)
    if kind == "delay":
        return DelayedAcceleration(inner, c.hook[1])
    if kind == "friction_blind":
        return FrictionBlindAcceleration(inner, c.friction, c.motor_inertia)
    raise ValueError(f"unknown hook {c.hook!r}")


def _rms(x: np.ndarray) -> list[float]:
    return [float(v) for v in np.sqrt(np.mean(x**2, axis=0))] if len(x) else [math.nan] * 3


def run(c: Case) -> dict[str, Any]:
    """Simulate ``c`` and return its summary (metrics, windows, ringing, settling)."""
    if MAX_DURATION is not None and c.duration > MAX_DURATION:
        c = replace(c, duration=MAX_DURATION)
    r = simulate(
        c.controller, friction=c.friction, duration=c.duration, h=H,
        overrides=dict(c.overrides), effort_limits=c.effort_limits,
        motor_inertia=c.motor_inertia, feed_applied_torque=c.feed_applied_torque,
        accel_estimator=accel_estimator(c),
    )  # fmt: skip
    out: dict[str, Any] = {"case": c, **tracking_metrics(r)}
    t, e, tau = r.t, r.error, r.tau_cmd
    for span in (5.0, 10.0):
        complete = r.success and c.duration >= span
        out[f"rms_first_{span:g}s"] = _rms(e[t < span]) if complete else [math.nan] * 3
    d2 = np.abs(np.diff(tau, 2, axis=0)) if len(tau) > 2 else np.zeros((0, 3))
    ring, settle = [], []
    for j in range(3):
        # Start-up ringing: the first cluster of |d2 tau| > RING_TOL (gaps < 50 ms), so that
        # the isolated torque steps of later friction reversals are not counted.
        idx = np.nonzero(d2[:, j] > RING_TOL)[0]
        if idx.size:
            gaps = np.nonzero(np.diff(idx) > round(0.05 / H))[0]
            ring.append(float(t[idx[gaps[0]] + 2]) if gaps.size else float(t[idx[-1] + 2]))
        else:
            ring.append(0.0)
        idx = np.nonzero(np.abs(e[:, j]) > SETTLE_TOL)[0]
        settle.append(float(t[idx[-1]] + H) if idx.size else 0.0)
    out["ring_end"], out["settle"] = ring, settle
    early = t < 0.5
    if early.sum() > 16:  # dominant frequency of the joint-1 torque oscillation, first 0.5 s
        x = np.diff(tau[early, 0])
        spec = np.abs(np.fft.rfft(x - x.mean()))
        out["ring_hz"] = float(np.fft.rfftfreq(x.size, H)[int(np.argmax(spec[1:])) + 1])
    else:
        out["ring_hz"] = math.nan
    big = np.abs(tau[:, 0]) > 1000.0
    out["over_1kNm_s"] = float(t[np.nonzero(big)[0][-1]] + H) if big.any() else 0.0
    limits = np.array(PUMA_LIMITS if c.effort_limits is None else c.effort_limits)
    beyond = np.any(np.abs(tau) > limits, axis=1)
    out["sat_frac"] = float(np.mean(beyond))  # share of steps with a command beyond the limits
    out["last_sat"] = float(t[np.nonzero(beyond)[0][-1]]) if beyond.any() else 0.0
    late = tau[t >= 2.0]
    out["dtau_rms"] = _rms(np.diff(late, axis=0)) if len(late) > 2 else [math.nan] * 3
    out["warnings"] = list(r.warnings)
    return out


def run_all(cases: Sequence[Case], jobs: int) -> list[dict[str, Any]]:
    """Run ``cases`` (in parallel when ``jobs > 1``), results in the order of ``cases``."""
    if jobs <= 1 or len(cases) < 2:
        return [run(c) for c in cases]
    # Longest first so the pool does not end on one long run.
    order = sorted(range(len(cases)), key=lambda i: -cases[i].duration)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        done = list(pool.map(run, [cases[i] for i in order]))
    out: list[dict[str, Any]] = [{}] * len(cases)
    for i, res in zip(order, done, strict=True):
        out[i] = res
    return out


# ---------------------------------------------------------------------------------------------
# Formatting


def g(x: float, digits: int = 3) -> str:
    """A number with ``digits`` significant digits ('-' for NaN/None)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 10 ** (digits + 1):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def vec(v: Sequence[float], digits: int = 3) -> str:
    return "[" + ", ".join(g(x, digits) for x in v) + "]"


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def status(res: dict[str, Any]) -> str:
    return f"diverged at {res['diverged_at']:.3f} s" if res["diverged"] else "ok"


def emit(text: str = "") -> None:
    print(text, flush=True)


# ---------------------------------------------------------------------------------------------
# Section 1: RMS windows


def section_windows(jobs: int) -> None:
    emit("## 1. RMS windows (20 s runs, h = 1 ms, literal Table 1 settings, backdiff)\n")
    cases = [case(f"{law}/{fr}", controller=law, friction=fr) for law in LAWS for fr in FRICTIONS]
    res = {(r["case"].controller, r["case"].friction): r for r in run_all(cases, jobs)}
    for fr, name in (("none", "Table 2, no friction"), ("stribeck", "Table 3, Stribeck")):
        emit(f"### {name}: RMS position error (rad) per joint [e1, e2, e3] and sum\n")
        rows = []
        for law in LAWS:
            r = res[(law, fr)]
            rows.append([law, "**paper**", vec(PAPER[fr][law], 4), g(sum(PAPER[fr][law]), 4)])
            for key, desc in WINDOWS:
                rows.append([law, desc, vec(r[key]), g(sum(r[key]))])
            rows.append([law, "peak torque (N m)", vec(r["peak_torque"]), status(r)])
        emit(table(["law", "window", "[e1, e2, e3]", "sum / status"], rows))
        emit()
    emit("### Distance to the paper per window\n")
    emit(
        "Score = mean over entries of |log10(ours / paper)| (0 = identical, 0.3 = a factor "
        "of 2, 1 = a factor of 10). 'all' = 9 entries (3 laws x 3 joints) of the table; "
        "'PID' = the 3 FOTSMC-PID entries; 'PID+FOTSMC' = 6 entries.\n"
    )
    rows = []
    for key, desc in WINDOWS:
        row: list[Any] = [desc]
        for fr in FRICTIONS:
            for subset in (LAWS, ("fotsmc_pid",), ("fotsmc_pid", "fotsmc")):
                logs = [
                    abs(math.log10(res[(law, fr)][key][j] / PAPER[fr][law][j]))
                    for law in subset
                    for j in range(3)
                ]
                row.append(f"{np.mean(logs):.2f}")
        rows.append(row)
    emit(
        table(
            ["window", "T2 all", "T2 PID", "T2 PID+FOTSMC", "T3 all", "T3 PID", "T3 PID+FOTSMC"],
            rows,
        )
    )
    emit()
    emit("### Settling: last time |e_j| > 0.01 rad (s), 20 s runs\n")
    rows = [
        [law, fr, vec(res[(law, fr)]["settle"]), vec(res[(law, fr)]["ring_end"])]
        for law in LAWS
        for fr in FRICTIONS
    ]
    emit(table(["law", "friction", "settle [j1, j2, j3] (s)", "start-up ringing ends (s)"], rows))
    emit()


# ---------------------------------------------------------------------------------------------
# Section 2: SOED inside the TDE


def levant_gains(lip: float, signal: str) -> tuple[float, float, float]:
    """Levant's recursive gains for a bound ``lip`` on |q'''| (position or velocity input)."""
    if signal == "position":
        return 2.0 * lip ** (1 / 3), 1.5 * lip**0.5, 1.1 * lip
    return 1.5 * lip**0.5, 1.1 * lip, 1.0  # d3 unused by the velocity variant


SOED_L = (50.0, 100.0, 500.0, 2000.0, 1e4, 1e5)


def soed_gain_sets(signal: str) -> list[tuple[str, tuple[float, float, float]]]:
    sets = [("paper (20, 5, 5)", (20.0, 5.0, 5.0))]
    sets += [(f"Levant L={lip:g}", levant_gains(lip, signal)) for lip in SOED_L]
    return sets


def tde_radius(beta: float, delay: int, second: bool) -> float:
    """Spectral radius of the 1-DOF TDE torque recursion, beta = alpha/m, ``delay`` samples late.

    plain: ``z^(d+1) - z^d + beta``; extrapolating: ``z^(d+2) - 2 z^(d+1) + z^d + 2 beta z - beta``
    (the acceleration paired with tau(k-1) is a(k-1-d); d = 0 is the exact pairing).
    """
    d = delay
    if second:
        poly = np.zeros(d + 3)
        poly[0], poly[1], poly[2] = 1.0, -2.0, 1.0
        poly[-2] += 2.0 * beta
        poly[-1] += -beta
    else:
        poly = np.zeros(d + 2)
        poly[0], poly[1] = 1.0, -1.0
        poly[-1] += beta
    return float(np.max(np.abs(np.roots(poly))))


def stable_beta(delay: int, second: bool) -> float:
    """Largest alpha/m for which the recursion of :func:`tde_radius` is stable (0 if none)."""
    if tde_radius(1e-6, delay, second) >= 1.0:
        return 0.0
    lo, hi = 1e-6, 3.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if tde_radius(mid, delay, second) < 1.0 else (lo, mid)
    return lo


def open_loop_soed(gains: tuple[float, float, float], signal: str, test: str) -> dict[str, float]:
    """The estimator alone on exact samples of a test signal; error and lag vs the true a.

    ``test = "reference"``: joint 1 of the paper's trajectory, 20 s, scored for t >= 2 s.
    ``test = "startup"``: q'' = 300 sin(2 pi 20 t) rad/s^2 (|q'''| <= 3.8e4, the size of the
    closed-loop start-up), 1 s, scored for t >= 0.5 s. The true value is the mean acceleration
    over step k-1, which is what the estimator must return at step k.
    """
    if test == "reference":
        n, start = 20_000, 2000
        refs = [make_trajectory("paper").evaluate(k * H) for k in range(n + 1)]
        q = np.array([r.q[0] for r in refs])
        v = np.array([r.qd[0] for r in refs])
    else:
        n, start = 1000, 500
        w, amp = 2.0 * math.pi * 20.0, 300.0
        t = np.arange(n + 1) * H
        v = amp / w * (1.0 - np.cos(w * t))
        q = amp / w * (t - np.sin(w * t) / w)
    est = Soed(H, 1, *gains, signal=signal)
    est.reset(q[:1], v[:1])
    a_hat = np.array([est.update(q[k : k + 1], v[k : k + 1])[0] for k in range(n + 1)])
    a_true = np.concatenate(([0.0], np.diff(v) / H))
    costs = [np.mean((a_hat[start:] - a_true[start - s : n + 1 - s]) ** 2) for s in range(51)]
    lag = int(np.argmin(costs))
    return {
        "rms_true": float(np.sqrt(np.mean(a_true[start:] ** 2))),
        "rms_err": float(np.sqrt(np.mean((a_hat[start:] - a_true[start:]) ** 2))),
        "lag_ms": lag * H * 1e3,
        "rms_after_lag": float(np.sqrt(costs[lag])),
    }


def _soed_cell(r: dict[str, Any]) -> str:
    if r["diverged"]:
        return f"div. {r['diverged_at']:.3f} s"
    return f"{sum(r['rms_after_1s']):.4f} / {r['peak_torque'][0]:.0f}"


def section_soed(jobs: int) -> None:
    emit("## 2. SOED inside the TDE\n")
    # (a) the mechanism on a 1-DOF plant
    emit("### 2a. TDE loop with a late acceleration estimate (1-DOF analysis, alpha = 0.77)\n")
    emit(
        "Spectral radius of the torque recursion when the acceleration paired with tau(k-1) is "
        "d samples old (> 1 = unstable): plain TDE z^(d+1) - z^d + b, extrapolating TDE "
        "z^(d+2) - 2z^(d+1) + z^d + 2bz - b, b = alpha/m. m: lambda_min(M) = 1.083, M33 = 1.162, "
        "M11(0) = 3.928, M22(0) = 6.773 kg m^2; without motor inertia lambda_min = 0.14.\n"
    )
    delays = (0, 1, 2, 5)
    rows = []
    for m_name, m in (
        ("lambda_min", MASS_MATRIX_EIGENVALUE_BOUNDS[0]),
        ("M33", 1.1624),
        ("M11", 3.928),
        ("M22", 6.7734),
        ("no motor: lambda_min", 0.14),
    ):
        beta = 0.77 / m
        row = [m_name, f"{beta:.3f}"]
        for second in (False, True):
            row += [f"{tde_radius(beta, d, second):.3f}" for d in delays]
        rows.append(row)
    lam = MASS_MATRIX_EIGENVALUE_BOUNDS[0]
    row = ["largest stable alpha at lambda_min", "-"]
    for second in (False, True):
        row += [f"{stable_beta(d, second) * lam:.3f}" for d in delays]
    rows.append(row)
    emit(
        table(["m", "alpha/m"] + [f"{k} d={d}" for k in ("plain", "extrap.") for d in delays], rows)
    )
    emit()
    # (b) start-up demand vs slew limit, and open-loop accuracy
    r = simulate("fotsmc_pid", friction="none", duration=0.2, h=H)
    a = np.diff(r.qd, axis=0) / H
    emit("### 2b. What the estimator must follow, and how it does in open loop\n")
    emit(
        f"Literal FOTSMC-PID (backdiff), first 0.2 s: max |q''| = {vec(np.abs(a).max(0))} "
        f"rad/s^2, max |q'''| = {vec((np.abs(np.diff(a, axis=0)) / H).max(0))} rad/s^3 "
        "(joints 1-3). The acceleration state of the SOED moves by at most h d_last per step "
        f"(d3 for position input, d2 for velocity input): with d3 = 5 it needs "
        f"{np.abs(a).max() / 5:.0f} s to reach the start-up acceleration. Levant's gains for "
        "a bound L on |q'''|: position d = (2 L^(1/3), 1.5 L^(1/2), 1.1 L), velocity "
        "d = (1.5 L^(1/2), 1.1 L).\n"
    )
    ref_rms = open_loop_soed((20.0, 5.0, 5.0), "position", "reference")["rms_true"]
    emit(
        "Open loop, exact samples: (i) joint-1 reference (|q'''| <= 0.13 rad/s^3, rms q'' = "
        f"{ref_rms:.3f} rad/s^2), t >= 2 s of 20 s; (ii) start-up-like q'' = 300 sin(2 pi 20 t) "
        "(rms 212 rad/s^2), t >= 0.5 s of 1 s. 'lag' = shift (0-50 ms) that best aligns the "
        "estimate with the true value, 'resid' = rms error left after that shift. backdiff: "
        "error 0 and lag 0 on both by construction.\n"
    )
    rows = []
    for signal in ("position", "velocity"):
        for name, gains in soed_gain_sets(signal):
            d_last = gains[2] if signal == "position" else gains[1]
            ref = open_loop_soed(gains, signal, "reference")
            st = open_loop_soed(gains, signal, "startup")
            rows.append([
                signal, name, vec(gains if signal == "position" else gains[:2]), g(d_last),
                g(300.0 / d_last), g(ref["rms_err"]), g(st["rms_err"]), g(st["lag_ms"]),
                g(st["rms_after_lag"]),
            ])  # fmt: skip
    emit(
        table(
            [
                "input",
                "gains",
                "d",
                "slew limit (rad/s^3)",
                "s to slew 300 rad/s^2",
                "(i) rms err",
                "(ii) rms err",
                "(ii) lag (ms)",
                "(ii) resid",
            ],
            rows,
        )
    )
    emit()
    # (c) closed loop, the grid of the brief
    emit("### 2c. Closed loop: literal FOTSMC-PID with SOED in the TDE (5 s runs)\n")
    emit(
        "Cell: sum over joints of RMS for t >= 1 s (rad) / peak |tau1| (N m), or the time of "
        "divergence (|e| > pi). The backdiff rows are the reference; 'delayed' = backdiff "
        "handed to the TDE d samples late (prototype hook).\n"
    )
    cases = []
    for signal in ("position", "velocity"):
        for name, gains in soed_gain_sets(signal):
            for st in (True, False):
                for fr in FRICTIONS:
                    cases.append(case(
                        f"{signal}/{name}", {"second_tde": st}, friction=fr, duration=5.0,
                        hook=("soed", *gains, signal), tag=(signal, name, st, fr),
                    ))  # fmt: skip
    for st in (True, False):
        for fr in FRICTIONS:
            cases.append(
                case(
                    "backdiff",
                    {"second_tde": st},
                    friction=fr,
                    duration=5.0,
                    tag=("-", "backdiff", st, fr),
                )
            )
            for d in (1, 2):
                cases.append(case(
                    f"backdiff +{d}", {"second_tde": st}, friction=fr, duration=5.0,
                    hook=("delay", d), tag=("-", f"backdiff delayed {d}", st, fr),
                ))  # fmt: skip
    by = {r["case"].tag: r for r in run_all(cases, jobs)}
    rows = []
    for sig, name in dict.fromkeys((c.tag[0], c.tag[1]) for c in cases):
        rows.append(
            [sig, name]
            + [_soed_cell(by[(sig, name, st, fr)]) for st in (True, False) for fr in FRICTIONS]
        )
    emit(
        table(
            [
                "input",
                "estimator",
                "2nd TDE on, none",
                "2nd TDE on, Stribeck",
                "2nd TDE off, none",
                "2nd TDE off, Stribeck",
            ],
            rows,
        )
    )
    emit()
    # (d) what it takes: plain TDE, smaller alpha, gentle start
    emit("### 2d. What it takes: plain TDE, smaller alpha (NOT Table 1), gentle start (5 s)\n")
    emit(
        "second_tde off; 'gentle' = integral_init surface + phi = 30 (section 5), which keeps "
        "the start-up command small. No friction. Cell as in 2c.\n"
    )
    ests = [
        ("position", 1e4),
        ("position", 1e5),
        ("velocity", 500.0),
        ("velocity", 2000.0),
        ("velocity", 1e4),
        ("velocity", 1e5),
    ]
    alphas = (0.77, 0.5, 0.3)
    starts = (("literal", {}), ("gentle", {"integral_init": "surface", "phi": 30.0}))
    cases = []
    for signal, lip in ests:
        for alpha in alphas:
            for sname, sov in starts:
                cases.append(case(
                    f"{signal} L={lip:g}", {"second_tde": False, "alpha": [alpha] * 3, **sov},
                    duration=5.0, hook=("soed", *levant_gains(lip, signal), signal),
                    tag=(signal, lip, alpha, sname),
                ))  # fmt: skip
    for alpha in alphas:
        for sname, sov in starts:
            cases.append(
                case(
                    "backdiff",
                    {"second_tde": False, "alpha": [alpha] * 3, **sov},
                    duration=5.0,
                    tag=("-", 0.0, alpha, sname),
                )
            )
    res = run_all(cases, jobs)
    by = {r["case"].tag: r for r in res}
    rows = []
    for signal, lip in [*ests, ("-", 0.0)]:
        name = "backdiff" if signal == "-" else f"Levant L={lip:g}"
        rows.append(
            [signal, name]
            + [
                _soed_cell(by[(signal, lip, alpha, sname)])
                for alpha in alphas
                for sname, _ in starts
            ]
        )
    emit(
        table(
            ["input", "estimator"] + [f"alpha {a:g}, {s}" for a in alphas for s, _ in starts], rows
        )
    )
    emit()
    soed_ok = [r for r in res if not r["diverged"] and r["case"].hook]
    if soed_ok:
        best = min(soed_ok, key=lambda r: sum(r["rms_after_1s"]))["case"]
        emit(f"### 2e. Best SOED setting of 2d at 20 s: {best.label}, {dict(best.overrides)}\n")
        long = [replace(best, duration=20.0, friction=fr) for fr in FRICTIONS]
        long += [case("backdiff", dict(best.overrides), friction=fr) for fr in FRICTIONS]
        long += [case("backdiff, literal Table 1", friction=fr) for fr in FRICTIONS]
        rows = []
        for r in run_all(long, jobs):
            rows.append(
                [
                    r["case"].label,
                    r["case"].friction,
                    vec(r["rms"]),
                    vec(r["rms_after_1s"]),
                    vec(r["rms_second_half"]),
                    vec(r["peak_torque"], 4),
                    status(r),
                ]
            )
        emit(
            table(
                [
                    "estimator",
                    "friction",
                    "RMS whole",
                    "RMS t >= 1 s",
                    "RMS 2nd half",
                    "peak |tau_cmd| (N m)",
                    "status",
                ],
                rows,
            )
        )
        emit()


# ---------------------------------------------------------------------------------------------
# Section 3: FOTSMC collapse under friction


def collapse_variants() -> list[tuple[str, dict[str, Any]]]:
    """(name, Case keyword arguments) of the FOTSMC variants tried for Table 3."""
    lim = {"effort_limits": PUMA_LIMITS}
    soed_l = ("soed", *levant_gains(1e4, "velocity"), "velocity")
    return [
        ("literal (Table 1, DESIGN 3.4)", {}),
        ("second_tde off (plain TDE)", {"overrides": {"second_tde": False}}),
        ("accel soed (20, 5, 5)", {"overrides": {"accel_source": "soed"}}),
        (
            "accel soed (20, 5, 5), 2nd TDE off",
            {"overrides": {"accel_source": "soed", "second_tde": False}},
        ),
        (
            "accel SOED velocity L=1e4, 2nd TDE off",
            {"overrides": {"second_tde": False}, "hook": soed_l},
        ),
        ("no motor inertia", {"motor_inertia": False}),
        (
            "no motor inertia, 2nd TDE off",
            {"motor_inertia": False, "overrides": {"second_tde": False}},
        ),
        ("no motor inertia, drive limits", {"motor_inertia": False, **lim}),
        (
            "no motor inertia, drive limits, 2nd TDE off",
            {"motor_inertia": False, **lim, "overrides": {"second_tde": False}},
        ),
        (
            "cross-check: FOTSMC-PID, no motor inertia, drive limits",
            {"controller": "fotsmc_pid", "motor_inertia": False, **lim},
        ),
        (
            "no motor inertia, alpha = 0.1 (stable; not Table 1)",
            {"motor_inertia": False, "overrides": {"alpha": [0.1] * 3}},
        ),
        ("caputo", {"overrides": {"fractional": "caputo"}}),
        ("drive limits, TDE fed applied torque", {**lim}),
        ("drive limits, TDE fed commanded torque", {**lim, "feed_applied_torque": False}),
        (
            "drive limits, commanded, 2nd TDE off",
            {**lim, "feed_applied_torque": False, "overrides": {"second_tde": False}},
        ),
        ("friction-blind TDE (oracle)", {"hook": ("friction_blind",)}),
        (
            "friction-blind TDE, 2nd TDE off",
            {"hook": ("friction_blind",), "overrides": {"second_tde": False}},
        ),
        ("K1 = 10", {"overrides": {"K1": [10.0] * 3}}),
        ("K1 = 1000", {"overrides": {"K1": [1000.0] * 3}}),
        ("phi = 0.01", {"overrides": {"phi": 0.01}}),
        ("phi = 10", {"overrides": {"phi": 10.0}}),
    ]


def stribeck_pattern(r: dict[str, Any], key: str) -> bool:
    """Table 3 pattern under Stribeck: e1, e3 >= 0.05 rad and e2 <= 0.01 rad, not diverged."""
    e = r[key]
    return not r["diverged"] and e[0] >= 0.05 and e[2] >= 0.05 and e[1] <= 0.01


def section_collapse(jobs: int) -> None:
    emit("## 3. FOTSMC under Stribeck friction: which variant collapses? (20 s runs)\n")
    emit(
        "Paper Table 3 FOTSMC: [0.137, 0.0043, 0.598] rad under Stribeck vs Table 2 "
        "[0.0029, 0.0032, 0.0035] without. 'pattern' (Stribeck row) = e1, e3 >= 0.05 and "
        "e2 <= 0.01 rad in the whole run or for t >= 2 s; 'clean w/o friction' = no divergence "
        "and all e <= 0.01 rad for t >= 2 s without friction (Table 2 is fine). '% sat' = share "
        "of steps with some |tau_cmd| beyond the PUMA drive limits.\n"
    )
    variants = collapse_variants()
    cases = [
        case(name, kw.get("overrides"), friction=fr,
             **{"controller": "fotsmc", **{k: v for k, v in kw.items() if k != "overrides"}})
        for name, kw in variants for fr in FRICTIONS
    ]  # fmt: skip
    res = run_all(cases, jobs)
    rows = []
    for i, (name, _) in enumerate(variants):
        none, strib = res[2 * i], res[2 * i + 1]
        pattern = stribeck_pattern(strib, "rms") or stribeck_pattern(strib, "rms_after_2s")
        clean = not none["diverged"] and max(none["rms_after_2s"]) <= 0.01
        for r in (none, strib):
            rows.append([
                name if r is none else "", r["case"].friction, vec(r["rms"]),
                vec(r["rms_after_2s"]) if not r["diverged"] else "-",
                vec(r["peak_torque"], 3), f"{100 * r['sat_frac']:.1f}", status(r),
                ("**yes**" if pattern else "no") if r is strib else "",
                ("yes" if clean else "no") if r is strib else "",
            ])  # fmt: skip
    emit(
        table(
            [
                "variant",
                "friction",
                "RMS whole [e1, e2, e3]",
                "RMS t >= 2 s",
                "peak |tau_cmd| (N m)",
                "% sat",
                "status",
                "pattern",
                "clean w/o friction",
            ],
            rows,
        )
    )
    emit()
    warned = sorted({w for r in res for w in r["warnings"]})
    if warned:
        emit("Warnings raised by simulate: " + "; ".join(warned) + "\n")
    emit("RMS of a diverged run covers the samples up to the divergence.\n")


# ---------------------------------------------------------------------------------------------
# Section 4: FOTSMC start-up spikes and joint-1 ringing


def section_spikes(jobs: int) -> None:
    emit("## 4. FOTSMC start-up spikes and joint-1 ringing (5 s runs)\n")
    m11 = 3.928
    c = 1.0 - 0.77 / m11
    z = np.roots([1.0, -2.0 * c, c])
    emit(
        f"Extrapolating-TDE root on joint 1 alone (z^2 - 2cz + c, c = 1 - alpha/M11 = {c:.3f}): "
        f"|z| = {abs(z[0]):.3f}, {abs(np.angle(z[0])) / (2 * math.pi * H):.0f} Hz, time constant "
        f"{-H / math.log(abs(z[0])) * 1e3:.1f} ms. Ringing end = end of the first cluster (gaps "
        f"< 50 ms) of |tau_k - 2 tau_k-1 + tau_k-2| > {RING_TOL:g} N m, so later friction "
        "reversals are not counted; f_ring = dominant frequency of Delta tau1 over 0-0.5 s.\n"
    )
    lim = {"effort_limits": PUMA_LIMITS}
    variants: list[tuple[str, dict[str, Any]]] = [
        ("literal", {}),
        ("second_tde off", {"overrides": {"second_tde": False}}),
        ("caputo", {"overrides": {"fractional": "caputo"}}),
        ("caputo, second_tde off", {"overrides": {"fractional": "caputo", "second_tde": False}}),
        ("drive limits, applied-torque TDE", {**lim}),
        ("drive limits, commanded-torque TDE", {**lim, "feed_applied_torque": False}),
        ("drive limits, applied, second_tde off", {**lim, "overrides": {"second_tde": False}}),
        ("phi = 10", {"overrides": {"phi": 10.0}}),
        ("phi = 10, second_tde off", {"overrides": {"phi": 10.0, "second_tde": False}}),
        (
            "phi = 10, second_tde off, drive limits",
            {**lim, "overrides": {"phi": 10.0, "second_tde": False}},
        ),
    ]
    cases = [
        case(name, kw.get("overrides"), controller="fotsmc", friction=fr, duration=5.0,
             **{k: v for k, v in kw.items() if k != "overrides"})
        for name, kw in variants for fr in FRICTIONS
    ]  # fmt: skip
    rows = []
    for r in run_all(cases, jobs):
        rows.append([
            r["case"].label, r["case"].friction, vec(r["peak_torque"], 3),
            vec(r["peak_applied"], 3), g(r["over_1kNm_s"]), vec(r["ring_end"]),
            g(r["ring_hz"]), f"{100 * r['sat_frac']:.1f}", vec(r["rms"]),
            vec(r["rms_after_1s"]), status(r),
        ])  # fmt: skip
    emit(
        table(
            [
                "variant",
                "friction",
                "peak |tau_cmd|",
                "peak |tau_applied|",
                "last |tau1| > 1 kN m (s)",
                "ringing ends [j1, j2, j3] (s)",
                "f_ring (Hz)",
                "% steps beyond PUMA limits",
                "RMS 0-5 s",
                "RMS t >= 1 s",
                "status",
            ],
            rows,
        )
    )
    emit()


# ---------------------------------------------------------------------------------------------
# Section 5: recommended FOTSMC-PID configuration

START_CHOICES = (("zero", "rl"), ("zero", "caputo"), ("surface", "rl"))
PHIS_CLIPPED = (0.3, 1.0, 3.0, 10.0)
PHIS_STRICT = (1.0, 3.0, 10.0, 15.0, 20.0, 30.0)


def _sweep(
    jobs: int,
    phis: Sequence[float],
    limits: tuple[float, ...] | None,
    feasible: Callable[[dict[str, Any]], bool],
) -> list[tuple[bool, float, tuple]]:
    """Sweep the open choices of FOTSMC-PID (10 s runs); print the table; return scores."""
    combos = [
        (ii, fd, st, phi) for ii, fd in START_CHOICES for st in (True, False) for phi in phis
    ]  # fmt: skip
    cases = [
        case("sweep", {"integral_init": ii, "fractional": fd, "second_tde": st, "phi": phi},
             friction=fr, duration=10.0, effort_limits=limits, tag=(ii, fd, st, phi, fr))
        for ii, fd, st, phi in combos for fr in FRICTIONS
    ]  # fmt: skip
    by = {r["case"].tag: r for r in run_all(cases, jobs)}
    rows, scored = [], []
    for combo in combos:
        rr = [by[(*combo, fr)] for fr in FRICTIONS]
        ok = all(feasible(r) for r in rr)
        j = max(sum(r["rms_after_1s"]) for r in rr)
        scored.append((ok, j, combo))
        rows.append([
            *combo[:3], g(combo[3]), f"{j:.4f}", g(sum(rr[0]["rms_after_1s"])),
            g(sum(rr[1]["rms_after_1s"])), vec(np.max([r["peak_torque"] for r in rr], axis=0), 3),
            g(max(r["last_sat"] for r in rr)), "yes" if ok else "no",
        ])  # fmt: skip
    emit(
        table(
            [
                "integral_init",
                "fractional",
                "second_tde",
                "phi",
                "J",
                "J none",
                "J Stribeck",
                "peak |tau_cmd| (N m)",
                "last step beyond limits (s)",
                "feasible",
            ],
            rows,
        )
    )
    emit()
    return scored


def _best(scored: list[tuple[bool, float, tuple]]) -> tuple | None:
    feasible = [s for s in scored if s[0]]
    if not feasible:
        emit("No feasible configuration in this sweep.\n")
        return None
    best = min(feasible, key=lambda s: s[1])
    emit(
        f"Best feasible: (integral_init, fractional, second_tde, phi) = {best[2]}, "
        f"J = {best[1]:.4f} (10 s run).\n"
    )
    return best[2]


def section_recommend(jobs: int) -> None:
    emit("## 5. Recommended FOTSMC-PID configuration\n")
    emit(
        "Metric: J = max over {no friction, Stribeck} of sum_j RMS(e_j, t >= 1 s) (rad). "
        "Gains of Table 1 fixed, accel_source backdiff (section 2), feed_applied_torque True "
        "(section 4: a commanded-torque TDE winds up under saturation). Sweeps: 10 s runs "
        "(J over 1-10 s). Two torque constraints, both with no divergence in either case:\n"
    )
    emit(
        f"- **5a (adopted)**: the plant enforces the PUMA 560 drive limits {list(PUMA_LIMITS)} "
        "N m and the TDE is fed the applied torque, as on the real robot; feasible = the "
        "command leaves the limits only during start-up (no step beyond them at t >= 1 s, the "
        "window the metric scores).\n"
        "- **5b (strict)**: no plant limits; feasible = peak |tau_cmd| within the drive limits "
        "on every joint (the command never needs clipping).\n"
    )
    emit("### 5a. Drive limits in the plant, saturation confined to t < 1 s\n")
    scored = _sweep(
        jobs, PHIS_CLIPPED, PUMA_LIMITS, lambda r: not r["diverged"] and r["last_sat"] < 1.0
    )
    rec_a = _best(scored)
    emit("### 5b. Strict: commanded torque within the drive limits, no clipping\n")
    scored = _sweep(
        jobs,
        PHIS_STRICT,
        None,
        lambda r: (
            not r["diverged"]
            and all(p <= lim for p, lim in zip(r["peak_torque"], PUMA_LIMITS, strict=True))
        ),
    )
    rec_b = _best(scored)
    emit("### 5c. Literal vs recommended, 20 s runs\n")
    configs: list[tuple[str, dict[str, Any], tuple[float, ...] | None]] = [
        ("literal", {}, None),
        ("literal + drive limits", {}, PUMA_LIMITS),
    ]
    for name, rec in (("recommended (5a)", rec_a), ("strict (5b)", rec_b)):
        if rec is None:
            continue
        ov = {
            "accel_source": "backdiff",
            "integral_init": rec[0],
            "fractional": rec[1],
            "second_tde": rec[2],
            "phi": rec[3],
        }
        emit(f"{name} overrides: `{ov}`\n")
        configs.append((f"{name} + drive limits", ov, PUMA_LIMITS))
        if name.startswith("recommended"):
            configs.append((f"{name}, no limits (command unclipped)", ov, None))
    long = [
        case(name, ov, friction=fr, effort_limits=lim)
        for name, ov, lim in configs
        for fr in FRICTIONS
    ]
    rows = []
    for r in run_all(long, jobs):
        rows.append(
            [
                r["case"].label,
                r["case"].friction,
                vec(r["rms"]),
                vec(r["rms_after_1s"]),
                vec(r["rms_after_2s"]),
                vec(r["rms_second_half"]),
                g(sum(r["rms_after_1s"])),
                vec(r["peak_torque"], 4),
                vec(r["peak_applied"], 4),
                g(r["last_sat"]),
                vec(r["dtau_rms"], 2),
                status(r),
            ]
        )
    emit(
        table(
            [
                "configuration",
                "friction",
                "RMS whole",
                "RMS t >= 1 s",
                "RMS t >= 2 s",
                "RMS 2nd half",
                "sum t >= 1 s",
                "peak |tau_cmd|",
                "peak |tau_applied|",
                "last step beyond limits (s)",
                "rms step of tau_cmd, t >= 2 s (N m)",
                "status",
            ],
            rows,
        )
    )
    emit()


# ---------------------------------------------------------------------------------------------

SECTIONS: dict[str, Callable[[int], None]] = {
    "windows": section_windows,
    "soed": section_soed,
    "collapse": section_collapse,
    "spikes": section_spikes,
    "recommend": section_recommend,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("section", choices=[*SECTIONS, "all"])
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--max-duration", type=float, help="cap on every closed-loop run (s)")
    args = parser.parse_args(argv)
    global MAX_DURATION
    MAX_DURATION = args.max_duration
    names = list(SECTIONS) if args.section == "all" else [args.section]
    for name in names:
        t0 = time.perf_counter()
        SECTIONS[name](args.jobs)
        emit(
            f"_Section `{name}`: {time.perf_counter() - t0:.0f} s wall time, --jobs {args.jobs}._\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
