"""Benchmark suite of tde_control: ``python benchmarks/run.py [--quick] [--out PATH]``.

Each benchmark times a piece of the project many times and reports the median and spread per
call; the results are written as a Markdown table (by default to docs/PERFORMANCE.md) together
with the machine and the command that produced them. Benchmarks are not tests: CI does not run
them, but ``--quick`` (a few hundred repetitions) is exercised by the test suite so the suite
stays runnable.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from bench_action import bench_action
from bench_analysis import bench_analysis, bench_bag_reading
from bench_arms import bench_arms
from bench_batch import bench_batch, bench_batch_memory, bench_sweep_workers
from bench_fractional import bench_fractional
from bench_latency import bench_latency
from bench_ros import bench_realtime_loop, bench_recorder, bench_ros_loop
from bench_sensing import bench_sensing
from bench_soak import bench_soak
from bench_startup import bench_startup
from harness import ROOT, Result, summarize, time_calls
from profile_node import bench_profile


def bench_machine_reference(quick: bool) -> list[Result]:
    """How fast the machine is at the time of the run: the two kinds of work a control step is
    made of, a numpy ufunc on a 3-vector and a Python float expression. The speed of this
    shared 2-vCPU machine varies by up to ~1.8x between runs (docs/PERFORMANCE.md, notes),
    so the other figures are to be read against these."""
    n = 2000 if quick else 100_000
    a, b = np.ones(3), np.full(3, 2.0)
    x, y = 1.5, 2.5
    return [
        summarize("machine reference: numpy a * b on 3 elements", time_calls(lambda: a * b, n,
                  n // 10), "reference (the speed of the machine now)"),
        summarize("machine reference: Python float x * y + x / y", time_calls(
            lambda: x * y + x / y, n, n // 10), "reference (the speed of the machine now)"),
    ]  # fmt: skip


def bench_plant_step(quick: bool) -> list[Result]:
    """One RK4 step of the PUMA 560 plant (4 forward-dynamics evaluations), with and without
    Stribeck friction, and the same RK4 step with the Robotics Toolbox's forward dynamics."""
    from sim_plant.friction import StribeckFriction
    from sim_plant.simulator import Simulator

    n = 300 if quick else 20_000
    tau = np.array([1.0, -37.0, 0.3])
    results = []
    medians = {}
    for label, friction in (("none", None), ("stribeck", StribeckFriction())):
        sim = Simulator() if friction is None else Simulator(friction=friction)
        samples = time_calls(lambda sim=sim: sim.step(tau), n, warmup=n // 10)
        medians[label] = float(np.median(samples))
        results.append(
            summarize(f"plant RK4 step, friction={label}", samples, "median <= 40 us (issue 2)")
        )
    results += _rtb_plant_step(n // 10, tau, medians["stribeck"])
    return results


def _rtb_plant_step(n: int, tau: np.ndarray, ours_us: float) -> list[Result]:
    """The plant step computed with roboticstoolbox-python: the same classic RK4 step of h =
    1 ms, each stage ``Puma560().accel(q, qd, tau)`` (its C recursive Newton-Euler, with the
    model's own motor inertia and viscous + Coulomb friction), on its 6-joint DH model with
    joints 4-6 at rest and unloaded. Not our model (the toolbox uses Corke's parameter set and
    6 links): the figure is what a Python user pays for a PUMA 560 step with that library."""
    target = "report, as a ratio to our Stribeck step (issue 6)"
    try:
        import roboticstoolbox as rtb
    except ImportError:
        return [
            Result("RTB Puma560 RK4 step (roboticstoolbox-python)", 0, 0, 0, 0, 0, target,
                   value="not installed", note="pip install -e '.[bench]' (make bench does)")
        ]  # fmt: skip
    robot = rtb.models.DH.Puma560()
    h = 1e-3
    state = {"q": np.array([0.0, 0.5, -0.5, 0.0, 0.0, 0.0]), "qd": np.zeros(6)}
    u = np.concatenate((tau, np.zeros(3)))
    accel = robot.accel

    def rk4() -> None:
        q, qd = state["q"], state["qd"]
        a1 = accel(q, qd, u)
        a2 = accel(q + 0.5 * h * qd, qd + 0.5 * h * a1, u)
        a3 = accel(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, u)
        a4 = accel(q + h * (qd + 0.5 * h * a2), qd + h * a3, u)
        state["q"] = q + h * qd + h * h / 6.0 * (a1 + a2 + a3)
        state["qd"] = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)

    samples = time_calls(rk4, n, warmup=max(1, n // 10))
    median = float(np.median(samples))
    return [
        summarize(f"RTB {rtb.__version__} Puma560 RK4 step (4 x accel)", samples, target),
        Result(
            "RTB Puma560 RK4 step / our plant RK4 step (Stribeck), same run", 0, 0, 0, 0, 1,
            target, value=f"{median / ours_us:.1f}x",
            note=f"{median:.0f} us vs {ours_us:.1f} us; 6-joint DH model vs our 3-joint AKB model",
        )
    ]  # fmt: skip


def bench_controller_step(quick: bool) -> list[Result]:
    """One control step of each law (acceleration estimate, TDE, fractional terms) after 1 s,
    20 s and 600 s of history, with the config's fractional memory (bounded). The history
    beyond the first second is loaded with ``seed`` (the laws' bulk history load), not stepped."""
    from tde_control.control.laws import make_law
    from tde_control.control.trajectory import PaperTrajectory

    traj = PaperTrajectory()
    history = (1000, 2000) if quick else (1000, 20_000, 600_000)
    n = 200 if quick else 2000
    q0 = np.array([0.1, 0.05, 0.1])
    tau = np.ones(3)
    results = []
    for name in ("fotsmc_pid", "fotsmc", "afontsmc", "pd"):
        for k0 in history:
            law = make_law(name)
            k_seed = k0 - 1000
            if k_seed > 0:
                errors = 1e-3 * np.sin(0.01 * np.arange(k_seed))[:, None] * np.ones(3)
                law.seed(errors)
            for k in range(max(k_seed, 0), k0):
                law.step(q0 + 1e-3 * np.sin(0.01 * k), np.zeros(3), traj.evaluate(k * 1e-3), tau)
            ks = iter(range(k0, k0 + n + n // 10))

            def one(law=law, ks=ks):
                k = next(ks)
                law.step(q0 + 1e-3 * np.sin(0.01 * k), np.zeros(3), traj.evaluate(k * 1e-3), tau)

            results.append(
                summarize(
                    f"controller step {name}, at t = {k0 / 1000:g} s",
                    time_calls(one, n, warmup=n // 10),
                    "FOTSMC-PID median <= 40 us at any history length (issue 6)",
                )
            )
    return results


def bench_closed_loop(quick: bool) -> list[Result]:
    """In-process closed loop (plant + law + reference), as a multiple of real time."""
    from tde_control.experiments.sim import simulate

    duration = 1.0 if quick else 20.0
    results = []
    for name in ("fotsmc_pid", "fotsmc", "afontsmc"):
        simulate(name, "stribeck", 0.05)  # kernels loaded (or compiled) outside the timing
        t0 = time.perf_counter()
        simulate(name, "stribeck", duration)
        wall = time.perf_counter() - t0
        results.append(
            Result(
                f"in-process loop {name}, {duration:g} s, Stribeck", 0, 0, 0, 0, 1,
                ">= 20x real time (issue 6)", note=f"{wall:.2f} s wall",
                value=f"{duration / wall:.1f}x real time",
            )
        )  # fmt: skip
    return results


BENCHMARKS: list[Callable[[bool], list[Result]]] = [
    bench_machine_reference,
    bench_plant_step,
    bench_controller_step,
    bench_closed_loop,
    bench_arms,
    bench_batch,
    bench_batch_memory,
    bench_sweep_workers,
    bench_fractional,
    bench_analysis,
    bench_bag_reading,
    bench_ros_loop,
    bench_realtime_loop,
    bench_recorder,
    bench_latency,
    bench_soak,
    bench_profile,
    bench_startup,
    bench_action,
    bench_sensing,
]


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.system()} {platform.release()}"
    )


# The targets of issue 6 (and 7's long runs), checked on the figures of the run: (target, rows
# by name, the number in the row — "median" or a regex on its value —, test on that number).
TARGETS: list[tuple[str, str, str, Callable[[float], bool]]] = [
    ("controller step FOTSMC-PID, median <= 40 us at every history length",
     r"^controller step fotsmc_pid, at t", "median", lambda x: x <= 40.0),
    ("in-process loop >= 20x real time", r"^in-process loop", r"^([\d.]+)x", lambda x: x >= 20.0),
    ("lock-step with FOTSMC-PID >= 0.85 of PD on the same executor (single, events)",
     r"^ROS lock-step, fotsmc_pid,", r"([\d.]+) of PD", lambda x: x >= 0.85),
    ("recorder: zero loss at 3,000 messages/s", r"^recorder, ", r"^lost (\d+)", lambda x: x == 0),
    ("recorder: CPU share with 0.5 s chunks within +20 % of size-only chunks",
     r"^recorder CPU share, ", r"^([\d.]+)$", lambda x: x <= 1.2),
    ("bounded GL: cost at t = 3600 s within 1.2x of t = 1 s", r"^bounded GL step cost, ",
     r"^([\d.]+)$", lambda x: x <= 1.2),
    ("bounded GL: <= 1e-7 of the signal's scale from full memory over 60 s",
     r"^bounded vs full, ", r"^([\d.e+-]+)$", lambda x: x <= 1e-7),
    ("batched engine: >= 40x per run over B = 1 at B = 1,000", r"^batched engine, B = 1000,",
     r"([\d.]+)x per run", lambda x: x >= 40.0),
    ("10,000 runs without traces: <= 200 MB", r"^memory of 10,000 runs",
     r"peak RSS ([\d.]+) MiB", lambda x: x <= 200.0 / 1.048576),
    ("sweep: 2 workers >= 1.6x one worker", r"^sweep of \d+ runs: 2 workers",
     r"^([\d.]+)x", lambda x: x >= 1.6),
    ("long runs: no command lost", r"^soak ", r"lost (\d+)", lambda x: x == 0),
    ("long runs: controller RSS grows < 10 MB", r"^soak ",
     r"RSS ([\d.]+) -> ([\d.]+) MiB", lambda x: x < 10.0 / 1.048576),
    ("issue 22: real-time loop <= 0.1 % periods without a fresh command (defaults; "
     "deployment.md settings)", r"^real-time loop, plant \+ controller", r"^([\d.]+) % stale",
     lambda x: x <= 0.1),
    ("issue 22: real-time loop round trip p99 <= 500 us", r"^real-time loop, plant \+ controller",
     r"stale; \d+ / (\d+) us", lambda x: x <= 500.0),
    ("issue 22: real-time loop controller callback p50 <= 80 us",
     r"^real-time loop, plant \+ controller", r"us; (\d+) / \d+ us$", lambda x: x <= 80.0),
    ("issue 22: lock-step FOTSMC-PID >= 2,000 steps/s (single, events)",
     r"^ROS lock-step, fotsmc_pid,", r"^(\d+) steps/s", lambda x: x >= 2000.0),
]  # fmt: skip


def check_targets(results: list[Result]) -> list[tuple[str, str, str]]:
    """``(target, figures, verdict)`` for each of :data:`TARGETS` that has rows in the run."""
    out = []
    for target, name_rx, number, test in TARGETS:
        rows = [r for r in results if re.search(name_rx, r.name)]
        values = []
        for r in rows:
            if number == "median":
                values.append((r.name, r.median_us, f"{r.median_us:.1f} us"))
                continue
            m = re.search(number, r.value)
            if m is None:
                continue
            groups = [float(g) for g in m.groups()]
            x = groups[1] - groups[0] if len(groups) == 2 else groups[0]  # growth: end - start
            values.append((r.name, x, m.group(0)))
        if not values:
            continue
        missed = [v for v in values if not test(v[1])]
        verdict = "met" if not missed else f"missed in {len(missed)} of {len(values)}"
        out.append((target, "; ".join(f"{text}" for _, _, text in values), verdict))
    return out


ISSUE_30 = [  # (target, measured, command, verdict) on 2026-12-22; rendered into the notes
    (
        "controller callback p50 / p99 with a goal running and without, A/B in one run: "
        "within noise",
        "the `bench_action` rows of the whole-loop figures above; two runs: p50 / p99 190 / "
        "338 and 173 / 310 us without a goal, 180 / 233 and 182 / 252 us with one: the p50 "
        "within 10 us either way, the p99 not higher (the spread of one run's no-goal rounds "
        "24-90 us)",
        "`python benchmarks/run.py --only bench_action`",
        "met",
    ),
    (
        "the set-up's first build of control_msgs on 2 cores",
        "**18 s** (configure 4 s, build and install; 23 s for the whole `make` step), 164 "
        "files, 3.0 MB; a second set-up builds nothing (`make --question` true, a test)",
        "`rm -rf build/control_msgs .venv/.control_msgs-installed && time make "
        ".venv/.control_msgs-installed`",
        "measured",
    ),
    (
        "the suite on a clean clone (~10 min on 2 cores)",
        "**1,060 passed, none re-run, 9 min 34 s of tests**, 10 min 39 s with set-up (its "
        "control_msgs build 18 s); the action's tests 25 s of it",
        "`make test` on a clean clone",
        "met within the ~",
    ),
]


ISSUE_29 = [  # (target, measured, command, verdict) on 2026-12-22; rendered into the notes
    (
        "restarts: 20 lock-step plants beside a busy process, 0 divergences, each run equal to "
        "its in-process run to 1e-9 rad",
        "**20 of 20 equal, 0 divergences**; before the fix plant 4 of 20 diverged (and 1 of 8 "
        "in the issue's reproduction: q ~ 1e120 rad, 2.4e6 N m at t = 0.045 s)",
        "`pytest test/ros/test_restarts.py -k twenty`",
        "met",
    ),
    (
        "`runtime_changes:=false` starts with both `autostart` values",
        "starts (it exited 2 with autostart), every read-only parameter set from a file",
        "`pytest test/ros/test_trajectories.py -k runtime_changes`",
        "met",
    ),
    (
        "real-time loop with the defaults: <= 0.1 % stale, round trip p99 <= 500 us",
        "**0.51 % stale** (60 s; 0.26-0.27 % in two 20 s runs; 13.0-18.8 % before), round "
        "trip p50 / p99 397 / 738 us, callback p50 / p99 284 / 543 us, 0 lost: the events "
        "executor is the default; with docs/deployment.md's core and priority 0.07 %, 283 / "
        "442 us, callback 159 / 266 us",
        "`python benchmarks/run.py --only bench_realtime_loop`",
        "missed (30x closer)",
    ),
    (
        "a 10 ms `tde sim` as a whole process within 1.5x of 930c438",
        "**0.33 s against 0.25 s (1.32x)**, 1.03 s before: the kernels run as Python for "
        "short runs (the same bits), numba not imported",
        "`python benchmarks/run.py --only bench_startup`",
        "met",
    ),
    (
        "a 20 s `tde sim` as a whole process >= 2x faster than 930c438",
        "1.74 s against 1.92 s (1.10x): inside the process the run is 2.2x faster, but numba's"
        " import (0.3 s, 0.23 of it its BLAS check importing scipy.linalg) and the loading of "
        "its cached code (0.5 s) are paid by every process that compiles",
        "the same",
        "missed",
    ),
    (
        "a node ready (parameters declared, subscribed) within 0.5 s of its process start",
        "recorder 0.32 s, plant 0.51 s, controller 0.61 s (imports 0.34 s, rclpy's logger "
        "finding its caller's source for the first lines ~0.07 s, parameters and configure "
        "0.1 s each); 0.9-1.3 s before",
        "the same",
        "met for the recorder, within 0.02 s for the plant, missed for the controller",
    ),
    (
        "the suite <= 6 min of tests on a clean clone",
        "**8 min 59 s and 9 min 30 s of tests** on two clean clones on 2026-12-22 (9 min 49 s "
        "and 10 min 20 s with set-up), 1,011 and 1,012 tests, none re-run (no flaky mark is "
        "left; the ROS tests also passed under a CPU hog); 11 min 2 s for 982 before: the ROS"
        " tests ~320 s (their nodes start 0.3-0.5 s sooner; the new restart campaign 45 s and"
        " interrupt table 30 s), the rest ~210 s (numba not loaded by the short runs)",
        "`make test` on a clean clone",
        "missed",
    ),
]


ISSUE_22 = [  # (target, measured, command, verdict) on 2026-12-18; rendered into the notes
    (
        "real-time loop with the defaults: <= 0.1 % stale, round trip p99 <= 500 us, "
        "callback p50 / p99 <= 80 / 250 us, 0 lost",
        "13.0-18.8 % stale, round trip p99 861-992 us, callback p50 312-395 / p99 "
        "773-1248 us, 0 lost (three 60 s runs; the 13.0 % one with the machine reference at"
        " 0.6 us, the others at 1.1-1.2 us)",
        "`python benchmarks/run.py --only bench_realtime_loop`",
        "missed",
    ),
    (
        "the same with docs/deployment.md's settings",
        "**0.03-0.12 % stale, round trip p99 476-545 us** (491 us in the run at 0.03 %),"
        " callback p50 199-247 / p99 315-360 us, 0 lost",
        "the same (second row)",
        "stale and round trip at the target, callback missed",
    ),
    (
        "lock-step FOTSMC-PID >= 2,000 steps/s",
        "**2,677 on the events executor**, 1,772 on the single-threaded one (the default),"
        " medians of 5 x 10 s with the machine reference at 0.6 us; 1,868 / 1,346 in an"
        " earlier run at 1.1-1.2 us",
        "`--only bench_ros_loop`",
        "met with `executor:=events`, missed with the default",
    ),
    (
        "single run >= 2x 930c438",
        "**2.20x** (2.36 s against 5.18 s for 60 s of FOTSMC-PID under Stribeck, median"
        " of 7 interleaved rounds; this tree's rounds 2.19-4.00 s; two runs of 5 rounds gave"
        " 1.87x and 2.26x: met by the median, not by every round on this shared machine;"
        " 1.17x before the laws were compiled, 1.54-1.61x before the engine's step check was)",
        "`python benchmarks/ab_single_run.py --rounds 7`",
        "met (median)",
    ),
    (
        "no law step slower than before",
        "FOTSMC-PID 0.38-0.60x (19 us against 31-51 us in two A/Bs of 3 and 6 "
        "interleaved rounds against eca7233), FOTSMC 0.53x, AFONTSMC 0.96-0.98x, PD "
        "0.99-1.00x",
        "`python benchmarks/ab_controller_step.py OTHER_TREE --rounds 6`",
        "met",
    ),
    (
        "tuning of config/tuning/fotsmc_pid.yaml <= 8 min, best within 1 % of 0.03782",
        "**5.6 min** (336 s; 7.3 min before the step check), best 0.0378922 rad, trial 3740"
        " both times (+0.2 %; docs/tuning.md: why its gains"
        " differ from config/tuned)",
        "`/usr/bin/time tde tune config/tuning/fotsmc_pid.yaml --out DIR`",
        "met",
    ),
    (
        "batched engine at B = 1,000 >= 2x 259 sim-s/s",
        "**732 sim-s/s** (B = 1: 24.7, was 7.7: the running metrics and the step check compiled)",
        "`--only bench_batch`",
        "met",
    ),
    (
        "suite <= 6 min on a clean clone",
        "11 min 2 s of tests on a clean clone on 2026-12-22 (12 min 1 s with set-up; 11 min 3 s"
        " to 11 min 57 s on five clean clones before): the ROS integration tests 348 s, 416 s in a"
        " run right after with Fast DDS's default 3 s announcement period (config/dds/"
        "fast_discovery.xml: 0.25 s), the benchmarks' quick-mode smoke test 86 s (121 s before;"
        " ~160 s where py-spy is installed), all the rest ~200 s",
        "`make test`",
        "missed",
    ),
]


# What the figures above cannot say by themselves (measured while building the suite).
NOTES = """
## Notes

- **The machine's speed varies.** This is a shared 2-vCPU virtual machine: within one session
  (2026-12-13) the same code measured 20-34 us for the plant step and 24-52 us for the
  FOTSMC-PID step, at different times. The two "machine reference" rows at the top time a numpy
  ufunc on a 3-vector and a Python float expression at the start of the run: read the other
  figures against them. Per-call figures are medians over thousands of calls; the ROS rates are
  medians of interleaved repeated runs; the bounded-memory cost ratio is timed in alternating
  blocks, so that a drift of the machine's speed affects both sides alike.
- **Controller step and in-process loop (where the time goes).** FOTSMC-PID's and FOTSMC's
  element-wise arithmetic (eqs. 15-31) runs in two compiled kernels per step since issue 22
  (`_surface` and `_torque` in `tde_control/control/laws/fotsmc_pid.py`: ~2 us each with their
  Python call; it was ~40 numpy operations on 3-vectors, ~0.5-0.7 us each). What is left of a
  FOTSMC-PID step is Python around them: the TDE front end (acceleration estimate + TDE, ~6 us)
  and the bounded Grünwald-Letnikov step (~8 us with its input check and backward difference).
  The in-process loop adds the plant's RK4 step (compiled, `tde_control/compiled.py`: ~4 us
  with its Python call, ~21 us on Python floats before), the reference (~2 us) and the
  engine's bookkeeping (the recorded traces, the stop flags; the divergence check of a step is
  one compiled call, `_sound` in `tde_control/experiments/batch.py`, since it cost ~4 us in
  four numpy reductions, and the flags are counted with `count_nonzero`, ~0.2 us against
  ~1.5 us for `.any()`'s Python wrapper on one run). The profile rows
  ("profile: in-process loop", py-spy) give the shares. (py-spy's share for compiled code,
  which runs without the GIL, overstates it: timed directly, `BatchSimulator.step` of one run
  takes 3.0 us of a ~60 us step; cProfile gives it 10 %.) AFONTSMC and PD stay numpy.
- **Lock-step rate.** The loop's cost is the ROS plumbing: two publish/take pairs per step, the
  rclpy executor's wait set and dispatch. In the controller's profile ("profile: controller
  node") the law is a few percent of the samples, waiting and dispatching most of the rest. The
  law's own extra cost over PD (the controller-step rows: ~22 us for FOTSMC-PID) predicts a
  FOTSMC-PID/PD ratio of 0.9-0.95 at 2,000-4,000 steps/s, but repeated runs of the *same* law
  spread by a factor of up to 2 on this shared machine (the "runs" column), and the laws do not
  even come out in the order of their cost (FOTSMC, the cheapest, above PD). The ratio of
  medians over interleaved runs measured 0.68-0.95 for FOTSMC-PID in this session: the 0.85
  target cannot be shown reliably here; the measurement noise, not the law, decides it.
  All lock-step rows run with the plant's drive limits (docs/reliability.md: FOTSMC's
  cold-start torque otherwise faults the loop).
- **Executors.** Both nodes spin with `spin_once`: `EventsExecutor.spin()` of these rclpy 7.1.6
  wheels runs no callback (docs/ros_interfaces.md, Executors). MultiThreadedExecutor is not
  offered (known 1 kHz collapse, DESIGN.md section 4).
- **Robotics Toolbox.** `roboticstoolbox-python`'s `Puma560` is Corke's 6-joint DH model with its
  own parameter set, motor inertia and viscous + Coulomb friction; its `accel` solves the
  forward dynamics with its C recursive Newton-Euler (n + 1 RNE calls for the inertia matrix).
  The row times the same classic RK4 step of 1 ms with it, joints 4-6 at rest: what a Python
  user would pay for a PUMA 560 step with that library, not a comparison of equal models.
- **Real-time loop, issue 22.** The controller reads and writes the loop's messages as CDR bytes
  (`tde_control/nodes/wire.py`): its callback called in a tight loop went from ~140-190 to
  78 us (p50), but in the running loop it measures ~200-400 us: there each state finds cold
  caches (the law step then took ~100 us before it was compiled, the command's publish ~50 us
  with a subscriber in another process; measured by instrumenting the node). With the law
  compiled (~20 us of the callback) the rest is rclpy: the SingleThreadedExecutor's Python wait
  set and dispatch, the two publishes, the decoding. The events executor with one core per node
  at SCHED_FIFO (docs/deployment.md) takes the stale periods from 16-19 % to 0.05-0.12 % (two
  60 s runs on 2026-12-18, the machine reference at 1.1 us against 0.6 us a day before).

- **Real-time loop.** A command that misses its 1 ms period is applied one period late
  ("periods without a new command"); states the controller could not take in time are dropped
  by its keep-last-10 queue (counted). Run with `second_tde:=false`: the extrapolating TDE does
  not tolerate that extra delay (docs/investigations.md, section 2). "Lost" commands leave out
  the controller's fault command of its state timeout after the plant has stopped.
- **Recorder.** CPU share = the recorder's CPU time (its exit line, start-up included) over the
  run's wall time, one core = 100%; loss = published minus recorded, per topic.
- **Fractional memory.** Full-memory Grünwald-Letnikov costs O(k) per step (the "full" rows);
  the controllers default to the bounded evaluation (docs/fractional_memory.md), whose cost does
  not grow. The controller-step rows use the config's default (bounded).
- **Batched engine (where the time goes).** At B = 1,000 one step of the whole batch measured
  ~3.7 ms in the plant before issue 22 (RK4 on joint columns of 1,000 runs: ~600 numpy
  operations per step), now a compiled loop over the runs, ~0.9 ms in FOTSMC-PID (of which ~0.55
  ms the Grünwald-Letnikov sums) and ~0.3 ms of bookkeeping and running metrics. The GL sums
  stay one BLAS matrix-vector product per run (numpy's stacked `matmul`): fusing the runs into
  one product would be cheaper, but OpenBLAS's `gemv` result for a column depends on the number
  of columns, and multithreaded `gemm` on the matrix size (measured), so a run's bits would
  depend on its batch. B = 1 is `simulate`; the speed-up is per run against it, measured in the
  same run before and after the others (the machine's speed drifts). Since issue 22 compiled
  the running metrics and the step check, B = 1 runs 3.2x faster (24.7 against 7.7 sim-s/s)
  and B = 1,000 a little (732 against 622): the issue-13 ratio of the two fell to 30x, under
  its 40x, because the single run gained most (the ratio measures B = 1's overhead, which
  issue 22 removed, not a slower batch).
- **OpenBLAS.** The machine sets OPENBLAS_CORETYPE; the figures are taken with it as CI has it.

## Issue 30 at a glance (2026-12-22)

{issue_30}

## Issue 29 at a glance (2026-12-22)

{issue_29}

## Issue 22 at a glance (2026-12-18)

{issue_22}

Where the rest goes. *Real-time callback*: rclpy's executor and publishing, not the law (above).
*Single run*: a step costs ~40 us (it was ~60 before the engine's check was compiled): the law
~17 (its two kernels ~3.5, the TDE front end ~4, the GL operator ~5, Python glue), the plant
~4, the reference ~2, the engine's per-step bookkeeping ~10; what is left is Python calls
around the kernels, each 0.3-2 us. *Lock-step*:
two publish/take pairs and two executor wake-ups per step (profile rows: the wait set is ~70 %
of the controller's samples). *Suite*: each of the ~80 ROS tests starts one to three node
processes (0.5-1.0 s of imports each: numba 0.3 s, rclpy and the messages), waits for discovery
(0.1-0.6 s with the nodes announcing every 0.25 s; up to 3 s with Fast DDS's default, about
half the time: docs/deployment.md) and runs its bounded loop; run on two pytest-xdist workers
the suite took 528-560 s but the real-time tests became flaky under the other worker's CPU load
(not adopted).
"""


def render(
    results: list[Result], command: str, machine: str, date: str, remeasured: dict[str, str]
) -> str:
    lines = [
        "# Performance",
        "",
        "Generated by `benchmarks/run.py`; do not edit by hand. Re-run with the command below.",
        "",
        f"- Command: `{command}`",
        f"- Machine: {machine}",
        f"- Date: {date}",
        "- Raw results: `PERFORMANCE.json` beside this file (`benchmarks/run.py --render` "
        "re-renders this page from it)",
    ]
    lines += [
        f"- Re-measured later with `python benchmarks/run.py --only {name}`: {when}"
        for name, when in remeasured.items()
    ]
    lines += [
        "",
        "Per-call wall time in microseconds (percentiles over n calls, after warm-up).",
        "",
        "| benchmark | median | p10 | p90 | p99 | n | target |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in (r for r in results if not r.value):
        lines.append(
            f"| {r.name} | {r.median_us:.1f} | {r.p10_us:.1f} | {r.p90_us:.1f} | "
            f"{r.p99_us:.1f} | {r.n} | {r.target} |"
        )
    figures = [r for r in results if r.value]
    if figures:
        lines += [
            "",
            "## Whole-loop figures (one run each)",
            "",
            "| figure | value | target | details |",
            "|---|---:|---|---|",
        ]
        lines += [f"| {r.name} | {r.value} | {r.target} | {r.note} |" for r in figures]
    checked = check_targets(results)
    if checked:
        lines += [
            "",
            "## Targets, checked on the figures above",
            "",
            "| target | figures (in row order) | verdict |",
            "|---|---|---|",
        ]
        lines += [f"| {t} | {f} | {v} |" for t, f, v in checked]
    issue_22 = "\n".join(
        ["| target | measured | command | verdict |", "|---|---|---|---|"]
        + [f"| {t} | {m} | {c} | {v} |" for t, m, c, v in ISSUE_22]
    )
    issue_29 = "\n".join(
        ["| target | measured | command | verdict |", "|---|---|---|---|"]
        + [f"| {t} | {m} | {c} | {v} |" for t, m, c, v in ISSUE_29]
    )
    issue_30 = "\n".join(
        ["| target | measured | command | verdict |", "|---|---|---|---|"]
        + [f"| {t} | {m} | {c} | {v} |" for t, m, c, v in ISSUE_30]
    )
    notes = (
        NOTES.replace("{issue_22}", issue_22)
        .replace("{issue_29}", issue_29)
        .replace("{issue_30}", issue_30)
    )
    return "\n".join(lines) + "\n" + notes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repetitions (smoke test)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "PERFORMANCE.md")
    parser.add_argument(
        "--render", action="store_true",
        help="measure nothing: re-render OUT from the results saved beside it (OUT.json)",
    )  # fmt: skip
    parser.add_argument(
        "--only", metavar="NAME", action="append", choices=[b.__name__ for b in BENCHMARKS],
        help="re-measure only this benchmark (repeatable) and replace its rows in OUT.json",
    )  # fmt: skip
    args = parser.parse_args(argv)
    # The figures are of the compiled kernels: loaded here, not inside a timing (a short run
    # alone would run them as Python: tde_control.compiled).
    from tde_control.compiled import compile_kernels

    compile_kernels()
    saved = args.out.with_suffix(".json")
    now = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    if args.render or args.only:
        run = json.loads(saved.read_text())
    else:
        run = {
            "command": "make bench" if not args.quick else "python benchmarks/run.py --quick",
            "machine": _machine(),
            "date": now,
            "rows": {},
            "remeasured": {},
        }
    if not args.render:
        for bench in BENCHMARKS:
            if args.only is None or bench.__name__ in args.only:
                started = time.monotonic()
                run["rows"][bench.__name__] = [dataclasses.asdict(r) for r in bench(args.quick)]
                print(f"{bench.__name__}: {time.monotonic() - started:.1f} s", file=sys.stderr)
                if args.only is not None:
                    run["remeasured"][bench.__name__] = now
        args.out.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps(run, indent=1, allow_nan=True) + "\n")
    results = [Result(**r) for b in BENCHMARKS for r in run["rows"].get(b.__name__, [])]
    text = render(results, run["command"], run["machine"], run["date"], run["remeasured"])
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
