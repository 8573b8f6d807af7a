"""Ctrl-C of the ``tde`` commands (issue 29, docs/reliability.md "Interrupts"): SIGINT to the
process alone or to its process group, at every phase of ``tde demo`` (starting, discovery,
running, writing the analysis) and during ``tde sim`` and ``tde send-trajectory``: exit 130,
one line "interrupted at t = X s of Y s", no traceback, no node process left behind (checked by
PID), and the bag closed and readable by ``rosbags`` when one was being recorded.

Each command runs in a session of its own (``start_new_session``), so that a signal to its
process group reaches it and the nodes it started, and nothing else. Isolation: ROS_DOMAIN_ID
90-99 (by pid), localhost discovery; only our own processes are signalled.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from tde_control.nodes.demo import loop_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # test/: child_signals
from child_signals import interruptible

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
STOP_BOUND_S = 10.0  # the test's bound (2 s measured here: docs/reliability.md, under load more)


def children(pid: int) -> set[int]:
    """The direct children of ``pid`` now (Linux /proc)."""
    out: set[int] = set()
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            text = Path(f"/proc/{pid}/task/{tid}/children").read_text()
            out |= {int(c) for c in text.split()}
    except (FileNotFoundError, ProcessLookupError):
        pass
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` is a running process (not gone, not a zombie)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return fields[0] != "Z"


def interrupt(args: list[str], when, group: bool, tmp_path: Path, env: dict) -> dict:
    """Start ``tde ARGS``, wait for ``when(proc, seen)`` (``seen``: every child PID so far),
    send SIGINT (to the process or its group); the outcome."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "tde_control.cli", *args], cwd=tmp_path, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
        preexec_fn=interruptible,  # as in a terminal, also when the suite runs in the background
    )  # fmt: skip
    seen: set[int] = set()
    deadline = time.monotonic() + 120
    try:
        while not when(proc, seen):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the phase never came"
            seen |= children(proc.pid)
            time.sleep(0.01)
        seen |= children(proc.pid)
        sent = time.monotonic()
        if group:
            os.killpg(proc.pid, signal.SIGINT)  # its own session: it and its nodes only
        else:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        stopped_s = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    left = time.monotonic() + 5.0  # nodes end with their parent (PDEATHSIG) at once
    while any(alive(p) for p in seen) and time.monotonic() < left:
        time.sleep(0.05)
    orphans = [p for p in seen if alive(p)]
    return {"rc": proc.returncode, "out": out.decode(), "err": err.decode(),
            "stopped_s": stopped_s, "orphans": orphans, "seen": seen}  # fmt: skip


def assert_interrupted(r: dict, duration: float) -> float:
    """Exit 130, the one line, no traceback, no orphan; returns the t of the line."""
    assert r["rc"] == 130, r
    assert "Traceback" not in r["err"] + r["out"], r["err"]
    lines = [ln for ln in r["err"].splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted at t = " in lines[0], r["err"]
    assert f" s of {duration:g} s" in lines[0], lines[0]
    assert r["orphans"] == [], r
    assert r["stopped_s"] < STOP_BOUND_S, r["stopped_s"]
    return float(lines[0].split("interrupted at t = ")[1].split(" s")[0])


def bag_is_readable(bag: Path) -> int:
    """The number of joint states in ``bag`` read with rosbags (metadata.yaml needed)."""
    assert (bag / "metadata.yaml").is_file(), sorted(p.name for p in bag.iterdir())
    with Reader(bag) as reader:
        return sum(1 for c, _, _ in reader.messages() if c.topic == "/joint_states")


def _env(i: int) -> dict:
    env = loop_env(90 + (os.getpid() % 5) * 2 + i)
    env["PYTHONPATH"] = str(ROOT)
    return env


PHASES = {
    # the command is up (its first line printed, imports done), no node started yet
    "starting": lambda proc, seen: _printed(proc),
    # recorder and controller started, the plant not yet (the graph wait)
    "discovery": lambda proc, seen: len(children(proc.pid)) == 2,
    # all three nodes started
    "running": lambda proc, seen: len(seen) >= 3 and len(children(proc.pid)) == 3,
}


def stepping(seconds: float):
    """A phase: the three nodes have run for ``seconds`` (the plant is stepping)."""
    since: list[float] = []

    def when(proc, seen) -> bool:
        if not since and PHASES["running"](proc, seen):
            since.append(time.monotonic())
        return bool(since) and time.monotonic() - since[0] > seconds

    return when


def _printed(proc) -> bool:
    """Whether ``tde demo`` printed its first line (it then starts the nodes)."""
    return bool(select.select([proc.stdout], [], [], 0)[0])


def after(seconds: float):
    """A phase: ``seconds`` after the command started."""
    t0 = time.monotonic()
    return lambda proc, seen: time.monotonic() - t0 > seconds


@pytest.mark.parametrize(
    ("phase", "group"),
    [("starting", False), ("discovery", False), ("running", False), ("running", True),
     ("discovery", True)],
)  # fmt: skip
def test_sigint_stops_tde_demo_at_every_phase(tmp_path, phase, group):
    """Before: SIGINT to the demo process alone was ignored (rclpy's handler, installed by the
    graph wait, swallowed it: the 20 s run finished, exit 0), and to its group the cut-short
    run was reported as a normal one (exit 0, no word)."""
    bag = tmp_path / "bag"
    r = interrupt(["demo", "--duration", "20", "--output", str(bag)], PHASES[phase], group,
                  tmp_path, _env(0))  # fmt: skip
    t = assert_interrupted(r, 20)
    assert 0.0 <= t < 20.0
    if phase == "running":
        assert len(r["seen"]) == 3  # recorder, controller, plant: all ended
    if phase != "starting" and bag.exists():
        # The recorder had opened its bag: it is closed (finalised on SIGINT) and readable.
        assert bag_is_readable(bag) >= 0
        assert "is closed (tde analyze" in r["err"]
    else:  # interrupted before the recorder opened a bag
        assert "nothing was recorded" in r["err"], r["err"]


def test_sigint_while_tde_demo_writes_its_analysis_keeps_the_complete_bag(tmp_path):
    """The nodes have ended (the run is complete), the analysis is being written: exit 130,
    the line says the bag is complete."""
    bag = tmp_path / "bag"

    def analysing(proc, seen) -> bool:
        return len(seen) == 3 and not children(proc.pid)  # the nodes started and ended

    r = interrupt(["demo", "--duration", "0.5", "--output", str(bag)], analysing, False,
                  tmp_path, _env(1))  # fmt: skip
    if r["rc"] == 0:  # the analysis of a 0.5 s bag was done before the signal landed
        pytest.skip("the analysis finished before the interrupt")
    t = assert_interrupted(r, 0.5)
    assert t == pytest.approx(0.5)
    assert "while writing the analysis" in r["err"] and "is complete" in r["err"]
    assert bag_is_readable(bag) == 501


def test_a_cut_short_demo_bag_says_so_above_its_tables(tmp_path):
    """``tde analyze`` of the bag of an interrupted demo: "Cut short" with the time reached,
    from the plant's status (a planned duration and no ``finished``)."""
    bag = tmp_path / "bag"
    r = interrupt(["demo", "--duration", "20", "--output", str(bag)], stepping(3.0), True,
                  tmp_path, _env(0))  # fmt: skip
    t = assert_interrupted(r, 20)
    assert t > 0
    analysed = subprocess.run(
        [sys.executable, "-m", "tde_control.cli", "analyze", str(bag), "--no-figures"],
        capture_output=True, text=True, timeout=120, env=_env(0),
    )  # fmt: skip
    assert analysed.returncode == 0, analysed.stderr
    first = analysed.stdout.strip().splitlines()[0]
    assert first.startswith("**Cut short**") and "of its planned 20 s" in first, first
    reached = float(first.split("stopped at t = ")[1].split(" s")[0])
    assert abs(reached - t) <= 0.01 + 1e-9, (reached, t)  # the bag's last state, the plant's


@pytest.mark.parametrize("group", [False, True])
def test_sigint_stops_tde_sim_with_its_line(tmp_path, group):
    """Before: a KeyboardInterrupt traceback and exit -2."""

    # 4 s: imports and kernels loaded, stepping
    r = interrupt(["sim", "--duration", "3600"], after(4.0), group, tmp_path, _env(0))
    t = assert_interrupted(r, 3600)
    assert 0.0 <= t < 3600


def test_sigint_stops_tde_send_trajectory_with_its_line(tmp_path):
    """No controller to send to: interrupted while waiting for one, nothing sent."""
    r = interrupt(
        ["send-trajectory", str(ROOT / "config" / "trajectories" / "pick.yaml"), "--wait", "60"],
        after(2.0), False, tmp_path, _env(1),
    )  # fmt: skip
    assert_interrupted(r, 3)
    assert "nothing was sent" in r["err"]
