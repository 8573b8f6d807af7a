"""Interleaved A/B of the controller node's law step between two source trees.

``python benchmarks/ab_controller_step.py OTHER_ROOT [--rounds 8]`` times one step of each law
as the controller node runs it (``make_law(name)``: one run, (3,) arrays, bounded memory, after
1 s of history) in child processes that alternate between this tree and ``OTHER_ROOT`` (e.g. a
``git worktree`` of an older commit), so that the drift of a shared machine's speed hits both
alike. Prints the median of the per-round medians per law and tree, and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = """
import sys, time
sys.path.insert(0, {root!r})
import numpy as np
from tde_control.control.laws import make_law
from tde_control.control.trajectory import PaperTrajectory
traj = PaperTrajectory()
q0, tau = np.array([0.1, 0.05, 0.1]), np.ones(3)
for name in ("fotsmc_pid", "fotsmc", "afontsmc", "pd"):
    law = make_law(name)
    for k in range(1000):
        law.step(q0 + 1e-3 * np.sin(0.01 * k), np.zeros(3), traj.evaluate(k * 1e-3), tau)
    refs = [traj.evaluate(k * 1e-3) for k in range(1000, 4000)]
    out = []
    for k, ref in zip(range(1000, 4000), refs):
        q = q0 + 1e-3 * np.sin(0.01 * k)
        t0 = time.perf_counter_ns()
        law.step(q, np.zeros(3), ref, tau)
        out.append(time.perf_counter_ns() - t0)
    print(name, float(np.median(out)) / 1e3)
"""


def _once(root: Path) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", CHILD.format(root=str(root))], check=True,
                         capture_output=True, text=True).stdout  # fmt: skip
    return {name: float(v) for name, v in (line.split() for line in out.splitlines())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="the other source tree (the reference)")
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args()
    runs: dict[str, list[dict[str, float]]] = {"this": [], "other": []}
    for _ in range(args.rounds):
        runs["other"].append(_once(args.other.resolve()))
        runs["this"].append(_once(HERE))
    print("| law | reference (us) | this tree (us) | this / reference |")
    print("|---|---:|---:|---:|")
    for name in runs["this"][0]:
        ref = statistics.median(r[name] for r in runs["other"])
        new = statistics.median(r[name] for r in runs["this"])
        print(f"| {name} | {ref:.1f} | {new:.1f} | {new / ref:.3f} |")


if __name__ == "__main__":
    main()
