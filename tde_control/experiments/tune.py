"""``tde tune``: a law's gains tuned by Optuna on the batched engine (issue 15).

The study lives here and is driven by ask/tell: each *generation* asks ``population`` trials,
evaluates all of them in every scenario of the spec as runs of the batched engine (one Dask task
per worker, each one :func:`~tde_control.experiments.sweep.run_batch` call), and tells their
values. The study is stored in the journal ``DIR/study.journal``
(``optuna.storages.JournalStorage``), so an interrupted tuning continues with ``resume=True``:
finished trials are kept; trials asked but not yet told are told from ``DIR/trials.jsonl`` when
their evaluation had finished, else evaluated with their stored parameters; a trial whose ask
was cut is failed and replaced (:func:`_next_generation`); lines torn by a kill are cut.

Samplers. CMA-ES (default, ``optuna.samplers.CmaEsSampler``, population = one generation) or
TPE (``TPESampler``, multivariate, constant liar for the batch). Generation 0 holds the
starting point (the law's configuration, clipped into the bounds) and ``population - 1``
uniform (or log-uniform) draws; CMA-ES then starts at the centre of the (log-scaled) box with
Optuna's default step (a sixth of each range; its ``x0`` and ``sigma0`` are deprecated). Each
generation's sampler is seeded with ``(seed, generation)``, so the trials depend on the spec's
seed alone, not on the workers (run i of a batch is the run alone, bit for bit).

Costs, constraints and the objective told to the samplers:
:mod:`~tde_control.experiments.tune_objective`.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tde_control.errors import ConfigError, TdeControlError
from tde_control.experiments.cluster import (
    check_reachable,
    check_workers,
    completed,
    connect,
    disconnect,
)
from tde_control.experiments.sweep import run_batch
from tde_control.experiments.tune_objective import Evaluation, score
from tde_control.experiments.tune_report import write_outputs
from tde_control.experiments.tune_spec import Scenario, TuneSpec, load_tune_spec
from tde_control.sigint import sigint_held

__all__ = ["TuningInterruptedError", "TuningResult", "evaluate_points", "run_tuning"]

JOURNAL = "study.journal"
TRIALS = "trials.jsonl"
STUDY = "tde_tune"
GENERATION = "generation"  # the user attribute of a trial: the generation it was asked in


class TuningInterruptedError(TdeControlError):
    """The tuning was interrupted (Ctrl-C); the finished trials are in the journal."""


@dataclass(frozen=True)
class TuningResult:
    """What :func:`run_tuning` wrote: the best trial, and counts."""

    out: Path
    best_number: int
    best: Evaluation
    start: Evaluation
    start_number: int
    trials: int
    trials_run: int
    files: tuple[Path, ...]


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
        rows = run_batch(runs, spec.controller, spec.duration, spec.loop)
    else:
        with sigint_held():  # a scheduler round trip through Dask's sync (cluster.completed)
            n = max(1, min(len(runs), len(client.nthreads())))
        chunks = [runs[i::n] for i in range(n)]  # interleaved: each task gets every scenario
        futures = {}  # future: its runs
        for chunk in chunks:
            future = client.submit(run_batch, chunk, spec.controller, spec.duration, spec.loop,
                                   pure=False)  # fmt: skip
            futures[future] = chunk
        by_index = {}
        for future, chunk_rows in completed(futures):
            for run, row in zip(futures[future], chunk_rows, strict=True):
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
        name: FloatDistribution(low, high, log=p.log)
        for p in spec.free
        for name, (low, high) in zip(p.trial_names, p.bounds(), strict=True)
    }


def _generation_seed(seed: int, generation: int) -> int:
    return int(np.random.default_rng((seed, generation)).integers(2**31 - 1))


def _sampler(spec: TuneSpec, generation: int, constraints: Callable) -> Any:
    import optuna

    seed = _generation_seed(spec.seed, generation)
    if spec.sampler == "tpe":
        # multivariate and constant_liar are "experimental"; constraints_func is deprecated
        # (Optuna 5.0, removal in 7.0) for Trial.set_constraint, which needs the live Trial of
        # the ask: a resumed tuning tells trials that an earlier process asked. setup.py pins
        # optuna < 7.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            warnings.simplefilter("ignore", FutureWarning)
            return optuna.samplers.TPESampler(
                seed=seed, n_startup_trials=spec.population, multivariate=True,
                constant_liar=True, constraints_func=constraints,
            )  # fmt: skip
    return optuna.samplers.CmaEsSampler(
        seed=seed, popsize=spec.population, warn_independent_sampling=False,
        independent_sampler=optuna.samplers.RandomSampler(seed=seed),
    )  # fmt: skip


def _cut_torn_line(path: Path) -> None:
    """Cut a line torn by a kill off the end of ``path`` (an append-only file of lines), so
    that the next append does not glue onto it."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _record(path: Path, number: int, params: Mapping[str, float], ev: Evaluation) -> None:
    line = {
        "number": number, "params": dict(params), "cost": ev.cost, "value": ev.value,
        "violations": ev.violations, "rows": ev.rows,
    }  # fmt: skip
    with open(path, "a") as f:
        f.write(json.dumps(line, allow_nan=True) + "\n")
        f.flush()


def _recorded(path: Path) -> dict[int, Evaluation]:
    """The evaluations of ``trials.jsonl`` by trial number."""
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        item = json.loads(line)
        out[int(item["number"])] = Evaluation(
            item["cost"], dict(item["violations"]), item["value"], dict(item["rows"])
        )
    return out


def _study(spec: TuneSpec, out: Path, resume: bool) -> Any:
    """The study in ``out``'s journal: created, or (resuming) loaded and checked to be of this
    spec; nothing is written to the journal before the check."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    journal = out / JOURNAL
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(journal))
    )
    if not resume:
        study = optuna.create_study(study_name=STUDY, storage=storage, direction="minimize")
        study.set_user_attr("spec", _spec_text(spec))
        return study
    try:
        study = optuna.load_study(study_name=STUDY, storage=storage)
    except KeyError:
        raise ConfigError(f"--resume: {journal} holds no study {STUDY!r}") from None
    if yaml.safe_load(study.user_attrs.get("spec", "null")) != yaml.safe_load(_spec_text(spec)):
        raise ConfigError(f"--resume: {journal} is a tuning of another spec")
    return study


def run_tuning(
    spec: TuneSpec | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = True,
) -> TuningResult:
    """Tune ``spec`` into ``out`` (module docstring); the best trial and the files written.

    Raises
    ------
    ConfigError
        A bad spec, ``out`` not empty without ``resume`` or holding another spec's tuning with
        it, an unreachable scheduler: before anything is written.
    TuningInterruptedError
        On KeyboardInterrupt; finished trials are kept for ``resume``.
    """
    from tqdm import tqdm

    spec = spec if isinstance(spec, TuneSpec) else load_tune_spec(spec)
    out = Path(out)
    check_workers(workers)
    if scheduler is not None:
        check_reachable(scheduler)
    _prepare(spec, out, resume)
    study = _study(spec, out, resume)
    record_path = out / TRIALS
    if resume:
        _cut_torn_line(out / JOURNAL)
        _cut_torn_line(record_path)
    recorded = _recorded(record_path)
    started = time.monotonic()
    client = cluster = None
    interrupted = False
    trials_run = 0
    violations: dict[int, list[float]] = {}  # for TPE's constraints_func, by trial number
    try:
        done = len(_complete(study))
        bar = tqdm(total=spec.trials, initial=done, unit="trial", disable=not progress,
                   desc=f"tde tune {spec.controller}")  # fmt: skip
        with bar:
            while True:
                with sigint_held():
                    generation, batch = _next_generation(spec, study, violations)
                if not batch:
                    break
                todo = [t for t in batch if t.number not in recorded]
                if todo and client is None:
                    with sigint_held():  # Client() waits in Dask's sync (cluster.completed)
                        client, cluster = connect(scheduler, workers)
                rows = evaluate_points(spec, [t.params for t in todo], client) if todo else []
                for trial, point_rows in zip(todo, rows, strict=True):
                    margin = spec.tde_margin(trial.params)
                    recorded[trial.number] = ev = score(spec, point_rows, margin)
                    _record(record_path, trial.number, trial.params, ev)
                trials_run += len(todo)
                with sigint_held():
                    for trial in batch:
                        ev = recorded[trial.number]
                        violations[trial.number] = list(ev.violations.values())
                        study.tell(trial.number, ev.value)
                best = min(t.value for t in _complete(study))
                bar.update(len(batch))
                bar.set_postfix_str(f"generation {generation}, best {best:.5g}")
    except KeyboardInterrupt:
        interrupted = True
        raise TuningInterruptedError(
            f"interrupted: {len(_complete(study))} trials are in {out / JOURNAL}; "
            "--resume continues"
        ) from None
    finally:
        disconnect(client, cluster, interrupted=interrupted)
    trials = _complete(study)
    best_trial = min(trials, key=lambda t: (t.value, t.number))
    start = _start_trial(spec, study)
    assert start is not None  # generation 0 asks it first
    generations = {t.number: t.user_attrs[GENERATION] for t in trials}
    files = write_outputs(spec, out, trials, generations, recorded, best_trial.number, start,
                          time.monotonic() - started)  # fmt: skip
    return TuningResult(out, best_trial.number, recorded[best_trial.number], recorded[start],
                        start, len(trials), trials_run, tuple(files))  # fmt: skip


def _start_trial(spec: TuneSpec, study: Any) -> int | None:
    """The number of the trial of the starting point (asked, or waiting in the queue)."""
    from optuna.trial import TrialState

    start = spec.start()
    for t in study.get_trials(deepcopy=False):
        if (
            t.state != TrialState.FAIL
            and t.params == start
            and (t.state == TrialState.WAITING or GENERATION in t.user_attrs)
        ):
            return t.number
    return None


def _complete(study: Any) -> list[Any]:
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def _next_generation(
    spec: TuneSpec, study: Any, violations: dict[int, list[float]]
) -> tuple[int, list[Any]]:
    """The generation to evaluate next and its trials: the ones asked and not told (a resumed
    generation), completed with new asks up to ``population`` (and the budget).

    A trial belongs to the generation in its user attribute ``generation``, set right after it
    is asked, as the last of its journal entries: a trial that is running (asked in a session
    that was interrupted) without it may lack parameters, and is told as failed (it counts
    nowhere; the generation is filled with a new ask).
    """
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    for t in trials:
        if t.state == TrialState.RUNNING and GENERATION not in t.user_attrs:
            study.tell(t.number, state=TrialState.FAIL)
    members = [t for t in trials if GENERATION in t.user_attrs
               and t.state in (TrialState.COMPLETE, TrialState.RUNNING)]  # fmt: skip
    complete = sum(t.state == TrialState.COMPLETE for t in members)
    generation = max((t.user_attrs[GENERATION] for t in members), default=0)
    current = [t for t in members if t.user_attrs[GENERATION] == generation]
    if len(current) >= spec.population and all(t.state == TrialState.COMPLETE for t in current):
        generation, current = generation + 1, []
    waiting = [t for t in current if t.state == TrialState.RUNNING]
    room = min(spec.population - len(current), spec.trials - complete - len(waiting))
    if generation == 0 and room > 0 and _start_trial(spec, study) is None:
        study.enqueue_trial(spec.start())  # the starting point, asked first (trial 0)
    if room > 0:
        study.sampler = _sampler(spec, generation, lambda t: violations[t.number])
    asked = []
    distributions = _distributions(spec)
    for _ in range(max(room, 0)):
        trial = study.ask(distributions)
        trial.set_user_attr(GENERATION, generation)
        asked.append(trial)
    return generation, [*waiting, *asked]
