"""Benchmark of the bag analysis (issue 5): ``tde analyze`` on a 60 s, 1 kHz bag of the three
loop topics (``/joint_states``, ``/controller/reference``, ``/effort_controller/commands``:
180,000 messages), figures included. Target: at most 5 s.

The bag holds a real closed-loop run: ``tde_control.experiments.sim.simulate`` (FOTSMC-PID, Stribeck
friction) written in the recorder's layout by :func:`tde_control.bags.write_loop_bag` (rosbags'
CDR serializer + our ``BagWriter``), so the figures draw realistic curves. Building the bag is
not timed. ``quick`` uses a 5 s run.

Registered in ``benchmarks/run.py`` as ``bench_analysis``; it can also run alone:
``python benchmarks/bench_analysis.py [--quick]``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import Result  # benchmarks/ is on sys.path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = ["bench_analysis", "write_sim_bag"]


def write_sim_bag(path: Path, duration: float, controller: str = "fotsmc_pid") -> Path:
    """Simulate ``controller`` under Stribeck friction for ``duration`` s and write it as the
    loop would have recorded it (state k carries as effort the torque applied over step k-1)."""
    from tde_control.bags import format_custom_data_value, write_loop_bag
    from tde_control.experiments.sim import simulate

    r = simulate(controller, "stribeck", duration)
    effort = np.vstack((np.zeros((1, 3)), r.tau_applied[:-1]))
    stamps = np.round(r.t * 1e9).astype(np.int64)
    custom = {"controller": controller}
    custom.update(
        {f"{controller}.{k}": format_custom_data_value(v)
         for k, v in r.settings["law_params"].items()}
    )  # fmt: skip
    return write_loop_bag(
        path, stamps, ("joint1", "joint2", "joint3"), r.q, r.qd, effort, r.ref_q, r.ref_qd,
        r.tau_cmd, custom_data=custom, t0_ns=1_700_000_000_000_000_000,
    )  # fmt: skip


def bench_analysis(quick: bool) -> list[Any]:
    """Wall time of ``tde analyze BAG --out DIR`` in a fresh interpreter (imports, reading,
    decoding, metrics, JSON/CSV/Markdown and the three PNG figures), and of the same work
    in-process through the Python API (no interpreter start-up)."""
    from tde_control.analysis import analyze_bags
    from tde_control.bags import bag_info

    duration = 5.0 if quick else 60.0
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_sim_bag(Path(tmp) / "bench_bag", duration)
        messages = bag_info(bag).message_count
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "tde_control.cli", "analyze", str(bag), "--out",
             str(Path(tmp) / "cli_out")],
            capture_output=True, text=True, cwd=ROOT, check=False,
        )  # fmt: skip
        wall_cli = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"tde analyze failed: {proc.stderr.strip()}")
        t0 = time.perf_counter()
        analyze_bags([bag], out=Path(tmp) / "api_out")
        wall_api = time.perf_counter() - t0
    target = "<= 5 s for 60 s at 1 kHz (issue 5)"
    note = f"{messages} messages, 3 figures"
    results.append(
        Result(
            f"tde analyze, {duration:g} s bag at 1 kHz, CLI",
            0,
            0,
            0,
            0,
            1,
            target,
            note=note + ", fresh interpreter",
            value=f"{wall_cli:.2f} s",
        )
    )
    results.append(
        Result(
            f"analyze_bags, {duration:g} s bag at 1 kHz, in-process",
            0,
            0,
            0,
            0,
            1,
            target,
            note=note,
            value=f"{wall_api:.2f} s",
        )
    )
    return results


if __name__ == "__main__":
    for r in bench_analysis("--quick" in sys.argv[1:]):
        print(f"{r.name}: {r.value} ({r.note}; target {r.target})")
