"""A parameter file that applies to no node is an error, not a silent default run (issue 31).

rclpy ignores a ``--params-file`` none of whose sections names the node (a plain ``plant:`` key
given to a plant in ``/left``): the default arm ran instead. The rule of which key applies is
checked against rclpy itself (the oracle: nodes created here with the file), then the three
nodes and ``tde demo`` refuse such a file with one line, exit 2. Isolation: ROS_DOMAIN_ID 17-19,
localhost discovery, bounded runs, processes ended by PID.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context

from tde_control.cli import main
from tde_control.control.parameters import applying_sections, section_applies
from tde_control.nodes.demo import loop_env

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
KEYS = ["plant", "/plant", "/**/plant", "/*/plant", "/left/plant", "left/plant", "/**", "/*",
        "/**/left/plant", "/left/*", "/a/**/plant", "/left/controller", "controller"]  # fmt: skip
NAMESPACES = ["/", "/left", "/a/b"]


def _rclpy_applies(key: str, namespace: str, tmp_path: Path) -> bool:
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({key: {"ros__parameters": {"probe": 1}}}))
    context = Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(path)])
    try:
        node = rclpy.create_node("plant", namespace=namespace, context=context,
                                 automatically_declare_parameters_from_overrides=True)  # fmt: skip
        found = node.has_parameter("probe")
        node.destroy_node()
        return found
    finally:
        rclpy.try_shutdown(context=context)


def test_which_section_applies_is_rclpys_rule(tmp_path):
    """Every key of the table in every namespace: section_applies says what rclpy does."""
    for namespace in NAMESPACES:
        full_name = namespace.rstrip("/") + "/plant"
        for key in KEYS:
            assert section_applies(key, full_name) == _rclpy_applies(key, namespace, tmp_path), (
                key, namespace)  # fmt: skip
    assert applying_sections({"plant": {}, "/**/plant": {}}, "/left/plant") == ["/**/plant"]


@pytest.mark.parametrize("node", ["plant", "controller", "recorder"])
def test_a_node_refuses_a_params_file_with_no_section_for_it(node, tmp_path):
    plain = tmp_path / "plain.yaml"
    plain.write_text(f"{node}:\n  ros__parameters: {{}}\nother: {{}}\n")
    module = {"plant": "sim_plant.nodes.plant", "controller": "tde_control.nodes.controller",
              "recorder": "tde_control.nodes.recorder"}[node]  # fmt: skip
    args = [sys.executable, "-m", module, "--ros-args", "--params-file", str(plain),
            "-r", "__ns:=/left"]  # fmt: skip
    if node == "recorder":
        args += ["-p", f"output:={tmp_path / 'bag'}"]
    run = subprocess.run(args, env=loop_env(17), capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    errors = [ln for ln in (run.stdout + run.stderr).splitlines() if "configuration error" in ln]
    assert len(errors) == 1 and errors[0].endswith(
        f"configuration error: --params-file {plain}: no section applies to "
        f"/left/{node} (its keys: {node}, other); a key is a node's full name, or /**/{node} "
        "for any namespace (a plain key applies in the root namespace only)"
    ), errors


def test_tde_demo_refuses_a_file_for_no_node_of_its_namespace_and_routes_one_that_fits(
    tmp_path, capsys, monkeypatch
):
    """Plain keys with --namespace: exit 2 before anything starts; config/controllers.yaml (a
    controller section only, root namespace) goes to the controller alone and the loop runs."""
    plain = tmp_path / "plain.yaml"
    plain.write_text("plant:\n  ros__parameters:\n    friction: none\n"
                     "controller:\n  ros__parameters:\n    controller: pd\n")  # fmt: skip
    assert main(["demo", "--params-file", str(plain), "--namespace", "/x", "--duration",
                 "0.1", "--output", str(tmp_path / "bag1")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "no section applies to /x/plant or /x/controller (its keys: plant, controller)" in err
    assert not (tmp_path / "bag1").exists()
    monkeypatch.setenv("ROS_DOMAIN_ID", "18")
    assert main(["demo", "--params-file", str(ROOT / "config" / "controllers.yaml"),
                 "--duration", "0.2", "--output", str(tmp_path / "bag2")]) == 0  # fmt: skip


def test_a_robot_file_from_tde_robot_init_runs_through_tde_demo(tmp_path, monkeypatch):
    """The Jaco fixture's generated file on the three nodes (lock-step, 1.5 s): exit 0, the bag
    analysed with its six joint names, the hold tracked (RMS < 1e-3 rad), no chattering."""
    import json

    from tde_control.experiments.robot_init import write_robot_init

    sys.path.insert(0, str(ROOT / "test"))  # test/arms.py
    from arms import shared_fixture

    jaco = shared_fixture("mjcf_dm_control/jaco_arm.xml")
    arm = [f"joint_{k}" for k in range(1, 7)]
    _, robot, _ = write_robot_init(jaco, tmp_path / "jaco.yaml", arm)
    monkeypatch.setenv("ROS_DOMAIN_ID", "19")
    bag = tmp_path / "bag"
    assert main(["demo", "--params-file", str(robot), "--duration", "1.5", "--output",
                 str(bag)]) == 0  # fmt: skip
    metrics = json.loads((tmp_path / "bag_analysis" / "metrics.json").read_text())
    (run,) = metrics["bags"].values()
    assert list(run["joints"]) == arm
    assert max(j["rms"] for j in run["joints"].values()) < 1e-3
    assert max(j["chattering_index"] for j in run["joints"].values()) < 0.5
