"""What the ROS tests share: a peer node in the test process, crafted JointStates, summaries.

A :class:`Peer` has its own rclpy context (so several can live in one process, on one domain or
on several), publishes one topic and collects another.
"""

from __future__ import annotations

import os
import re
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from sim_plant.simulator import Simulator
from tde_control.control.laws import make_law
from tde_control.control.trajectory import PaperTrajectory
from tde_control.nodes.common import LOOP_QOS, ns_to_stamp

JOINTS = ["joint1", "joint2", "joint3"]
SETTLE_S = 0.3  # s: see Peer.wait_matched


class Peer:
    """A node in this process: publishes one topic, collects another."""

    def __init__(self, domain_id: int, pub: tuple, sub: tuple, name: str | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name or f"peer_{os.getpid()}", context=self.context)
        self.pub = self.node.create_publisher(pub[0], pub[1], LOOP_QOS)
        self.received: list = []
        self.sub = self.node.create_subscription(sub[0], sub[1], self.received.append, LOOP_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return cond()

    def wait_matched(self, timeout: float = 30.0, both: bool = False) -> None:
        """Our publisher has a subscriber; with ``both`` our subscription a publisher too (an
        answer published before that is matched would be lost: volatile QoS).

        Each side matches the other's endpoints on its own schedule, and only ours is visible
        here: our reader can have matched the peer's writer before that writer has matched our
        reader, and an answer written in between is lost (seen once under load: the first
        command of a controller never arrived). A further SETTLE_S of spinning lets the other
        side's matching catch up."""
        assert self.spin_until(
            lambda: (
                self.pub.get_subscription_count() > 0
                and (not both or self.sub.get_publisher_count() > 0)
            ),
            timeout,
        )
        if both:
            self.spin_until(lambda: False, SETTLE_S)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def joint_state(k: int, q, qd, effort, names=JOINTS) -> JointState:
    msg = JointState()
    ns_to_stamp(k * 1_000_000, msg.header.stamp)
    msg.name = list(names)
    msg.position = [float(v) for v in q]
    msg.velocity = [float(v) for v in qd]
    msg.effort = [float(v) for v in effort]
    return msg


def in_process_states(n: int):
    """n states (q, q', applied torque) of the in-process loop (FOTSMC-PID with the defaults,
    no friction), and the torques the undisturbed law commands for them."""
    sim = Simulator()
    law = make_law("fotsmc_pid")
    traj = PaperTrajectory()
    states, taus = [], []
    for _ in range(n):
        st = sim.state
        effort = sim.applied_torque
        states.append((st.q, st.qd, effort))
        taus.append(law.step(st.q, st.qd, traj.evaluate(st.t), effort))
        sim.step(taus[-1])
    return states, taus


def summary(log: str) -> dict[str, int]:
    line = [ln for ln in log.splitlines() if "summary:" in ln][-1]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


def ask(peer: Peer, msg, timeout: float = 10.0) -> list[float]:
    """Publish ``msg`` and return the next command."""
    n = len(peer.received)
    peer.pub.publish(msg)
    assert peer.spin_until(lambda: len(peer.received) > n, timeout), "no command"
    return list(peer.received[n].data)
