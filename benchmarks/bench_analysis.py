"""Benchmark of the bag analysis (issue 5): ``tde analyze`` on a 60 s, 1 kHz bag of the three
loop topics (``/joint_states``, ``/controller/reference``, ``/effort_controller/commands``:
180,000 messages), figures included. Target: at most 5 s.

The bag holds a real closed-loop run: ``tde_control.experiments.sim.simulate`` (FOTSMC-PID,
Stribeck friction) written in the recorder's layout by
:func:`tde_control.experiments.bag_export.write_sim_bag` (rosbags' CDR serializer + our
``BagWriter``), so the figures draw realistic curves. Building the bag is not timed. ``quick``
uses a 5 s run.

``bench_bag_reading``: why ``tde_control.bags`` keeps its own MCAP container reader and CDR fast
path. On a 20 s demo bag (the three loop topics, 20,000 JointStates on ``/joint_states``), the
median of 5 interleaved repeats of: our container pass (``read_raw_topics``) against the ``mcap``
package's ``make_reader(...).iter_messages`` over the same topic, and our reading plus decoding
(``read_joint_states``) against ``rosbags``' ``AnyReader`` + ``deserialize_cdr`` of every
message.

Registered in ``benchmarks/run.py`` as ``bench_analysis`` and ``bench_bag_reading``; they can
also run alone: ``python benchmarks/bench_analysis.py [--quick]``.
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

__all__ = ["bench_analysis", "bench_bag_reading", "write_bench_bag"]


def write_bench_bag(path: Path, duration: float, controller: str = "fotsmc_pid") -> Path:
    """Simulate ``controller`` under Stribeck friction for ``duration`` s and write it as the
    loop would have recorded it (``write_sim_bag``)."""
    from tde_control.experiments.bag_export import write_sim_bag
    from tde_control.experiments.sim import simulate

    return write_sim_bag(simulate(controller, "stribeck", duration), path)


def bench_analysis(quick: bool) -> list[Any]:
    """Wall time of ``tde analyze BAG --out DIR`` in a fresh interpreter (imports, reading,
    decoding, metrics, JSON/CSV/Markdown and the three PNG figures), and of the same work
    in-process through the Python API (no interpreter start-up)."""
    from tde_control.analysis import analyze_bags
    from tde_control.bags import bag_info

    duration = 5.0 if quick else 60.0
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_bench_bag(Path(tmp) / "bench_bag", duration)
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


def bench_bag_reading(quick: bool) -> list[Any]:
    """Our MCAP container pass and CDR fast path against the ``mcap`` and ``rosbags`` readers
    (median of interleaved repeats, 20 s demo bag; ``quick``: 5 s bag, 3 repeats)."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from tde_control.bags import read_joint_states, read_raw_topics

    duration, repeats = (5.0, 3) if quick else (20.0, 5)
    topic = "/joint_states"

    def ours_container(bag: Path) -> int:
        return len(read_raw_topics(bag, [topic])[topic])

    def mcap_container(bag: Path) -> int:
        with open(next(bag.glob("*.mcap")), "rb") as f:
            return sum(1 for _ in make_reader(f).iter_messages(topics=[topic]))

    def ours_decoded(bag: Path) -> int:
        return len(read_joint_states(bag, topic).stamp_ns)

    def rosbags_decoded(bag: Path) -> int:
        with AnyReader([bag]) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
        return len(msgs)

    readers = {
        "container: read_raw_topics": ours_container,
        "container: mcap iter_messages": mcap_container,
        "read + decode: read_joint_states": ours_decoded,
        "read + decode: rosbags AnyReader + deserialize": rosbags_decoded,
    }
    times: dict[str, list[float]] = {name: [] for name in readers}
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_bench_bag(Path(tmp) / "demo", duration)
        counts = {name: fn(bag) for name, fn in readers.items()}  # warm-up, and the counts
        if len(set(counts.values())) != 1:
            raise RuntimeError(f"the readers disagree on the message count: {counts}")
        for _ in range(repeats):
            for name, fn in readers.items():
                t0 = time.perf_counter()
                fn(bag)
                times[name].append(time.perf_counter() - t0)
    medians = {name: float(np.median(v)) for name, v in times.items()}
    n = counts[next(iter(counts))]
    results = []
    for name, wall in medians.items():
        kind = name.split(":")[0]
        ours = medians[next(k for k in medians if k.startswith(kind))]
        note = f"{n} JointStates, median of {repeats}"
        if wall != ours:
            note += f"; {wall / ours:.1f}x ours"
        results.append(
            Result(
                f"bag reading, {duration:g} s demo bag, {name}",
                0,
                0,
                0,
                0,
                repeats,
                "ours faster (issue 12: why not mcap.reader)",
                note=note,
                value=f"{wall:.3f} s",
            )
        )
    return results


if __name__ == "__main__":
    for r in bench_analysis("--quick" in sys.argv[1:]) + bench_bag_reading(
        "--quick" in sys.argv[1:]
    ):
        print(f"{r.name}: {r.value} ({r.note}; target {r.target})")
