"""Soak benchmark (issue 7): long runs of the ROS loop, FOTSMC-PID under Stribeck friction.

Two runs, each a plant and a controller as separate processes (``tde_control.nodes.demo``'s
``start_node``, so that the controller's PID is known), no recorder:

- lock-step, 5 s simulated (``quick``) or 600 s;
- real time at 1 kHz, 5 s (``quick``) or 600 s, in the recommended real-time configuration
  (plain TDE, S(0) = 0, drive limits: the extrapolating TDE does not take the one period of
  extra delay a late command brings, docs/investigations.md section 2).

Reported per run, from the ``summary:`` log lines of both nodes: steps, lost commands
(controller ``commands_sent`` minus plant ``commands_received``, less the fault command of the
controller's state timeout after the plant stopped: ``harness.lost_commands``); from
``/proc/<pid>/status``: the controller's ``VmRSS`` at start (the first sample after the plant's
first second of wall time, imports and warm-up done; the plant starts only once the controller
reports its kernels compiled on ``/diagnostics``, so that numba's load is not in the run) and
at the end (the last sample before the plant exits); and the step cost at start and end: the
``compute_p50_us`` the controller publishes on ``/diagnostics`` (median compute time of its
last 1000 steps, 1 Hz), the median of the first and of the last 60 reports of the run (a minute
each; a third of the reports in short runs; reports of 0 us, whose window holds no step, are
skipped).
The step cost is the controller's own callback time, not a loop rate: it isolates the
controller from the plant and from the scheduling of the lock-step loop.

Function to register in ``benchmarks/run.py``: ``bench_soak`` (not registered here). Alone:
``python benchmarks/bench_soak.py [--quick]``.
"""

from __future__ import annotations

import re
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from harness import REALTIME_PARAMS, Result, lost_commands, node_summary  # on sys.path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = ["SoakRun", "bench_soak", "soak_run", "wait_for_controller", "wait_for_kernels"]

COST_WINDOW = 60  # reports (1 Hz) whose median is the step cost at the start and at the end
_DOMAIN = 58  # ROS_DOMAIN_ID of the benchmark (tests of restarts use 40-57)


@dataclass(frozen=True)
class SoakRun:
    """Figures of one soak run; RSS in kB, step cost in us."""

    mode: str
    duration: float
    returncodes: dict[str, int | None]
    plant: dict[str, int]
    controller: dict[str, int]
    lost_commands: int
    rss_start_kb: int
    rss_end_kb: int
    cost_start_us: float
    cost_end_us: float
    wall_s: float


def _rss_kb(pid: int) -> int | None:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    m = re.search(r"^VmRSS:\s+(\d+)\s+kB", text, re.MULTILINE)
    return int(m.group(1)) if m else None


class _Diagnostics:
    """``compute_p50_us`` of the controller from ``/diagnostics``, in a thread of its own."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.values: list[float] = []
        self.kernels = ""  # the controller's last reported ``kernels`` state
        self._ctx = Context()
        rclpy.init(
            context=self._ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO
        )
        self._node = rclpy.create_node("tde_soak_watch", context=self._ctx)
        self._node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self._executor = SingleThreadedExecutor(context=self._ctx)
        self._executor.add_node(self._node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            for kv in status.values:
                if kv.key == "compute_p50_us":
                    self.values.append(float(kv.value))
                elif kv.key == "kernels":
                    self.kernels = kv.value

    def _spin(self) -> None:
        while not self._stop.is_set() and self._ctx.ok():
            self._executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(timeout=5)
        self._executor.shutdown(timeout_sec=1)
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)


def wait_for_controller(domain_id: int, timeout: float) -> None:
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("tde_soak_graph", context=ctx)
    try:
        deadline = time.monotonic() + timeout
        while node.count_publishers("/effort_controller/commands") == 0:
            if time.monotonic() > deadline:
                raise RuntimeError(f"controller not on the ROS graph after {timeout:g} s")
            time.sleep(0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def wait_for_kernels(diag: _Diagnostics, timeout: float) -> None:
    """Until the controller reports its kernels compiled: numba's load in the background
    (~0.8 s, seconds on a cold cache under load) takes ~10 MiB and would land in the run."""
    deadline = time.monotonic() + timeout
    while diag.kernels != "compiled":
        if time.monotonic() > deadline:
            state = diag.kernels or "no report"
            raise RuntimeError(f"controller kernels not compiled after {timeout:g} s ({state})")
        time.sleep(0.05)


def soak_run(
    mode: str, duration: float, domain_id: int = _DOMAIN, log_dir: Path | None = None
) -> SoakRun:
    """One run of plant + controller (FOTSMC-PID, Stribeck) for ``duration`` simulated s."""
    from tde_control.nodes.demo import loop_env, start_node, stop_process

    env = loop_env(domain_id)
    logs = Path(log_dir or tempfile.mkdtemp(prefix="tde_soak_"))
    logs.mkdir(parents=True, exist_ok=True)
    log = {n: logs / f"{mode}_{n}.log" for n in ("plant", "controller")}
    if mode == "lockstep":
        controller_params, plant_params = ["state_timeout:=0.0"], []
    else:  # the recommended real-time configuration (docs/investigations.md, section 2)
        controller_params = REALTIME_PARAMS["controller_params"]
        plant_params = REALTIME_PARAMS["plant_params"]
    started = time.monotonic()
    procs = {}
    rss: list[int] = []
    costs: list[float] = []
    diag = _Diagnostics(domain_id)
    try:
        procs["controller"] = start_node(
            "controller", ["controller:=fotsmc_pid", *controller_params], env, log["controller"]
        )
        wait_for_controller(domain_id, 30.0)
        wait_for_kernels(diag, 60.0)
        procs["plant"] = start_node(
            "plant",
            [f"mode:={mode}", "friction:=stribeck", f"duration:={float(duration)}",
             "wait_for_subscribers:=1", *plant_params],
            env, log["plant"],
        )  # fmt: skip
        plant_started = time.monotonic()
        deadline = plant_started + 60.0 + 10.0 * duration
        pid = procs["controller"].pid
        first_diag = None
        while procs["plant"].poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the plant did not finish a {duration:g} s run in time")
            if time.monotonic() - plant_started >= 1.0:
                if first_diag is None:
                    first_diag = len(diag.values)
                value = _rss_kb(pid)
                if value is not None:
                    rss.append(value)
            time.sleep(0.25)
        # Reports of the run only (before it the window is empty; after it watchdog commands).
        # A report of 0 us has no step in its window (states not yet or no longer arriving).
        costs = [v for v in diag.values[first_diag or 0 :] if v > 0.0]
    finally:
        codes = {n: stop_process(p) for n, p in procs.items()}
        diag.close()
    texts = {n: p.read_text(errors="replace") if p.exists() else "" for n, p in log.items()}
    plant, controller = node_summary(texts["plant"]), node_summary(texts["controller"])
    costs = costs or [float("nan")]
    window = max(1, min(COST_WINDOW, len(costs) // 3))  # first and last minute of reports
    return SoakRun(
        mode=mode,
        duration=duration,
        returncodes=codes,
        plant=plant,
        controller=controller,
        lost_commands=lost_commands(controller, plant),
        rss_start_kb=rss[0] if rss else 0,
        rss_end_kb=rss[-1] if rss else 0,
        cost_start_us=float(np.median(costs[:window])),
        cost_end_us=float(np.median(costs[-window:])),
        wall_s=time.monotonic() - started,
    )


def bench_soak(quick: bool) -> list[Result]:
    """Lock-step and real-time soak runs of FOTSMC-PID: 5 s each (quick) or 600 s each."""
    runs = [("lockstep", 5.0 if quick else 600.0), ("realtime", 5.0 if quick else 600.0)]
    out = []
    for i, (mode, duration) in enumerate(runs):
        r = soak_run(mode, duration, domain_id=_DOMAIN + i)
        value = (
            f"steps {r.plant.get('steps', 0)}, lost {r.lost_commands}, "
            f"resends {r.plant.get('resends', 0)}, "
            f"rejected states {r.controller.get('rejected_messages', 0)}, "
            f"RSS {r.rss_start_kb / 1024:.1f} -> {r.rss_end_kb / 1024:.1f} MiB, "
            f"step cost p50 {r.cost_start_us:.0f} -> {r.cost_end_us:.0f} us, "
            f"wall {r.wall_s:.0f} s"
        )
        out.append(
            Result(
                name=f"soak {mode} {duration:g} s, FOTSMC-PID (controller RSS, lost commands)",
                median_us=r.cost_end_us,
                p10_us=float("nan"),
                p90_us=float("nan"),
                p99_us=float("nan"),
                n=r.plant.get("steps", 0),
                target="0 lost; RSS growth < 10 MB; step cost flat",
                note=f"exit codes {r.returncodes}",
                value=value,
            )
        )
    return out


if __name__ == "__main__":
    for res in bench_soak(quick="--quick" in sys.argv):
        print(f"{res.name}: {res.value} ({res.note})")
