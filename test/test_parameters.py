"""Parameter schemas and config/controllers.yaml (tde_control.control.parameters and .laws)."""

import math

import pytest
import yaml

from tde_control.control.laws import LAWS, law_class, make_law
from tde_control.control.parameters import (
    ParamSpec,
    config_path,
    load_law_params,
    read_controller_config,
    validate_params,
)
from tde_control.errors import ConfigError


def test_config_file_is_a_ros2_parameter_file_with_every_law():
    params = read_controller_config()
    assert params["controller"] in LAWS
    for name, cls in LAWS.items():
        section = params[name]
        assert set(section) == {s.name for s in cls.SPECS}, name  # complete, nothing unknown
        validate_params(name, cls.SPECS, section)


def test_config_floats_are_written_as_floats():
    """ROS 2 types `100` as an integer and rejects it for a double parameter (DESIGN.md 4)."""
    params = read_controller_config()
    for name, cls in LAWS.items():
        for spec in cls.SPECS:
            value = params[name][spec.name]
            if spec.kind == "vector":
                assert all(isinstance(v, float) for v in value), (name, spec.name)
            elif spec.kind == "float":
                assert isinstance(value, float), (name, spec.name)


def test_table1_defaults():
    """Paper Table 1 (FOTSMC-PID, FOTSMC, AFONTSMC)."""
    p = load_law_params("fotsmc_pid", LAWS["fotsmc_pid"].SPECS)
    assert p["K"] == (30.0,) * 3 and p["Kp"] == p["Ki"] == p["Kd"] == (0.2,) * 3
    assert p["alpha"] == (0.77,) * 3 and p["K1"] == (100.0,) * 3
    assert (p["gamma"], p["lam"]) == (0.9, 1.9)
    f = load_law_params("fotsmc", LAWS["fotsmc"].SPECS)
    assert f["K"] == (200.0,) * 3 and f["gamma"] == 0.1
    a = load_law_params("afontsmc", LAWS["afontsmc"].SPECS)
    assert a["k1"] == (50.0,) * 3 and a["k2"] == (10.0,) * 3 and a["K"] == (10.0,) * 3
    assert a["order"] == 0.1


@pytest.mark.parametrize(
    ("law", "name", "value", "match"),
    [
        ("fotsmc_pid", "lam", 2.0, r"fotsmc_pid\.lam = 2\.0: allowed range is \(1, 2\)"),
        ("fotsmc_pid", "lam", 1.0, r"fotsmc_pid\.lam"),
        ("fotsmc_pid", "gamma", 0.0, r"fotsmc_pid\.gamma = 0\.0: allowed range is \(0, 1\)"),
        ("fotsmc_pid", "K", 0.0, r"fotsmc_pid\.K = 0\.0: allowed values are 3 numbers"),
        ("fotsmc_pid", "Kp", [0.2, -0.1, 0.2], r"fotsmc_pid\.Kp"),
        ("fotsmc_pid", "Ki", [0.2, 0.2], r"fotsmc_pid\.Ki"),
        ("fotsmc_pid", "Kd", math.nan, r"fotsmc_pid\.Kd"),
        ("fotsmc_pid", "alpha", -1.0, r"fotsmc_pid\.alpha"),
        ("fotsmc_pid", "K1", "big", r"fotsmc_pid\.K1"),
        ("fotsmc_pid", "accel_source", "imu", r"one of soed, backdiff, filtered, true"),
        ("fotsmc_pid", "second_tde", 1, r"true or false"),
        ("fotsmc_pid", "integral_init", "half", r"one of zero, surface"),
        ("fotsmc", "gamma", 1.0, r"fotsmc\.gamma"),
        ("fotsmc", "K", -200.0, r"fotsmc\.K"),
        ("afontsmc", "order", 1.5, r"afontsmc\.order"),
        ("afontsmc", "k1", 0.0, r"afontsmc\.k1"),
    ],
)
def test_out_of_range_gains_raise_one_clear_error(law, name, value, match):
    with pytest.raises(ConfigError, match=match):
        make_law(law, overrides={name: value})


def test_scalar_broadcasts_to_every_joint():
    law = make_law("fotsmc_pid", overrides={"K": 12.0})
    assert law.params["K"] == (12.0, 12.0, 12.0)


def test_unknown_law_and_unknown_parameter():
    with pytest.raises(ConfigError, match="allowed values are fotsmc_pid, fotsmc, afontsmc"):
        law_class("pid")
    with pytest.raises(ConfigError, match="unknown parameter"):
        make_law("fotsmc_pid", overrides={"Kx": 1.0})


def test_missing_parameter_in_file(tmp_path):
    doc = {"controller": {"ros__parameters": {"fotsmc_pid": {"K": 30.0}}}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="missing parameter"):
        make_law("fotsmc_pid", config=path)
    with pytest.raises(ConfigError, match="no section for law 'fotsmc'"):
        make_law("fotsmc", config=path)


@pytest.mark.parametrize(
    ("text", "match"),
    [("controller: [1, 2", "not valid YAML"), ("plant: {}", "expected 'controller: ros__param")],
)
def test_bad_config_files(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        read_controller_config(path)
    with pytest.raises(ConfigError, match="cannot read"):
        read_controller_config(tmp_path / "missing.yaml")


def test_spec_allowed_text():
    spec = ParamSpec("x", "float", "demo", 0.0, 1.0, low_open=False)
    assert spec.allowed() == "[0, 1)"
    assert spec.validate(0.0, "law") == 0.0
    assert config_path().name == "controllers.yaml"


def test_generated_parameter_docs_are_current():
    """docs/parameters.md is generated from the schemas; regenerate with
    `python -m tde_control.docgen > docs/parameters.md` when a schema or default changes."""
    from pathlib import Path

    from tde_control.docgen import render_parameters

    doc = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"
    assert doc.read_text() == render_parameters()
