"""``tde tune`` (issue 15): a small tuning lowers the cost from its starting point, is the same
with the same seed, across a SIGINT and a ``--resume`` that repeats no finished trial;
infeasible trials rank below feasible ones by how far they violate; bad input is one line,
exit 2, nothing written.

The small tuning: two shared gains of FOTSMC-PID (K, K1), two scenarios (Stribeck friction, and
a 2.5 kg payload, both under the drive limits), 2 s runs, 3 generations of 8 trials. Every Dask
cluster is the embedded LocalCluster on 127.0.0.1, started and closed by ``run_tuning``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from child_signals import interruptible  # test/child_signals.py

from tde_control.cli import main
from tde_control.control.laws import law_class
from tde_control.control.parameters import load_law_params, read_controller_config
from tde_control.errors import ConfigError
from tde_control.experiments.sim import simulate
from tde_control.experiments.tune import TuningInterruptedError, evaluate_points, run_tuning
from tde_control.experiments.tune_objective import PENALTY_BASE, score
from tde_control.experiments.tune_spec import load_tune_spec

LIMITS = [97.6, 186.4, 89.4]
SPEC = {
    "controller": "fotsmc_pid",
    "duration": 2.0,
    "set": {"second_tde": False, "integral_init": "surface"},
    "free": {"K": [1.0, 300.0, "log"], "K1": [1.0, 1000.0, "log"]},
    "scenarios": [
        {"name": "stribeck", "friction": "stribeck", "effort_limits": LIMITS},
        {"name": "payload", "friction": "stribeck", "payload": 2.5, "effort_limits": LIMITS},
    ],
    "population": 8,
    "trials": 24,
    "seed": 3,
}


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "small.yaml"
    path.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def tuned(spec_file: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("tune") / "out"
    return run_tuning(spec_file, out, workers=1, progress=False)


def _trials(out: Path) -> list[dict[str, str]]:
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_small_tuning_lowers_the_cost_from_its_starting_point(tuned):
    best = json.loads((tuned.out / "best.json").read_text())
    assert tuned.trials == 24 and tuned.trials_run == 24
    assert best["start"]["params"] == {"K": 30.0, "K1": 100.0}  # config/controllers.yaml
    assert tuned.best.feasible and tuned.best.cost < tuned.start.cost
    assert best["cost"] == tuned.best.cost < best["start"]["cost"]
    # the cost is the worst scenario's whole-run RMS sum of what the best trial's law does
    worst = max(best["scenarios"][s]["rms_sum"] for s in ("stribeck", "payload"))
    assert worst == pytest.approx(best["cost"], rel=1e-12)
    rows = _trials(tuned.out)
    assert [int(r["number"]) for r in rows] == list(range(24))
    assert min(float(r["value"]) for r in rows) == best["objective"]
    for name in ("tuned.yaml", "best.json", "trials.csv", "report.md", "figures/convergence.png",
                 "figures/error_stribeck.png", "figures/torque_payload.png"):  # fmt: skip
        assert (tuned.out / name).is_file(), name


def test_tuned_yaml_is_a_parameter_file_with_the_best_trials_law_parameters(tuned):
    """The file's law section is the whole validated set with the tuned values, exactly; the
    in-process loop run from it gives the cost the tuner measured."""
    params = read_controller_config(tuned.out / "tuned.yaml")
    best = json.loads((tuned.out / "best.json").read_text())
    assert params["controller"] == "fotsmc_pid"
    section = params["fotsmc_pid"]
    assert section["K"] == [best["params"]["K"]] * 3 and section["K1"] == [best["params"]["K1"]] * 3
    assert section["second_tde"] is False and section["integral_init"] == "surface"
    assert load_law_params("fotsmc_pid", law_class("fotsmc_pid").SPECS, section) == {
        k: tuple(v) if isinstance(v, list) else v for k, v in best["law_params"].items()
    }
    run = simulate("fotsmc_pid", "stribeck", 2.0, overrides=section, effort_limits=LIMITS)
    rms = float(np.sqrt(np.mean(run.error**2, axis=0)).sum())
    assert rms == pytest.approx(best["scenarios"]["stribeck"]["rms_sum"], rel=1e-9)


def test_sigint_keeps_finished_trials_and_resume_repeats_none(spec_file, tuned, tmp_path):
    """A real ``tde tune`` process (same seed, one worker) interrupted by SIGINT in its second
    generation, then resumed: no finished trial is evaluated again, and the trials are exactly
    those of the uninterrupted tuning of the fixture (another process): the same seed and one
    worker give the same trials, across an interruption too."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tde_control.cli", "tune", str(spec_file), "--out", str(out),
         "--workers", "1", "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=interruptible,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    journal = out / "trials.jsonl"
    while not (journal.exists() and len(journal.read_text().splitlines()) >= 8
               and _asked_with_generation(out / "study.journal") >= 16):  # fmt: skip
        assert time.monotonic() < deadline and proc.poll() is None, "no generation asked"
        time.sleep(0.05)
    # The second generation is asked (its 8 trials carry their generation, the last entry an
    # ask writes) and its evaluation has begun: a SIGINT now lands in the evaluation, not in
    # the asks (which would fail and replace the cut trial: the other test below).
    time.sleep(0.2)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole group of the session we started
    _, err = proc.communicate(timeout=60)
    elapsed = time.monotonic() - sent
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()  # one line, no Dask traceback (issue 23, item 3)
    assert len(lines) == 1 and lines[0].endswith("--resume continues"), err
    assert elapsed < 5.0, elapsed
    before = [json.loads(line)["number"] for line in journal.read_text().splitlines()]
    assert 8 <= len(before) < 24 and not (out / "best.json").exists()
    resumed = run_tuning(spec_file, out, workers=1, resume=True, progress=False)
    numbers = [json.loads(line)["number"] for line in journal.read_text().splitlines()]
    assert resumed.trials_run == 24 - len(before)
    assert sorted(numbers) == list(range(24))  # every trial evaluated once, none repeated
    assert (out / "trials.csv").read_text() == (tuned.out / "trials.csv").read_text()
    assert (out / "tuned.yaml").read_text().splitlines()[2:] == (
        (tuned.out / "tuned.yaml").read_text().splitlines()[2:]  # the header names the path
    )


# --- resume paths, with an instant stand-in for the batched engine ---------------------------


def _bowl(spec, points, client=None, scenarios=None):
    """Rows of a smooth cost in log space (minimum at K = 50, K1 = 200), instantly."""
    rows = []
    for p in points:
        cost = math.log(p["K"] / 50.0) ** 2 + math.log(p["K1"] / 200.0) ** 2 + 0.01
        row = {"diverged": False, "diverged_at": math.nan, "rms_sum": cost,
               "late_limit_ratio": 0.5, "chattering_index_max": 0.0}  # fmt: skip
        rows.append({sc.name: dict(row) for sc in spec.scenarios})
    return rows


FAST = {**SPEC, "duration": 0.6, "population": 4, "trials": 16, "scenarios": SPEC["scenarios"][:1],
        "constraints": {"chattering_index_max": None}}  # fmt: skip


@pytest.fixture
def bowl(monkeypatch):
    import tde_control.experiments.tune as tune

    monkeypatch.setattr(tune, "evaluate_points", _bowl)
    monkeypatch.setattr(tune, "connect", lambda scheduler, workers: (None, None))


def _asked_with_generation(path: Path) -> int:
    """Trials of an Optuna journal that have their generation user attribute (fully asked)."""
    if not path.exists():
        return 0
    count = 0
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:  # a line being written
            continue
        count += entry.get("op_code") == 8 and "generation" in entry.get("user_attr", {})
    return count


def _interrupt_at(monkeypatch, owner, method: str, call: int) -> None:
    """Make ``owner.method`` raise KeyboardInterrupt at its ``call``-th call (then work)."""
    original, calls = getattr(owner, method), []

    def wrapped(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(owner, method, wrapped)


def _evaluated(out: Path) -> list[int]:
    return [json.loads(line)["number"] for line in (out / "trials.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("where", ["tell", "ask"])
def test_an_interrupted_generation_resumes_without_losing_or_repeating_trials(
    bowl, monkeypatch, tmp_path, where
):
    """Ctrl-C while a generation is told (after 2 of its 4 tells), or while it is asked (the
    3rd trial asked, its generation not yet stored), then --resume: every finished evaluation
    kept and none repeated, every generation exactly ``population`` trials; interrupted
    between tells, the trials are those of the uninterrupted tuning."""
    import optuna

    reference = run_tuning(FAST, tmp_path / "ref", progress=False)
    out = tmp_path / "out"
    with monkeypatch.context() as m:
        if where == "tell":
            _interrupt_at(m, optuna.study.Study, "tell", 4 + 3)
        else:
            _interrupt_at(m, optuna.trial.Trial, "set_user_attr", 4 + 3)
        with pytest.raises(TuningInterruptedError):
            run_tuning(FAST, out, progress=False)
    before = _evaluated(out)
    resumed = run_tuning(FAST, out, resume=True, progress=False)
    after = _evaluated(out)
    assert after[: len(before)] == before and len(set(after)) == len(after)
    assert resumed.trials == 16 and resumed.trials_run == len(after) - len(before)
    rows = _trials(out)
    generations = [int(r["generation"]) for r in rows]
    assert sorted(generations) == [g for g in range(4) for _ in range(4)]
    if where == "tell":  # nothing was lost: the very same study
        assert _trials(out) == _trials(reference.out) and len(before) == 8
    else:  # the trial whose ask was cut is failed and replaced, in the same generation
        assert len(rows) == 16 and int(rows[-1]["number"]) == 16
        assert resumed.best.cost <= reference.best.cost * 2  # still converges


def test_a_sigint_inside_a_tell_is_held_until_the_generation_is_told(bowl, monkeypatch, tmp_path):
    """A real SIGINT delivered while Optuna writes a tell to the journal (inside its file lock,
    where a KeyboardInterrupt once ended ``tde tune`` with a FileNotFoundError) takes effect
    after the generation's last tell: the tuning stops cleanly with every tell of it stored."""
    import optuna

    original, calls = optuna.study.Study.tell, []

    def tell_with_sigint(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 4 + 2:  # generation 1, its 2nd tell: the signal arrives mid-write
            os.kill(os.getpid(), signal.SIGINT)
        return original(self, *args, **kwargs)

    out = tmp_path / "out"
    monkeypatch.setattr(optuna.study.Study, "tell", tell_with_sigint)
    # Python's handler, as in a terminal (a background job of a script starts with SIGINT
    # ignored, and then there is nothing to hold).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(TuningInterruptedError, match="8 trials"):
            run_tuning(FAST, out, progress=False)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(calls) == 8  # the generation's other tells ran; the next was never asked


def test_resume_cuts_lines_torn_by_a_kill(bowl, monkeypatch, tmp_path):
    """A kill can leave a torn last line in the journal and in trials.jsonl: --resume cuts
    them (Optuna would glue its next entry onto the journal's) and finishes the tuning."""
    import optuna

    out = tmp_path / "out"
    with monkeypatch.context() as m:
        _interrupt_at(m, optuna.study.Study, "tell", 4 + 3)
        with pytest.raises(TuningInterruptedError):
            run_tuning(FAST, out, progress=False)
    for name in ("study.journal", "trials.jsonl"):
        with open(out / name, "a") as f:
            f.write('{"op_code": 5, "worker_id": "torn')
    resumed = run_tuning(FAST, out, resume=True, progress=False)
    assert resumed.trials == 16 and sorted(_evaluated(out)) == list(range(16))


def test_resume_refuses_a_journal_of_another_spec(bowl, tmp_path, capsys):
    """The journal itself names its spec: a matching spec.yaml beside another spec's journal is
    refused too, with one line, and the journal is not touched."""
    out = tmp_path / "out"
    run_tuning({**FAST, "seed": 4}, out, progress=False)
    (out / "spec.yaml").write_text(yaml.safe_dump(FAST, sort_keys=True))
    spec = _write(tmp_path, FAST)
    journal = (out / "study.journal").read_bytes()
    assert main(["tune", str(spec), "--out", str(out), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tde tune: --resume: {out / 'study.journal'} is a tuning of another spec"]
    assert (out / "study.journal").read_bytes() == journal


def _rows(spec, point):
    return evaluate_points(spec, [point])[0]


def test_a_trial_commanding_beyond_the_limits_after_half_a_second_is_infeasible():
    """The same gains: feasible under the real drive limits; with 20 N m drives the law still
    commands beyond them after 0.5 s: a torque violation, ranked below every feasible trial
    and below a lesser violation."""
    base = {
        **SPEC,
        "duration": 1.2,
        "scenarios": [SPEC["scenarios"][0]],
        "constraints": {"chattering_index_max": None},
    }  # the torque constraint alone
    point = {"K": 30.0, "K1": 100.0}
    real = load_tune_spec(base)
    ok = score(real, _rows(real, point))
    assert ok.feasible and ok.value == ok.cost < PENALTY_BASE
    weak = load_tune_spec({**base, "scenarios": [{**base["scenarios"][0], "effort_limits": 20.0}]})
    rows = _rows(weak, point)
    bad = score(weak, rows)
    assert rows["stribeck"]["late_limit_ratio"] > 1.0
    assert bad.violations["torque"] == pytest.approx(rows["stribeck"]["late_limit_ratio"] - 1)
    assert not bad.feasible and bad.value == PENALTY_BASE + bad.violation > 3 * math.pi
    off = {"torque_within_limits": False, "chattering_index_max": None}
    unconstrained = load_tune_spec({**weak.source, "constraints": off})
    assert score(unconstrained, rows).feasible


def test_divergence_and_chattering_are_violations():
    base = {**SPEC, "duration": 1.5, "scenarios": [{"name": "free", "friction": "none"}]}
    diverging = load_tune_spec({**base, "free": {"alpha": [0.1, 5.0]}})
    ev = score(diverging, _rows(diverging, {"alpha": 4.0}))  # alpha > 2 lambda_min: unstable
    assert ev.rows["free"]["diverged"] and math.isnan(ev.cost)
    assert 1.0 < ev.violations["divergence"] <= 2.0 and not ev.feasible
    strict = load_tune_spec({**base, "constraints": {"chattering_index_max": 1e-6}})
    ev = score(strict, _rows(strict, {"K": 30.0, "K1": 100.0}))
    chatter = ev.rows["free"]["chattering_index_max"]
    assert ev.violations["chattering"] == pytest.approx(chatter / 1e-6 - 1) and not ev.feasible


def test_tpe_takes_the_constraints_through_optuna(spec_file: Path, tmp_path: Path):
    """With TPE the violations reach Optuna's constraints_func: the journal's trials carry
    them, and the best trial is a feasible one."""
    import optuna

    spec = {**SPEC, "sampler": "tpe", "duration": 1.2, "population": 4, "trials": 8,
            "scenarios": [{**SPEC["scenarios"][0], "effort_limits": 60.0}]}  # fmt: skip
    result = run_tuning(spec, tmp_path / "out", workers=1, progress=False)
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "out" / "study.journal"))
    )
    trials = optuna.load_study(study_name="tde_tune", storage=storage).get_trials()
    constraints = [t.system_attrs["constraints"] for t in trials]
    assert len(constraints) == 8 and all(len(c) == 4 for c in constraints)
    feasible = [all(v <= 0 for v in c) for c in constraints]
    assert any(feasible) and not all(feasible)  # 60 N m drives: some trials ask for more
    assert result.best.feasible


def _write(tmp_path: Path, doc: dict) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"free": {"Kx": [1.0, 2.0]}}, "tuning spec: free.Kx: unknown fotsmc_pid parameter"),
        ({"free": {"gamma": [0.5, 1.5]}}, "free.gamma: bounds [0.5, 1.5] leave the schema's"),
        ({"free": {"K": [0.0, 10.0, "log"]}}, "free.K: bounds [0, 10] leave the schema's range"),
        ({"free": {"K": [10.0, 1.0]}}, "free.K: bounds [10, 1] are reversed or empty"),
        ({"free": {}}, "tuning spec: free: need a non-empty mapping"),
        ({"free": {"fractional": [0, 1]}}, "free.fractional: a choice parameter chooses the"),
        ({"free": {"phi": [0.1, 1.0, "per_joint"]}}, "free.phi: per_joint applies to per-joint"),
        ({"scenarios": [{"friction": "stribeck", "wind": 3.0}]}, "scenarios[0].wind: unknown"),
        ({"scenarios": [{"friction": "coulomb"}]}, "scenarios[0].friction: 'coulomb': allowed"),
        ({"cost": "median"}, "tuning spec: cost: 'median': allowed values are worst, mean"),
        ({"metric": "rms_after_2s_sum"}, "metric: rms_after_2s_sum starts at t = 2 s: the runs"),
        (
            {"duration": 0.4, "constraints": {"chattering_index_max": None}},
            "constraints.torque_within_limits: counts t >= 0.5 s: the runs",
        ),
        ({"duration": 0.8}, "constraints.chattering_index_max: counts t >= 1 s: the runs"),
        (
            {"constraints": {"chattering_index_max": 1.0}, "duration": 1.0},
            "constraints.chattering_index_max: counts t >= 1 s: the runs (1 s) end before",
        ),
        ({"report_scenarios": [{"name": "payload"}]}, "'payload' is also the name of a tuning"),
        ({"trials": 0}, "tuning spec: trials: 0: need an integer >= 1"),
    ],
)
def test_bad_spec_is_one_line_exit_2_nothing_written(tmp_path, capsys, change, match):
    spec = _write(tmp_path, {**SPEC, **change})
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tde tune: tuning spec: ") and match in err[0]
    assert not out.exists()


@pytest.mark.parametrize("case", ["non_empty_out", "resume_nothing", "resume_other_spec"])
def test_bad_directory_is_one_line_exit_2_nothing_overwritten(tuned, tmp_path, capsys, case):
    spec = _write(tmp_path, SPEC)
    extra = []
    if case == "non_empty_out":
        out = tmp_path / "out"
        out.mkdir()
        (out / "notes.txt").write_text("mine")
        match = "exists and is not empty (use --resume to continue it)"
    elif case == "resume_nothing":
        out, extra, match = tmp_path / "empty", ["--resume"], "holds no tuning"
        out.mkdir()
    else:
        out, extra, match = tuned.out, ["--resume"], "study.journal is a tuning of another spec"
        spec = _write(tmp_path, {**SPEC, "seed": 4})
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["tune", str(spec), "--out", str(out), "--no-progress", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_sim_params_file_overlays_the_configuration(tuned, tmp_path, capsys):
    """``tde sim --params-file tuned.yaml`` runs the file's law with its parameters; a partial
    file overlays config/controllers.yaml; a bad one is one line, exit 2."""
    out = tmp_path / "sim.json"
    args = ["sim", "--params-file", str(tuned.out / "tuned.yaml"), "--duration", "0.5",
            "--effort-limits", *map(str, LIMITS), "--json", str(out)]  # fmt: skip
    assert main(args) == 0
    section = read_controller_config(tuned.out / "tuned.yaml")["fotsmc_pid"]
    sim = simulate("fotsmc_pid", "stribeck", 0.5, overrides=section, effort_limits=LIMITS)
    got = json.loads(out.read_text())
    assert got["rms"] == list(np.sqrt(np.mean(sim.error**2, axis=0)))
    assert got["settings"]["law_params"]["K"] == section["K"]
    partial = tmp_path / "partial.yaml"
    partial.write_text("controller:\n  ros__parameters:\n    pd:\n      Kp: [50.0, 50.0, 50.0]\n")
    assert main(["sim", "--params-file", str(partial), "--controller", "pd", "--duration",
                 "0.2", "--json", str(out)]) == 0  # fmt: skip
    law = json.loads(out.read_text())["settings"]["law_params"]
    assert law["Kp"] == [50.0] * 3 and law["Kd"] == [40.0] * 3  # Kd from controllers.yaml
    partial.write_text("controller:\n  ros__parameters:\n    pd:\n      Kq: [50.0, 50.0, 50.0]\n")
    capsys.readouterr()
    assert main(["sim", "--params-file", str(partial), "--controller", "pd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--params-file" in err[0] and "Kq is not a parameter of pd" in err[0]


def test_the_report_says_which_constraint_rejected_how_many_trials_and_by_how_much(tuned):
    """Issue 23, item 8: per constraint, the trials it rejected and the largest and median
    violation; they agree with trials.csv (a trial is infeasible iff its violation > 0)."""
    from tde_control.experiments.tune_objective import Evaluation
    from tde_control.experiments.tune_report import constraint_summary

    evals = [Evaluation(1.0, {"torque": v, "divergence": d}, 1.0, {})
             for v, d in ((0.0, 0.0), (0.5, 0.0), (2.0, 1.0), (0.1, 0.0))]  # fmt: skip
    summary = constraint_summary(evals)
    assert summary["infeasible"] == 3 and summary["trials"] == 4
    assert summary["by_constraint"]["torque"] == {"trials": 3, "max": 2.0, "median": 0.5}
    assert summary["by_constraint"]["divergence"] == {"trials": 1, "max": 1.0, "median": 1.0}
    best = json.loads((tuned.out / "best.json").read_text())
    infeasible = sum(float(r["violation"]) > 0 for r in _trials(tuned.out))
    assert best["constraints"]["infeasible"] == infeasible
    report = (tuned.out / "report.md").read_text()
    assert f"{infeasible} of 24 trials violate a constraint" in report
    for name in ("divergence", "torque", "chattering"):
        row = f"| {name} | {best['constraints']['by_constraint'][name]['trials']} |"
        assert row in report


def test_the_sampler_finds_a_known_minimum(bowl, tmp_path):
    """Issue 23, item 10: ``best < start`` holds for any search that samples; this checks the
    search against an independent expectation: on a smooth bowl (minimum 0.01 at K = 50,
    K1 = 200, both in their ranges) 96 CMA-ES trials end within 15 % of the minimum point (log
    distance 0.10 measured) and at most half as far as the best of 96 uniformly random points
    (0.55; log space, seed printed)."""
    spec = {**FAST, "trials": 96, "population": 8}
    path = tmp_path / "bowl.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    result = run_tuning(path, tmp_path / "out", workers=1, progress=False)
    best = json.loads((tmp_path / "out" / "best.json").read_text())["params"]
    distance = math.hypot(math.log(best["K"] / 50.0), math.log(best["K1"] / 200.0))
    rng = np.random.default_rng(spec["seed"])
    k = np.exp(rng.uniform(math.log(1.0), math.log(300.0), 96))
    k1 = np.exp(rng.uniform(math.log(1.0), math.log(1000.0), 96))
    random_best = np.min(np.hypot(np.log(k / 50.0), np.log(k1 / 200.0)))
    print(f"seed {spec['seed']}: CMA-ES {distance:.4f}, random search {random_best:.4f}")
    assert result.best.cost == pytest.approx(0.01 + distance**2, rel=1e-9)
    assert distance < 0.15 and distance < 0.5 * random_best


def _alpha_bowl(minimum):
    """A bowl in the per-joint alpha variables (log space) with its minimum at ``minimum``."""

    def rows_of(spec, points, client=None, scenarios=None):
        rows = []
        for p in points:
            cost = 0.01 + sum(math.log(p[f"alpha.joint{j + 1}"] / m) ** 2
                              for j, m in enumerate(minimum))  # fmt: skip
            row = {"diverged": False, "diverged_at": math.nan, "rms_sum": cost,
                   "late_limit_ratio": 0.5, "chattering_index_max": 0.0}  # fmt: skip
            rows.append({sc.name: dict(row) for sc in spec.scenarios})
        return rows

    return rows_of


def test_per_joint_bounds_are_each_joints_own(monkeypatch, tmp_path):
    """free: alpha: {per_joint: [[low, high], ...], log: true}: every trial's value of a joint
    stays in that joint's bounds, and on a bowl whose minimum lies outside joint 2's range the
    best trial ends at that joint's bound and at the other joints' minima (within 10 %)."""
    import tde_control.experiments.tune as tune

    monkeypatch.setattr(tune, "evaluate_points", _alpha_bowl([0.2, 2.0, 0.1]))
    monkeypatch.setattr(tune, "connect", lambda scheduler, workers: (None, None))
    bounds = [[0.1, 0.3], [0.5, 1.0], [0.05, 0.2]]
    off = {"chattering_index_max": None, "tde_margin": None}
    spec = {**FAST, "free": {"alpha": {"per_joint": bounds, "log": True}}, "trials": 96,
            "population": 8, "constraints": off}  # fmt: skip
    loaded = load_tune_spec(spec)
    assert loaded.trial_names == ("alpha.joint1", "alpha.joint2", "alpha.joint3")
    assert loaded.free[0].bounds() == [tuple(b) for b in bounds]
    run_tuning(spec, tmp_path / "out", progress=False)
    rows = _trials(tmp_path / "out")
    for j, (low, high) in enumerate(bounds):
        values = [float(r[f"alpha.joint{j + 1}"]) for r in rows]
        assert low <= min(values) and max(values) <= high, (j, min(values), max(values))
    best = json.loads((tmp_path / "out" / "best.json").read_text())["params"]
    for name, want in (("alpha.joint1", 0.2), ("alpha.joint2", 1.0), ("alpha.joint3", 0.1)):
        assert best[name] == pytest.approx(want, rel=0.1), (name, best[name])
    for value, match in (
        ({"per_joint": [[0.1, 0.3]] * 2}, "need 3 \\[low, high\\] pairs"),
        ({"per_joint": [[0.3, 0.1]] * 3}, "per_joint\\[0\\]: bounds \\[0.3, 0.1\\] are reversed"),
        ({"per_joint": [[0.0, 0.1]] * 3, "log": True}, "leave the schema's range"),
        ({"per_joint": [[0.1, 0.3]] * 3, "scale": "log"}, "alpha.scale: unknown"),
    ):
        with pytest.raises(ConfigError, match=match):
            load_tune_spec({**FAST, "free": {"alpha": value}})
    with pytest.raises(ConfigError, match="per_joint applies to per-joint"):
        load_tune_spec({**FAST, "free": {"phi": {"per_joint": [[0.1, 1.0]] * 3}}})


def _two_pendulums(tmp_path: Path, m1: float, m2: float) -> Path:
    """Two hinges on separate bodies of the world, no gravity: M = diag(m1, m2) everywhere
    (each joint's inertia is its armature alone: massless links but a tiny mass)."""
    model = tmp_path / "two.xml"
    model.write_text(
        '<mujoco><option gravity="0 0 0"/><worldbody>'
        f'<body><joint name="a" axis="0 0 1" armature="{m1}"/><inertial pos="0 0 0" '
        'mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/></body>'
        f'<body pos="1 0 0"><joint name="b" axis="0 0 1" armature="{m2}"/><inertial pos="0 0 0" '
        'mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/></body>'
        "</worldbody></mujoco>"
    )
    robot = tmp_path / "two.yaml"
    robot.write_text(
        f"/**/plant:\n  ros__parameters:\n    model: {model}\n    friction: none\n"
        "/**/controller:\n  ros__parameters:\n    joints: [a, b]\n    trajectory: hold\n"
        "    fotsmc_pid: {K: [30.0, 30.0], Kp: [0.2, 0.2], Ki: [0.2, 0.2], Kd: [0.2, 0.2], "
        "alpha: [0.1, 0.1], K1: [100.0, 100.0], second_tde: false}\n"
    )
    return robot


def test_the_margin_constraint_on_a_two_joint_arm_with_a_closed_form_bound(monkeypatch, tmp_path):
    """M = diag(m1, m2): the plain TDE's whole-arm margin is min_j 2 m_j / alpha_j (the
    extrapolating one's (4/3) m_j / alpha_j). A trial under margin 1 is infeasible by 1 -
    margin; on a bowl whose minimum breaks the bound, the tuned gains end at it (margin in
    [1, 1.1]) and tde robot check passes them."""
    import tde_control.experiments.tune as tune

    m1, m2 = 0.5, 0.05
    robot = _two_pendulums(tmp_path, m1, m2)
    spec = {"controller": "fotsmc_pid", "duration": 2.0, "robot": str(robot),
            "set": {"second_tde": False},
            "free": {"alpha": {"per_joint": [[0.01, 5.0], [0.001, 1.0]], "log": True}},
            "scenarios": [{"name": "hold"}], "population": 8, "trials": 96, "seed": 4,
            "constraints": {"chattering_index_max": None,
                            "torque_within_limits": False}}  # fmt: skip
    loaded = load_tune_spec(spec)
    assert loaded.tde_margin_min == 1.0  # the default
    for a1, a2 in ((0.5, 0.05), (1.5, 0.02), (0.1, 0.2)):
        point = {"alpha.joint1": a1, "alpha.joint2": a2}
        want = min(2 * m1 / a1, 2 * m2 / a2)
        assert loaded.tde_margin(point) == pytest.approx(want, rel=1e-6)
        ev = score(loaded, {"hold": {"diverged": False, "diverged_at": math.nan, "rms_sum": 0.1,
                                     "late_limit_ratio": 0.5, "chattering_index_max": 0.0}},
                   loaded.tde_margin(point))  # fmt: skip
        assert ev.violations["tde_margin"] == pytest.approx(max(0.0, 1.0 - want), rel=1e-6)
    second = load_tune_spec({**spec, "set": {"second_tde": True}})
    assert second.tde_margin({"alpha.joint1": 0.5, "alpha.joint2": 0.05}) == pytest.approx(4 / 3)
    # the bowl's minimum (alpha 2 m_j: margin 1 / 2) breaks the bound: the tuning stops at it
    monkeypatch.setattr(tune, "evaluate_points", _alpha_bowl([2 * m1 * 2, 2 * m2 * 2]))
    monkeypatch.setattr(tune, "connect", lambda scheduler, workers: (None, None))
    result = run_tuning(spec, tmp_path / "out", progress=False)
    best = json.loads((tmp_path / "out" / "best.json").read_text())
    assert result.best.feasible and 1.0 <= best["tde_margin"] <= 1.1, best["tde_margin"]
    assert "Whole-arm TDE margin" in (tmp_path / "out" / "report.md").read_text()
    from tde_control.experiments.robot_check import check_robot

    report = check_robot(tmp_path / "out" / "tuned.yaml", samples=50)
    assert report.errors == [] and report.margins["fotsmc_pid"] >= 1.0


def test_a_tuning_that_beats_no_start_or_is_all_infeasible_exits_1(monkeypatch, tmp_path, capsys):
    import tde_control.experiments.tune as tune

    monkeypatch.setattr(tune, "connect", lambda scheduler, workers: (None, None))
    spec = {**FAST, "free": {"alpha": [0.01, 1.0, "log"]}, "trials": 8,
            "constraints": {"chattering_index_max": None, "tde_margin": None}}  # fmt: skip
    path = tmp_path / "spec.yaml"
    # the start (alpha of config/controllers.yaml) is the bowl's minimum: nothing beats it
    start = load_tune_spec(spec).start()["alpha"]

    def at_the_start(s, points, client=None, scenarios=None):
        return [{sc.name: {"diverged": False, "diverged_at": math.nan, "late_limit_ratio": 0.5,
                           "rms_sum": 0.01 + math.log(p["alpha"] / start) ** 2,
                           "chattering_index_max": 0.0} for sc in s.scenarios}
                for p in points]  # fmt: skip

    monkeypatch.setattr(tune, "evaluate_points", at_the_start)
    path.write_text(yaml.safe_dump(spec))
    assert main(["tune", str(path), "--out", str(tmp_path / "a"), "--no-progress"]) == 1
    assert "no trial beat the starting point" in capsys.readouterr().err
    monkeypatch.setattr(tune, "evaluate_points", lambda s, points, client=None, scenarios=None: [
        {sc.name: {"diverged": True, "diverged_at": 0.1, "rms_sum": math.nan,
                   "late_limit_ratio": 0.5, "chattering_index_max": 0.0}
         for sc in s.scenarios} for p in points])  # fmt: skip
    assert main(["tune", str(path), "--out", str(tmp_path / "b"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "every trial is infeasible (the best violates divergence)" in err
    assert "**Every trial is infeasible.**" in (tmp_path / "b" / "report.md").read_text()
