"""Benchmarks of the loop on a real ROS graph (issue 6): lock-step rate per law and executor,
the real-time round trip, and the recorder's CPU share and loss.

Every run starts plant and controller (and the recorder) as separate processes with
:func:`tde_control.nodes.demo.run_loop`, exactly as ``tde demo`` does, and reads the figures
from the ``summary:`` log lines the nodes print at exit.

- **Lock-step rate.** Steps per second of wall time inside the plant's loop (``steps`` /
  ``loop_wall_us``, start-up excluded) for each law and the trivial PD law, on the
  SingleThreadedExecutor and on the EventsExecutor (both nodes on the same one), with the
  plant's drive limits: without them FOTSMC's cold-start torque (1.2e5 N m, the paper's gains)
  spins the simulated arm to 60 rad/s, the controller rejects the states as position jumps
  and the loop measured is a faulted one (a run with rejected states is an error here). The runs are
  interleaved (PD, FOTSMC-PID, FOTSMC, AFONTSMC, then again) and repeated, and the ratio is
  that of the medians: a single pair of runs on a shared 2-core machine differs by +-20% from
  the machine's load alone (docs/PERFORMANCE.md, notes).
- **Real time.** FOTSMC-PID at 1 kHz for 60 s: round trip p50/p99, lost commands, states
  dropped by the controller's keep-last queue, late periods.
- **Real-time target (issue 22).** Plant + controller + recorder, 60 s at 1 kHz, with the
  nodes' defaults and with docs/deployment.md's settings (events executor, one core each,
  SCHED_FIFO 50): stale periods, round trip, the controller's callback p50/p99, loss in the bag.
- **Recorder.** The same real-time run recorded: the three loop topics at 1 kHz (3,000
  messages/s, plus /diagnostics at 1 Hz). Loss is what was published minus what the bag holds,
  per topic; the CPU share is the recorder's CPU time (``cpu_s`` of its exit line) over the
  run's wall time.

Registered in ``benchmarks/run.py``; alone: ``python benchmarks/bench_ros.py [--quick]``.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
from harness import (  # benchmarks/ is on sys.path
    DRIVE_LIMITS,
    REALTIME_PARAMS,
    Result,
    lost_commands,
    node_summary,
)

__all__ = ["TUNED_REALTIME", "bench_realtime_loop", "bench_recorder", "bench_ros_loop"]

LAWS = ("pd", "fotsmc_pid", "fotsmc", "afontsmc")
EXECUTORS = ("single", "events")


def _domain() -> int:
    return 60 + os.getpid() % 20  # benchmarks use ROS_DOMAIN_ID 60-79


def bench_ros_loop(quick: bool) -> list[Result]:
    """Lock-step steps/s per law beside PD, per executor (interleaved, repeated), and the
    real-time round trip over 60 s."""
    from tde_control.nodes.demo import run_loop

    duration = 1.0 if quick else 10.0
    repeats = 1 if quick else 5
    laws = ("pd", "fotsmc_pid") if quick else LAWS
    rates: dict[tuple[str, str], list[float]] = {}
    rtt: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for _ in range(repeats):
        for executor in EXECUTORS:
            for law in laws:
                run = run_loop(
                    law, "stribeck", duration, record=False, domain_id=_domain(),
                    plant_params=[f"executor:={executor}", DRIVE_LIMITS],
                    controller_params=[f"executor:={executor}"],
                )  # fmt: skip
                c = node_summary(run.logs["controller"])
                if c.get("rejected_messages", 0):  # a faulted loop says nothing of the rate
                    raise RuntimeError(f"{law}: the controller rejected states: {c}")
                s = node_summary(run.logs["plant"])
                rates.setdefault((executor, law), []).append(s["steps"] / (s["loop_wall_us"] / 1e6))
                rtt.setdefault((executor, law), []).append((s["rtt_p50_us"], s["rtt_p99_us"]))
    results = []
    for executor in EXECUTORS:
        pd_rate = float(np.median(rates[(executor, "pd")]))
        for law in laws:
            r = rates[(executor, law)]
            p50s = [a for a, _ in rtt[(executor, law)]]
            p99s = [b for _, b in rtt[(executor, law)]]
            ratio = float(np.median(r)) / pd_rate
            results.append(
                Result(
                    f"ROS lock-step, {law}, {executor} executor, {duration:g} s x {repeats}",
                    0, 0, 0, 0, len(r),
                    ">= 0.85 of PD for FOTSMC-PID; the others: report (issue 6); "
                    "FOTSMC-PID >= 2,000 steps/s (issue 22)",
                    value=(f"{np.median(r):.0f} steps/s" if law == "pd"
                           else f"{np.median(r):.0f} steps/s, {ratio:.2f} of PD"),
                    note=(f"runs {', '.join(f'{x:.0f}' for x in r)} steps/s; round trip p50 "
                          f"{np.median(p50s):.0f} us, p99 {np.median(p99s):.0f} us"),
                )
            )  # fmt: skip
    rt_duration = 2.0 if quick else 60.0
    run = run_loop(
        "fotsmc_pid", "none", rt_duration, record=False, mode="realtime", domain_id=_domain(),
        **REALTIME_PARAMS,
    )  # fmt: skip
    s, c = node_summary(run.logs["plant"]), node_summary(run.logs["controller"])
    dropped = s["states_published"] - (c["states_received"] - c["duplicate_states"])
    results.append(
        Result(
            f"ROS real-time loop, {rt_duration:g} s, round trip p50 / p99",
            0,
            0,
            0,
            0,
            1,
            "report; 0 lost (issue 6)",
            value=f"{s['rtt_p50_us']} / {s['rtt_p99_us']} us",
            note=(
                f"commands sent {c['commands_sent']} (of which {c['fault_commands']} after the "
                f"plant stopped, state_timeout), received {s['commands_received']} (lost "
                f"{lost_commands(c, s)}); states dropped by the "
                f"controller's queue {dropped}; periods without a new command "
                f"{s['missing_commands']} of {s['steps']}; late periods {s['late_periods']}"
            ),
        )
    )
    return results


def bench_recorder(quick: bool) -> list[Result]:
    """Recorder CPU share and loss while recording the real-time loop (3,000 messages/s), with
    the default ``max_chunk_interval`` (0.5 s: a kill loses at most that) and with size-only
    chunks (``max_chunk_interval:=0``, the recorder before issue 14), run one after the other."""
    from tde_control.bags import bag_info
    from tde_control.nodes.demo import run_loop

    duration = 2.0 if quick else 60.0
    results, cpu_shares = [], []
    for label, params in (
        ("chunks closed at 768 KiB or 0.5 s (default)", []),
        ("chunks closed at 768 KiB only", ["max_chunk_interval:=0.0"]),
    ):
        with tempfile.TemporaryDirectory(prefix="tde_bench_rec_") as tmp:
            bag = Path(tmp) / "bag"
            run = run_loop(
                "fotsmc_pid", "none", duration, bag, mode="realtime", domain_id=_domain(),
                recorder_params=params, **REALTIME_PARAMS,
            )  # fmt: skip
            counts = {t.name: t.message_count for t in bag_info(bag).topics}
        s, c = node_summary(run.logs["plant"]), node_summary(run.logs["controller"])
        cpu = re.findall(r"cpu_s=([0-9.]+)", run.logs["recorder"])
        cpu_s = float(cpu[-1]) if cpu else float("nan")
        published = {
            "/joint_states": s["states_published"],
            "/effort_controller/commands": c["commands_sent"],
            # One reference per law step: every command but repeated answers and fault commands.
            "/controller/reference": c["commands_sent"]
            - c["duplicate_states"]
            - c["fault_commands"],
        }
        lost = {t: n - counts.get(t, 0) for t, n in published.items()}
        total = sum(published.values())
        results.append(
            Result(
                f"recorder, real-time loop {duration:g} s, 3 loop topics at 1 kHz, {label}",
                0,
                0,
                0,
                0,
                total,
                "0 lost at 3,000 messages/s (issue 6); CPU within +20 % of size-only (issue 14)",
                value=f"lost {sum(lost.values())} of {total}; CPU {100 * cpu_s / run.wall_s:.0f}%",
                note=(
                    f"{total / duration:.0f} messages/s of loop topics; lost per topic "
                    f"{', '.join(f'{t} {n}' for t, n in lost.items())}; recorder CPU "
                    f"{cpu_s:.1f} s over {run.wall_s:.1f} s of wall time (one core = 100%), "
                    f"{1e6 * cpu_s / max(sum(counts.values()), 1):.0f} us per message; "
                    f"exit codes {run.returncodes}"
                ),
            )
        )
        cpu_shares.append(cpu_s / run.wall_s)
    results.append(
        Result(
            "recorder CPU share, chunks closed at 0.5 s / at 768 KiB only, same load",
            0,
            0,
            0,
            0,
            2,
            "<= 1.2 (issue 14)",
            value=f"{cpu_shares[0] / cpu_shares[1]:.2f}",
            note="one run each, one after the other (the two rows above)",
        )
    )
    return results


# The settings of docs/deployment.md ("A 1 kHz loop in real time") on this 2-core machine: each
# loop node on its own core at SCHED_FIFO 50 (ros2_control's default thread priority), on the
# events executor; the recorder left to the normal scheduler.
TUNED_REALTIME = {
    "plant": ["executor:=events", "cpu_affinity:=[0]", "realtime_priority:=50"],
    "controller": ["executor:=events", "cpu_affinity:=[1]", "realtime_priority:=50"],
}


def bench_realtime_loop(quick: bool) -> list[Result]:
    """Issue 22's first target: plant + controller + recorder in real time at 1 kHz (FOTSMC-PID
    with plain TDE and S(0) = 0, Stribeck friction, drive limits; everything else the nodes'
    defaults), then the same loop with the settings of docs/deployment.md. Stale periods (the
    plant's ``missing_commands``), round trip and the controller's callback time (its
    ``compute_p50_us`` / ``compute_p99_us`` over the run) from the summary lines; loss from the
    bag."""
    from tde_control.bags import bag_info
    from tde_control.nodes.demo import run_loop

    duration = 2.0 if quick else 60.0
    results = []
    for label, extra in (("defaults", {"plant": [], "controller": []}),
                         ("deployment.md settings", TUNED_REALTIME)):  # fmt: skip
        with tempfile.TemporaryDirectory(prefix="tde_bench_rt_") as tmp:
            bag = Path(tmp) / "bag"
            run = run_loop(
                "fotsmc_pid", "stribeck", duration, bag, mode="realtime", domain_id=_domain(),
                plant_params=REALTIME_PARAMS["plant_params"] + extra["plant"],
                controller_params=REALTIME_PARAMS["controller_params"] + extra["controller"],
            )  # fmt: skip
            counts = {t.name: t.message_count for t in bag_info(bag).topics}
        plant, ctl = node_summary(run.logs["plant"]), node_summary(run.logs["controller"])
        published = {"/joint_states": plant["states_published"],
                     "/effort_controller/commands": ctl["commands_sent"]}  # fmt: skip
        lost = sum(n - counts.get(t, 0) for t, n in published.items())
        stale = plant["missing_commands"] / max(plant["steps"], 1)
        results.append(Result(
            f"real-time loop, plant + controller + recorder, {duration:g} s at 1 kHz, {label}: "
            "stale periods; round trip p50 / p99; controller callback p50 / p99",
            0, 0, 0, 0, plant["steps"],
            "<= 0.1 % stale; round trip p99 <= 500 us; callback p50 <= 80 us, p99 <= 250 us; "
            "0 lost (issue 22)",
            value=(f"{100 * stale:.2f} % stale; {plant['rtt_p50_us']} / {plant['rtt_p99_us']} "
                   f"us; {ctl['compute_p50_us']} / {ctl['compute_p99_us']} us"),
            note=(f"{plant['missing_commands']} of {plant['steps']} periods without a fresh "
                  f"command, late periods {plant['late_periods']}; lost in the bag {lost} of "
                  f"{sum(published.values())} states and commands; settings "
                  f"{' '.join(extra['plant'] + extra['controller']) or 'none'}"),
        ))  # fmt: skip
    return results


if __name__ == "__main__":
    quick = "--quick" in sys.argv[1:]
    for res in bench_ros_loop(quick) + bench_realtime_loop(quick) + bench_recorder(quick):
        print(f"{res.name}: {res.value} ({res.note})")
