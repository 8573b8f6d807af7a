"""What the benchmark modules share: a result record, per-call timing, and the reading of the
nodes' ``summary:`` exit lines for the runs on a ROS graph."""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = [
    "DRIVE_LIMITS",
    "REALTIME_PARAMS",
    "ROOT",
    "Result",
    "lost_commands",
    "node_summary",
    "summarize",
    "time_calls",
]

DRIVE_LIMITS = "effort_limits:=[97.6, 186.4, 89.4]"  # the plant's drive limits (N m)
REALTIME_PARAMS = {  # the recommended real-time configuration (docs/investigations.md, 2)
    "controller_params": ["fotsmc_pid.second_tde:=false", "fotsmc_pid.integral_init:=surface"],
    "plant_params": [DRIVE_LIMITS],
}
"""``run_loop`` keyword arguments of a real-time FOTSMC-PID run: plain TDE, S(0) = 0 and the
drive limits; the extrapolating TDE does not take the period of delay a late command adds."""


@dataclass(frozen=True)
class Result:
    """One benchmark figure: per-call cost in microseconds (median and spread) and a target."""

    name: str
    median_us: float
    p10_us: float
    p90_us: float
    p99_us: float
    n: int
    target: str
    note: str = ""
    value: str = ""  # a single figure (rates, ratios, loop runs): shown in the second table


def time_calls(fn: Callable[[], object], n: int, warmup: int) -> np.ndarray:
    """Per-call wall time in microseconds of ``n`` calls of ``fn`` after ``warmup`` calls.

    The benchmarks run with the environment's OpenBLAS settings (docs/PERFORMANCE.md notes).
    """
    for _ in range(warmup):
        fn()
    out = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = (clock() - t0) / 1e3
    return out


def summarize(name: str, samples: np.ndarray, target: str, note: str = "") -> Result:
    p10, p50, p90, p99 = np.percentile(samples, [10, 50, 90, 99])
    return Result(name, p50, p10, p90, p99, samples.size, target, note)


def node_summary(log: str) -> dict[str, int]:
    """The integer fields of the last ``summary:`` line a node printed at exit ({} if none)."""
    lines = [ln for ln in log.splitlines() if "summary:" in ln]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", lines[-1])} if lines else {}


def lost_commands(controller: dict[str, int], plant: dict[str, int]) -> int:
    """Commands sent in answer to a state that the plant never received.

    ``fault_commands`` are left out: in real time the controller's ``state_timeout`` fires once
    after the plant has stopped and publishes its fault command to nobody (it is counted in
    ``commands_sent``; the run's ``state_timeout`` count shows it happened at the end).
    """
    answers = controller.get("commands_sent", 0) - controller.get("fault_commands", 0)
    return answers - plant.get("commands_received", 0)
