"""Start-up (issue 29): a ``tde sim`` as a whole process, short and long, against an older
tree, and how soon each node is ready.

- ``tde sim --duration 0.01`` and ``--duration 20`` as whole processes (interpreter start,
  imports, the run, the report), this tree and 930c438 (the last tree without numba) in a
  temporary ``git worktree``, interleaved round by round so that the drift of a shared
  machine's speed hits both alike; medians. The older tree is imported from its own checkout
  (the editable install's finder removed, as ``ab_single_run.py`` does).
- Node ready: from ``Popen`` to the node's own log line that it is ready (controller ``active:
  commanding from the next state``, plant ``... plant, joints ...``, recorder ``recording``):
  parameters declared, subscriptions made; the log line's stamp, not the reader's poll.

``python benchmarks/run.py --only bench_startup``.
"""

from __future__ import annotations

import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import ROOT, Result

OLD = "930c438"
CLI = """
import sys
sys.meta_path = [f for f in sys.meta_path if "__editable__" not in getattr(f, "__module__", "")]
sys.path.insert(0, {root!r})
from tde_control.cli import main
sys.exit(main(["sim", "--duration", {duration!r}]))
"""
READY = {
    "controller": "active: commanding from the next state",
    "plant": "plant, joints",
    "recorder": "recording",
}


def whole_process(root: Path, duration: str) -> float:
    """Wall time (s) of ``tde sim --duration DURATION`` as a fresh process of the tree at
    ``root``."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", CLI.format(root=str(root), duration=duration)],
                   check=True, cwd=root, capture_output=True)  # fmt: skip
    return time.perf_counter() - t0


def node_ready(name: str, log_dir: Path, domain_id: int) -> float:
    """Seconds from starting node ``name`` to its ready line (its log's own stamp)."""
    from tde_control.nodes.demo import loop_env, start_node, stop_process

    log = log_dir / f"{name}.log"
    started = time.time()
    params = [f"output:={log_dir / f'bag_{time.monotonic_ns()}'}"] if name == "recorder" else []
    proc = start_node(name, params, loop_env(domain_id), log)
    try:
        deadline = time.monotonic() + 60
        while READY[name] not in log.read_text(errors="replace"):
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"{name} never said it was ready:\n{log.read_text()[-2000:]}")
            time.sleep(0.002)
    finally:
        stop_process(proc)
    line = next(ln for ln in log.read_text().splitlines() if READY[name] in ln)
    return float(re.search(r"\[(\d+\.\d+)\]", line).group(1)) - started


def bench_startup(quick: bool) -> list[Result]:
    rounds = 2 if quick else 7
    results = []
    with tempfile.TemporaryDirectory(prefix="tde_startup_") as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old),
                        OLD], check=True)  # fmt: skip
        try:
            for duration, target in (("0.01", "within 1.5x of 930c438 (issue 29)"),
                                     ("20", ">= 2x faster than 930c438 (issue 29)")):  # fmt: skip
                if quick and duration == "20":
                    duration = "1"
                times: dict[str, list[float]] = {"ours": [], "old": []}
                for _ in range(rounds):
                    times["ours"].append(whole_process(ROOT, duration))
                    times["old"].append(whole_process(old, duration))
                ours, theirs = (statistics.median(v) for v in times.values())
                results.append(Result(
                    f"start-up: tde sim --duration {duration}, whole process, vs {OLD}", 0, 0,
                    0, 0, rounds, target, value=f"{ours:.2f} s vs {theirs:.2f} s",
                    note=f"{theirs / ours:.2f}x as fast; medians of {rounds} interleaved rounds",
                ))  # fmt: skip
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                           check=False)  # fmt: skip
        for i, name in enumerate(READY):
            ready = [node_ready(name, Path(tmp), 17 + (i % 2)) for _ in range(2 if quick else 5)]
            results.append(Result(
                f"start-up: {name} node ready (parameters declared, subscribed)", 0, 0, 0, 0,
                len(ready), "<= 0.5 s (issue 29)", value=f"{statistics.median(ready):.2f} s",
                note=f"median of {len(ready)}; from Popen to its ready line",
            ))  # fmt: skip
    return results
