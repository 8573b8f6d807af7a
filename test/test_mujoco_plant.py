"""The MuJoCo plant: loading and joint selection, dynamics against closed forms, the held
command against a plain MuJoCo loop, divergence, and the closed loop at n = 1, 3, 6, 7 joints
through every law (run i of a batch = the run alone, bit for bit)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from arms import chain_mjcf, gains_for, write_chain  # test/arms.py

from sim_plant.friction import make_friction
from sim_plant.mujoco_plant import MujocoModel, MujocoPlant, MujocoSimulator, resolve_model_path
from sim_plant.plants import load_plant_model
from tde_control.control.laws import LAWS, make_law
from tde_control.control.trajectory import make_trajectory
from tde_control.errors import ConfigError
from tde_control.experiments.batch import LoopRun, simulate_batch
from tde_control.experiments.sim import simulate, tracking_metrics

PENDULUM = """<mujoco><option timestep="0.001" gravity="0 0 -9.81"/>
<worldbody><body name="arm">
  <joint name="swing" type="hinge" axis="0 -1 0" armature="0.3" damping="{damping}"/>
  <inertial pos="{length} 0 0" mass="{mass}" diaginertia="0.03 {iyy} 0.03"/>
</body></worldbody></mujoco>"""


def _pendulum(tmp_path, mass=2.0, length=0.4, iyy=0.05, damping=0.0):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM.format(mass=mass, length=length, iyy=iyy, damping=damping))
    return MujocoModel(path)


def test_pendulum_dynamics_match_the_closed_form(tmp_path):
    """One hinge about -y with its mass m at distance l along x: M = Iyy + m l^2 + armature,
    gravity torque m g l cos(q) (q = 0 horizontal, positive lifts the mass)."""
    arm = _pendulum(tmp_path)
    m, ln, iyy, ja, g = 2.0, 0.4, 0.05, 0.3, 9.81
    for q in (-1.0, 0.0, 0.7, 2.5):
        assert arm.mass_matrix([q])[0, 0] == pytest.approx(iyy + m * ln * ln + ja, rel=1e-12)
        assert arm.bias([q], [0.0])[0] == pytest.approx(m * g * ln * math.cos(q), rel=1e-9)
        qdd = 1.7
        tau = arm.inverse_dynamics(np.array([q]), np.array([0.3]), np.array([qdd]))[0]
        expected = (iyy + m * ln * ln + ja) * qdd + m * g * ln * math.cos(q)
        assert tau == pytest.approx(expected, rel=1e-9)
    assert arm.lambda_min(samples=20) == pytest.approx(iyy + m * ln * ln + ja, rel=1e-12)


def test_a_held_torque_is_what_a_plain_mujoco_loop_gives(tmp_path):
    """The plant's steps equal MuJoCo stepped by hand with qfrc_applied (open-loop rollout of
    the same commands from the same initial state), RK4 at the period."""
    path = write_chain(tmp_path, 4)
    arm = MujocoModel(path)
    plant = arm.batch(1, [make_friction("none")], q0=[0.1, -0.2, 0.3, 0.05])
    rng = np.random.default_rng(3)
    commands = rng.uniform(-5, 5, (200, 4))
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    d.qpos[:] = [0.1, -0.2, 0.3, 0.05]
    for k, tau in enumerate(commands):
        plant.step(tau[None], k * 1e-3)
        d.qfrc_applied[:] = tau
        mujoco.mj_step(m, d)
        np.testing.assert_array_equal(plant.q[0], d.qpos)
        np.testing.assert_array_equal(plant.qd[0], d.qvel)


def test_effort_limits_clip_and_are_reported(tmp_path):
    arm = MujocoModel(write_chain(tmp_path, 2))
    plant = arm.batch(2, [make_friction("none")] * 2, effort_limits=[[1.0, 2.0], [10.0, 10.0]])
    applied = plant.step(np.array([[5.0, -5.0], [5.0, -5.0]]), 0.0)
    np.testing.assert_array_equal(applied, [[1.0, -2.0], [5.0, -5.0]])
    np.testing.assert_array_equal(plant.saturated, [True, False])


def test_stribeck_friction_opposes_the_motion(tmp_path):
    """eq. 11 at the step's starting velocity, held: a joint spinning about a vertical axis
    (no gravity torque) slows down by (b0 + ...) / M per second."""
    path = tmp_path / "spin.xml"
    path.write_text(
        '<mujoco><worldbody><body><joint name="z" type="hinge" axis="0 0 1" armature="1"/>'
        '<geom type="sphere" size="0.01" mass="0.001"/></body></worldbody></mujoco>'
    )
    arm = MujocoModel(path)
    plant = MujocoPlant(arm, 1, [make_friction("stribeck")], qd0=2.0)  # a spinning start
    plant.step(np.zeros((1, 1)), 0.0)
    inertia = arm.mass_matrix([0.0])[0, 0]
    f = make_friction("stribeck").joint_torque(2.0)
    assert plant.qd[0, 0] == pytest.approx(2.0 - 1e-3 * f / inertia, rel=1e-9)


def test_the_files_actuators_are_off_unless_asked(tmp_path):
    path = write_chain(tmp_path, 2, actuator=True)
    (tmp_path / "plain").mkdir()
    free = MujocoModel(write_chain(tmp_path / "plain", 2))  # the same arm without the servo
    off = MujocoModel(path)
    on = MujocoModel(path, use_model_actuators=True)
    q0 = [0.0, 0.5]
    runs = {name: a.batch(1, [make_friction("none")], q0=q0) for name, a in
            (("free", free), ("off", off), ("on", on))}  # fmt: skip
    for plant in runs.values():
        plant.data(0).ctrl[:] = 1.0  # a servo target that would move joint 1
        for k in range(50):
            plant.step(np.zeros((1, 2)), k * 1e-3)
    np.testing.assert_array_equal(runs["off"].q, runs["free"].q)
    assert abs(runs["on"].q[0, 0]) > 1e-3


def test_a_diverging_run_is_restored_and_flagged(tmp_path):
    arm = MujocoModel(write_chain(tmp_path, 2))
    plant = arm.batch(2, [make_friction("none")] * 2)
    before = plant.q
    tau = np.array([[0.0, 0.0], [np.inf, 0.0]])
    plant.step(tau, 0.0)
    assert plant.diverged.tolist() == [False, True]
    np.testing.assert_array_equal(plant.q[1], before[1])


@pytest.mark.parametrize(
    ("content", "joints", "message"),
    [
        (None, None, "no such file"),
        ("<mujoco><worldbody>", None, "XML"),
        (chain_mjcf(2), ["j1", "nope"], "'nope' is not a joint"),
        (chain_mjcf(2), ["j1", "j1"], "duplicated name(s) j1"),
        (
            '<mujoco><worldbody><body><freejoint name="float"/><geom size="0.1"/></body>'
            "</worldbody></mujoco>",
            ["float"],
            "not a hinge or slide",
        ),
        (
            '<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>',
            None,
            "no hinge or slide joint",
        ),
    ],
)
def test_bad_model_files_are_one_line(tmp_path, content, joints, message):
    path = tmp_path / "arm.xml"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError) as err:
        MujocoModel(path, joints)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_the_integrator_names_checked_without_mujoco_are_mujocos():
    from sim_plant.mujoco_plant import INTEGRATORS
    from sim_plant.plants import INTEGRATOR_NAMES

    assert tuple(INTEGRATORS) == INTEGRATOR_NAMES


def test_model_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_model_path("arm.xml") == tmp_path / "arm.xml"
    assert resolve_model_path("package://tde_control/config/controllers.yaml").is_file()
    with pytest.raises(ConfigError, match="only package://tde_control/"):
        resolve_model_path("package://other/arm.xml")
    with pytest.raises(ConfigError, match="MJCF"):
        MujocoModel(tmp_path / "arm.stl")


def test_payload_and_disturbance_belong_to_the_file(tmp_path):
    arm = MujocoModel(write_chain(tmp_path, 2))
    with pytest.raises(ConfigError, match="payload"):
        arm.batch(1, [make_friction("none")], payload=1.0)


@pytest.mark.parametrize("n", [1, 3, 6, 7])
@pytest.mark.parametrize("controller", list(LAWS))
def test_every_law_on_n_joints_batch_equals_single(tmp_path, n, controller):
    """Three runs with different gains, limits, initial positions and noise in one batch on a
    MuJoCo chain of n joints; each equals the same run alone bit for bit (``simulate``, the
    engine with B = 1), and the first also equals an independent loop of the law and the plant
    node's simulator (``make_law`` + ``MujocoSimulator``, no engine) to 1e-12 rad. (Whether the
    loop tracks is the next test's: these randomised gains and offsets need longer than 0.3 s,
    and the bound this test had, RMS < 0.2 rad, held with zero torque.)"""
    arm = load_plant_model(str(write_chain(tmp_path, n)))
    base = gains_for(controller, n)
    rng = np.random.default_rng(n)
    traj = {"amplitude": [0.2] * n, "omega": [1.0] * n, "phase": [0.0] * n, "offset": [0.0] * n}
    runs = [
        LoopRun(
            overrides={k: list(v * rng.uniform(0.7, 1.3, n)) for k, v in base.items()},
            friction=("none", "stribeck")[i % 2],
            q0=list(rng.uniform(-0.05, 0.05, n)),
            effort_limits=[300.0] * n if i == 1 else None,
            noise_sd=(1e-5, 1e-4) if i == 2 else (0.0, 0.0),
            noise_seed=i,
        )
        for i in range(3)
    ]
    kwargs = {"model": arm, "trajectory": "sinusoid", "trajectory_params": traj}
    batch = simulate_batch(runs, controller, 0.3, record=(0, 1, 2), **kwargs)

    for i, run in enumerate(runs):
        alone = simulate(
            controller, run.friction, 0.3, overrides=run.overrides, q0=run.q0,
            effort_limits=run.effort_limits, noise_sd=run.noise_sd, noise_seed=run.noise_seed,
            **kwargs,
        )  # fmt: skip
        for name in ("q", "qd", "tau_cmd", "tau_applied"):
            np.testing.assert_array_equal(getattr(batch.traces[i], name), getattr(alone, name))
        assert alone.q.shape == (300, n)
        assert alone.success, alone.message
        assert alone.settings["joints"] == [f"j{j}" for j in range(1, n + 1)]
    if controller != "afontsmc":  # (model-based: its nominal model is the engine's to build)
        law = make_law(controller, 1e-3, runs[0].overrides, n_joints=n)
        sim = MujocoSimulator(arm, make_friction(runs[0].friction), q0=runs[0].q0)
        reference = make_trajectory("sinusoid", **traj)
        q = []
        for _ in range(300):
            st = sim.state
            q.append(st.q)
            sim.step(law.step(st.q, st.qd, reference.evaluate(st.t), sim.applied_torque))
        np.testing.assert_allclose(batch.traces[0].q, np.array(q), rtol=0, atol=1e-12)


@pytest.mark.parametrize("n", [1, 3, 6, 7])
def test_every_law_tracks_a_sinusoid_on_n_joints(tmp_path, n):
    """Table 1's gains on a MuJoCo chain of n joints, 0.3 s of a 0.2 rad sinusoid: every law's
    RMS error is under half that of the same arm without torque (drive limits of 1e-12 N m;
    measured 0.034-0.106 rad against 0.002-0.038 for PD), the TDE laws' under 0.005 rad
    (measured 0.0015-0.0031)."""
    arm = load_plant_model(str(write_chain(tmp_path, n)))
    traj = {"amplitude": [0.2] * n, "omega": [1.0] * n, "phase": [0.0] * n, "offset": [0.0] * n}
    kwargs = {"model": arm, "trajectory": "sinusoid", "trajectory_params": traj}
    zero = simulate("pd", "none", 0.3, overrides=gains_for("pd", n), effort_limits=[1e-12] * n,
                    **kwargs)  # fmt: skip
    uncontrolled = max(tracking_metrics(zero)["rms"])
    assert uncontrolled > 0.03  # the reference moves: holding still is far off
    for controller in LAWS:
        run = simulate(controller, "none", 0.3, overrides=gains_for(controller, n), **kwargs)
        rms = max(tracking_metrics(run)["rms"])
        assert rms < 0.5 * uncontrolled, (controller, rms, uncontrolled)
        assert controller == "pd" or rms < 0.005, (controller, rms)


def test_vector_parameters_for_another_arm_must_be_given(tmp_path):
    """config/controllers.yaml's 3-value defaults do not apply to 6 joints: one line naming
    the parameter and the length expected."""
    with pytest.raises(ConfigError, match=r"missing parameter\(s\) K \(6 values, one per joint\)"):
        make_law("fotsmc_pid", 1e-3, {}, n_joints=6)
    with pytest.raises(ConfigError, match="6 numbers"):
        make_law("pd", 1e-3, {"Kp": [1.0] * 3, "Kd": 1.0}, n_joints=6)
    law = make_law("pd", 1e-3, {"Kp": [1.0] * 6, "Kd": 2.0}, n_joints=6)
    assert law.params["Kd"] == (2.0,) * 6


def test_the_paper_reference_needs_three_joints(tmp_path):
    arm = load_plant_model(str(write_chain(tmp_path, 2)))
    with pytest.raises(ConfigError, match=r"'paper'.*3 joints"):
        simulate("pd", "none", 0.01, overrides=gains_for("pd", 2), model=arm)
