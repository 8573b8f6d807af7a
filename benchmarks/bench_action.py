"""The FollowJointTrajectory action in the loop (issue 30): the controller's state callback with a
goal running and without, A/B in one run.

The real-time plant node and the controller node with their defaults (events executor), and
this process as the action client. Phases of ``PHASE_S`` s alternate: no goal (the controller
holds), then a goal whose trajectory moves every joint for the whole phase (a point every
0.1 s), ``ROUNDS`` times. The controller's ``/diagnostics`` give, once a second, the p50 and
p99 of its state callback over the last 1,000 states (``compute_p50_us``, ``compute_p99_us``);
the first message of each phase is dropped (its window straddles the switch). Reported: the
median over a phase kind's seconds, and the spread between the rounds of the same kind (what
"within noise" is measured against).

Registered in ``benchmarks/run.py`` as ``bench_action``; alone: ``python
benchmarks/bench_action.py [--quick]``.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import Result  # benchmarks/ is on sys.path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = ["bench_action", "measure"]

DOMAIN = 61
PHASE_S = 6.0
ROUNDS = 3


def _goal(action_type, joints, q0, duration: float):
    from tde_control.control.joint_trajectory import make_command
    from tde_control.nodes.trajectory import msg_from_command

    points = []
    for k in range(1, round(duration / 0.1) + 1):
        t = 0.1 * k
        offset = 0.1 * math.sin(2 * math.pi * t / duration) if k < round(duration / 0.1) else 0
        points.append((t, [q + offset for q in q0], [], []))
    goal = action_type.Goal()
    goal.trajectory = msg_from_command(make_command(joints, points, joints))
    return goal


def measure(quick: bool) -> dict[str, list[tuple[float, float]]]:
    """Per phase kind ("goal", "none"): the (p50, p99) us of each second kept, per round."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from sim_plant.simulator import PAPER_INITIAL_POSITION
    from tde_control.nodes.demo import loop_env, start_node, stop_processes
    from tde_control.nodes.trajectory.interfaces import load_control_msgs

    types = load_control_msgs()
    if isinstance(types, str):
        raise RuntimeError(types)
    phase_s, rounds = (3.0, 1) if quick else (PHASE_S, ROUNDS)
    env = loop_env(DOMAIN)
    out = Path(tempfile.mkdtemp(prefix="bench_action_"))
    procs = [
        start_node("controller", ["trajectory:=hold"], env, out / "controller.log"),
        start_node("plant", ["mode:=realtime", "friction:=stribeck"], env, out / "plant.log"),
    ]
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    node = rclpy.create_node(f"bench_action_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen: list[tuple[float, float, float]] = []  # (wall, p50, p99)

    def on_diag(msg) -> None:
        for status in msg.status:
            if status.name == "tde_control: controller":
                v = {kv.key: kv.value for kv in status.values}
                if v.get("lifecycle_state") == "active" and float(v["compute_p50_us"]) > 0:
                    seen.append((time.monotonic(), float(v["compute_p50_us"]),
                                 float(v["compute_p99_us"])))  # fmt: skip

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    client = ActionClient(node, types.FollowJointTrajectory, "/controller/follow_joint_trajectory")
    phases: dict[str, list[tuple[float, float]]] = {"none": [], "goal": []}

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.monotonic() + 30
        while not client.server_is_ready() or not seen:
            if time.monotonic() > deadline:
                raise RuntimeError(f"no controller (logs in {out})")
            spin(0.1)
        spin(2.0)  # the kernels compiled, the loop settled
        q0 = list(PAPER_INITIAL_POSITION)  # the plant's start, which the controller holds
        for _ in range(rounds):
            for kind in ("none", "goal"):
                start = time.monotonic()
                if kind == "goal":
                    joints = ["joint1", "joint2", "joint3"]
                    goal = _goal(types.FollowJointTrajectory, joints, q0, phase_s)
                    sent = client.send_goal_async(goal)
                    while not sent.done():
                        spin(0.01)
                    assert sent.result().accepted
                spin(phase_s)
                kept = [(p50, p99) for wall, p50, p99 in seen
                        if start + 1.0 < wall <= start + phase_s]  # fmt: skip
                phases[kind].append(kept[1:] if len(kept) > 1 else kept)
                if kind == "goal":
                    spin(0.5)  # the goal's end
    finally:
        client.destroy()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop_processes(procs)
    return phases


def bench_action(quick: bool) -> list[Result]:
    phases = measure(quick)
    rows = []
    medians = {}
    for kind in ("none", "goal"):
        every = [x for round_ in phases[kind] for x in round_]
        p50 = float(np.median([a for a, _ in every]))
        p99 = float(np.median([b for _, b in every]))
        per_round = [float(np.median([b for _, b in r])) for r in phases[kind] if r]
        medians[kind] = (p50, p99, per_round)
    spread = max(medians["none"][2]) - min(medians["none"][2]) if len(medians["none"][2]) > 1 else 0
    for kind, label in (("none", "no goal"), ("goal", "a goal running")):
        p50, p99, per_round = medians[kind]
        rows.append(Result(
            name=f"controller state callback, real-time loop, {label} (p50 / p99 us)",
            median_us=0, p10_us=0, p90_us=0, p99_us=0, n=sum(len(r) for r in phases[kind]),
            target="the same within noise (issue 30)",
            value=f"{p50:.0f} / {p99:.0f}",
            note=f"per round p99 {', '.join(f'{x:.0f}' for x in per_round)} us; "
                 f"{len(phases[kind])} phases of {3.0 if quick else PHASE_S:g} s, "
                 f"the medians of the controller's per-second figures",
        ))  # fmt: skip
    goal_p99, none_p99 = medians["goal"][1], medians["none"][1]
    rows.append(Result(
        name="controller callback p99, a goal running minus none (us)",
        median_us=0, p10_us=0, p90_us=0, p99_us=0, n=0,
        target="within the spread of the no-goal rounds",
        value=f"{goal_p99 - none_p99:+.0f}",
        note=f"no-goal rounds spread {spread:.0f} us (max - min of their p99)",
    ))  # fmt: skip
    return rows


if __name__ == "__main__":
    for r in bench_action("--quick" in sys.argv):
        print(f"{r.name}: {r.value} ({r.note})")
