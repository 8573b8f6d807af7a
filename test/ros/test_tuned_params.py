"""A ``tde tune`` result on a ROS graph (issue 15): ``tuned.yaml`` starts the controller node
with exactly the tuned values, and ``config/tuned/fotsmc_pid.yaml`` with the plant's drive
limits reproduces the in-process loop (lock-step, 1e-9 rad).

Isolation: ROS_DOMAIN_ID in 80-89, discovery localhost only, bounded waits, only the
processes started here are ended, by PID; the tiny tuning's LocalCluster is on 127.0.0.1.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from tde_control.bags import read_joint_states
from tde_control.control.parameters import read_controller_config
from tde_control.experiments.sim import simulate
from tde_control.experiments.tune import run_tuning
from tde_control.nodes.demo import loop_env, run_loop, start_node, stop_process

pytestmark = pytest.mark.ros

_BASE = 80 + (os.getpid() % 5) * 2  # 2 consecutive ids per run, all in 80-89
LIMITS = [97.6, 186.4, 89.4]
TUNED = Path(__file__).resolve().parents[2] / "config" / "tuned" / "fotsmc_pid.yaml"


def test_tuned_yaml_starts_the_controller_node_with_exactly_the_tuned_values(tmp_path):
    spec = {
        "controller": "fotsmc_pid", "duration": 0.6,
        "free": {"K": [35.0, 300.0, "log", "per_joint"], "phi": [0.01, 10.0, "log"]},
        "scenarios": [{"name": "stribeck", "friction": "stribeck", "effort_limits": LIMITS}],
        "constraints": {"chattering_index_max": None}, "population": 4, "trials": 4, "seed": 2,
    }  # fmt: skip
    result = run_tuning(spec, tmp_path / "tune", workers=1, progress=False)
    expected = json.loads((result.out / "best.json").read_text())["law_params"]
    assert expected["K"] != [30.0] * 3  # not the configuration's values (bounds exclude them)
    env = loop_env(_BASE)
    ctrl = start_node("controller", [], env, tmp_path / "controller.log",
                      params_files=[result.out / "tuned.yaml"])  # fmt: skip
    context = Context()
    rclpy.init(context=context, domain_id=_BASE)
    node = rclpy.create_node("tuned_params_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        client = AsyncParameterClient(node, "controller")
        assert client.wait_for_services(timeout_sec=30.0)
        names = ["controller", *(f"fotsmc_pid.{k}" for k in expected)]
        future = client.get_parameters(names)
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        values = [parameter_value_to_python(v) for v in future.result().values]
    finally:
        stop_process(ctrl)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    got = dict(zip(names, values, strict=True))
    assert got.pop("controller") == "fotsmc_pid"
    for name, value in expected.items():
        node_value = got[f"fotsmc_pid.{name}"]
        node_value = list(node_value) if isinstance(value, list) else node_value
        assert node_value == value, name  # exactly: the file keeps every digit


def test_committed_tuned_file_on_the_graph_is_the_in_process_loop(tmp_path):
    """``tde demo --params-file config/tuned/fotsmc_pid.yaml --effort-limits ...`` runs this
    loop: the plant's drive limits, the tuned law, lock-step; 1 s against ``simulate``."""
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=_BASE + 1, timeout=90,
        plant_params=[f"effort_limits:={LIMITS}"], controller_params_files=[TUNED],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    section = read_controller_config(TUNED)["fotsmc_pid"]
    sim = simulate("fotsmc_pid", "stribeck", 1.0, overrides=section, effort_limits=LIMITS)
    assert len(states.stamp_ns) == 1001
    assert np.max(np.abs(states.position[:1000] - sim.q)) <= 1e-9
    np.testing.assert_allclose(states.effort[1:1001], sim.tau_applied, rtol=0, atol=1e-9)
    literal = simulate("fotsmc_pid", "stribeck", 1.0, effort_limits=LIMITS)
    assert np.max(np.abs(sim.q - literal.q)) > 1e-3  # the tuned law is not the literal one


def test_the_command_line_wins_over_a_plant_params_file_on_the_graph(tmp_path):
    """``tde demo``'s order for the nodes: the ``--params-file`` first, then the ``-p`` values
    (``start_node``), so the command line wins. A plant file says friction none and drive
    limits of 10 N m; ``friction:=stribeck`` and the PUMA's limits on the command line win: the
    lock-step run equals ``simulate`` with them to 1e-9 rad, and not the file's (fails with the
    file after the ``-p`` values: the in-process test of the precedence cannot see that order)."""
    plant_file = tmp_path / "plant.yaml"
    plant_file.write_text(
        "plant:\n  ros__parameters:\n    friction: none\n    effort_limits: [10.0, 10.0, 10.0]\n"
    )
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 0.3, out, domain_id=_BASE + 1, timeout=90,
        plant_params=[f"effort_limits:={LIMITS}"], plant_params_files=[plant_file],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    ours = simulate("fotsmc_pid", "stribeck", 0.3, effort_limits=LIMITS)
    files = simulate("fotsmc_pid", "none", 0.3, effort_limits=[10.0] * 3)
    assert np.max(np.abs(states.position[:300] - ours.q)) <= 1e-9
    assert np.max(np.abs(states.position[:300] - files.q)) > 1e-3
