"""control_msgs for the FollowJointTrajectory action (interfaces/README.md, docs/moveit.md).

The type hashes of the installed control_msgs (the venv's build, or a sourced ROS's) equal
upstream Jazzy's: the action and its feedback message as DESIGN.md section 7 gives them, the
rest as the upstream package (control_msgs 5.8.0, the jazzy tag) built here from its own
sources on 2026-12-22 reported them. Equal hashes are what lets a client built against the
upstream package talk to this controller. The set-up step's decisions are tested on the script
itself: found elsewhere (nothing built), tools missing (one line, nothing built, set-up goes on),
and a second set-up that has nothing to do.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# RIHS01 hashes of upstream control_msgs 5.8.0 (ROS 2 Jazzy)
UPSTREAM_HASHES = {
    # DESIGN.md section 7
    "control_msgs/action/FollowJointTrajectory":
        "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "control_msgs/action/FollowJointTrajectory_FeedbackMessage":
        "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71",
    # the upstream package built from its jazzy tag (share/control_msgs/*/*.json)
    "control_msgs/action/FollowJointTrajectory_Goal":
        "RIHS01_8a9060704b269608f5a340934cc26e66869dd14bdac29e2e7fd9ec8b9882d205",
    "control_msgs/action/FollowJointTrajectory_Result":
        "RIHS01_8002e99ed2c14c6faa522f2a93c26d744c5982f254f9e98ff9c6f19789bdb220",
    "control_msgs/action/FollowJointTrajectory_Feedback":
        "RIHS01_3fd0aaecf71725121ae1ff7f01098a5e0da581e672be18a6b2c286cb43d96b49",
    "control_msgs/action/FollowJointTrajectory_SendGoal":
        "RIHS01_b13789dddc325a7a962825c45e28c77d37237ec129dd0c34dc5994562938c57f",
    "control_msgs/action/FollowJointTrajectory_GetResult":
        "RIHS01_e3ceb38e3e1867c8dc0f46014df26e90eb93422f27e9e97f936e07f94be4bc8b",
    "control_msgs/msg/JointTolerance":
        "RIHS01_c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
    "control_msgs/msg/JointComponentTolerance":
        "RIHS01_739ea7566931944d33830fa10f1bf5e7a7fbdc3172bce7a7eaac642bd6e3ffa4",
    "control_msgs/msg/JointTrajectoryControllerState":
        "RIHS01_51d8dd89cc624cbe9daaeeb4d80d6de9b86168ffdc3be41fefc0953e3c26e480",
}  # fmt: skip


def _build_script():
    spec = importlib.util.spec_from_file_location("build_interfaces", ROOT / "interfaces/build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _installed_share() -> Path:
    """share/control_msgs of the control_msgs this interpreter imports (PREFIX/lib/pythonX.Y/
    site-packages/control_msgs -> PREFIX/share/control_msgs)."""
    module = pytest.importorskip("control_msgs", reason="no control_msgs (no compiler here)")
    return Path(module.__file__).resolve().parents[4] / "share" / "control_msgs"


def test_the_installed_control_msgs_has_upstream_jazzys_type_hashes():
    share = _installed_share()
    found = {}
    for rel in (
        "action/FollowJointTrajectory.json",
        "msg/JointTolerance.json",
        "msg/JointComponentTolerance.json",
        "msg/JointTrajectoryControllerState.json",
    ):
        for entry in json.loads((share / rel).read_text())["type_hashes"]:
            found[entry["type_name"]] = entry["hash_string"]
    assert {name: found.get(name) for name in UPSTREAM_HASHES} == UPSTREAM_HASHES


def test_the_definitions_are_upstreams_fields_types_and_constants():
    """The .msg/.action files here hold exactly the field and constant lines of upstream's
    (what the hash depends on); comments may differ. Checked against the generated type
    description of the installed package, field by field."""
    share = _installed_share()
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance, JointTrajectoryControllerState

    assert FollowJointTrajectory.Result.GOAL_TOLERANCE_VIOLATED == -5
    assert FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED == -4
    assert FollowJointTrajectory.Result.OLD_HEADER_TIMESTAMP == -3
    assert FollowJointTrajectory.Result.INVALID_JOINTS == -2
    assert FollowJointTrajectory.Result.INVALID_GOAL == -1
    assert FollowJointTrajectory.Result.SUCCESSFUL == 0
    assert list(JointTolerance.get_fields_and_field_types()) == [
        "name", "position", "velocity", "acceleration"]  # fmt: skip
    assert "speed_scaling_factor" in JointTrajectoryControllerState.get_fields_and_field_types()
    assert (share / "package.xml").exists()


def test_the_venvs_control_msgs_is_this_projects_build_and_a_second_setup_builds_nothing():
    """Without a sourced ROS the set-up built the package into .venv (its manifest lists what
    it installed), and ``make`` finds the step up to date (a re-run builds nothing)."""
    if os.environ.get("ROS_DISTRO"):
        pytest.skip("a sourced ROS provides control_msgs")
    share = _installed_share()
    manifest = ROOT / "build" / "control_msgs" / "install_manifest.txt"
    assert "tde_control" in (share / "package.xml").read_text()  # ours, not upstream's
    assert manifest.exists() and str(share / "package.xml") in manifest.read_text()
    if shutil.which("make") is None:
        pytest.skip("no make")
    run = subprocess.run(["make", "--question", ".venv/.control_msgs-installed"], cwd=ROOT,
                         capture_output=True, text=True, check=False)  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr


def test_detection_of_a_control_msgs_outside_the_prefix(tmp_path):
    build = _build_script()
    venv, ros, empty = tmp_path / "venv", tmp_path / "ros", tmp_path / "empty"
    for prefix in (venv, ros):
        (prefix / build.RESOURCE).parent.mkdir(parents=True)
        (prefix / build.RESOURCE).touch()
    empty.mkdir()
    path = os.pathsep.join(map(str, (venv, empty, ros)))
    assert build.installed_elsewhere(venv, path) == ros  # our own prefix does not count
    assert build.installed_elsewhere(venv, os.pathsep.join(map(str, (venv, empty)))) is None
    assert build.installed_elsewhere(venv, "") is None


def _main(build, prefix: Path, capsys) -> tuple[int, str]:
    code = build.main(["build.py", str(prefix)])
    return code, capsys.readouterr().out


def test_found_elsewhere_it_is_used_and_nothing_is_built(tmp_path, monkeypatch, capsys):
    build = _build_script()
    ros = tmp_path / "ros"
    (ros / build.RESOURCE).parent.mkdir(parents=True)
    (ros / build.RESOURCE).touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ros))
    monkeypatch.setattr(build, "imports_with_type_support", lambda python: "")
    monkeypatch.setattr(build, "build", lambda *a: pytest.fail("built although found"))
    prefix = tmp_path / "venv"
    prefix.mkdir()
    code, out = _main(build, prefix, capsys)
    assert code == 0 and out == f"control_msgs: {ros}'s is used, nothing built\n"
    assert (prefix / build.STAMP).exists()


@pytest.mark.parametrize(
    ("tools", "why"),
    [
        ({"cmake": "3.25.1", "ninja": True}, "no C compiler (cc, gcc or clang) on PATH"),
        ({"cc": True, "ninja": True}, "no cmake on PATH"),
        ({"cc": True, "cmake": "3.16.3", "make": True}, "cmake 3.16 is older than 3.21"),
        ({"cc": True, "cmake": "3.25.1"}, "neither ninja nor make on PATH"),
    ],
)
def test_without_the_tools_setup_says_why_in_one_line_and_goes_on(
    tools, why, tmp_path, monkeypatch, capsys
):
    build = _build_script()
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool, value in tools.items():
        script = bin_dir / tool
        version = f"echo 'cmake version {value}'" if tool == "cmake" else "true"
        script.write_text(f"#!/bin/sh\n{version}\n")
        script.chmod(0o755)
    assert build.missing_tools(lambda name: shutil.which(name, path=str(bin_dir))) == why
    monkeypatch.delenv("ROS_DISTRO", raising=False)
    monkeypatch.setenv("AMENT_PREFIX_PATH", "")
    monkeypatch.setattr(build, "missing_tools", lambda: why)
    monkeypatch.setattr(build, "build", lambda *a: pytest.fail("built without the tools"))
    prefix = tmp_path / "venv"
    prefix.mkdir()
    code, out = _main(build, prefix, capsys)
    assert code == 0 and out.count("\n") == 1, out
    assert out.startswith(f"note: control_msgs not built: {why}; the controller runs without")
    assert not (prefix / build.STAMP).exists()  # the next set-up checks again


def test_a_sourced_ros_without_control_msgs_is_told_what_to_install(tmp_path, monkeypatch, capsys):
    build = _build_script()
    monkeypatch.setenv("ROS_DISTRO", "jazzy")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "opt"))
    monkeypatch.setattr(build, "build", lambda *a: pytest.fail("built into a sourced ROS"))
    code, out = _main(build, tmp_path, capsys)
    assert code == 0 and "install ros-jazzy-control-msgs" in out and out.count("\n") == 1
