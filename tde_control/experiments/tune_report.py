"""The results of ``tde tune`` in its directory (issue 15, item 3).

- ``tuned.yaml``: a ROS 2 parameter file of the ``controller`` node with the best trial's law
  parameters (the whole set: the configuration, ``set``, the tuned values), loadable as it is
  (``controller --ros-args --params-file DIR/tuned.yaml``, ``tde sim``/``tde demo
  --params-file``);
- ``best.json``: the best trial's optimiser variables and law parameters, cost, objective,
  violations, every metric per scenario (and per report scenario), the same for the starting
  point, and the budget used;
- ``trials.csv``: every trial told (number, generation, variables, cost, objective, violation);
- ``report.md`` with ``figures/``: the convergence (best objective against trials), the best
  trial's tracking error and torque per scenario against the starting point's, and a table of
  both per scenario.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tde_control.analysis.figures import plot_comparison
from tde_control.control.laws import law_class
from tde_control.control.parameters import load_law_params, params_file_text
from tde_control.experiments.batch import SimResult, simulate_batch
from tde_control.experiments.robot_config import plant_parameters, read_robot_config
from tde_control.experiments.sim import json_safe
from tde_control.experiments.sweep import batch_rows, loop_arguments
from tde_control.experiments.tune_objective import PENALTY_BASE, Evaluation
from tde_control.experiments.tune_spec import Scenario, TuneSpec

__all__ = ["PointRun", "format_value", "simulate_points", "write_outputs"]

_STYLES = {"start": ("C7", "--"), "tuned": ("C3", "-")}
_TABLE = (
    ("rms_sum", "RMS sum (rad)", ".5f"),
    ("rms_after_2s_sum", "t >= 2 s (rad)", ".3e"),
    ("rms_second_half_sum", "2nd half (rad)", ".3e"),
    ("peak_torque_max", "peak |tau| (N m)", ".1f"),
    ("late_limit_ratio", "late |tau|/limit", ".3f"),
    ("chattering_index_max", "chattering (N m)", ".3g"),
)


def _law_params(spec: TuneSpec, point: Mapping[str, float]) -> dict[str, Any]:
    cls = law_class(spec.controller)
    return load_law_params(
        spec.controller, cls.SPECS, spec.law_params(point), n_joints=spec.n_joints
    )


@dataclass(frozen=True)
class PointRun:
    """One point of the search space in one scenario, with its traces: the sweep row (sums
    over the joints), the per-joint running metrics and the recorded run."""

    row: dict[str, Any]
    metrics: dict[str, Any]
    trace: SimResult


def simulate_points(
    spec: TuneSpec,
    points: Mapping[str, Mapping[str, float]],
    scenarios: Sequence[Scenario],
    decimate: int = 10,
) -> dict[str, dict[str, PointRun]]:
    """Every named point in every scenario as one batch of the batched engine, traces kept
    (every ``decimate``-th sample): ``{point: {scenario: PointRun}}``."""
    pairs = [(name, sc) for name in points for sc in scenarios]
    runs = [sc.sweep_run(k, spec.law_params(points[name])) for k, (name, sc) in enumerate(pairs)]
    result = simulate_batch([r.loop_run() for r in runs], spec.controller, spec.duration,
                            record=range(len(runs)), decimate=decimate,
                            **loop_arguments(spec.loop))  # fmt: skip
    rows = batch_rows(result, runs)
    out: dict[str, dict[str, PointRun]] = {name: {} for name in points}
    for k, (name, sc) in enumerate(pairs):
        metrics = {key: value[k] for key, value in result.metrics.items()}
        out[name][sc.name] = PointRun(rows[k], metrics, result.traces[k])
    return out


def _convergence(trials: Sequence[Any], population: int, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    number = np.array([t.number for t in trials])
    value = np.array([t.value for t in trials])
    order = np.argsort(number)
    number, value = number[order], value[order]
    best = np.minimum.accumulate(value)
    fig, ax = plt.subplots(figsize=(7, 4))
    feasible = value < PENALTY_BASE
    ax.plot(number[feasible], value[feasible], ".", ms=2, color="C7", alpha=0.5,
            label="feasible trials")  # fmt: skip
    ax.plot(number, best, color="C3", lw=1.5, label="best so far")
    for g in range(population, int(number.max()) + 1, population * 10):
        ax.axvline(g, color="k", lw=0.3, alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (rad)")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Convergence: best objective against trials")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _trials_csv(
    spec: TuneSpec,
    trials: Sequence[Any],
    generations: Mapping[int, int],
    evals: Mapping[int, Evaluation],
    path: Path,
) -> None:
    columns = ["number", "generation", *spec.trial_names, "cost", "value", "violation"]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for t in sorted(trials, key=lambda t: t.number):
            ev = evals[t.number]
            writer.writerow([
                t.number, generations[t.number], *(repr(t.params[n]) for n in
                spec.trial_names), repr(ev.cost), repr(t.value), repr(ev.violation),
            ])  # fmt: skip


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def tuned_file_sections(spec: TuneSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """The plant section of ``tuned.yaml`` (the robot file's plant, under the settings of the
    first scenario) and the controller parameters beside the law: every key of the robot
    file's controller section (joints, limits, reference, the other laws' gains), so that
    ``--params-file tuned.yaml`` runs what was tuned where the robot file runs."""
    plant: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    robot_file = spec.source.get("robot")
    if robot_file is not None:
        robot = read_robot_config(robot_file)
        plant.update(robot.plant)
        controller.update(robot.controller)
        controller.pop(spec.controller, None)  # (the tuned law's section: written in place)
    first = spec.scenarios[0]
    plant.update(plant_parameters(first.settings, first.noise_seed))
    return plant, controller


def write_outputs(
    spec: TuneSpec,
    out: Path,
    trials: Sequence[Any],
    generations: Mapping[int, int],
    evals: Mapping[int, Evaluation],
    best_number: int,
    start_number: int,
    elapsed: float,
) -> list[Path]:
    """Write the files of the module docstring for the completed ``trials`` (Optuna's frozen
    trials), their generations and evaluations by trial number; returns the files written."""
    by_number = {t.number: t for t in trials}
    best_trial, best_ev, start_ev = by_number[best_number], evals[best_number], evals[start_number]
    start = dict(by_number[start_number].params)
    scenarios = [*spec.scenarios, *spec.report_scenarios]
    runs = simulate_points(spec, {"start": start, "tuned": dict(best_trial.params)}, scenarios)
    rows = {name: {sc: r.row for sc, r in per.items()} for name, per in runs.items()}
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    files = [_convergence(trials, spec.population, figures / "convergence.png")]
    for sc in scenarios:
        pair = {name: runs[name][sc.name].trace for name in runs}
        t = {name: r.t for name, r in pair.items()}
        for kind, field in (("error", "error"), ("torque", "tau_cmd")):
            series = {name: getattr(r, field) for name, r in pair.items()}
            files.append(plot_comparison(
                kind, t, series, figures / f"{kind}_{sc.name}.png",
                f"{spec.controller}, scenario {sc.name}: tuned (trial {best_number}) and start",
                styles=_STYLES,
            ))  # fmt: skip
    tuned = _law_params(spec, best_trial.params)
    feasible = best_ev.feasible
    header = [
        f"{spec.controller} tuned by `tde tune` (trial {best_number} of {len(trials)}, "
        f"{spec.sampler}, seed {spec.seed}): cost {best_ev.cost:.6g} rad "
        f"({spec.cost} {spec.metric} over {', '.join(s.name for s in spec.scenarios)})"
        + ("" if feasible else f"; INFEASIBLE, violation {best_ev.violation:.4g}"),
        f"Load with: controller --ros-args --params-file {out / 'tuned.yaml'}",
    ]
    plant, controller = tuned_file_sections(spec)
    header.append(
        "Its plant section is the first scenario's "
        f"({spec.scenarios[0].name}): tde sim/demo --params-file on this file reproduce it"
    )
    (out / "tuned.yaml").write_text(
        params_file_text(spec.controller, tuned, header, controller=controller, plant=plant)
    )
    best = {
        "controller": spec.controller,
        "trial": best_number,
        "feasible": feasible,
        "cost": best_ev.cost,
        "objective": best_trial.value,
        "violations": best_ev.violations,
        "tde_margin": spec.tde_margin(best_trial.params),
        "params": dict(best_trial.params),
        "law_params": tuned,
        "scenarios": rows["tuned"],
        "start": {
            "trial": start_number,
            "params": start,
            "law_params": _law_params(spec, start),
            "cost": start_ev.cost,
            "objective": start_ev.value,
            "violations": start_ev.violations,
            "tde_margin": spec.tde_margin(start),
            "scenarios": rows["start"],
        },
        "trials": len(trials),
        "constraints": constraint_summary([evals[t.number] for t in trials]),
        "elapsed_s": elapsed,
        "spec": spec.source,
    }
    (out / "best.json").write_text(json.dumps(json_safe(best), indent=1, allow_nan=False) + "\n")
    _trials_csv(spec, trials, generations, evals, out / "trials.csv")
    (out / "report.md").write_text(_report(spec, best, rows, scenarios, files, out))
    return [out / "tuned.yaml", out / "best.json", out / "trials.csv", out / "report.md", *files]


def _report(
    spec: TuneSpec,
    best: Mapping[str, Any],
    rows: Mapping[str, Mapping[str, Mapping[str, Any]]],
    scenarios: Sequence[Scenario],
    files: Sequence[Path],
    out: Path,
) -> str:
    tuned_names = [s.name for s in spec.scenarios]
    lines = [
        f"# Tuning of {spec.controller}",
        "",
        f"Generated by `tde tune`: {best['trials']} trials ({spec.sampler}, population "
        f"{spec.population}, seed {spec.seed}) in {best['elapsed_s'] / 60:.1f} min; cost: the "
        f"{spec.cost} {spec.metric} over the scenarios {', '.join(tuned_names)}; "
        f"{spec.duration:g} s runs. Best: trial {best['trial']}, cost "
        f"{_fmt(best['cost'], '.6g')} rad, "
        + ("feasible." if best["feasible"] else f"**infeasible** ({best['violations']}).")
        + f" Starting point: cost {_fmt(best['start']['cost'], '.6g')} rad."
        + _margins(best),
        "",
        "## Best against the starting point",
        "",
        "| scenario | point | " + " | ".join(h for _, h, _ in _TABLE) + " |",
        "|---|---|" + "---|" * len(_TABLE),
    ]
    for sc in scenarios:
        tag = sc.name if sc.name in tuned_names else f"{sc.name} (report only)"
        for point in ("start", "tuned"):
            r = rows[point][sc.name]
            cells = " | ".join(_fmt(r[k], f) for k, _, f in _TABLE)
            lines.append(f"| {tag} | {point} | {cells} |")
    lines += ["", "## Constraints", ""]
    summary = best["constraints"]
    if not best["feasible"] or not beats_start(best):
        lines += [
            "**Every trial is infeasible.** "
            if not best["feasible"]
            else "**No trial beat the starting point.** ",
            "",
        ]
    lines += [
        f"{summary['infeasible']} of {summary['trials']} trials violate a constraint "
        "(trials.csv has every violation).",
        "",
        "| constraint | trials violating it | largest violation | median violation |",
        "|---|---|---|---|",
    ]
    for name, c in summary["by_constraint"].items():
        lines.append(f"| {name} | {c['trials']} | {_fmt(c['max'], '.4g')} "
                     f"| {_fmt(c['median'], '.4g')} |")  # fmt: skip
    lines += ["", "## Parameters", "", "| parameter | start | tuned |", "|---|---|---|"]
    for p in spec.free:
        a, b = best["start"]["law_params"][p.name], best["law_params"][p.name]
        lines.append(f"| {p.name} | {format_value(a)} | {format_value(b)} |")
    lines += ["", "## Figures", ""]
    lines += [f"![{f.stem}]({f.relative_to(out).as_posix()})" for f in files]
    return "\n".join(lines) + "\n"


def _margins(best: Mapping[str, Any]) -> str:
    if best.get("tde_margin") is None:
        return ""
    return (f" Whole-arm TDE margin over the workspace sample: tuned {best['tde_margin']:.3g}, "
            f"start {best['start']['tde_margin']:.3g} (> 1 stable).")  # fmt: skip


def beats_start(best: Mapping[str, Any]) -> bool:
    """Whether the best trial of ``best.json``'s content is better than the starting point
    (by the objective the sampler was told: a feasible trial beats an infeasible start)."""
    start = best["start"]
    return best["trial"] != start["trial"] and best["objective"] < start["objective"]


def constraint_summary(evals: Sequence[Evaluation]) -> dict[str, Any]:
    """How many trials each constraint rejected and by how much (its violations > 0: the
    largest and the median), and how many trials were infeasible at all."""
    names = sorted({k for ev in evals for k in ev.violations})
    by_constraint = {}
    for name in names:
        values = [ev.violations.get(name, 0.0) for ev in evals]
        positive = [v for v in values if v > 0]
        by_constraint[name] = {
            "trials": len(positive),
            "max": max(positive) if positive else 0.0,
            "median": float(np.median(positive)) if positive else 0.0,
        }
    return {"trials": len(evals), "infeasible": sum(not ev.feasible for ev in evals),
            "by_constraint": by_constraint}  # fmt: skip


def format_value(value: Any) -> str:
    """A law parameter for a table: 4 significant digits, vectors as ``[a, b, c]``."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(f"{v:.4g}" for v in value) + "]"
    return f"{value:.4g}" if isinstance(value, float) else str(value)
