"""``tde robot init``: a robot file and a tuning spec from a model file (issue 31).

On MJCF and URDF files written here from primitives (every source of a drive limit, keyframes,
ranges), on the Jaco fixture no one here wrote and on the shipped models: the keys, the limits
and where they came from, the start, the margin (>= 2, checked by ``tde robot check`` on the
written file), the generated file tracking in ``tde sim`` (no divergence, no chattering), the
tuning spec loading; and the bad-input table, each one line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sim_plant.plants import load_plant_model
from tde_control.cli import main
from tde_control.errors import ConfigError
from tde_control.experiments.robot_check import check_robot, mass_samples
from tde_control.experiments.robot_config import read_robot_config
from tde_control.experiments.robot_init import write_robot_init
from tde_control.experiments.sim import simulate, tracking_metrics
from tde_control.experiments.tune_spec import load_tune_spec

ROOT = Path(__file__).resolve().parents[1]
JACO_ARM = [f"joint_{k}" for k in range(1, 7)]

THREE = """<mujoco model="three"><compiler angle="radian"/><option gravity="0 0 -9.81"/>
<worldbody><body name="l1"><joint name="a" axis="0 0 1" armature="0.2" range="-2 2"/>
<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="2"/>
<body name="l2" pos="0.3 0 0"><joint name="b" axis="0 1 0" armature="0.1" range="-1.5 1.5"/>
<geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.03" mass="1"/>
<body name="l3" pos="0.25 0 0"><joint name="c" axis="0 1 0" armature="0.05"
 actuatorfrcrange="-5 5" actuatorfrclimited="true"/>
<geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5"/>
<body name="l4" pos="0.2 0 0"><joint name="d" axis="1 0 0" armature="0.01"/>
<geom type="sphere" size="0.02" mass="0.1"/></body></body></body></body></worldbody>
<actuator><motor joint="a" ctrlrange="-1 1" ctrllimited="true" gear="50"/>
<general joint="b" forcerange="-20 20" forcelimited="true"/></actuator>
<keyframe><key name="first" qpos="0.1 0.1 0.1 0.1"/><key name="home" qpos="0.5 -0.3 0.4 0"/>
</keyframe></mujoco>"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_mjcf_limits_from_each_source_the_home_keyframe_and_the_ranges(tmp_path, capsys):
    model = _write(tmp_path, "three.xml", THREE)
    out = tmp_path / "three.yaml"
    assert main(["robot", "init", str(model), "--joints", "a", "b", "c", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "a: drive limit 50 N m (motor #0 ctrlrange x gear)" in printed
    assert "b: drive limit 20 N m (actuator #1 forcerange)" in printed
    assert "c: drive limit 5 N m (joint actuatorfrcrange)" in printed
    doc = yaml.safe_load(out.read_text())
    plant = doc["/**/plant"]["ros__parameters"]
    controller = doc["/**/controller"]["ros__parameters"]
    assert plant["joints"] == controller["joints"] == ["a", "b", "c"]
    assert plant["effort_limits"] == [50.0, 20.0, 5.0]
    assert plant["initial_position"] == [0.5, -0.3, 0.4]  # the keyframe named home
    assert controller["hold"]["position"] == [0.5, -0.3, 0.4]
    limits = controller["position_limits"]
    assert limits[:4] == [-2.0, 2.0, -1.5, 1.5]  # the model's ranges
    assert limits[4:] == pytest.approx([-2 * np.pi, 2 * np.pi], abs=1e-3)  # c: none
    assert "Joints of the model left out (held by the plant at qpos0, passive): d" in (
        out.read_text())  # fmt: skip
    section = controller["fotsmc_pid"]
    assert section["second_tde"] is False and section["K"] == [30.0] * 3
    # the whole-arm margin over the workspace sample is 2 (four digits written)
    report = check_robot(out)
    assert report.margins["fotsmc_pid"] == pytest.approx(2.0, rel=1e-3)
    assert report.errors == []
    robot = read_robot_config(out)
    run = simulate(robot.law, duration=3.0, overrides=robot.law_params(robot.law),
                   **robot.simulate_kwargs())  # fmt: skip
    metrics = tracking_metrics(run)
    assert run.success and max(metrics["rms"]) < 1e-3 and max(metrics["chattering_after_1s"]) < 0.5
    spec = load_tune_spec(tmp_path / "three_tune.yaml")
    assert spec.tde_margin_min == 1.0 and spec.n_joints == 3
    (alpha,) = [p for p in spec.free if p.name == "alpha"]
    for (low, high), a, bound in zip(alpha.bounds(), section["alpha"], report.alpha_max_plain,
                                     strict=True):  # fmt: skip
        assert low < a < high <= bound  # around the generated value, inside the stable range
    assert spec.start() and spec.tde_margin(spec.start()) == pytest.approx(2.0, rel=1e-3)


def test_every_law_gets_gains_and_a_tuning_spec(tmp_path):
    """FOTSMC with FOTSMC-PID's alpha (the same margin), the PD critically damped on each
    joint's largest inertia with Kp >= gravity / 0.01 rad of sag, every law tracking the hold
    without chattering; each law's spec loads with its own bounds around the generated gains."""
    model = _write(tmp_path, "three.xml", THREE)
    _, robot, tunes = write_robot_init(model, tmp_path / "three.yaml", ["a", "b", "c"])
    assert sorted(p.name for p in tunes.values()) == [
        "three_tune.yaml", "three_tune_fotsmc.yaml", "three_tune_pd.yaml"]  # fmt: skip
    config = read_robot_config(robot)
    fotsmc = config.law_params("fotsmc")
    assert fotsmc["alpha"] == config.law_params("fotsmc_pid")["alpha"]
    assert fotsmc["second_tde"] is False and fotsmc["K"] == [200.0] * 3  # Table 1
    assert check_robot(robot).margins["fotsmc"] == pytest.approx(2.0, rel=1e-3)
    arm = load_plant_model(str(model), ["a", "b", "c"])
    mass, grav = mass_samples(arm, 500, 0)
    m_max = np.diagonal(mass, axis1=1, axis2=2).max(axis=0)
    kp, kd = (np.array(config.law_params("pd")[k]) for k in ("Kp", "Kd"))
    assert np.all(kp >= m_max * 400.0 * (1 - 1e-3))  # w = 20 rad/s on the largest inertia
    assert np.all(kp * 0.01 >= np.abs(grav).max(axis=0) * (1 - 1e-3))  # sag <= 0.01 rad
    np.testing.assert_allclose(kd, 2.0 * np.sqrt(kp * m_max), rtol=2e-3)  # critically damped
    for law in ("fotsmc", "pd"):
        run = simulate(law, duration=3.0, overrides=config.law_params(law),
                       **config.simulate_kwargs())  # fmt: skip
        metrics = tracking_metrics(run)
        assert run.success and max(metrics["chattering_after_1s"]) < 0.5, law
        assert max(metrics["rms"]) < (1e-3 if law == "fotsmc" else 1e-2), (law, metrics["rms"])
        spec = load_tune_spec(tunes[law])
        assert spec.controller == law and spec.tde_margin_min == (1.0 if law == "fotsmc" else None)
    # the tunings start from the generated gains, inside the per-joint bounds (not clipped)
    pd_spec = load_tune_spec(tunes["pd"])
    start = pd_spec.law_params(pd_spec.start())
    np.testing.assert_allclose(start["Kp"], kp, rtol=1e-3)
    np.testing.assert_allclose(start["Kd"], kd, rtol=1e-3)
    (kp_free,) = [p for p in pd_spec.free if p.name == "Kp"]
    np.testing.assert_allclose(kp_free.bounds(), np.c_[kp / 100, kp * 100], rtol=1e-3)
    fotsmc_spec = load_tune_spec(tunes["fotsmc"])
    assert fotsmc_spec.tde_margin(fotsmc_spec.start()) == pytest.approx(2.0, rel=1e-3)


def test_the_first_keyframe_then_qpos0_clipped_into_the_ranges(tmp_path):
    no_home = THREE.replace('name="home"', 'name="other"')
    r, _, _ = write_robot_init(_write(tmp_path, "k.xml", no_home), tmp_path / "k.yaml", ["a", "b"])
    assert r.initial_position == [0.1, 0.1] and r.initial_source == "the first keyframe 'first'"
    bare = THREE[: THREE.index("<keyframe>")] + "</mujoco>"
    bare = bare.replace('range="-2 2"', 'range="0.5 2" ref="0"')
    r, _, _ = write_robot_init(_write(tmp_path, "q.xml", bare), tmp_path / "q.yaml", ["a", "b"])
    assert r.initial_position == [0.5, 0.0] and r.initial_source.startswith("qpos0")


URDF = """<robot name="two">
<link name="base"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="12" velocity="1"/></joint>
<link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/>
<axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="7" velocity="1"/></joint>
<link name="l2">INERTIAL</link>
</robot>"""
INERTIAL = ('<inertial><origin xyz="0.1 0 0"/><mass value="0.5"/><inertia ixx="0.005" '
            'iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>')  # fmt: skip


def test_urdf_effort_limits_and_a_link_without_inertial_refused(tmp_path):
    model = _write(tmp_path, "two.urdf", URDF.replace("INERTIAL", INERTIAL))
    r, robot, _ = write_robot_init(model, tmp_path / "two.yaml")
    assert r.joints == ("j1", "j2") and r.effort_limits == [12.0, 7.0]
    assert r.limit_sources == ["URDF <limit effort>"] * 2
    assert yaml.safe_load(robot.read_text())["/**/controller"]["ros__parameters"][
        "position_limits"] == [-1.0, 1.0, -2.0, 2.0]  # fmt: skip
    bad = _write(tmp_path, "bad.urdf", URDF.replace("INERTIAL", ""))
    with pytest.raises(ConfigError, match="link 'l2' \\(moved by joint 'j2'\\) has no <inertial>"):
        write_robot_init(bad, tmp_path / "bad.yaml")


def test_the_jaco_fixture_tracks_on_the_first_try(tmp_path):
    """dm_control's Jaco (no armature on the arm joints, link inertias ~70x apart, no
    actuators, a ground plane whose margin pushes from 10 cm away, the arm on it at qpos0):
    the fingers left out, no limit found (said so), a start where nothing pushes the arm, and
    the generated file holds it without chattering or divergence; its tuning spec loads."""
    from arms import shared_fixture  # test/arms.py

    jaco = shared_fixture("mjcf_dm_control/jaco_arm.xml")
    r, robot, tune = write_robot_init(jaco, tmp_path / "jaco.yaml", JACO_ARM)
    assert r.left_out == ("joint_finger_1", "joint_finger_2", "joint_finger_3")
    assert r.effort_limits is None and any("no drive limit found" in n for n in r.notes)
    assert any("contacts push the arm at the model's start" in n for n in r.notes)
    assert max(r.alpha) / min(r.alpha) > 30  # the joints' inertias, far apart
    config = read_robot_config(robot)
    run = simulate(config.law, duration=3.0, overrides=config.law_params(config.law),
                   **config.simulate_kwargs())  # fmt: skip
    metrics = tracking_metrics(run)
    assert run.success and max(metrics["rms"]) < 1e-3, metrics["rms"]
    assert max(metrics["chattering_after_1s"]) < 0.5
    assert check_robot(robot).margins["fotsmc_pid"] >= 2.0 * 0.999
    assert {law: load_tune_spec(path).n_joints for law, path in tune.items()} == {
        "fotsmc_pid": 6, "fotsmc": 6, "pd": 6}  # fmt: skip


@pytest.mark.parametrize("name", ["puma560_3dof", "puma560_6dof", "ur5e"])
def test_the_shipped_models(name, tmp_path):
    r, robot, _ = write_robot_init(ROOT / "models" / f"{name}.xml", tmp_path / f"{name}.yaml")
    assert r.margin == pytest.approx(2.0, rel=1e-9)
    config = read_robot_config(robot)
    run = simulate(config.law, duration=1.5, overrides=config.law_params(config.law),
                   **config.simulate_kwargs())  # fmt: skip
    assert run.success and max(tracking_metrics(run)["chattering_after_1s"]) < 0.5


@pytest.mark.parametrize(
    ("model", "joints", "match"),
    [
        ("missing.xml", None, "no such file"),
        ("<mujoco><worldbody><body><joint name='a'/></body></mujoco>", None,
         "model .*bad.xml: XML parse error"),
        ("<mujoco><worldbody><body><geom size='0.1'/></body></worldbody></mujoco>", None,
         "no hinge or slide joint to control"),
        ("<mujoco><worldbody><body><freejoint name='float'/><geom size='0.1'/><body>"
         "<joint name='a'/><geom size='0.1'/></body></body></worldbody></mujoco>", None,
         "joint 'float' is a free joint \\(a floating base\\)"),
        (THREE, ["a", "bb"], "'bb' is not a hinge or slide joint of bad.xml; did you mean 'b'"),
    ],
)  # fmt: skip
def test_bad_models_are_one_line(model, joints, match, tmp_path):
    missing = model == "missing.xml"
    path = tmp_path / "missing.xml" if missing else _write(tmp_path, "bad.xml", model)
    with pytest.raises(ConfigError, match=match):
        write_robot_init(path, tmp_path / "out.yaml", joints)
    assert not (tmp_path / "out.yaml").exists()


def test_out_and_force(tmp_path, capsys):
    model = _write(tmp_path, "three.xml", THREE)
    assert main(["robot", "init", str(model), "--out", str(tmp_path / "no" / "x.yaml")]) == 2
    assert "no directory" in capsys.readouterr().err
    out = tmp_path / "x.yaml"
    assert main(["robot", "init", str(model), "--out", str(out)]) == 0
    text = out.read_text()
    out.write_text("mine")
    assert main(["robot", "init", str(model), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists: --force overwrites it" in err
    assert out.read_text() == "mine"  # nothing lost
    assert main(["robot", "init", str(model), "--out", str(out), "--force"]) == 0
    assert out.read_text() == text


def test_gravity_beyond_a_drive_limit_is_a_note(tmp_path):
    """b's forcerange of 1 N m cannot hold the two links beyond it (up to ~4 N m)."""
    weak = THREE.replace('forcerange="-20 20"', 'forcerange="-1 1"')
    r, _, _ = write_robot_init(
        _write(tmp_path, "w.xml", weak), tmp_path / "w.yaml", ["a", "b", "c"]
    )
    (note,) = [n for n in r.notes if "gravity" in n]
    assert note.startswith("b: gravity needs up to ") and "beyond its drive limit 1 N m" in note
