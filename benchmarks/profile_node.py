"""Where the time goes (issue 6: a missed target is profiled): py-spy samples of the controller
node in a lock-step loop and of the in-process loop.

- **controller node**: the controller is started as its own process (``start_node``), a plant
  runs the lock-step loop against it, and ``py-spy record --format raw`` samples the
  controller's Python stacks at 500 Hz for the whole run (sampling slows the loop about 2x; the
  shares, not the rates, are the figure);
- **in-process loop**: ``tde_control.experiments.sim.simulate`` in a child interpreter under py-spy.

The result is the *inclusive* share of the samples in which a function is on the stack (a
function and its callees), for the functions that say where a control step spends its time.
Needs ``py-spy`` (``pip install -e '.[bench]'``) and the right to trace a child (root here).
Registered in ``benchmarks/run.py`` (full mode); alone:
``python benchmarks/profile_node.py [--quick]``.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from harness import ROOT, Result  # benchmarks/ is on sys.path

__all__ = ["bench_profile", "inclusive_shares", "profile_controller", "profile_in_process"]

RATE_HZ = 500
CONTROLLER_LOOP = r"^_spin \(tde_control/nodes/common\.py\)"  # the node's spin loop
IN_PROCESS_LOOP = r"^simulate \(tde_control/experiments/sim\.py\)"
CONTROLLER_FRAMES = (  # (label, regex on "function (file)" of a frame)
    ("executor: wait for work (rclpy wait set)", r"^Executor\.wait_for_ready_callbacks "),
    ("executor: take + dispatch the state", r"^Executor\._take_subscription\.<locals>\._execute "),
    ("ControllerNode._on_state (whole callback)", r"^ControllerNode\._on_state "),
    ("  JointState checks (_parse)", r"^ControllerNode\._parse "),
    ("  control law step", r"^\w+\.step \(tde_control/control/laws/"),
    ("  publish command + reference", r"^Publisher\.publish "),
)
IN_PROCESS_FRAMES = (
    # The plant's RK4, forward dynamics and friction are compiled (tde_control.compiled): py-spy
    # sees their Python caller only.
    ("plant RK4 step (BatchSimulator.step, compiled)", r"^BatchSimulator\.step "),
    ("control law step", r"^\w+\.step \(tde_control/control/laws/"),
    ("  TDE front end (acceleration estimate + TDE)", r"^TdeFrontEnd\.estimate "),
    ("  fractional operator", r"^BoundedGrunwaldLetnikov\.step "),
    ("reference (PaperTrajectory.evaluate)", r"^PaperTrajectory\.evaluate "),
)


def inclusive_shares(
    raw: str, frames: tuple[tuple[str, str], ...], within: str
) -> dict[str, float]:
    """Share (0-1) of the samples of py-spy's raw output whose stack holds a matching frame,
    among the samples whose stack holds a frame matching ``within`` (the loop, not start-up).

    A raw line is ``frame;frame;...;frame count``, a frame ``function (file:line)``; the line
    number is dropped so that a function counts once per sample.
    """
    total = 0
    hits: Counter[str] = Counter()
    patterns = [(label, re.compile(rx)) for label, rx in frames]
    scope = re.compile(within)
    for line in raw.splitlines():
        stack, _, count = line.rstrip().rpartition(" ")
        if not count.isdigit():
            continue
        names = {re.sub(r":\d+\)$", ")", f) for f in stack.split(";")}
        if not any(scope.search(name) for name in names):
            continue
        n = int(count)
        total += n
        for label, rx in patterns:
            if any(rx.search(name) for name in names):
                hits[label] += n
    return {label: hits[label] / total if total else 0.0 for label, _ in frames}


def _py_spy() -> str | None:
    found = shutil.which("py-spy")
    if found:
        return found
    candidate = Path(sys.executable).with_name("py-spy")
    return str(candidate) if candidate.exists() else None


def _record(py_spy: str, target: list[str], out: Path, seconds: float) -> subprocess.Popen:
    return subprocess.Popen(
        [py_spy, "record", "--rate", str(RATE_HZ), "--format", "raw", "--output", str(out),
         "--duration", str(int(seconds) + 1), "--nonblocking", *target],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def profile_controller(law: str, duration: float, domain_id: int) -> dict[str, float]:
    """Shares of :data:`CONTROLLER_FRAMES` in the spin loop of the controller of a
    ``duration`` s lock-step run."""
    from bench_soak import wait_for_controller

    from tde_control.nodes.demo import loop_env, start_node, stop_process

    py_spy = _py_spy()
    if py_spy is None:
        raise RuntimeError("py-spy is not installed (pip install -e '.[bench]')")
    env = loop_env(domain_id)
    with tempfile.TemporaryDirectory(prefix="tde_profile_") as tmp:
        raw = Path(tmp) / "controller.txt"
        ctl = start_node("controller", [f"controller:={law}", "state_timeout:=0.0"], env,
                         Path(tmp) / "controller.log")  # fmt: skip
        spy = None
        try:
            wait_for_controller(domain_id, 30.0)
            spy = _record(py_spy, ["--pid", str(ctl.pid)], raw, 10.0 * duration + 30.0)
            time.sleep(0.5)  # py-spy attached
            plant = start_node(
                "plant", [f"duration:={float(duration)}", "friction:=stribeck"], env,
                Path(tmp) / "plant.log",
            )  # fmt: skip
            plant.wait(timeout=60.0 + 10.0 * duration)
        finally:
            if spy is not None and spy.poll() is None:
                spy.send_signal(signal.SIGINT)  # py-spy writes its output on SIGINT
                spy.wait(timeout=30)
            stop_process(ctl)
        text = raw.read_text() if raw.exists() else ""
    return inclusive_shares(text, CONTROLLER_FRAMES, CONTROLLER_LOOP)


def profile_in_process(law: str, duration: float) -> dict[str, float]:
    """Shares of :data:`IN_PROCESS_FRAMES` in ``simulate(law, "stribeck", duration)``."""
    py_spy = _py_spy()
    if py_spy is None:
        raise RuntimeError("py-spy is not installed (pip install -e '.[bench]')")
    code = (
        "from tde_control.experiments.sim import simulate; "
        f"simulate({law!r}, 'stribeck', {duration!r})"
    )
    with tempfile.TemporaryDirectory(prefix="tde_profile_") as tmp:
        raw = Path(tmp) / "sim.txt"
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        subprocess.run(
            [py_spy, "record", "--rate", str(RATE_HZ), "--format", "raw", "--output", str(raw),
             "--", sys.executable, "-c", code],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, timeout=600,
            check=True,
        )  # fmt: skip
        return inclusive_shares(raw.read_text(), IN_PROCESS_FRAMES, IN_PROCESS_LOOP)


def bench_profile(quick: bool) -> list[Result]:
    """The two profiles as report rows (share of samples per frame)."""
    if _py_spy() is None:
        return [
            Result("profile (py-spy)", 0, 0, 0, 0, 0, "where the time goes (issue 6)",
                   value="not installed", note="pip install -e '.[bench]' (make bench does)")
        ]  # fmt: skip
    duration = 1.0 if quick else 10.0
    out = []
    for law in ("fotsmc_pid", "pd"):
        shares = profile_controller(law, duration, 60 + os.getpid() % 20)
        out.append(
            Result(
                f"profile: controller node ({law}), lock-step {duration:g} s under py-spy", 0, 0,
                0, 0, 1, "where the time goes (issue 6)", value="shares of its loop's samples",
                note="; ".join(f"{k.strip()} {100 * v:.0f}%" for k, v in shares.items()),
            )
        )  # fmt: skip
    shares = profile_in_process("fotsmc_pid", 2.0 if quick else 20.0)
    out.append(
        Result(
            "profile: in-process loop (fotsmc_pid, Stribeck) under py-spy", 0, 0, 0, 0, 1,
            "where the time goes (issue 6)", value="shares of its loop's samples",
            note="; ".join(f"{k.strip()} {100 * v:.0f}%" for k, v in shares.items()),
        )
    )  # fmt: skip
    return out


if __name__ == "__main__":
    for res in bench_profile("--quick" in sys.argv[1:]):
        print(f"{res.name}: {res.value}\n  {res.note}")
