"""Latency tolerance of the laws (issue 8): each command applied N steps late.

The kernel here has no ``netem``; the plant emulates a slow link with its read-only
``command_latency_steps`` parameter (a FIFO of the last N commands, zeros until full, one step
per received command, so lock-step stays deterministic). For N in 0, 1, 2, 5 and each law
(fotsmc_pid, fotsmc, afontsmc, and fotsmc_pid with ``second_tde:=false``), 10 s on the paper
trajectory under Stribeck friction: RMS position error after 1 s per joint, peak |commanded
torque|, diverged or not.

Sources: fotsmc_pid comes from the ROS loop (``run_loop(..., record=True,
plant_params=["command_latency_steps:=N"])``, lock-step, bag analysed by
``tde_control.analysis.analyze_bags``); every law also from an in-process emulation (the loop of
``tde_control.experiments.sim.simulate`` with the same FIFO between law and plant), which must agree
with the ROS run (checked: ``ros_vs_emulation_rad``, the largest position difference). ``quick``:
ROS for N in 0, 2 only and 1.5 s runs.

Registered in ``benchmarks/run.py`` as ``bench_latency``; it can also run alone:
``python benchmarks/bench_latency.py [--quick]`` (prints the Markdown table of
docs/deployment.md).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from harness import Result  # benchmarks/ is on sys.path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = ["LATENCIES", "VARIANTS", "bench_latency", "emulate", "ros_run", "table"]

LATENCIES = (0, 1, 2, 5)
# label -> (law, overrides in-process, controller parameters on the ROS graph)
VARIANTS: dict[str, tuple[str, dict[str, Any], list[str]]] = {
    "fotsmc_pid": ("fotsmc_pid", {}, []),
    "fotsmc_pid, second_tde false": (
        "fotsmc_pid",
        {"second_tde": False},
        ["fotsmc_pid.second_tde:=false"],
    ),
    "fotsmc": ("fotsmc", {}, []),
    "afontsmc": ("afontsmc", {}, []),
}


def emulate(
    law_name: str, latency: int, duration: float, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The in-process loop (Stribeck, paper trajectory) with ``latency`` commands in flight
    between law and plant: ``simulate(command_latency_steps=latency)``, the plant node's
    semantics."""
    from tde_control.experiments.sim import simulate, tracking_metrics

    r = simulate(
        law_name, "stribeck", duration, overrides=overrides or None,
        command_latency_steps=latency,
    )  # fmt: skip
    m = tracking_metrics(r)
    return {
        "rms_after_1s": m["rms_after_1s"],
        "peak_torque": m["peak_torque"],
        "diverged": m["diverged"],
        "diverged_at": m["diverged_at"],
        "q": r.q,
        "e": r.error,
    }


def ros_run(
    controller_params: list[str], law_name: str, latency: int, duration: float, domain: int
) -> dict[str, Any]:
    """A lock-step run of the nodes with ``command_latency_steps:=latency``, bag analysed."""
    from tde_control.analysis import analyze_bags
    from tde_control.bags import read_joint_states
    from tde_control.control.trajectory import make_trajectory
    from tde_control.experiments.sim import DIVERGENCE_LIMIT
    from tde_control.nodes.demo import run_loop

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        run = run_loop(
            law_name, "stribeck", duration, bag, record=True, domain_id=domain,
            plant_params=[f"command_latency_steps:={latency}"],
            controller_params=controller_params, timeout=60 + 10 * duration,
        )  # fmt: skip
        if not (bag / "metadata.yaml").is_file():
            raise RuntimeError(f"no bag: {run.returncodes}: {run.logs.get('plant', '')}")
        m = analyze_bags([bag], figures=False, allow_truncated=True).metrics[0]
        states = read_joint_states(bag)
        steps = round(duration * 1e3)
        q = states.position[:steps]
        traj = make_trajectory("paper")
        t = (states.stamp_ns[: len(q)] - states.stamp_ns[0]) / 1e9
        e = np.array([qk - traj.evaluate(tk).q for tk, qk in zip(t, q, strict=True)])
        # Diverged as simulate() defines it: |e| > pi, or the plant stopped early (it ends the
        # run when the integration diverges).
        beyond = np.flatnonzero(np.abs(e).max(axis=1) > DIVERGENCE_LIMIT)
        diverged = len(q) < steps or len(beyond) > 0
        diverged_at = float(t[beyond[0]]) if len(beyond) else (float(t[-1]) if diverged else None)
        if diverged:  # the figures of the analysis after divergence mean nothing: up to it
            k = len(q) if not len(beyond) else int(beyond[0]) + 1
            cmd = read_joint_states(bag, "/controller/reference", states.joints)
            peak = [float(v) for v in np.abs(cmd.effort[:k]).max(axis=0)]
        else:
            peak = m.column("peak_torque")
        return {
            "rms_after_1s": m.column("rms_after_1s"),
            "peak_torque": peak,
            "diverged": diverged,
            "diverged_at": diverged_at,
            "q": q,
            "wall_s": run.wall_s,
            "plant_exit": run.returncodes.get("plant"),
        }


def _fmt(m: dict[str, Any]) -> tuple[str, str, str]:
    if m["diverged"]:
        rms = "—"
        div = f"**yes**, \\|e\\| > pi at t = {m['diverged_at']:.3f} s"
    else:
        rms = " / ".join(f"{v:.3g}" for v in m["rms_after_1s"])
        div = "no"
    peak = " / ".join(f"{v:.3g}" for v in m["peak_torque"])
    return rms, peak, div


def table(rows: list[tuple[str, int, str, dict[str, Any]]]) -> str:
    out = [
        "| law | latency (steps = ms) | source | RMS error after 1 s, joints 1/2/3 (rad) "
        "| peak torque 1/2/3 (N m; diverged: up to then) | diverged |",
        "|---|---|---|---|---|---|",
    ]
    for label, n, source, m in rows:
        rms, peak, div = _fmt(m)
        out.append(f"| {label} | {n} | {source} | {rms} | {peak} | {div} |")
    return "\n".join(out)


def measure(quick: bool) -> tuple[list[tuple[str, int, str, dict[str, Any]]], dict[int, float]]:
    duration = 1.5 if quick else 10.0
    ros_latencies = (0, 2) if quick else LATENCIES
    domain = 60 + os.getpid() % 10
    ros_labels = ("fotsmc_pid",) if quick else ("fotsmc_pid", "fotsmc_pid, second_tde false")
    rows: list[tuple[str, int, str, dict[str, Any]]] = []
    agreement: dict[tuple[str, int], tuple[float, float]] = {}
    for label, (law, overrides, params) in VARIANTS.items():
        for n in LATENCIES:
            emu = emulate(law, n, duration, overrides)
            if label in ros_labels and n in ros_latencies:
                ros = ros_run(params, law, n, duration, domain)
                # Compared while the emulated run is sane (|e| < 1 rad, speeds < 10 rad/s):
                # after that a diverging run is no longer comparable (the controller node
                # rejects states that imply more than max_joint_speed = 20 rad/s, the
                # emulation stops at |e| > pi).
                speed = np.abs(np.diff(emu["q"], axis=0, prepend=emu["q"][:1])) / 1e-3
                ok = (np.abs(emu["e"]).max(axis=1) < 1.0) & (speed.max(axis=1) < 10.0)
                k = min(len(ros["q"]), int(np.argmin(ok)) if not ok.all() else len(ok))
                diff = float(np.max(np.abs(ros["q"][:k] - emu["q"][:k])))
                agreement[(label, n)] = (diff, k * 1e-3)
                rows.append((label, n, "ROS lock-step", ros))
            else:
                rows.append((label, n, "in-process", emu))
    return rows, agreement


def bench_latency(quick: bool) -> list[Result]:
    rows, agreement = measure(quick)
    results = []
    for label, n, source, m in rows:
        rms, peak, div = _fmt(m)
        results.append(
            Result(
                f"latency {n} steps, {label} ({source})", 0, 0, 0, 0, 1, "documented",
                note="docs/deployment.md", value=f"RMS>1s {rms} rad, peak {peak} N m, "
                f"diverged {div.strip('*')}",
            )
        )  # fmt: skip
    for (label, n), (diff, span) in agreement.items():
        results.append(
            Result(
                f"latency {n} steps, {label}: ROS run vs in-process emulation", 0, 0, 0, 0, 1,
                "<= 1e-9 rad", value=f"max |dq| {diff:.2g} rad over the first {span:g} s",
            )
        )  # fmt: skip
    return results


if __name__ == "__main__":
    rows, agreement = measure("--quick" in sys.argv)
    print(table(rows))
    print()
    for (label, n), (diff, span) in agreement.items():
        print(
            f"ROS run vs in-process emulation, {label}, latency {n}: max |dq| = {diff:.3g} rad "
            f"over the first {span:g} s"
        )
