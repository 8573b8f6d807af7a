"""Robot parameter files: the shipped ones load and run, the 3-DOF one is today's default run
bit for bit, misspellings are refused with the closest name, and the TDE gain margin."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim_plant.friction import make_friction
from sim_plant.mujoco_plant import MujocoModel, MujocoPlant
from sim_plant.plants import PumaArm
from tde_control.cli import main
from tde_control.control.tde import tde_gain_margin, tde_stability_bound
from tde_control.errors import ConfigError
from tde_control.experiments.robot_config import read_robot_config
from tde_control.experiments.sim import simulate

ROBOTS = Path(__file__).resolve().parents[1] / "config" / "robots"


def test_the_3dof_file_is_the_default_run_bit_for_bit():
    robot = read_robot_config(ROBOTS / "puma560_3dof.yaml")
    kwargs = robot.simulate_kwargs()
    alone = simulate("fotsmc_pid", "stribeck", 0.5)
    filed = simulate(robot.law, duration=0.5, overrides=robot.law_params(robot.law), **kwargs)
    for name in ("q", "qd", "tau_cmd", "tau_applied"):
        np.testing.assert_array_equal(getattr(filed, name), getattr(alone, name))


@pytest.mark.parametrize("name", sorted(p.name for p in ROBOTS.glob("*.yaml")))
def test_every_shipped_robot_runs_with_every_law_it_names(name):
    robot = read_robot_config(ROBOTS / name)
    kwargs = robot.simulate_kwargs()
    laws = [k for k in robot.controller if k in ("fotsmc_pid", "fotsmc", "afontsmc", "pd")]
    assert robot.law in laws
    for law in laws:
        result = simulate(law, duration=0.3, overrides=robot.law_params(law), **kwargs)
        assert result.success, (name, law, result.message)
        assert result.q.shape[1] == kwargs["model"].n_joints
        assert result.warnings == (), (name, law)


@pytest.mark.parametrize("name", sorted(p.name for p in ROBOTS.glob("*.yaml")))
def test_every_shipped_robot_tracks_its_own_reference_without_chattering(name):
    """The robot file's own law and reference, 3 s: the chattering index after 1 s is at most
    0.5 N m per sample on every joint (the UR5e's extrapolating TDE gave 20.9 on shoulder_pan
    before its file chose the plain one), and no chattering warning."""
    from tde_control.analysis.metrics import chattering_warnings
    from tde_control.experiments.sim import tracking_metrics

    robot = read_robot_config(ROBOTS / name)
    kwargs = robot.simulate_kwargs()
    result = simulate(robot.law, duration=3.0, overrides=robot.law_params(robot.law), **kwargs)
    chatter = tracking_metrics(result)["chattering_after_1s"]
    assert result.success and max(chatter) <= 0.5, (name, chatter)
    joints = kwargs["model"].joint_names
    assert chattering_warnings(joints, chatter, kwargs.get("effort_limits")) == []


def test_chattering_is_warned_of_per_joint_with_its_likely_cause(tmp_path, capsys):
    """Over 1 % of a joint's drive limit per sample (1 N m without one): one warning naming the
    joint and the likely cause; `tde sim` prints it and writes `chattering_after_1s`; `tde
    analyze` warns of a recorded run the same way."""
    import json

    from tde_control.analysis.metrics import chattering_index, chattering_warnings

    t = np.arange(6) * 1e-3 + 0.998
    tau = np.array([[0, 0], [0, 0], [2, 0.5], [0, 0], [2, 0.5], [0, 0]], dtype=float)
    index = chattering_index(t, tau)
    np.testing.assert_allclose(index, [2.0, 0.5])  # the differences from t = 1 s on
    assert chattering_warnings(["a", "b"], index) == [chattering_warnings(["a"], [2.0])[0]]
    lines = chattering_warnings(["a", "b"], index, [150.0, 10.0], second_tde=True)
    assert len(lines) == 2 and "1 % of its 150 N m drive limit" in lines[0]
    assert "try second_tde: false" in lines[0]
    plain = chattering_warnings(["a"], [9.0], second_tde=False)[0]
    assert "alpha near its stable bound" in plain and "second_tde" not in plain
    assert chattering_warnings(["a"], [1.4], [150.0]) == []  # under 1.5
    out = tmp_path / "sim.json"
    ur5e = str(ROBOTS / "ur5e.yaml")
    assert main(["sim", "--params-file", ur5e, "--duration", "1.5", "--set", "second_tde=true",
                 "--json", str(out)]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "warning: shoulder_pan_joint: the command chatters" in err
    assert "try second_tde: false" in err
    report = json.loads(out.read_text())
    assert len(report["chattering_after_1s"]) == 6 and report["chattering_after_1s"][0] > 1.5
    assert main(["sim", "--params-file", ur5e, "--duration", "1.5"]) == 0
    assert "chatters" not in capsys.readouterr().err
    from tde_control.experiments.bag_export import write_sim_bag

    # the paper's FOTSMC baseline chatters on the PUMA's joint 1 (1.84 N m per sample)
    bag = write_sim_bag(simulate("fotsmc", "stribeck", 1.5), tmp_path / "bag")
    assert main(["analyze", str(bag), "--no-figures", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert err.count("the command chatters") == 1 and "joint1" in err, err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("plant:\n  ros__parameters:\n    efort_limits: [1.0]\n", "did you mean 'effort_limits'"),
        ("controller:\n  ros__parameters:\n    trajectry: hold\n", "did you mean 'trajectory'"),
        ("controller:\n  ros__parameters:\n    fotsmc_pid: {lamda: 1.5}\n", "did you mean 'lam'"),
        ("controller:\n  ros__parameters:\n    sinusoid: {amplitud: [1.0]}\n", "'amplitude'"),
        ("robot: {}\n", "expected a 'plant' and/or 'controller' section"),
        ("plant: [1, 2]\n", "expected 'plant: ros__parameters: ...'"),
        ("plant: {ros__parameters: {\n", "not valid YAML"),
    ],
)
def test_bad_robot_files_are_one_line(tmp_path, text, message):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_robot_config(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_controller_joints_must_be_the_plants(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(
        "plant:\n  ros__parameters:\n    model: puma560\n"
        "controller:\n  ros__parameters:\n    joints: [joint3, joint2, joint1]\n"
    )
    with pytest.raises(ConfigError, match="differ from the plant's"):
        read_robot_config(path).plant_model()


def test_tde_sim_reads_a_robot_file_and_its_errors_exit_2(tmp_path, capsys):
    out = tmp_path / "m.json"
    code = main(["sim", "--params-file", str(ROBOTS / "puma560_6dof.yaml"), "--duration",
                 "0.2", "--json", str(out)])  # fmt: skip
    assert code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == [f"joint{j}" for j in range(1, 7)]  # the names over the columns
    assert len(lines[2].split()) == 3 + 6  # "RMS error (rad)" and six joints
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "plant:\n  ros__parameters:\n    model: package://tde_control/models/puma560_6dof.xml\n"
        "controller:\n  ros__parameters:\n    fotsmc_pid: {K: [1.0, 1.0, 1.0], Kp: 0.2, "
        "Ki: 0.2, Kd: 0.2, alpha: 0.1, K1: 100.0}\n"
    )
    assert main(["sim", "--params-file", str(bad), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "fotsmc_pid.K" in err and "6 numbers" in err


def test_per_joint_stribeck_on_a_model_file(tmp_path):
    """Each joint its own eq. 11: a spinning joint slows by its own Coulomb level; the
    built-in PUMA refuses per-joint coefficients."""
    path = tmp_path / "two.xml"
    path.write_text(
        '<mujoco><option gravity="0 0 0"/><worldbody>'
        '<body><joint name="a" axis="0 0 1" armature="1"/><geom size="0.01" mass="0.001"/>'
        '</body><body pos="1 0 0"><joint name="b" axis="0 0 1" armature="1"/>'
        '<geom size="0.01" mass="0.001"/></body></worldbody></mujoco>'
    )
    arm = MujocoModel(path)
    friction = make_friction("stribeck", b0=[1.0, 5.0], b1=0.0, b2=0.0)
    plant = MujocoPlant(arm, 1, [friction], qd0=[2.0, 2.0])
    plant.step(np.zeros((1, 2)), 0.0)
    m = np.diag(arm.mass_matrix([0.0, 0.0]))
    np.testing.assert_allclose(plant.qd[0], 2.0 - 1e-3 * np.array([1.0, 5.0]) / m, rtol=1e-9)
    with pytest.raises(ConfigError, match="per-joint"):
        PumaArm().batch(1, [friction])
    with pytest.raises(ConfigError, match="2 joints expected"):
        MujocoPlant(arm, 1, [make_friction("stribeck", b0=[1.0, 2.0, 3.0])])


def test_tde_gain_margin():
    """Equal gains: the 1-DOF bound over lambda_min; a diagonal M: the worst joint alone."""
    samples = PumaArm().mass_matrix_samples()
    lam = float(np.linalg.eigvalsh(samples).min())
    assert tde_gain_margin(samples, [0.5] * 3, True) == pytest.approx(
        tde_stability_bound(lam, True) / 0.5, rel=1e-12
    )
    diag = np.array([np.diag([2.0, 0.2])])
    assert tde_gain_margin(diag, [1.0, 0.1], False) == pytest.approx(4.0)
    assert tde_gain_margin(diag, [1.0, 0.5], False) == pytest.approx(0.8)  # joint 2 unstable


def test_tde_gain_margin_with_unequal_gains_on_a_coupled_inertia():
    """M = [[2, 0.5], [0.5, 1]], alpha = (1, 0.25): A^-1/2 M A^-1/2 = [[2, 1], [1, 4]], whose
    smallest eigenvalue is 3 - sqrt(2) (closed form), so the plain margin is 2 (3 - sqrt(2))
    and the extrapolating one (4/3)(3 - sqrt(2)); the same as the recursion's own statement,
    2 / max eig(M^-1 A). Fails with the coupling ignored (the diagonal alone gives 4) or the
    gains scaled on one side only."""
    m = np.array([[[2.0, 0.5], [0.5, 1.0]]])
    alpha = [1.0, 0.25]
    worst = 3.0 - math.sqrt(2.0)
    assert tde_gain_margin(m, alpha, False) == pytest.approx(2.0 * worst, rel=1e-12)
    assert tde_gain_margin(m, alpha, True) == pytest.approx(4.0 / 3.0 * worst, rel=1e-12)
    recursion = np.linalg.eigvals(np.linalg.inv(m[0]) @ np.diag(alpha)).real.max()
    assert tde_gain_margin(m, alpha, False) == pytest.approx(2.0 / recursion, rel=1e-12)


def test_a_sweep_on_a_robot_file_runs_its_arm_and_reference():
    """A sweep spec's ``robot``: every run on the 6-DOF arm with the file's reference, limits
    and gains under the spec's values; each row equals the run simulated on its own."""
    from tde_control.experiments.sweep import metric_columns, run_batch
    from tde_control.experiments.sweep_spec import load_sweep_spec

    spec = load_sweep_spec({
        "controller": "pd", "duration": 0.3, "robot": str(ROBOTS / "puma560_6dof.yaml"),
        "grid": {"Kp": [300.0, 500.0]},
    })  # fmt: skip
    assert spec.n_joints == 6 and spec.loop["trajectory"] == "sinusoid"
    rows = run_batch(spec.runs, spec.controller, spec.duration, spec.loop)
    robot = read_robot_config(ROBOTS / "puma560_6dof.yaml")
    for run, row in zip(spec.runs, rows, strict=True):
        overrides = {**robot.law_params("pd"), "Kp": run.settings["Kp"]}
        alone = simulate("pd", duration=0.3, overrides=overrides, **robot.simulate_kwargs())
        rms = np.sqrt(np.mean(alone.error**2, axis=0))
        assert [row[f"rms_joint{k}"] for k in range(1, 7)] == pytest.approx(rms, rel=1e-12)
    assert metric_columns(6)[5] == "rms_joint6"


def test_a_tuning_on_a_robot_file_and_its_tuned_file():
    """A tuning spec's ``robot``: per-joint variables for its six joints, the start from the
    file's gains, and tuned.yaml's sections (the robot's plant under the first scenario, its
    joints and reference) so that --params-file reproduces what was tuned."""
    from tde_control.experiments.tune_report import tuned_file_sections
    from tde_control.experiments.tune_spec import load_tune_spec

    spec = load_tune_spec({
        "controller": "fotsmc_pid", "duration": 2.0,
        "robot": str(ROBOTS / "puma560_6dof.yaml"),
        "free": {"alpha": [0.01, 2.0, "log", "per_joint"], "K": [1.0, 100.0, "log"]},
        "scenarios": [{"name": "limits", "friction": "none", "effort_limits": 50.0}],
    })  # fmt: skip
    assert spec.trial_names == (*(f"alpha.joint{j}" for j in range(1, 7)), "K")
    start = spec.start()
    assert [start[f"alpha.joint{j}"] for j in range(1, 7)] == [0.77, 0.77, 0.5, 0.15, 0.15, 0.15]
    assert spec.scenarios[0].settings["effort_limits"] == [50.0] * 6
    plant, controller = tuned_file_sections(spec)
    assert plant["model"].endswith("puma560_6dof.xml")
    assert plant["effort_limits"] == [50.0] * 6  # the scenario's, over the file's
    assert controller["joints"] == [f"joint{j}" for j in range(1, 7)]
    assert controller["trajectory"] == "sinusoid" and len(controller["sinusoid"]["omega"]) == 6
    # every key of the robot file's controller section (limits, reference, other laws' gains)
    robot = read_robot_config(ROBOTS / "puma560_6dof.yaml")
    assert set(robot.controller) - {"fotsmc_pid"} <= set(controller)
    assert controller["position_limits"] == robot.controller["position_limits"]
    import yaml

    from tde_control.control.parameters import params_file_text, section_applies

    text = params_file_text("fotsmc_pid", {"K": [1.0] * 6}, controller=controller, plant=plant)
    doc = yaml.safe_load(text)
    assert list(doc) == ["/**/controller", "/**/plant"]  # in any namespace
    assert all(section_applies(k, f"/left/{k.rsplit('/', 1)[1]}") for k in doc)


def test_robot_check_on_a_pendulum_against_its_closed_form(tmp_path, capsys):
    """One hinge, mass m at l, inertia Iyy, armature Ja: M = Iyy + m l^2 + Ja everywhere,
    alpha < 2 M (plain) and (4/3) M, |G| max = m g l; a robot file with a 1 N m limit and an
    alpha beyond the bound gets both warnings, exit 1."""
    from tde_control.experiments.robot_check import check_robot

    model = tmp_path / "pendulum.xml"
    model.write_text(
        '<mujoco><option gravity="0 0 -9.81"/><worldbody><body><joint name="swing" '
        'axis="0 -1 0" armature="0.3"/><inertial pos="0.4 0 0" mass="2" '
        'diaginertia="0.03 0.05 0.03"/></body></worldbody></mujoco>'
    )
    r = check_robot(model, samples=50)
    m = 0.05 + 2.0 * 0.4**2 + 0.3
    assert r.joints == ("swing",)
    assert r.m_diag_min[0] == pytest.approx(m, rel=1e-12)
    assert r.alpha_max_plain[0] == pytest.approx(2 * m) and r.alpha_max_second[0] == pytest.approx(
        4 / 3 * m
    )
    assert r.gravity_max[0] == pytest.approx(2.0 * 9.81 * 0.4, rel=1e-3)  # max over samples
    assert r.warnings == []
    robot = tmp_path / "robot.yaml"
    robot.write_text(
        f"plant:\n  ros__parameters:\n    model: {model}\n    effort_limits: [1.0]\n"
        "controller:\n  ros__parameters:\n    joints: [swing]\n    pd: {Kp: 1.0, Kd: 1.0}\n"
        "    fotsmc: {alpha: [2.0], second_tde: true}\n"
    )
    r = check_robot(robot, samples=50)
    assert r.margins["fotsmc"] == pytest.approx(4 / 3 * m / 2.0, rel=1e-12)
    assert any("beyond the drive limit 1 N m" in e for e in r.errors)
    assert any("fotsmc.alpha of swing = 2 is outside" in e for e in r.errors)
    assert r.warnings == []
    # the suggested gain: the plain TDE's bound 2 M halved (margin 2): M itself
    assert r.suggested_alpha == pytest.approx([m], rel=1e-12)
    assert main(["robot", "check", str(robot), "--samples", "20"]) == 1
    out = capsys.readouterr().out
    assert "margin" in out and "error: fotsmc.alpha of swing" in out
    assert main(["robot", "check", str(tmp_path / "arm.stl")]) == 2


def test_robot_check_bounds_alpha_by_the_smallest_inertia_of_a_joint(tmp_path):
    """A planar two-link arm: joint 1's inertia depends on q2, M_11 = I1 + I2 + m2 (l1^2 + c^2
    + 2 l1 c cos q2) + armature (c: link 2's centre of mass from joint 2), here 1.7x from its
    smallest to its largest over q2 in [0.3, 2.8]; M_22 = I2 + m2 c^2 + armature is constant.
    The per-joint alpha bound uses each joint's smallest sampled inertia (fails with the
    largest: the pendulum test above cannot tell, its inertia is constant)."""
    from tde_control.experiments.robot_check import check_robot

    m1, m2, l1, c, iyy, ja = 1.0, 2.0, 0.5, 0.3, 0.02, 0.1
    model = tmp_path / "two_link.xml"
    model.write_text(
        '<mujoco><compiler angle="radian"/><option gravity="0 0 0"/><worldbody><body>'
        '<joint name="j1" axis="0 -1 0" '
        f'armature="{ja}"/><inertial pos="0.25 0 0" mass="{m1}" diaginertia="0.01 {iyy} 0.01"/>'
        f'<body pos="{l1} 0 0"><joint name="j2" axis="0 -1 0" range="0.3 2.8" armature="{ja}"/>'
        f'<inertial pos="{c} 0 0" mass="{m2}" diaginertia="0.01 {iyy} 0.01"/></body></body>'
        "</worldbody></mujoco>"
    )
    r = check_robot(model, samples=2000)
    i1 = iyy + m1 * 0.25**2
    m11 = lambda q2: i1 + iyy + m2 * (l1**2 + c**2 + 2 * l1 * c * math.cos(q2)) + ja  # noqa: E731
    assert r.m_diag_min[0] == pytest.approx(m11(2.8), rel=2e-3)  # the sample's smallest
    assert r.m_diag_max[0] == pytest.approx(m11(0.3), rel=2e-3)
    assert r.m_diag_max[0] / r.m_diag_min[0] > 1.6
    assert r.m_diag_min[1] == pytest.approx(iyy + m2 * c**2 + ja, rel=1e-9)
    assert r.alpha_max_plain == pytest.approx([2 * r.m_diag_min[0], 2 * r.m_diag_min[1]])
    assert r.alpha_max_second == pytest.approx([4 / 3 * v for v in r.m_diag_min])


def test_robot_check_warns_of_a_joint_without_armature(tmp_path, capsys):
    """A warning alone exits 0; a missing limit prints "none", small numbers three significant
    digits (not 0.0); the suggested gains have the whole-arm margin 2 on the same sample."""
    from tde_control.control.tde import tde_gain_margin
    from tde_control.experiments.robot_check import check_robot, format_robot_check, mass_samples

    path = tmp_path / "chain.xml"
    from arms import chain_mjcf  # test/arms.py

    path.write_text(chain_mjcf(2, armature=0.0))
    r = check_robot(path, samples=50)
    assert sum("no armature" in w for w in r.warnings) == 2 and r.errors == []
    assert main(["robot", "check", str(path), "--samples", "50"]) == 0
    out = capsys.readouterr().out
    assert "warning: " in out and "error" not in out
    row = out.splitlines()[2].split()
    assert row[-1] == "none"  # no drive limit in a model file
    from sim_plant.plants import load_plant_model

    mass, _ = mass_samples(load_plant_model(str(path)), 50, 0)
    assert tde_gain_margin(mass, r.suggested_alpha, False) == pytest.approx(2.0, rel=1e-12)
    tiny = type(r)(**{**r.to_dict(), "m_diag_min": [4.1234e-5, 1.0]})
    assert "4.12e-05" in format_robot_check(tiny)


def test_the_payload_variant_is_the_arm_plus_a_point_mass_at_the_wrist_centre():
    """models/puma560_6dof_payload.xml: M(q) of the variant minus the base's is m J^T J of
    the wrist centre (link6's origin; J from MuJoCo's mj_jac on the base), m = 2.5 kg."""
    import mujoco

    models = ROBOTS.parents[1] / "models"
    base = MujocoModel(models / "puma560_6dof.xml")
    variant = MujocoModel(models / "puma560_6dof_payload.xml")
    assert variant.joint_names == base.joint_names
    m, d = base.model, mujoco.MjData(base.model)
    rng = np.random.default_rng(7)
    lo, hi = base.joint_ranges().T
    for _ in range(20):
        q = rng.uniform(lo, hi)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        jac = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jac, None, d.xpos[m.body("link6").id], m.body("link6").id)
        expected = base.mass_matrix(q) + 2.5 * jac.T @ jac
        np.testing.assert_allclose(variant.mass_matrix(q), expected, rtol=0, atol=1e-8)
    import sys

    sys.path.insert(0, str(ROBOTS.parents[1] / "benchmarks"))
    try:
        from write_payload_variant import VARIANT, variant_xml
    finally:
        sys.path.pop(0)
    assert VARIANT.read_text() == variant_xml()  # the committed file is the script's


@pytest.mark.parametrize(
    "name", sorted(p.name for p in (ROBOTS.parent / "tuned").glob("*.yaml") if "_" in p.stem)
)
def test_every_committed_tuned_file_runs_what_was_tuned(name):
    """A tuned file carries its plant (model, joints, limits) and reference: it runs as it is,
    on the arm it was tuned for, and its gains keep the TDE stable over the whole workspace
    (margin >= 1, no warning): the UR5e's, tuned before the margin constraint at 0.58 and 0.82,
    were tuned again with it (docs/robots.md)."""
    robot = read_robot_config(ROBOTS.parent / "tuned" / name)
    result = simulate(robot.law, duration=0.3, overrides=robot.law_params(robot.law),
                      **robot.simulate_kwargs())  # fmt: skip
    assert result.success and result.warnings == (), result.warnings
    from tde_control.experiments.robot_check import check_robot

    assert check_robot(ROBOTS.parent / "tuned" / name).errors == []
    assert result.q.shape[1] == len(robot.plant.get("joints") or ("j",) * 3)


def test_a_trajectory_file_is_checked_against_the_robot_files_position_limits(tmp_path, capsys):
    """``tde sim --params-file ROBOT --trajectory-file F`` checks F as the controller node would,
    with the file's ``position_limits`` (docs/trajectories.md)."""
    from tde_control.cli import main

    path = tmp_path / "t.yaml"
    names = "[shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, " \
            "wrist_2_joint, wrist_3_joint]"  # fmt: skip
    path.write_text(f"joint_names: {names}\npoints:\n"
                    "  - {time_from_start: 1.0, positions: [0, 0, 3.5, 0, 0, 0]}\n")  # fmt: skip
    assert main(["sim", "--params-file", str(ROBOTS / "ur5e.yaml"), "--trajectory-file",
                 str(path), "--duration", "0.1"]) == 2  # fmt: skip
    assert "elbow_joint position 3.5 rad outside position_limits [-3.1416, 3.1416]" in (
        capsys.readouterr().err
    )


@pytest.mark.parametrize("robot", sorted(p.stem for p in ROBOTS.glob("*.yaml")))
def test_every_shipped_robot_has_a_moveit_controllers_file(robot):
    """config/moveit/<robot>_controllers.yaml in moveit_simple_controller_manager's format names
    the controller node, its action namespace and the robot file's joints in their order."""
    import yaml

    moveit = yaml.safe_load((ROBOTS.parent / "moveit" / f"{robot}_controllers.yaml").read_text())
    assert moveit["moveit_controller_manager"] == (
        "moveit_simple_controller_manager/MoveItSimpleControllerManager")  # fmt: skip
    manager = moveit["moveit_simple_controller_manager"]
    assert manager["controller_names"] == ["controller"]
    controller = manager["controller"]
    assert controller["type"] == "FollowJointTrajectory" and controller["default"] is True
    assert controller["action_ns"] == "follow_joint_trajectory"
    robot_file = yaml.safe_load((ROBOTS / f"{robot}.yaml").read_text())
    assert controller["joints"] == robot_file["/**/controller"]["ros__parameters"]["joints"]
