"""``tde tune``: a law's gains tuned by Optuna on the batched engine (issue 15).

The study lives here and is driven by ask/tell: each *generation* asks ``population`` trials,
evaluates all of them in every scenario of the spec as runs of the batched engine (one Dask task
per worker, each one :func:`~tde_control.experiments.sweep.run_batch` call), and tells their
values. The study is stored in the journal ``DIR/study.journal``
(``optuna.storages.JournalStorage``), so an interrupted tuning continues with ``resume=True``:
finished trials are kept; trials asked but not yet told are told from ``DIR/trials.jsonl`` when
their evaluation had finished, else evaluated again with their stored parameters.

Samplers. CMA-ES (default, ``optuna.samplers.CmaEsSampler``, population = one generation) or
TPE (``TPESampler``, multivariate, constant liar for the batch). Generation 0 holds the
starting point (the law's configuration, clipped into the bounds) and ``population - 1``
uniform (or log-uniform) draws; CMA-ES then starts at the centre of the (log-scaled) box with
Optuna's default step (a sixth of each range; its ``x0`` and ``sigma0`` are deprecated). Each
generation's sampler is seeded with ``(seed, generation)``, so the trials depend on the spec's
seed alone, not on the workers (run i of a batch is the run alone, bit for bit).

Constraints (each a violation >= 0, 0 when met; a trial is feasible when all are 0):

- ``divergence``: per diverged scenario, ``1 + (duration - diverged_at) / duration``;
- ``torque``: ``max(0, late_limit_ratio - 1)``, the command's excess over the drive limits for
  t >= 0.5 s (scenarios with ``effort_limits``, ``constraints.torque_within_limits``);
- ``chattering``: ``max(0, chattering_index / chattering_index_max - 1)`` (if a bound is set);

the largest over the scenarios of each, summed. TPE takes them as Optuna constraints
(``constraints_func``). Optuna's CMA-ES takes none: its objective is then :func:`penalized`,
``cost`` for a feasible trial and ``PENALTY_BASE + violation`` for an infeasible one, where
:data:`PENALTY_BASE` = 3 pi rad bounds every feasible cost (a run that did not diverge has
|e| <= pi rad at every sample, so each joint's RMS is <= pi): every infeasible trial ranks below
every feasible one, and among themselves by how far they violate. The same value is told to
TPE, so both samplers' stored values read the same way.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tde_control.errors import ConfigError, TdeControlError
from tde_control.experiments.batch import DIVERGENCE_LIMIT
from tde_control.experiments.cluster import check_reachable, check_workers, connect
from tde_control.experiments.sweep import run_batch
from tde_control.experiments.tune_spec import Scenario, TuneSpec, load_tune_spec

__all__ = [
    "PENALTY_BASE",
    "Evaluation",
    "TuningInterruptedError",
    "TuningResult",
    "evaluate_points",
    "penalized",
    "run_tuning",
    "score",
]

PENALTY_BASE = 3.0 * DIVERGENCE_LIMIT
"""Bound (rad) of any feasible cost: the objective of an infeasible trial starts here."""

JOURNAL = "study.journal"
TRIALS = "trials.jsonl"


class TuningInterruptedError(TdeControlError):
    """The tuning was interrupted (Ctrl-C); the finished trials are in the journal."""


@dataclass(frozen=True)
class Evaluation:
    """A point of the search space evaluated in every scenario.

    ``cost`` is NaN when a scenario diverged; ``value`` is what the sampler is told
    (:func:`penalized`); ``rows`` the sweep rows (metrics) per scenario name.
    """

    cost: float
    violations: dict[str, float]
    value: float
    rows: dict[str, dict[str, Any]]

    @property
    def violation(self) -> float:
        """The sum of the violations (0 for a feasible point)."""
        return float(sum(self.violations.values()))

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0


@dataclass(frozen=True)
class TuningResult:
    """What :func:`run_tuning` wrote: the best trial, and counts."""

    out: Path
    best_number: int
    best: Evaluation
    start: Evaluation
    trials: int
    trials_run: int
    files: tuple[Path, ...]


def penalized(cost: float, violation: float) -> float:
    """The objective told to the sampler: ``cost`` when feasible, else ``PENALTY_BASE +
    violation`` (module docstring)."""
    return float(cost) if violation == 0.0 else PENALTY_BASE + float(violation)


def score(spec: TuneSpec, rows: Mapping[str, Mapping[str, Any]]) -> Evaluation:
    """Cost, violations and objective of one point from its rows (one per scenario)."""
    values, diverge, torque, chatter = [], 0.0, 0.0, 0.0
    for scenario in spec.scenarios:
        row = rows[scenario.name]
        if row["diverged"]:
            diverge = max(diverge, 1.0 + (spec.duration - row["diverged_at"]) / spec.duration)
            values.append(math.nan)
            continue
        values.append(float(row[spec.metric]))
        if spec.torque_within_limits and "effort_limits" in scenario.settings:
            torque = max(torque, float(row["late_limit_ratio"]) - 1.0)
        if spec.chattering_index_max is not None and math.isfinite(row["chattering_index_max"]):
            chatter = max(chatter, row["chattering_index_max"] / spec.chattering_index_max - 1)
    if any(math.isnan(v) for v in values):
        cost = math.nan
    else:
        cost = max(values) if spec.cost == "worst" else float(np.mean(values))
    violations = {"divergence": diverge, "torque": max(torque, 0.0), "chattering": max(chatter, 0)}
    total = sum(violations.values())
    rows = {name: dict(row) for name, row in rows.items()}
    return Evaluation(cost, violations, penalized(cost, total), rows)


def _runs(
    spec: TuneSpec, points: Sequence[Mapping[str, float]], scenarios: Sequence[Scenario]
) -> list[Any]:
    return [
        scenario.sweep_run(i * len(scenarios) + j, spec.law_params(point))
        for i, point in enumerate(points)
        for j, scenario in enumerate(scenarios)
    ]


def evaluate_points(
    spec: TuneSpec,
    points: Sequence[Mapping[str, float]],
    client: Any | None = None,
    scenarios: Sequence[Scenario] | None = None,
) -> list[dict[str, dict[str, Any]]]:
    """The rows of every point in every scenario (default: the spec's), ``{name: row}`` per
    point: the runs split into one batched-engine task per worker of ``client`` (in this
    process without one)."""
    scenarios = list(spec.scenarios if scenarios is None else scenarios)
    runs = _runs(spec, points, scenarios)
    if client is None:
        rows = run_batch(runs, spec.controller, spec.duration)
    else:
        n = max(1, min(len(runs), len(client.nthreads())))
        chunks = [runs[i::n] for i in range(n)]  # interleaved: each task gets every scenario
        futures = [
            client.submit(run_batch, chunk, spec.controller, spec.duration, pure=False)
            for chunk in chunks
        ]
        by_index = {}
        for chunk, future in zip(chunks, futures, strict=True):
            for run, row in zip(chunk, future.result(), strict=True):
                by_index[run.index] = row
        rows = [by_index[run.index] for run in runs]
    s = len(scenarios)
    return [
        {sc.name: rows[i * s + j] for j, sc in enumerate(scenarios)} for i in range(len(points))
    ]


def _spec_text(spec: TuneSpec) -> str:
    return yaml.safe_dump(spec.source, sort_keys=True)


def _prepare(spec: TuneSpec, out: Path, resume: bool) -> None:
    """Check ``out`` (new or empty; or, resuming, a tuning of this very spec); write
    ``spec.yaml``. Nothing is written when the check fails."""
    saved = out / "spec.yaml"
    if resume:
        if not (out / JOURNAL).is_file() or not saved.is_file():
            raise ConfigError(f"--resume: {out} holds no tuning (no {JOURNAL} and spec.yaml)")
        if yaml.safe_load(saved.read_text()) != yaml.safe_load(_spec_text(spec)):
            raise ConfigError(f"--resume: {out / JOURNAL} is a tuning of another spec")
        return
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"--out {out}: exists and is not empty (use --resume to continue it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        saved.write_text(_spec_text(spec))
    except OSError as err:
        raise ConfigError(f"--out {out}: cannot be written ({err.strerror or err})") from err


def _distributions(spec: TuneSpec) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {
        name: FloatDistribution(p.low, p.high, log=p.log)
        for p in spec.free
        for name in p.trial_names
    }


def _generation_seed(seed: int, generation: int) -> int:
    return int(np.random.default_rng((seed, generation)).integers(2**31 - 1))


def _sampler(spec: TuneSpec, generation: int, constraints: Callable) -> Any:
    import optuna

    seed = _generation_seed(spec.seed, generation)
    independent = optuna.samplers.RandomSampler(seed=seed)
    if spec.sampler == "tpe":
        with warnings.catch_warnings():  # multivariate and constant_liar are "experimental"
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.TPESampler(
                seed=seed, n_startup_trials=spec.population, multivariate=True,
                constant_liar=True, constraints_func=constraints,
            )  # fmt: skip
    return optuna.samplers.CmaEsSampler(
        seed=seed, popsize=spec.population, independent_sampler=independent,
        warn_independent_sampling=False,
    )  # fmt: skip


def _record(path: Path, number: int, params: Mapping[str, float], ev: Evaluation) -> None:
    line = {
        "number": number, "params": dict(params), "cost": ev.cost, "value": ev.value,
        "violations": ev.violations, "rows": ev.rows,
    }  # fmt: skip
    with open(path, "a") as f:
        f.write(json.dumps(line, allow_nan=True) + "\n")
        f.flush()


def _recorded(path: Path) -> dict[int, dict[str, Any]]:
    """The evaluations of ``trials.jsonl`` by trial number (a torn last line is dropped)."""
    if not path.is_file():
        return {}
    text = path.read_text()
    if text and not text.endswith("\n"):  # cut a line torn by a kill, before appending more
        text = text[: text.rfind("\n") + 1]
        path.write_text(text)
    out = {}
    for line in text.splitlines():
        try:
            item = json.loads(line)
        except json.JSONDecodeError:
            continue
        out[int(item["number"])] = item
    return out


def _evaluation(item: Mapping[str, Any]) -> Evaluation:
    return Evaluation(item["cost"], dict(item["violations"]), item["value"], dict(item["rows"]))


def run_tuning(
    spec: TuneSpec | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = True,
    on_generation: Callable[[int], None] | None = None,
) -> TuningResult:
    """Tune ``spec`` into ``out`` (module docstring); the best trial and the files written.

    ``on_generation``, if given, is called with the number of trials told after each
    generation (progress hooks; a test interrupts the tuning from it).

    Raises
    ------
    ConfigError
        A bad spec, ``out`` not empty without ``resume`` or holding another spec's tuning with
        it, an unreachable scheduler: before anything is written.
    TuningInterruptedError
        On KeyboardInterrupt; finished trials are kept for ``resume``.
    """
    import optuna
    from optuna.trial import TrialState
    from tqdm import tqdm

    spec = spec if isinstance(spec, TuneSpec) else load_tune_spec(spec)
    out = Path(out)
    check_workers(workers)
    if scheduler is not None:
        check_reachable(scheduler)
    _prepare(spec, out, resume)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(out / JOURNAL))
    )
    study = optuna.create_study(
        study_name="tde_tune", storage=storage, direction="minimize", load_if_exists=resume
    )
    if not resume:
        study.set_user_attr("spec", _spec_text(spec))
    elif yaml.safe_load(study.user_attrs.get("spec", "null")) != yaml.safe_load(_spec_text(spec)):
        raise ConfigError(f"--resume: {out / JOURNAL} is a tuning of another spec")
    distributions = _distributions(spec)
    start = spec.start()
    record_path = out / TRIALS
    recorded = _recorded(record_path)
    pending_constraints: dict[int, list[float]] = {}

    def constraints(trial: Any) -> list[float]:
        return pending_constraints[trial.number]

    def told() -> list[Any]:
        return [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]

    started = time.monotonic()
    client = cluster = None
    trials_run = 0
    try:
        complete = told()
        best = min((t.value for t in complete), default=math.inf)
        bar = tqdm(total=spec.trials, initial=len(complete), unit="trial", disable=not progress,
                   desc=f"tde tune {spec.controller}")  # fmt: skip
        with bar:
            while True:
                complete = told()
                waiting = [t for t in study.get_trials(deepcopy=False)
                           if t.state == TrialState.RUNNING]  # fmt: skip
                if len(complete) >= spec.trials and not waiting:
                    break
                generation = len(complete) // spec.population
                if not study.get_trials(deepcopy=False):
                    study.enqueue_trial(start)  # trial 0: the starting point
                study.sampler = _sampler(spec, generation, constraints)
                room = min(spec.population, spec.trials - len(complete)) - len(waiting)
                asked = [study.ask(distributions) for _ in range(max(room, 0))]
                batch = [(t.number, t.params) for t in waiting] + [
                    (t.number, t.params) for t in asked
                ]
                todo = [(n, p) for n, p in batch if n not in recorded]
                if todo and client is None:
                    client, cluster = connect(scheduler, workers)
                rows = evaluate_points(spec, [p for _, p in todo], client) if todo else []
                for (number, params), point_rows in zip(todo, rows, strict=True):
                    ev = score(spec, point_rows)
                    _record(record_path, number, params, ev)
                    recorded[number] = {"cost": ev.cost, "violations": ev.violations,
                                        "value": ev.value, "rows": ev.rows}  # fmt: skip
                trials_run += len(todo)
                for number, _ in batch:
                    ev = _evaluation(recorded[number])
                    pending_constraints[number] = list(ev.violations.values())
                    study.tell(number, ev.value)
                    best = min(best, ev.value)
                bar.update(len(batch))
                bar.set_postfix_str(f"best {best:.5g}")
                if on_generation is not None:
                    on_generation(len(told()))
    except KeyboardInterrupt:
        done = len(told())
        raise TuningInterruptedError(
            f"interrupted: {done} trials are in {out / JOURNAL}; --resume continues"
        ) from None
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    from tde_control.experiments.tune_report import write_outputs

    trials = told()
    best_trial = min(trials, key=lambda t: (t.value, t.number))
    files, best_ev, start_ev = write_outputs(
        spec, out, trials, {n: _evaluation(item) for n, item in recorded.items()},
        best_trial.number, start, time.monotonic() - started,
    )  # fmt: skip
    return TuningResult(out, best_trial.number, best_ev, start_ev, len(trials), trials_run,
                        tuple(files))  # fmt: skip
