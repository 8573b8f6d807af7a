"""Integration tests of the control loop with the real nodes in separate processes.

plant + controller (+ recorder) are started by :func:`tde_control.nodes.demo.run_loop` exactly
as ``tde demo`` starts them. Bags are read back with ``rosbags`` (tde_control.bags), an
independent reader. Isolation: every test has its own ROS_DOMAIN_ID in 100-119, discovery is
localhost only, every wait is bounded, and only processes started here are ended, by PID.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from sim_plant.sensor import Sensor, sensor_profile
from tde_control.bags import align_by_stamp, read_custom_data, read_joint_states
from tde_control.control.laws import make_law
from tde_control.control.trajectory import PaperTrajectory
from tde_control.experiments.sim import simulate
from tde_control.nodes.common import LOOP_QOS
from tde_control.nodes.demo import loop_env, run_loop, start_node, stop_process

pytestmark = pytest.mark.ros

_BASE = 100 + (os.getpid() % 2) * 10  # 10 consecutive ids per run, all in 100-119


def domain(i: int) -> int:
    assert 0 <= i < 10
    return _BASE + i


def _summary(log: str) -> dict[str, int]:
    line = [ln for ln in log.splitlines() if "summary:" in ln][-1]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


@pytest.fixture(scope="module")
def lockstep_bags(tmp_path_factory) -> list[Path]:
    """Two recorded 2 s lock-step runs of FOTSMC-PID under Stribeck friction."""
    bags = []
    for i in range(2):
        out = tmp_path_factory.mktemp(f"loop{i}") / "bag"
        run = run_loop("fotsmc_pid", "stribeck", 2.0, out, domain_id=domain(i), timeout=120)
        assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
        bags.append(out)
    return bags


def test_lockstep_reproduces_the_in_process_simulation(lockstep_bags):
    """Same law, same settings, 2 s: joint positions agree to 1e-9 rad at every step."""
    states = read_joint_states(lockstep_bags[0]).once_per_stamp()
    sim = simulate("fotsmc_pid", "stribeck", 2.0)
    assert len(states.stamp_ns) == 2001  # states 0..2000; the sim records the 2000 it answered
    np.testing.assert_array_equal(states.stamp_ns[:2000], np.arange(2000) * 1_000_000)
    assert np.max(np.abs(states.position[:2000] - sim.q)) <= 1e-9
    assert np.max(np.abs(states.velocity[:2000] - sim.qd)) <= 1e-9
    np.testing.assert_allclose(states.effort[1:2001], sim.tau_applied, rtol=0, atol=1e-9)


def test_two_lockstep_runs_are_identical(lockstep_bags):
    a, b = (read_joint_states(bag).once_per_stamp() for bag in lockstep_bags)
    np.testing.assert_array_equal(a.stamp_ns, b.stamp_ns)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.effort, b.effort)


def test_recorded_bag_reads_back_with_rosbags(lockstep_bags):
    bag = lockstep_bags[0]
    recorded = read_joint_states(bag)
    # In arrival order; a state the plant re-sent (unanswered) repeats its stamp, once.
    assert np.all(np.diff(recorded.stamp_ns) >= 0)
    states = recorded.once_per_stamp()
    refs = read_joint_states(bag, "/controller/reference", states.joints)
    assert states.joints == ("joint1", "joint2", "joint3")
    assert len(refs.stamp_ns) == len(states.stamp_ns)  # one reference per state, none lost
    assert np.all(np.diff(refs.stamp_ns) > 0)
    ia, ib = align_by_stamp(states, refs)
    assert len(ia) == 2001
    sim = simulate("fotsmc_pid", "stribeck", 2.0)
    np.testing.assert_allclose(refs.position[ib][:2000], sim.ref_q, atol=1e-12)
    np.testing.assert_allclose(refs.effort[ib][:2000], sim.tau_cmd, atol=1e-9)  # commanded
    custom = read_custom_data(bag)
    assert custom["controller"] == "fotsmc_pid"
    assert custom["fotsmc_pid.K"] == "[30.0, 30.0, 30.0]"
    assert "tde_control_version" in custom


def test_lockstep_on_the_events_executor_reproduces_the_in_process_simulation(tmp_path):
    """``executor:=events`` on plant and controller: the loop runs (the nodes spin it with
    ``spin_once``, since ``EventsExecutor.spin()`` runs no callback with these wheels) and,
    being lock-step, gives the in-process result; SIGINT at the end stops every node."""
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=domain(6), timeout=90,
        plant_params=["executor:=events"], controller_params=["executor:=events"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    sim = simulate("fotsmc_pid", "stribeck", 1.0)
    assert len(states.stamp_ns) == 1001
    assert np.max(np.abs(states.position[:1000] - sim.q)) <= 1e-9


def test_plant_payload_and_friction_scale_reproduce_the_in_process_ones(tmp_path):
    """``payload:=2.5`` and ``friction_scale:=1.5`` on the plant node are
    ``simulate(payload=2.5, friction_scale=1.5)``: lock-step, 1e-9 rad."""
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=domain(7), timeout=90,
        plant_params=["payload:=2.5", "friction_scale:=1.5"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    sim = simulate("fotsmc_pid", "stribeck", 1.0, payload=2.5, friction_scale=1.5)
    assert np.max(np.abs(states.position[:1000] - sim.q)) <= 1e-9
    assert np.max(np.abs(sim.q - simulate("fotsmc_pid", "stribeck", 1.0).q)) > 1e-6


def test_plant_command_latency_is_the_in_process_command_latency(tmp_path):
    """``command_latency_steps:=2`` on the plant node and ``simulate(command_latency_steps=2)``
    apply each command two steps late with the same FIFO: lock-step equals in-process."""
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=domain(8), timeout=90,
        plant_params=["command_latency_steps:=2"],
        controller_params=["fotsmc_pid.second_tde:=false"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    sim = simulate(
        "fotsmc_pid", "stribeck", 1.0, command_latency_steps=2, overrides={"second_tde": False}
    )
    assert sim.success
    assert np.max(np.abs(states.position[:1000] - sim.q)) <= 1e-9


def test_plant_measurement_noise_is_the_in_process_noise(tmp_path):
    """``noise_sd`` and ``noise_seed`` on the plant node draw what ``simulate`` draws for its
    law: the recorded (measured) positions minus that noise sequence are the in-process arm's
    true positions, 1e-9 rad; a re-sent state carries the same noise."""
    sd_q, sd_qd, seed = 1e-4, 1e-3, 11
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=domain(9), timeout=90,
        plant_params=[f"noise_sd:=[{sd_q}, {sd_qd}]", f"noise_seed:={seed}"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    sim = simulate("fotsmc_pid", "stribeck", 1.0, noise_sd=(sd_q, sd_qd), noise_seed=seed)
    rng = np.random.default_rng(seed)
    noise = np.array([rng.standard_normal(6) for _ in range(1000)])
    np.testing.assert_allclose(states.position[:1000] - sd_q * noise[:, :3], sim.q, atol=1e-9)
    np.testing.assert_allclose(states.velocity[:1000] - sd_qd * noise[:, 3:], sim.qd, atol=1e-9)


def test_plant_sensor_is_the_in_process_sensor(tmp_path):
    """``sensor:=encoder_1e-4`` (1e-4 rad counts, differenced velocity) with a one-step delay
    and noise on the plant node measure what ``simulate(sensor=...)`` measures for its law:
    the recorded states are the sensor applied to the in-process arm's true states, 1e-9."""
    out = tmp_path / "bag"
    run = run_loop(
        "fotsmc_pid", "stribeck", 1.0, out, domain_id=domain(9), timeout=90,
        plant_params=["sensor:=encoder_1e-4", "sensor_delay_steps:=1",
                      "noise_sd:=[1.0e-5, 0.0]", "noise_seed:=5"],
        controller_params=["fotsmc_pid.second_tde:=false"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    states = read_joint_states(out).once_per_stamp()
    settings = replace(sensor_profile("encoder_1e-4"), delay_steps=1)
    sim = simulate("fotsmc_pid", "stribeck", 1.0, sensor=settings, noise_sd=(1e-5, 0.0),
                   noise_seed=5, overrides={"second_tde": False})  # fmt: skip
    assert sim.success
    sensor = Sensor([replace(settings, noise_sd=(1e-5, 0.0))], [5], 3, 1e-3)
    measured = [sensor.measure(k, sim.q[k][None], sim.qd[k][None]) for k in range(1000)]
    np.testing.assert_allclose(states.position[:1000], [m[0][0] for m in measured], atol=1e-9)
    np.testing.assert_allclose(states.velocity[:1000], [m[1][0] for m in measured], atol=1e-9)
    assert np.abs(states.position[:1000] - sim.q).max() > 1e-5  # quantised and noisy, not true


def test_realtime_loop_runs_at_1khz_without_lost_messages():
    """2 s on the wall clock. A command that misses its period is applied one period late; the
    extrapolating TDE cannot take that extra delay (docs/investigations.md, section 2), so the
    real-time loop runs the recommended configuration: plain TDE, S(0) = 0, drive limits."""
    run = run_loop(
        "fotsmc_pid", "none", 2.0, record=False, mode="realtime", domain_id=domain(2),
        controller_params=["fotsmc_pid.second_tde:=false", "fotsmc_pid.integral_init:=surface"],
        plant_params=["effort_limits:=[97.6, 186.4, 89.4]"], timeout=60,
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0}, run.logs
    plant, ctrl = _summary(run.logs["plant"]), _summary(run.logs["controller"])
    assert plant["steps"] == 2000, run.logs["plant"]
    # No command lost. The controller's state_timeout may fire once after the plant stopped:
    # that fault command is published to nobody (counted in commands_sent and fault_commands).
    assert ctrl["fault_commands"] <= 1 and ctrl["state_timeout"] == ctrl["fault_commands"]
    assert plant["commands_received"] == ctrl["commands_sent"] - ctrl["fault_commands"]
    # States: a controller that falls behind the 1 kHz wall clock (two cores shared by three
    # processes) keeps the newest 10 (KEEP_LAST) and drops the oldest; counted, bounded here.
    dropped = plant["states_published"] - (ctrl["states_received"] - ctrl["duplicate_states"])
    assert 0 <= dropped < 0.2 * plant["steps"]
    assert plant["rejected_commands"] == 0
    # About 1 kHz: most periods on time and answered before the next tick.
    # Wall-clock figures depend on the load of the machine: bounded loosely here, measured
    # in docs/PERFORMANCE.md (real-time loop, 60 s).
    assert plant["late_periods"] < 0.5 * plant["steps"]
    assert plant["missing_commands"] < 0.5 * plant["steps"]
    assert 1.9 < run.wall_s < 30.0  # paced by the wall clock, not as fast as possible


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        (["controller:=bogus"], "controller = 'bogus': allowed values are fotsmc_pid, fotsmc"),
        (["fotsmc_pid.lam:=2.5"], "fotsmc_pid.lam = 2.5: allowed range is (1, 2)"),
        (["fotsmc_pid.accel_source:='true'"], "not available on a ROS graph"),
        (["fotsmc_pid.phi:=1"], "phi"),  # an integer for a double parameter (DESIGN.md 4)
    ],
)
def test_bad_startup_parameter_exits_2_with_one_line(params, expected):
    env = loop_env(domain(3))
    args = [sys.executable, "-m", "tde_control.nodes.controller", "--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    errors = [ln for ln in proc.stderr.splitlines() if "configuration error" in ln]
    assert len(errors) == 1 and expected in errors[0], proc.stderr


def _stamp(msg: JointState) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_runtime_switch_and_refused_change(tmp_path):
    """Switch fotsmc_pid -> fotsmc at t ~ 1.5 s. The new law is warm-started (TDE from the last
    sample, fractional memory from the error history), so its first torque is what it commands
    in steady state: far from the jump a cold start would give. An out-of-range gain at runtime
    is refused with its reason and changes nothing."""
    env = loop_env(domain(4))
    ctrl = start_node("controller", [], env, tmp_path / "controller.log")
    plant = None
    context = Context()
    rclpy.init(context=context, domain_id=domain(4))
    node = rclpy.create_node("switch_probe", context=context)
    refs: dict[int, list[float]] = {}
    states: dict[int, JointState] = {}
    node.create_subscription(
        JointState, "/controller/reference", lambda m: refs.__setitem__(_stamp(m), list(m.effort)),
        LOOP_QOS,
    )  # fmt: skip
    node.create_subscription(
        JointState, "/joint_states", lambda m: states.__setitem__(_stamp(m), m), LOOP_QOS
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    def wait(future, seconds=10.0):
        deadline = time.monotonic() + seconds
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        return future.result()

    try:
        client = AsyncParameterClient(node, "controller")
        assert client.wait_for_services(timeout_sec=30.0)
        plant = start_node(
            "plant", ["duration:=3.0", "friction:=stribeck", "wait_for_subscribers:=2"], env,
            tmp_path / "plant.log",
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while max(refs, default=0) < 1_500_000_000 and time.monotonic() < deadline:
            time.sleep(0.002)
        bad = wait(client.set_parameters([Parameter("fotsmc_pid.lam", value=2.5)])).results[0]
        assert not bad.successful and "allowed range is (1, 2)" in bad.reason
        assert wait(client.get_parameters(["fotsmc_pid.lam"])).values[0].double_value == 1.9
        switched = wait(client.set_parameters([Parameter("controller", value="fotsmc")]))
        assert switched.results[0].successful
        plant.wait(90)
    finally:
        if plant is not None:
            stop_process(plant)
        stop_process(ctrl)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    log = (tmp_path / "controller.log").read_text()
    k = int(re.search(r"switched to law fotsmc at sample (\d+)", log).group(1))
    stamp = k * 1_000_000  # lock-step stamps are k h
    before, after = np.array(refs[stamp - 1_000_000]), np.array(refs[stamp])
    warm_jump = np.abs(after - before).max()
    # What a cold start of FOTSMC at that state would command (no TDE history, no memory).
    msg = states[stamp]
    cold = make_law("fotsmc")
    ref = PaperTrajectory().evaluate(k * 1e-3)
    cold_tau = cold.step(np.array(msg.position), np.array(msg.velocity), ref, np.array(msg.effort))
    cold_jump = np.abs(cold_tau - before).max()
    normal = np.abs(np.diff([refs[s] for s in sorted(refs) if s < stamp], axis=0))[-200:].max()
    assert cold_jump > 10.0  # the check below is not trivial
    print(
        f"switch at sample {k}: warm jump {warm_jump:.3g} N m, cold {cold_jump:.3g} N m, "
        f"largest step-to-step change in the 200 samples before {normal:.3g} N m"
    )
    assert warm_jump < 0.1 * cold_jump, (warm_jump, cold_jump, normal)


def test_tde_demo_writes_bag_and_analysis(tmp_path, monkeypatch, capsys):
    """`make demo` runs `tde demo`: nodes, bag, analysis beside it, the table printed."""
    from tde_control.cli import main

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain(5)))
    bag = tmp_path / "demo_bag"
    assert main(["demo", "--duration", "0.5", "--output", str(bag)]) == 0
    out = capsys.readouterr().out
    assert f"bag: {bag}" in out and "fotsmc_pid" in out
    analysis = tmp_path / "demo_bag_analysis"
    for name in ("metrics.json", "metrics.csv", "table.md", "tracking.png", "error.png"):
        assert (analysis / name).is_file(), name
    assert (bag / "metadata.yaml").is_file()
    # The README's headline is RMS for t >= 2 s (issue 23, item 5); the peak explained.
    assert "### RMS position error (rad), t >= 2 s (the paper's tables)" in out
    assert "this plant applies no drive limits" in out and "97.6, 186.4, 89.4 N m" in out
    assert "Incomplete recording" not in out  # the demo's plant waits for the recorder
