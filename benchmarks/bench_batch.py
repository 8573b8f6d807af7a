"""The batched engine (issue 13): throughput against the batch size, memory, Dask scaling.

- ``bench_batch``: aggregate simulated seconds per wall second on one core at B = 1, 10, 100,
  1,000 and 10,000 (FOTSMC-PID with the paper's gains, Stribeck friction with per-run scale and
  payload, bounded memory, RK4), and the per-run speed-up over B = 1 measured in the same run;
  the peak memory of 10,000 runs held in one batch without traces (``bench_batch_memory``, a
  child process: its own high-water mark).
- ``bench_sweep_workers``: a 2,000-run sweep of 20 s runs with one and with two Dask workers.

``python benchmarks/run.py --only bench_batch`` (and ``--only bench_sweep_workers``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import ROOT, Result

SIZES = (1, 10, 100, 250, 1000, 10_000)
TARGET = ">= 40x per run over B = 1 at B = 1,000 (issue 13)"


def _runs(b: int, seed: int = 0) -> list:
    from tde_control.experiments.batch import LoopRun

    rng = np.random.default_rng(seed)
    return [
        LoopRun(payload=float(rng.uniform(0.0, 2.5)), friction_scale=float(rng.uniform(0.5, 2.0)))
        for _ in range(b)
    ]


def _throughput(b: int, duration: float) -> float:
    """Simulated seconds per wall second of ``b`` loops of ``duration`` s in one batch."""
    from tde_control.experiments.batch import simulate_batch

    runs = _runs(b)
    t0 = time.perf_counter()
    simulate_batch(runs, "fotsmc_pid", duration)
    return b * duration / (time.perf_counter() - t0)


_MEMORY_CHILD = """
import sys, time
sys.path.insert(0, {root!r})
import numpy as np
from tde_control.experiments.batch import LoopRun, simulate_batch

def status(key):  # /proc's high-water mark is per process image (ru_maxrss inherits the parent's)
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 1024

base = status("VmHWM")
rng = np.random.default_rng(0)
runs = [LoopRun(payload=float(rng.uniform(0, 2.5)), friction_scale=float(rng.uniform(0.5, 2)))
        for _ in range({runs})]
t0 = time.perf_counter()
r = simulate_batch(runs, "fotsmc_pid", {duration})
wall = time.perf_counter() - t0
print(base, status("VmHWM"), wall, int(r.metrics["diverged"].sum()))
"""


def _memory(runs: int, duration: float) -> tuple[float, float, float, int]:
    """(RSS after imports, peak RSS, wall, diverged) of a child running one batch (MiB, s)."""
    code = _MEMORY_CHILD.format(root=str(ROOT), runs=runs, duration=duration)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=3600).stdout.split()  # fmt: skip
    return float(out[0]), float(out[1]), float(out[2]), int(out[3])


def bench_batch(quick: bool) -> list[Result]:
    """Throughput per batch size; B = 1 is measured first and last (the machine's speed drifts)
    and the speed-ups are against the mean of the two."""
    sizes = (1, 10) if quick else SIZES
    results = []
    rates: dict[int, float] = {}
    durations = {b: 0.1 if quick else (20.0 if b <= 1000 else 2.0) for b in sizes}
    first = _throughput(1, durations[1])
    for b in sizes[1:]:
        rates[b] = _throughput(b, durations[b])
    last = _throughput(1, durations[1])
    rates[1] = 0.5 * (first + last)
    for b in sizes:
        duration = durations[b]
        speedup = rates[b] / rates[1]
        note = f"{b * duration / rates[b]:.1f} s wall for {b} runs, one core"
        if b == 1:
            note += f"; {first:.1f} and {last:.1f} sim-s/s before and after the others"
        results.append(
            Result(
                f"batched engine, B = {b}, FOTSMC-PID, Stribeck, {duration:g} s runs", 0, 0, 0, 0,
                1, TARGET, value=f"{rates[b]:.1f} sim-s/s, {speedup:.1f}x per run over B = 1",
                note=note,
            )
        )  # fmt: skip
    return results


def bench_batch_memory(quick: bool) -> list[Result]:
    """Peak resident memory of a child process that holds every run in one batch."""
    runs = 100 if quick else 10_000
    base, peak, wall, diverged = _memory(runs, 0.1 if quick else 1.0)
    return [
        Result(
            f"memory of {runs:,} runs in one batch, no traces", 0, 0, 0, 0, 1,
            "<= 200 MB for 10,000 runs (issue 13)", value=f"peak RSS {peak:.0f} MiB",
            note=f"{base:.0f} MiB after imports; {wall:.1f} s for 1 s of every run; "
            f"{diverged} diverged; independent of the run length (no traces)",
        )
    ]  # fmt: skip


def bench_sweep_workers(quick: bool) -> list[Result]:
    """The same sweep (payload x friction scale, the paper's gains, 20 s runs) on one and on
    two LocalCluster workers; each figure is the whole ``run_sweep`` wall time."""
    from tde_control.experiments.sweep import run_sweep

    n = 8 if quick else 2000
    duration = 0.2 if quick else 20.0
    spec = {
        "controller": "fotsmc_pid",
        "duration": duration,
        "set": {"effort_limits": [97.6, 186.4, 89.4]},
        "random": {"n": n, "seed": 1, "payload": {"uniform": [0.0, 2.5]},
                   "friction_scale": {"uniform": [0.5, 2.0]}},
    }  # fmt: skip
    walls = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "spec.json")
        path.write_text(json.dumps(spec))
        for workers in (1, 2):
            t0 = time.perf_counter()
            run_sweep(path, Path(tmp, f"out{workers}"), workers=workers, progress=False)
            walls[workers] = time.perf_counter() - t0
        same = (
            Path(tmp, "out1", "results.csv").read_bytes()
            == Path(tmp, "out2", "results.csv").read_bytes()
        )
    ratio = walls[1] / walls[2]
    return [
        Result(
            f"sweep of {n} runs of {duration:g} s, {w} worker(s)", 0, 0, 0, 0, 1,
            ">= 1.6x with 2 workers on 2 cores (issue 13)", value=f"{walls[w]:.1f} s wall",
            note=f"{n * duration / walls[w]:.0f} sim-s/s",
        )
        for w in (1, 2)
    ] + [
        Result(
            f"sweep of {n} runs: 2 workers / 1 worker", 0, 0, 0, 0, 1,
            ">= 1.6x with 2 workers on 2 cores (issue 13)", value=f"{ratio:.2f}x",
            note=f"results.csv {'identical' if same else 'DIFFERENT'}; {os.cpu_count()} cores",
        )
    ]  # fmt: skip
