"""``tde sweep`` on Dask (issue 13, item 5): the same rows whatever the batches, the workers or
the cluster; a killed worker costs only time; Ctrl-C keeps the finished batches and
``--resume`` runs the others; bad input is one line, exit 2, nothing written.

Isolation: every cluster is on 127.0.0.1 with a free port, started and ended by the test (the
embedded LocalCluster by ``run_sweep`` itself; ``dask scheduler`` / ``dask worker`` processes
here, ended by PID).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from child_signals import interruptible  # test/child_signals.py

from tde_control.experiments.sweep import run_sweep
from tde_control.experiments.sweep_spec import load_sweep_spec

SPEC = {
    "controller": "fotsmc_pid",
    "duration": 0.3,
    "set": {"second_tde": False},
    "grid": {"payload": [0.0, 2.5], "friction_scale": [0.5, 2.0]},
    "random": {"n": 2, "seed": 4, "noise_sd_qd": {"uniform": [0.0, 1e-3]}},
}
DASK = Path(sys.executable).with_name("dask")


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "spec.yaml"
    path.write_text(yaml.safe_dump(SPEC, sort_keys=False))  # the grid keeps its order
    return path


@pytest.fixture(scope="module")
def reference(spec_file: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    """``results.csv`` of one LocalCluster worker, one batch."""
    out = tmp_path_factory.mktemp("ref") / "out"
    run_sweep(spec_file, out, workers=1, batch_size=8, progress=False)
    return (out / "results.csv").read_text()


def test_results_have_a_row_per_run_and_the_files(spec_file: Path, reference: str, tmp_path):
    lines = reference.splitlines()
    assert lines[0].startswith("run,payload,friction_scale,noise_sd_qd,rms_joint1")
    assert [int(ln.split(",")[0]) for ln in lines[1:]] == list(range(8))
    spec = load_sweep_spec(spec_file)
    assert len(spec.runs) == 8


def test_rows_are_the_reference_metrics_of_each_run_alone(spec_file: Path, reference: str):
    """The batched engine's running metrics equal simulate + tracking_metrics + compute_metrics
    of every run on its own (to rounding)."""
    import csv
    import io

    import numpy as np

    from tde_control.analysis.metrics import compute_metrics
    from tde_control.experiments.running_metrics import LATE_FROM
    from tde_control.experiments.sim import simulate, tracking_metrics

    spec = load_sweep_spec(spec_file)
    rows = list(csv.DictReader(io.StringIO(reference)))
    for run, row in zip(spec.runs, rows, strict=True):
        r = simulate(**run.simulate_kwargs(spec.controller, spec.duration))
        m = tracking_metrics(r)
        full = compute_metrics(r.t, r.error, r.tau_cmd, spec.duration)
        expected = {
            "rms_sum": m["rms_sum"],
            "rms_second_half_sum": sum(m["rms_second_half"]),
            "peak_torque_max": max(m["peak_torque"]),
            "chattering_index_max": (
                float(np.nanmax(full["chattering_index"]))
                if np.isfinite(full["chattering_index"]).any()
                else None  # 0.3 s runs: nothing after the chattering span's start (1 s)
            ),
            "settling_time_max": float(np.max(full["settling_time"])),
            **{f"rms_joint{k + 1}": m["rms"][k] for k in range(3)},
            "peak_applied_max": float(np.max(np.abs(r.tau_applied))),
            "peak_torque_late_max": (  # |command| after LATE_FROM s: none in 0.3 s runs
                float(np.max(np.abs(r.tau_cmd[r.t >= LATE_FROM])))
                if np.any(r.t >= LATE_FROM)
                else None
            ),
            "late_limit_ratio": None,  # relative to drive limits, which the spec does not set
        }
        for key, value in expected.items():
            if value is None or np.isnan(value):
                assert row[key] == "", key
                continue
            assert float(row[key]) == pytest.approx(value, rel=1e-12, abs=1e-15), key
        assert row["diverged"] == "false" and row["saturated_fraction"] == ""


def test_same_rows_whatever_the_batch_size_and_workers(spec_file: Path, reference: str, tmp_path):
    out = tmp_path / "out"
    result = run_sweep(spec_file, out, workers=2, batch_size=3, progress=False)
    assert (out / "results.csv").read_text() == reference
    assert result.batches_run == 3
    assert {p.name for p in out.iterdir()} == {
        "batches", "figures", "results.csv", "spec.yaml", "summary.md"
    }  # fmt: skip
    assert "| rms_sum |" in (out / "summary.md").read_text()
    assert (out / "figures" / "rms_sum_payload_x_friction_scale.png").stat().st_size > 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=open(log, "wb"), stderr=subprocess.STDOUT)


def _wait_port(port: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return
        except OSError:
            time.sleep(0.2)
    pytest.fail(f"no dask scheduler on 127.0.0.1:{port} after {timeout:g} s")


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)


def test_a_real_dask_cluster_gives_the_same_rows_and_survives_a_killed_worker(
    spec_file: Path, reference: str, tmp_path: Path
) -> None:
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; one worker is
    SIGKILLed (by its PID) after the first batch: the sweep completes, every run once."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                     "--no-dashboard"], tmp_path / "scheduler.log")]  # fmt: skip
    try:
        _wait_port(port)
        for i in range(2):
            procs.append(_start(
                [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1",
                 "--no-dashboard", "--host", "127.0.0.1"], tmp_path / f"worker{i}.log",
            ))  # fmt: skip
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        killed = []

        def kill_one(done: int) -> None:
            if done == 1 and not killed:
                os.kill(procs[1].pid, signal.SIGKILL)
                killed.append(procs[1].pid)

        out = tmp_path / "out"
        run_sweep(spec_file, out, scheduler=address, batch_size=1, progress=False,
                  on_batch=kill_one)  # fmt: skip
        assert killed and procs[1].wait(10) == -signal.SIGKILL
        assert (out / "results.csv").read_text() == reference
    finally:
        _stop(procs)


def _tde(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tde_control.cli", *args],
        cwd=cwd, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip


def test_sigint_keeps_finished_batches_and_resume_runs_the_rest(
    spec_file: Path, reference: str, tmp_path: Path
) -> None:
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group (our own child's new
    session: the CLI, the scheduler and the worker processes). One line, exit 130, no Dask
    traceback or log noise, within a few seconds (issue 23, item 3; measured in the log)."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tde_control.cli", "sweep", str(spec_file), "--out", str(out),
         "--workers", "1", "--batch-size", "1", "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=interruptible,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out.exists() and any((out / "batches").glob("batch_*.csv"))):
        assert time.monotonic() < deadline and proc.poll() is None, "no batch finished"
        time.sleep(0.05)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # the group of the session we started
    _, err = proc.communicate(timeout=60)
    elapsed = time.monotonic() - sent
    print(f"exit {proc.returncode} {elapsed:.2f} s after Ctrl-C")
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith("--resume runs the others"), err
    assert elapsed < 5.0  # ~1 s here on an idle machine; bounded loosely under load
    kept = {p.name for p in (out / "batches").glob("batch_*.csv")}
    assert 1 <= len(kept) < 8 and not (out / "results.csv").exists()
    again = _tde("sweep", str(spec_file), "--out", str(out), "--resume", "--workers", "1",
                 "--batch-size", "1", "--no-progress", cwd=tmp_path)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert f"{len(kept)} kept" in again.stdout
    assert (out / "results.csv").read_text() == reference  # every run once, the same rows


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("non_empty_out", "exists and is not empty (use --resume to continue it)"),
        ("unreachable", "--scheduler tcp://127.0.0.1:9: unreachable"),
        ("bad_spec", "sweep spec: grid.Kx: unknown name"),
        ("resume_other", "is another sweep's spec than this one"),
        ("batch_size", "--batch-size 0"),
    ],
)
def test_bad_input_is_one_line_exit_2_nothing_written(
    spec_file: Path, tmp_path: Path, case: str, match: str
) -> None:
    out = tmp_path / "out"
    spec = spec_file
    extra: list[str] = []
    if case == "non_empty_out":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    elif case == "unreachable":
        extra = ["--scheduler", "tcp://127.0.0.1:9"]
    elif case == "bad_spec":
        spec = tmp_path / "bad.yaml"
        spec.write_text(yaml.safe_dump({**SPEC, "grid": {"Kx": [1.0]}}))
    elif case == "resume_other":
        out.mkdir()
        (out / "spec.yaml").write_text(yaml.safe_dump({**SPEC, "duration": 9.0}))
        extra = ["--resume"]
    elif case == "batch_size":
        extra = ["--batch-size", "0"]
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    r = _tde("sweep", str(spec), "--out", str(out), "--no-progress", *extra, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], r.stderr
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_summary_and_figures_are_readable(spec_file: Path, reference: str, tmp_path, monkeypatch):
    """Issue 23, item 7: axis labels with units, tick labels inside the figure, the heat map's
    spread relative to its mean in the title; summary columns without any value say why;
    best/worst tables with 4 significant digits."""
    import csv
    import io

    import numpy as np
    from matplotlib.figure import Figure

    from tde_control.experiments import sweep

    spec = load_sweep_spec(spec_file)
    rows = list(csv.DictReader(io.StringIO(reference)))
    seen = []
    original = Figure.savefig

    def record(fig, path, **kw):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes[:1]:
            labels = [t.get_window_extent(renderer) for t in ax.get_yticklabels() if t.get_text()]
            seen.append((ax.get_xlabel(), ax.get_ylabel(), ax.get_title(),
                         min(b.x0 for b in labels) >= 0))  # fmt: skip
        return original(fig, path, **kw)

    monkeypatch.setattr(Figure, "savefig", record)
    sweep._figures(spec, rows, tmp_path)
    assert seen[0][:2] == ("payload (kg)", "rms_sum, whole run (rad)") and seen[0][3]
    assert seen[1][0] == "friction_scale (dimensionless)" and seen[1][3]
    heat = seen[-1]
    assert heat[:2] == ("payload (kg)", "friction_scale (dimensionless)")
    cells: dict = {}
    for r in rows:  # the heat map's cells: the mean over the random draws of a grid point
        cells.setdefault((r["payload"], r["friction_scale"]), []).append(float(r["rms_sum"]))
    y = np.array([np.mean(v) for v in cells.values()])
    assert f"spread (max - min) / mean = {(y.max() - y.min()) / y.mean():.2%}" in heat[2]
    text = sweep._summary(spec, rows)
    assert "| saturated_fraction | n/a [^none] |" in text
    assert "they need effort_limits, which no run set" in text
    best = [ln for ln in text.splitlines() if ln.startswith("| 0 |") or ln.startswith("| 1 |")]
    assert best and all(len(c.strip()) <= 10 for ln in best for c in ln.split("|")[2:-2])
