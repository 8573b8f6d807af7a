"""Interleaved A/B of a single in-process run between this tree and an older commit (issue 22).

``python benchmarks/ab_single_run.py [--commit 930c438] [--rounds 3] [--duration 60]`` checks the
commit out into a temporary ``git worktree`` and times ``simulate("fotsmc_pid", "stribeck",
duration)`` (what ``tde sim --controller fotsmc_pid --friction stribeck`` runs) in fresh child
interpreters that alternate between the two trees, so that the drift of a shared machine's
speed hits both alike. Import and compile time are left out (each child times the run only,
after a warm-up run of 0.1 s). Prints the wall time of each round, the medians and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = """
import sys, time
# Only the tree at root: not the editable install's finder, which would fill in the modules an
# older tree does not have from this one.
sys.meta_path = [f for f in sys.meta_path if "__editable__" not in getattr(f, "__module__", "")]
sys.path.insert(0, {root!r})
try:
    from tde_control.experiments.sim import simulate
except ImportError:  # before the experiments subpackage (930c438)
    from tde_control.sim import simulate
simulate("fotsmc_pid", "stribeck", 0.1)
t0 = time.perf_counter()
simulate("fotsmc_pid", "stribeck", {duration!r})
print(time.perf_counter() - t0)
"""


def time_run(root: Path, duration: float) -> float:
    """Wall time (s) of one run in a fresh interpreter importing the tree at ``root``."""
    code = CHILD.format(root=str(root), duration=duration)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=root)  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", default="930c438")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="tde_ab_") as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", "-q", str(old),
                        args.commit], check=True)  # fmt: skip
        try:
            times: dict[str, list[float]] = {"this tree": [], args.commit: []}
            for r in range(args.rounds):
                for label, root in (("this tree", HERE), (args.commit, old)):
                    times[label].append(time_run(root, args.duration))
                    print(f"round {r + 1}: {label} {times[label][-1]:.2f} s", flush=True)
        finally:
            subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(old)],
                           check=False)  # fmt: skip
    ours, theirs = (statistics.median(v) for v in times.values())
    print(f"median: this tree {ours:.2f} s, {args.commit} {theirs:.2f} s; "
          f"speed-up {theirs / ours:.2f}x")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
