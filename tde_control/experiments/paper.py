"""The paper's experiment (section 6): Tables 2-3 and Figures 2-7, regenerated in process.

:func:`run_paper` runs the three laws with and without Stribeck friction on the simulated PUMA
560 (h = 1 ms, RK4, paper trajectory and initial state), plus the recommended configuration of
FOTSMC-PID and its tuned configuration (:data:`TUNED_FILE`, from ``tde tune``), and writes
``paper_reproduction.md`` (our tables beside the paper's, every RMS window stated),
``paper_reproduction.json`` (the same numbers) and PNG figures.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tde_control.analysis.figures import plot_comparison
from tde_control.control.parameters import config_path, read_controller_config
from tde_control.experiments.sim import SimResult, json_safe, simulate, tracking_metrics

__all__ = ["PAPER_TABLES", "RECOMMENDED", "TUNED_FILE", "WINDOWS", "run_paper", "tuned_file"]

# Paper Tables 2 (no friction) and 3 (Stribeck): RMS position error per joint (rad).
PAPER_TABLES: dict[str, dict[str, tuple[float, float, float]]] = {
    "none": {
        "fotsmc_pid": (0.0057, 0.0036, 0.0057),
        "fotsmc": (0.0029, 0.0032, 0.0035),
        "afontsmc": (0.0077, 0.0112, 0.0073),
    },
    "stribeck": {
        "fotsmc_pid": (0.0060, 0.0048, 0.0060),
        "fotsmc": (0.1369, 0.0043, 0.5980),
        "afontsmc": (0.0098, 0.0218, 0.0138),
    },
}
WINDOWS = {
    "rms": "whole run",
    "rms_after_1s": "t >= 1 s",
    "rms_after_2s": "t >= 2 s",
    "rms_second_half": "second half",
}
# The configuration of FOTSMC-PID we stand behind (docs/investigations.md section 5): Table 1
# gains unchanged; S(0) = 0 removes the reaching phase of the literal surface; the plain TDE
# (no extrapolation) removes the 74 Hz ringing and tolerates one sample of extra delay; a
# narrower tanh (phi = 0.3) sharpens friction rejection; the plant's drives saturate at the
# PUMA 560's joint torque limits and the TDE is fed the applied torque (no wind-up).
RECOMMENDED: dict[str, Any] = {
    "overrides": {
        "accel_source": "backdiff",
        "second_tde": False,
        "fractional": "rl",
        "integral_init": "surface",
        "phi": 0.3,
    },
    "effort_limits": (97.6, 186.4, 89.4),
    "feed_applied_torque": True,
}
TUNED_FILE = Path("tuned") / "fotsmc_pid.yaml"
"""The tuned configuration of FOTSMC-PID, beside ``controllers.yaml`` (``config/tuned/``): made
by ``tde tune config/tuning/fotsmc_pid.yaml`` (docs/tuning.md), run under the drive limits of
:data:`RECOMMENDED` with the applied torque fed back, as it was tuned."""


def tuned_file() -> Path:
    """Where :data:`TUNED_FILE` is (the checkout's ``config/``, or the installed share)."""
    return config_path().parent / TUNED_FILE


_TITLES = {
    "none": ("Case 1, without Stribeck friction", (2, 3, 4)),
    "stribeck": ("Case 2, under Stribeck friction", (5, 6, 7)),
}
_NAMES = {"fotsmc_pid": "FOTSMC-PID", "fotsmc": "FOTSMC", "afontsmc": "AFONTSMC*"}


def _row(label: str, values: list[float] | tuple[float, ...]) -> str:
    cells = " | ".join(f"{v:.4f}" for v in values)
    return f"| {label} | {cells} | {sum(values):.4f} |"


def _table(case: str, metrics: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "| controller / source | e1 RMS | e2 RMS | e3 RMS | sum |",
        "|---|---:|---:|---:|---:|",
    ]
    for law in PAPER_TABLES[case]:
        lines.append(_row(f"**{_NAMES[law]}**, paper", PAPER_TABLES[case][law]))
        m = metrics[law]
        for key, window in WINDOWS.items():
            lines.append(_row(f"{_NAMES[law]}, ours, {window}", m[key]))
    return lines


def _closest_window(metrics: dict[str, dict[str, dict[str, Any]]]) -> tuple[str, float]:
    """The RMS window whose FOTSMC-PID numbers are closest to the paper's (both tables)."""
    best = ("", float("inf"))
    for key in WINDOWS:
        dist = sum(
            abs(a - b)
            for case in PAPER_TABLES
            for a, b in zip(
                metrics[case]["fotsmc_pid"][key], PAPER_TABLES[case]["fotsmc_pid"], strict=True
            )
        )
        if dist < best[1]:
            best = (key, dist)
    return best


def _figures(case: str, runs: dict[str, SimResult], out: Path) -> list[Path]:
    title, numbers = _TITLES[case]
    t = {law: r.t for law, r in runs.items()}
    ref = runs["fotsmc_pid"]
    paths = []
    for number, kind, data in (
        (numbers[0], "tracking", {law: r.q for law, r in runs.items()}),
        (numbers[1], "error", {law: r.error for law, r in runs.items()}),
        (numbers[2], "torque", {law: r.tau_cmd for law, r in runs.items()}),
    ):
        path = out / "figures" / f"fig{number}_{kind}_{case}.png"
        paths.append(
            plot_comparison(
                kind, t, data, path, f"Figure {number} (ours): {kind}, {title}",
                reference=ref.ref_q if kind == "tracking" else None,
                t_ref=ref.t if kind == "tracking" else None,
            )
        )  # fmt: skip
    return paths


def run_paper(
    out: Path,
    duration: float = 20.0,
    progress: Callable[[str], None] = lambda _: None,
    fractional_memory: str = "full",
) -> dict[str, Any]:
    """Run the six paper cases and the recommended configuration; write report, JSON, figures.

    ``fractional_memory`` defaults to ``full``, the exact Grünwald-Letnikov reference (the
    bounded evaluation agrees to ~1e-10 of each signal's scale, docs/fractional_memory.md).
    """
    memory = {"fractional_memory": fractional_memory}
    started = time.perf_counter()
    metrics: dict[str, dict[str, dict[str, Any]]] = {}
    settings: dict[str, dict[str, Any]] = {}
    figures: list[Path] = []
    for case in PAPER_TABLES:
        runs = {}
        for law in PAPER_TABLES[case]:
            t0 = time.perf_counter()
            runs[law] = simulate(law, case, duration, overrides=memory)
            metrics.setdefault(case, {})[law] = tracking_metrics(runs[law])
            settings.setdefault(case, {})[law] = runs[law].settings
            progress(f"{law:>10s} friction={case:<8s} {runs[law].message} "
                     f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip
        figures += _figures(case, runs, out)
    recommended: dict[str, dict[str, Any]] = {}
    for case in PAPER_TABLES:
        run = simulate(
            "fotsmc_pid", case, duration,
            overrides={**RECOMMENDED["overrides"], **memory},
            effort_limits=RECOMMENDED["effort_limits"],
            feed_applied_torque=RECOMMENDED["feed_applied_torque"],
        )  # fmt: skip
        recommended[case] = tracking_metrics(run)
        progress(f"recommended fotsmc_pid friction={case:<8s} {run.message}")
    tuned_params = read_controller_config(tuned_file())["fotsmc_pid"]
    tuned: dict[str, dict[str, Any]] = {}
    for case in PAPER_TABLES:
        run = simulate(
            "fotsmc_pid", case, duration, overrides={**tuned_params, **memory},
            effort_limits=RECOMMENDED["effort_limits"], feed_applied_torque=True,
        )  # fmt: skip
        tuned[case] = tracking_metrics(run)
        progress(f"tuned fotsmc_pid friction={case:<8s} {run.message}")
    elapsed = time.perf_counter() - started
    data = {
        "duration": duration,
        "fractional_memory": fractional_memory,
        "h": 1e-3,
        "paper": PAPER_TABLES,
        "ours": metrics,
        "recommended": {"configuration": RECOMMENDED, "metrics": recommended},
        "tuned": {
            "file": TUNED_FILE.as_posix(),
            "parameters": tuned_params,
            "effort_limits": RECOMMENDED["effort_limits"],
            "metrics": tuned,
        },
        "settings": settings,
        "elapsed_s": elapsed,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "paper_reproduction.json").write_text(
        json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n"
    )
    (out / "paper_reproduction.md").write_text(_report(data, figures, out))
    progress(f"wrote {out / 'paper_reproduction.md'}, the JSON and {len(figures)} figures "
             f"in {elapsed:.0f} s")  # fmt: skip
    return data


def _report(data: dict[str, Any], figures: list[Path], out: Path) -> str:
    metrics = data["ours"]
    rec = data["recommended"]["metrics"]
    tuned = data["tuned"]["metrics"]
    window, _ = _closest_window(metrics)
    peak = {
        case: {law: max(m["peak_torque"]) for law, m in ms.items()} for case, ms in metrics.items()
    }
    lines = [
        "# Reproduction of the paper's Tables 2-3 and Figures 2-7",
        "",
        "Generated by `tde paper` (`tde_control/experiments/paper.py`); do not edit by hand. "
        "Numbers: "
        "`paper_reproduction.json` beside this file.",
        "",
        f"Setting: simulated 3-DOF PUMA 560 (AKB model with motor inertia), RK4 at h = 1 ms with "
        f"the torque held over each step, the paper's trajectory and initial state "
        f"q(0) = (0.1, 0.05, 0.1) rad, **{data['duration']:g} s per run** (the paper states "
        "neither run length nor RMS window, so every window is shown). Gains: Table 1, from "
        "`config/controllers.yaml`. Acceleration for the TDE: backward difference of q' "
        "(the paper's SOED destabilises the TDE loop: DESIGN.md 3.7, docs/investigations.md). "
        "AFONTSMC* is our **reconstruction** (the paper gives only its gains; docs/afontsmc.md). "
        f"Fractional operators: Grünwald-Letnikov with **{data['fractional_memory']}** memory.",
        "",
        "## Table 2: without friction (RMS position error, rad)",
        "",
        *_table("none", metrics["none"]),
        "",
        "## Table 3: under Stribeck friction (RMS position error, rad)",
        "",
        *_table("stribeck", metrics["stribeck"]),
        "",
        "## Peak commanded torque (N m, max over joints)",
        "",
        "| controller | no friction | Stribeck |",
        "|---|---:|---:|",
        *[
            f"| {_NAMES[law]} | {peak['none'][law]:.4g} | {peak['stribeck'][law]:.4g} |"
            for law in PAPER_TABLES["none"]
        ],
        "",
        "## What reproduces and what does not",
        "",
        f"- **FOTSMC-PID** reproduces the paper's numbers only when the RMS skips the reaching "
        f"transient: the window closest to the paper's rows is **{WINDOWS[window]}**. Over the "
        "whole run the error is several times the paper's, because on S = 0 the error obeys "
        "e' = -K sig(e, 1.9), an algebraic (not finite-time) decay (DESIGN.md 3.3, 3.7); the "
        "second half is far below the paper.",
        "- **Friction barely matters** for the TDE laws: the TDE absorbs the Stribeck torque "
        "(compare the two tables row by row). The paper's collapse of FOTSMC under friction "
        "(Table 3: 0.137 and 0.598 rad on joints 1 and 3) is **not reproduced** by the reading "
        "of DESIGN.md 3.4; docs/investigations.md lists the variants tried.",
        "- **Start-up torque spikes**: the RL fractional operators with e(0) != 0 command "
        "hundreds to 1e5 N m in the first milliseconds (table above; the torque figures clip "
        "the axis and state the peak). Real drives saturate; see the recommended configuration.",
        "- **AFONTSMC\\*** is a reconstruction; its rows compare our law, not ref. [31]'s.",
        "",
        "## Recommended and tuned configurations of FOTSMC-PID",
        "",
        "Table 1 gains unchanged; the open choices set as below (justification and the sweep "
        "behind it: docs/investigations.md, section 5). Metric, chosen before the sweep: sum "
        "over joints of the RMS error for t >= 1 s, worst case of the two friction cases, with "
        "no divergence; the plant enforces the PUMA 560 drive limits (the applied torque never "
        "exceeds them; the command may, during the start-up transient).",
        "",
        "```json",
        json.dumps(data["recommended"]["configuration"], indent=1),
        "```",
        "",
        "The **tuned** configuration is `config/tuned/fotsmc_pid.yaml`: every gain of FOTSMC-PID "
        "tuned by CMA-ES on the batched engine under Stribeck friction and the same drive limits "
        "(`tde tune config/tuning/fotsmc_pid.yaml --out DIR`; cost: whole-run RMS sum; "
        "constraints: no divergence, commanded torque within the limits for t >= 0.5 s, bounded "
        "chattering). How it was obtained, how to regenerate it, and every law tuned the same "
        "way: docs/tuning.md.",
        "",
        "| case | window | e1 RMS | e2 RMS | e3 RMS | sum | peak torque (N m) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for case, label in (("none", "no friction"), ("stribeck", "Stribeck")):
        sources = (("literal", metrics[case]["fotsmc_pid"]), ("recommended", rec[case]),
                   ("tuned", tuned[case]))  # fmt: skip
        for source, m in sources:
            for key in ("rms", "rms_after_1s", "rms_second_half"):
                vals = m[key]
                lines.append(
                    f"| {label}, {source} | {WINDOWS[key]} | "
                    + " | ".join(f"{v:.4f}" for v in vals)
                    + f" | {sum(vals):.4f} | {max(m['peak_torque']):.4g} |"
                )
    lines += ["", "## Figures", ""]
    for path in figures:
        rel = path.relative_to(out)
        lines.append(f"![{path.stem}]({rel.as_posix()})")
    lines += ["", f"Run time of `tde paper`: {data['elapsed_s']:.0f} s.", ""]
    return "\n".join(lines)
