"""``tde sweep``: the runs of a spec on a ``dask.distributed`` cluster, results in a directory.

The runs of a :class:`~tde_control.experiments.sweep_spec.SweepSpec` go out in batches of
``batch_size`` runs, one Dask task each, to a cluster: by default an embedded ``LocalCluster``
on 127.0.0.1 with one single-threaded worker process per core, or an existing one
(``scheduler="tcp://HOST:PORT"``, started with ``dask scheduler`` / ``dask worker``). Each
finished batch is written at once to ``DIR/batches/`` (atomically), so an interrupted sweep
keeps every finished batch and ``resume=True`` runs only the others; a worker that dies costs
only time (the scheduler gives its batches to another worker). The rows do not depend on the
batch size, the workers or the cluster: a run's settings come from ``(seed, index)`` alone and
each run is simulated on its own.

At the end ``DIR/results.csv`` has one row per run in index order: the varied names, then the
metrics (:data:`METRIC_COLUMNS`), accumulated on the fly by
:class:`~tde_control.experiments.running_metrics.RunningMetrics` (equal to the reference
definitions :func:`~tde_control.experiments.sim.tracking_metrics` and
:func:`~tde_control.analysis.metrics.compute_metrics` of the full traces, to rounding).
``DIR/summary.md`` gives the best and worst runs and quantiles per metric; ``DIR/figures/`` a
metric against each varied name and, for two varied names, a heat map. ``DIR/spec.yaml`` is the
spec, so that a resume can check it continues the same sweep.

Each Dask task is one batch of the batched engine
(:func:`~tde_control.experiments.batch.simulate_batch`): the batch's runs advance together, and
since a run's arithmetic does not depend on its batch-mates, the rows are the same bits
whatever the batch size.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tde_control.control.laws import law_class
from tde_control.control.parameters import STRUCTURAL_KINDS
from tde_control.errors import ConfigError, TdeControlError
from tde_control.experiments.batch import BatchResult, LoopRun, simulate_batch
from tde_control.experiments.cluster import (
    check_reachable,
    check_workers,
    completed,
    connect,
    disconnect,
)
from tde_control.experiments.robot_config import load_loop_model
from tde_control.experiments.sweep_spec import SweepRun, SweepSpec, load_sweep_spec
from tde_control.sigint import sigint_held

__all__ = [
    "DEFAULT_BATCH_SIZE",
    "METRIC_COLUMNS",
    "SUMMARY_COLUMNS",
    "SweepInterruptedError",
    "SweepResult",
    "batch_rows",
    "loop_arguments",
    "metric_columns",
    "run_batch",
    "run_sweep",
]

DEFAULT_BATCH_SIZE = 250
"""Runs per Dask task, one batched-engine call (docs/sweeps.md, Cost: where the per-run cost is
most of the way down, and a 1,000-run sweep still makes four tasks)."""

SUMMARY_COLUMNS = (
    "rms_sum", "rms_second_half_sum",
    "rms_after_1s_sum", "rms_after_2s_sum", "peak_torque_max", "peak_applied_max",
    "peak_torque_late_max", "late_limit_ratio", "saturated_fraction", "chattering_index_max",
    "settling_time_max", "diverged", "diverged_at",
)  # fmt: skip
"""The metric columns of ``results.csv`` after the per-joint RMS (sums and maxima over the
joints)."""


def metric_columns(n_joints: int = 3) -> tuple[str, ...]:
    """The metric columns of ``results.csv``: ``rms_joint1`` .. ``rms_joint<n>``, then
    :data:`SUMMARY_COLUMNS`."""
    return (*(f"rms_joint{k + 1}" for k in range(n_joints)), *SUMMARY_COLUMNS)


METRIC_COLUMNS = metric_columns(3)
"""The metric columns of a sweep of the 3-joint PUMA 560."""


class SweepInterruptedError(TdeControlError):
    """The sweep was interrupted (Ctrl-C); the finished batches are kept in the directory."""


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` wrote: the rows (index order) and the files."""

    rows: list[dict[str, Any]]
    out: Path
    files: tuple[Path, ...]
    batches_run: int
    batches_resumed: int


def loop_arguments(loop: Mapping[str, Any]) -> dict[str, Any]:
    """The shared arguments of :func:`~tde_control.experiments.batch.simulate_batch` for a
    spec's ``loop`` (the plant model loaded, the reference)."""
    if not loop:
        return {}
    out: dict[str, Any] = {"model": load_loop_model(loop)}
    if "trajectory" in loop:
        out["trajectory"] = loop["trajectory"]
        out["trajectory_params"] = dict(loop.get("trajectory_params") or {})
    return out


def _structure(run: LoopRun, controller: str) -> tuple[Any, ...]:
    """The structural (bool, choice) law parameters of a run: runs that differ in them go to
    separate engine batches."""
    specs = law_class(controller).SPECS
    return tuple(repr(run.overrides.get(s.name)) for s in specs if s.kind in STRUCTURAL_KINDS)


def run_batch(
    runs: Sequence[SweepRun],
    controller: str,
    duration: float,
    loop: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The rows of ``runs`` (the Dask task of one batch): one batched-engine call per group of
    runs with the same structural law parameters (usually one), metrics on the fly. ``loop``
    is the arm and reference the runs share (a spec's ``loop``; empty: the built-in PUMA 560,
    the paper's reference), loaded here, in the task."""
    loops = [run.loop_run() for run in runs]
    shared = loop_arguments(loop or {})
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, loop in enumerate(loops):
        groups.setdefault(_structure(loop, controller), []).append(i)
    rows: list[dict[str, Any]] = [{} for _ in runs]
    for members in groups.values():
        result = simulate_batch([loops[i] for i in members], controller, duration, **shared)
        for i, row in zip(members, batch_rows(result, [runs[i] for i in members]), strict=True):
            rows[i] = row
    return rows


def batch_rows(result: BatchResult, runs: Sequence[SweepRun]) -> list[dict[str, Any]]:
    """The rows (``run``, the varied names, :data:`METRIC_COLUMNS`) of a batched-engine result
    whose runs are ``runs``, in order."""
    m = result.metrics
    rows = []
    for j, run in enumerate(runs):
        limited = "effort_limits" in run.settings
        row: dict[str, Any] = {"run": run.index, **run.varied}
        row.update({f"rms_joint{k + 1}": float(m["rms"][j, k]) for k in range(m["rms"].shape[1])})
        row.update({
            "rms_sum": float(m["rms_sum"][j]),
            "rms_second_half_sum": float(m["rms_second_half"][j].sum()),
            "rms_after_1s_sum": float(m["rms_after_1s"][j].sum()),
            "rms_after_2s_sum": float(m["rms_after_2s"][j].sum()),
            "peak_torque_max": float(np.nanmax(m["peak_torque"][j])),
            "peak_applied_max": float(np.nanmax(m["peak_applied"][j])),
            "peak_torque_late_max": _nanmax(m["peak_torque_late"][j]),
            "late_limit_ratio": float(m["late_limit_ratio"][j]) if limited else math.nan,
            "saturated_fraction": float(m["saturated_fraction"][j]) if limited else math.nan,
            "chattering_index_max": _nanmax(m["chattering_index"][j]),
            "settling_time_max": float(np.max(m["settling_time"][j])),
            "diverged": bool(m["diverged"][j]),
            "diverged_at": float(m["diverged_at"][j]),
        })  # fmt: skip
        rows.append(row)
    return rows


def _nanmax(values: np.ndarray) -> float:
    """The largest finite value over the joints, NaN when there is none."""
    return float(np.nanmax(values)) if np.isfinite(values).any() else math.nan


def _columns(spec: SweepSpec) -> list[str]:
    return ["run", *spec.varied, *metric_columns(spec.n_joints)]


def _write_csv(path: Path, columns: Sequence[str], rows: Sequence[dict[str, Any]]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row[c]) for c in columns])
    os.replace(tmp, path)


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, list | tuple):
        return " ".join(_cell(v) for v in value)
    return str(value)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _prepare(spec: SweepSpec, out: Path, resume: bool) -> None:
    """Check ``out`` (new, empty, or the same sweep when resuming) and write ``spec.yaml``."""
    text = yaml.safe_dump(spec.source, sort_keys=True)
    saved = out / "spec.yaml"
    if resume:
        if not saved.is_file():
            raise ConfigError(f"--resume: {out} holds no sweep (no spec.yaml)")
        if yaml.safe_load(saved.read_text()) != yaml.safe_load(text):
            raise ConfigError(f"--resume: {saved} is another sweep's spec than this one")
        return
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"--out {out}: exists and is not empty (use --resume to continue it)")
    try:
        (out / "batches").mkdir(parents=True, exist_ok=True)
        saved.write_text(text)
    except OSError as err:
        raise ConfigError(f"--out {out}: cannot be written ({err.strerror or err})") from err


def run_sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
    resume: bool = False,
    progress: bool = True,
    on_batch: Callable[[int], None] | None = None,
) -> SweepResult:
    """Run every run of ``spec`` into ``out`` (module docstring); the rows and files.

    ``on_batch``, if given, is called with the number of batches finished so far after each
    batch is written (a hook for progress reporting, or a test that kills a worker mid-sweep).

    Raises
    ------
    ConfigError
        A bad spec, ``out`` not empty without ``resume`` (or holding another sweep with it),
        an unreachable scheduler, a bad batch size: before anything is written.
    SweepInterruptedError
        On KeyboardInterrupt; the finished batches are in ``out/batches``.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_sweep_spec(spec)
    out = Path(out)
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ConfigError(f"--batch-size {batch_size!r}: need an integer >= 1")
    check_workers(workers)
    if scheduler is not None:
        check_reachable(scheduler)
    _prepare(spec, out, resume)
    batches = [spec.runs[i : i + batch_size] for i in range(0, len(spec.runs), batch_size)]
    done_files = {p.name for p in (out / "batches").glob("batch_*.csv")}
    todo = [b for b in batches if _batch_name(b) not in done_files]
    columns = _columns(spec)
    if todo:
        _compute(spec, out, todo, columns, scheduler, workers, progress, on_batch)
    rows = _merge(out, batches, columns)
    _write_csv(out / "results.csv", columns, rows)
    (out / "summary.md").write_text(_summary(spec, rows))
    files = [out / "results.csv", out / "summary.md", *_figures(spec, rows, out / "figures")]
    return SweepResult(rows, out, tuple(files), len(todo), len(batches) - len(todo))


def _batch_name(batch: Sequence[SweepRun]) -> str:
    return f"batch_{batch[0].index:07d}_{batch[-1].index:07d}.csv"


def _compute(
    spec: SweepSpec,
    out: Path,
    todo: list[Sequence[SweepRun]],
    columns: list[str],
    scheduler: str | None,
    workers: int | None,
    progress: bool,
    on_batch: Callable[[int], None] | None,
) -> None:
    from tqdm import tqdm

    client = cluster = None
    futures = {}
    interrupted = False
    try:
        with sigint_held():  # Client() waits in Dask's sync (cluster.completed)
            client, cluster = connect(scheduler, workers)
        for batch in todo:
            future = client.submit(
                run_batch, list(batch), spec.controller, spec.duration, spec.loop,
                key=f"tde-sweep-{_batch_name(batch)}", pure=False,
            )  # fmt: skip
            futures[future] = batch
        total = sum(len(b) for b in todo)
        with tqdm(total=total, unit="run", disable=not progress, desc="tde sweep") as bar:
            for done, (future, rows) in enumerate(completed(futures), start=1):
                batch = futures[future]
                _write_csv(out / "batches" / _batch_name(batch), columns, rows)
                bar.update(len(batch))
                if on_batch is not None:
                    on_batch(done)
    except KeyboardInterrupt:
        interrupted = True
        finished = len(list((out / "batches").glob("batch_*.csv")))
        raise SweepInterruptedError(
            f"interrupted: {finished} batches of runs are in {out / 'batches'}; "
            "--resume runs the others"
        ) from None
    finally:
        if not interrupted and client is not None:  # (interrupted: workers closed first)
            client.cancel(list(futures))
        disconnect(client, cluster, interrupted=interrupted)


def _merge(out: Path, batches: list[Sequence[SweepRun]], columns: list[str]) -> list[dict]:
    rows: list[dict[str, Any]] = []
    for batch in batches:
        part = _read_csv(out / "batches" / _batch_name(batch))
        if [int(r["run"]) for r in part] != [run.index for run in batch]:
            raise ConfigError(f"{out / 'batches' / _batch_name(batch)}: not the runs it names")
        # A batch written by an older version lacks the newer metric columns: empty cells.
        rows += [{c: r.get(c, "") for c in columns} for r in part]
    return rows


def _numbers(rows: Sequence[dict[str, Any]], column: str) -> np.ndarray:
    return np.array([float(r[column]) if r[column] not in ("", None) else math.nan for r in rows])


def _summary(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> str:
    metrics = [c for c in metric_columns(spec.n_joints) if c not in ("diverged", "diverged_at")]
    diverged = sum(r["diverged"] == "true" for r in rows)
    lines = [
        "# Sweep summary",
        "",
        f"Generated by `tde sweep`: {len(rows)} runs of `{spec.controller}`, {spec.duration:g} s "
        f"each; varied: {', '.join(spec.varied) or 'nothing'}; {diverged} diverged. Rows: "
        "`results.csv`.",
        "",
        "| metric | min | 5 % | median | 95 % | max |",
        "|---|---|---|---|---|---|",
    ]
    empty = []
    for c in metrics:
        x = _numbers(rows, c)
        x = x[np.isfinite(x)]
        if x.size == 0:
            lines.append(f"| {c} | n/a [^none] | | | | |")
            empty.append(c)
            continue
        q = np.quantile(x, [0.0, 0.05, 0.5, 0.95, 1.0])
        lines.append(f"| {c} | " + " | ".join(f"{v:.4g}" for v in q) + " |")
    if empty:
        lines += ["", f"[^none]: {', '.join(empty)}: no run has a value: "
                  + _why_empty(empty, diverged, len(rows))]  # fmt: skip
    cost = _numbers(rows, "rms_sum")
    completed = np.array([r["diverged"] == "false" for r in rows])
    cost = np.where(completed & np.isfinite(cost), cost, np.inf)  # diverged runs rank last
    order = np.argsort(cost, kind="stable")
    head = "| run | " + " | ".join(spec.varied) + " | rms_sum | diverged |"
    rule = "|---|" + "---|" * (len(spec.varied) + 2)
    for title, pick in (
        ("Best runs (rms_sum)", order[:5]),
        ("Worst runs (rms_sum; diverged runs first)", order[::-1][:5]),
    ):
        lines += ["", f"## {title}", "", head, rule]
        for i in pick:
            r = rows[int(i)]
            cells = " | ".join(_short(r[v]) for v in spec.varied)
            lines.append(f"| {r['run']} | {cells} | {_short(r['rms_sum'])} | {r['diverged']} |")
    return "\n".join(lines) + "\n"


def _why_empty(columns: Sequence[str], diverged: int, runs: int) -> str:
    """Why a metric column of summary.md has no value (the footnote of its table)."""
    reasons = []
    if diverged == runs:
        reasons.append("every run diverged")
    if {"late_limit_ratio", "saturated_fraction"} & set(columns):
        reasons.append("late_limit_ratio and saturated_fraction are relative to the drive "
                       "limits: they need effort_limits, which no run set")  # fmt: skip
    if {"peak_torque_late_max", "chattering_index_max", "rms_after_1s_sum",
            "rms_after_2s_sum"} & set(columns):  # fmt: skip
        reasons.append("late-window metrics (after 0.5 s, 1 s, 2 s) need runs longer than that")
    return "; ".join(reasons) or "the metric is undefined for these runs"


def _short(cell: str) -> str:
    """A results.csv cell for a table: numbers to 4 significant digits, the rest as is."""
    try:
        return " ".join(f"{float(v):.4g}" for v in cell.split()) if cell else cell
    except ValueError:
        return cell


_UNITS = {"payload": "kg", "noise_sd_q": "rad", "noise_sd_qd": "rad/s", "friction_b0": "N m",
          "friction_b1": "N m", "friction_b2": "N m", "friction_psi1": "s/rad",
          "friction_psi2": "s/rad", "command_latency_steps": "steps"}  # fmt: skip


def _axis_label(spec: SweepSpec, name: str) -> str:
    """A varied name with its unit (the law's ParamSpec for a law parameter)."""
    from tde_control.control.laws import law_class

    base = name.split("[", 1)[0]
    unit = _UNITS.get(base) or next(
        (p.unit for p in law_class(spec.controller).SPECS if p.name == base), ""
    )
    return f"{name} ({unit or 'dimensionless'})"


def _figures(spec: SweepSpec, rows: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """rms_sum against each numeric varied name; a heat map of it for the first two."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    y = _numbers(rows, "rms_sum")
    files = []
    numeric = []
    for name in spec.varied:
        try:
            x = _numbers(rows, name)
        except ValueError:
            continue  # a choice or a vector
        numeric.append((name, x))
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(x, y, "o", ms=3, alpha=0.6)
        ax.set_xlabel(_axis_label(spec, name))
        ax.set_ylabel("rms_sum, whole run (rad)")
        ax.set_title(f"{spec.controller}: rms_sum against {name}")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()  # long tick labels (1e-5 rad) stay inside the figure
        path = out / f"rms_sum_vs_{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        files.append(path)
    if len(numeric) >= 2:
        (na, xa), (nb, xb) = numeric[:2]
        ua, ub = np.unique(xa), np.unique(xb)
        total, count = np.zeros((len(ub), len(ua))), np.zeros((len(ub), len(ua)))
        for a, b, v in zip(xa, xb, y, strict=True):
            if np.isfinite(v):  # the mean over the repeats (random draws) of a grid point
                i, j = np.searchsorted(ub, b), np.searchsorted(ua, a)
                total[i, j] += v
                count[i, j] += 1
        with np.errstate(invalid="ignore"):
            grid = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        mesh = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(ua)), [f"{v:.3g}" for v in ua], rotation=45)
        ax.set_yticks(range(len(ub)), [f"{v:.3g}" for v in ub])
        ax.set_xlabel(_axis_label(spec, na))
        ax.set_ylabel(_axis_label(spec, nb))
        fig.colorbar(mesh, label="rms_sum (rad), mean over repeats")
        finite = grid[np.isfinite(grid)]
        spread = (finite.max() - finite.min()) / finite.mean() if finite.size else math.nan
        ax.set_title(f"{spec.controller}: rms_sum over {na} x {nb}\n"
                     f"spread (max - min) / mean = {spread:.2%}"
                     + (" (negligible)" if spread < 0.01 else ""), fontsize=10)  # fmt: skip
        fig.tight_layout()
        path = out / f"rms_sum_{na}_x_{nb}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        files.append(path)
    return files
