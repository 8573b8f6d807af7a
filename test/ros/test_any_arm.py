"""The loop on an arm of a model file: plant (MuJoCo, the 6-DOF PUMA 560), controller and
recorder as separate processes, read back by an independent reader.

- lock-step equals the in-process run of the same robot file to 1e-9 rad;
- the recorded states equal an open-loop MuJoCo rollout (MuJoCo called here directly) of the
  recorded commands from the recorded initial state;
- the bag is analysed with the arm's six joint names.

Isolation: ROS_DOMAIN_ID in 2-16, localhost discovery, bounded runs, processes ended by PID.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tde_control.analysis import analyze_run, load_run
from tde_control.bags import align_by_stamp, read_float64_arrays, read_joint_states
from tde_control.experiments.robot_config import read_robot_config
from tde_control.experiments.sim import simulate
from tde_control.nodes.demo import run_loop

pytestmark = pytest.mark.ros

_BASE = 2 + (os.getpid() % 3) * 5  # 5 consecutive ids per run, all in 2-16
ROBOT = Path(__file__).resolve().parents[2] / "config" / "robots" / "puma560_6dof.yaml"
JOINTS = [f"joint{i}" for i in range(1, 7)]


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("arm6") / "bag"
    run = run_loop(
        "fotsmc_pid", "none", 2.0, out, domain_id=_BASE, timeout=120,
        controller_params_files=[ROBOT], plant_params_files=[ROBOT],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    return out


def test_lockstep_on_a_mujoco_arm_equals_the_in_process_run(bag):
    robot = read_robot_config(ROBOT)
    sim = simulate("fotsmc_pid", duration=2.0, overrides=robot.law_params("fotsmc_pid"),
                   **robot.simulate_kwargs())  # fmt: skip
    states = read_joint_states(bag).once_per_stamp()
    assert states.joints == tuple(JOINTS)
    assert len(states.stamp_ns) == 2001
    assert np.max(np.abs(states.position[:2000] - sim.q)) <= 1e-9
    assert np.max(np.abs(states.velocity[:2000] - sim.qd)) <= 1e-9
    np.testing.assert_allclose(states.effort[1:2001], sim.tau_applied, rtol=0, atol=1e-9)


def test_recorded_states_are_an_open_loop_rollout_of_the_recorded_commands(bag):
    """MuJoCo by hand: the model file, RK4 at 1 ms, actuators off, qfrc_applied = the
    recorded command clipped to the limits; from the first recorded state, each recorded
    command in turn must give the next recorded state. The commands are taken from the
    controller's reference (its effort is the torque commanded for the state of the same
    stamp): the unstamped command topic repeats the answer to a state the plant re-sent."""
    robot = read_robot_config(ROBOT)
    states = read_joint_states(bag).once_per_stamp()
    refs = read_joint_states(bag, "/controller/reference", states.joints)
    ia, ib = align_by_stamp(states, refs)
    np.testing.assert_array_equal(ia, np.arange(len(ia)))  # every state from the first on
    commands = refs.effort[ib]
    assert {tuple(c) for c in read_float64_arrays(bag).data} >= {tuple(c) for c in commands}
    limits = np.array(robot.plant["effort_limits"])
    m = mujoco.MjModel.from_xml_path(str(Path(ROBOT).parents[2] / "models" / "puma560_6dof.xml"))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = states.position[0], states.velocity[0]
    assert len(commands) >= 2000
    worst = 0.0
    for k in range(2000):
        d.qfrc_applied[:] = np.clip(commands[k], -limits, limits)
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.abs(d.qpos - states.position[k + 1]).max()))
    assert worst <= 1e-12


def test_the_bag_analyses_with_the_arms_joint_names(bag):
    run = load_run(bag)
    assert list(run.joints) == JOINTS
    metrics = analyze_run(run)
    assert set(metrics.joints) == set(JOINTS)
    assert all(metrics.joints[j]["rms"] < 0.01 for j in JOINTS)


def test_two_loops_in_two_namespaces_share_a_domain(tmp_path):
    """The 3-DOF PUMA in /left and the 6-DOF MuJoCo arm in /right, at the same time on one
    domain: each bag holds its own namespaced loop, each equals its in-process run, and the
    analysis finds each loop's topics by itself."""
    import threading

    puma = ROBOT.with_name("puma560_3dof.yaml")
    runs = {}

    def loop(name: str, robot: Path) -> None:
        runs[name] = run_loop(
            "fotsmc_pid", read_robot_config(robot).plant.get("friction", "none"), 1.0,
            tmp_path / name, domain_id=_BASE + 1, timeout=120, namespace=f"/{name}",
            controller_params_files=[robot], plant_params_files=[robot],
        )  # fmt: skip

    threads = [threading.Thread(target=loop, args=a) for a in (("left", puma), ("right", ROBOT))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(180)
    for name, robot in (("left", puma), ("right", ROBOT)):
        run = runs[name]
        assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
        states = read_joint_states(tmp_path / name, f"/{name}/joint_states").once_per_stamp()
        cfg = read_robot_config(robot)
        sim = simulate("fotsmc_pid", duration=1.0, overrides=cfg.law_params("fotsmc_pid"),
                       **cfg.simulate_kwargs())  # fmt: skip
        assert len(states.stamp_ns) == 1001
        assert np.max(np.abs(states.position[:1000] - sim.q)) <= 1e-9
        loaded = load_run(tmp_path / name)  # the namespace found in the bag
        assert len(loaded.joints) == sim.q.shape[1]


@pytest.mark.parametrize("keep", [False, True])
def test_the_plant_node_disables_a_model_files_actuators_unless_asked(tmp_path, keep):
    """A chain whose file has a position servo on j1 (kp 500, target 0), started at
    q = (0.3, 0) and answered with zero torque by a peer: with ``use_model_actuators`` unset
    the plant node's states are the rollout of the same arm without the servo, bit for bit; with
    it true, the servo pulls j1 towards 0 (fails if the node kept, or dropped, the file's
    actuators whatever the parameter: no model on the ROS path had one)."""
    import sys
    import time

    from peers import Peer
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from arms import write_chain  # test/arms.py

    from sim_plant.friction import make_friction
    from sim_plant.mujoco_plant import MujocoModel
    from tde_control.nodes.demo import loop_env, start_node, stop_process

    path = write_chain(tmp_path, 2, actuator=True)
    (tmp_path / "plain").mkdir()
    free = MujocoModel(write_chain(tmp_path / "plain", 2))
    q0 = [0.3, 0.0]
    plant = free.batch(1, [make_friction("none")], q0=q0)
    expected = []
    for k in range(30):
        expected.append(plant.q[0].copy())
        plant.step(np.zeros((1, 2)), k * 1e-3)
    domain_id = _BASE + 2 + int(keep)
    params = [f"model:={path}", "friction:=none", f"initial_position:={q0}", "duration:=0.029",
              f"use_model_actuators:={str(keep).lower()}"]  # fmt: skip
    proc = start_node("plant", params, loop_env(domain_id), tmp_path / "plant.log")
    peer = Peer(domain_id, (Float64MultiArray, "/effort_controller/commands"),
                (JointState, "/joint_states"))  # fmt: skip
    try:
        peer.wait_matched(both=True)
        zero = Float64MultiArray(data=[0.0, 0.0])
        answered = 0
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            peer.spin_until(lambda n=answered: len(peer.received) > n, 0.1)
            for _ in range(len(peer.received) - answered):  # each state (a re-sent one too)
                peer.pub.publish(zero)
                answered += 1
        assert proc.wait(30) == 0, (tmp_path / "plant.log").read_text()[-2000:]
    finally:
        stop_process(proc)
        peer.close()
    states = {m.header.stamp.nanosec // 1_000_000: np.array(m.position) for m in peer.received}
    got = np.array([states[k] for k in range(30)])
    if keep:
        assert got[-1, 0] < 0.3 - 1e-3  # the servo pulled j1 towards its target 0
    else:
        np.testing.assert_array_equal(got, np.array(expected))
