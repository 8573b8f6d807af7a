"""In-process closed loop (tde_control.experiments.sim): tracking, determinism, divergence."""

import json
import math

import numpy as np
import pytest

from sim_plant.puma560 import GRAVITY, Puma560, wrist_centre
from sim_plant.simulator import PAPER_INITIAL_POSITION
from tde_control.cli import main
from tde_control.experiments.paper import RECOMMENDED
from tde_control.experiments.sim import SimResult, simulate, tracking_metrics


@pytest.mark.parametrize("friction", ["none", "stribeck"])
def test_fotsmc_pid_backdiff_tracks_the_paper_trajectory(friction):
    result = simulate("fotsmc_pid", friction, 10.0)
    assert result.success, result.message
    m = tracking_metrics(result)
    assert result.settings["law_params"]["accel_source"] == "backdiff"
    second_half = np.abs(result.error[result.t >= 5.0])
    assert second_half.max() < 0.01  # bounded error once the transient is over (rad)
    assert max(m["rms_second_half"]) < 0.005
    assert max(m["rms_second_half"]) < 0.2 * max(m["rms"])  # it converges


def test_deterministic_bit_identical():
    a = simulate("fotsmc_pid", "stribeck", 1.0)
    b = simulate("fotsmc_pid", "stribeck", 1.0)
    for field in ("t", "q", "qd", "tau_cmd", "tau_applied"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("law", ["fotsmc_pid", "fotsmc", "afontsmc"])
def test_every_law_gives_finite_torque(law):
    result = simulate(law, "stribeck", 2.0)
    assert result.success, result.message
    assert np.all(np.isfinite(result.tau_cmd))
    assert result.t.shape == (2000,) and result.q.shape == (2000, 3)


def test_tde_gain_above_the_stability_bound_warns_and_diverges():
    """alpha must stay below (4/3) lambda_min(M) = 1.444 with the second TDE (DESIGN.md 3.3)."""
    result = simulate("fotsmc_pid", "none", 1.0, overrides={"alpha": 2.0})
    assert any("stability bound 1.444" in w for w in result.warnings)
    assert not result.success and result.diverged_at is not None
    assert result.diverged_at < 0.5
    assert "diverged" in result.message
    assert tracking_metrics(result)["diverged"] is True
    assert simulate("fotsmc_pid", "none", 0.01).warnings == ()


def test_paper_soed_destabilises_the_tde_loop():
    """DESIGN.md 3.7: eq. 33 with d = (20, 5, 5) feeding the TDE diverges within ~50 ms."""
    result = simulate("fotsmc_pid", "none", 1.0, overrides={"accel_source": "soed"})
    assert not result.success
    assert result.diverged_at < 0.2


def test_saturated_plant_feeds_applied_torque():
    result = simulate("fotsmc_pid", "stribeck", 1.0, effort_limits=(97.6, 186.4, 89.4))
    assert result.success
    assert np.all(np.abs(result.tau_applied) <= np.array([97.6, 186.4, 89.4]) + 1e-12)
    assert np.abs(result.tau_cmd).max() > 97.6  # the law did ask for more


def test_metrics_on_synthetic_data_with_known_answers():
    n = 1000
    t = np.arange(n) * 1e-3
    q = np.zeros((n, 3))
    q[:, 0] = 0.1  # constant error 0.1 rad on joint 1
    q[:, 1] = np.where(t < 0.5, 0.2, 0.0)  # 0.2 rad for the first half only
    q[:, 2] = np.sqrt(2.0) * 0.3 * np.sin(2 * np.pi * 10 * t)  # RMS 0.3 over whole periods
    tau = np.zeros((n, 3))
    tau[3, 2] = -50.0
    zeros = np.zeros((n, 3))
    result = SimResult(
        t, q, zeros, zeros, zeros, zeros, tau, tau, True, "completed", None, {"duration": 1.0}
    )
    m = tracking_metrics(result, skip=(0.25,))
    np.testing.assert_allclose(m["rms"], [0.1, 0.2 / math.sqrt(2), 0.3], rtol=1e-9)
    np.testing.assert_allclose(m["rms_second_half"][:2], [0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(m["rms_after_0.25s"][1], 0.2 / math.sqrt(3), rtol=1e-9)
    assert m["peak_torque"] == [0.0, 0.0, 50.0]
    assert m["rms_sum"] == pytest.approx(sum(m["rms"]))
    assert m["diverged"] is False


def test_recommended_configuration_beats_the_literal_one():
    """The metric of docs/investigations.md section 5: sum of RMS for t >= 1 s, no divergence,
    commanded torque within the drive limits (here over 6 s runs, to keep the suite short)."""
    literal = tracking_metrics(simulate("fotsmc_pid", "stribeck", 6.0))
    rec_run = simulate(
        "fotsmc_pid", "stribeck", 6.0,
        overrides=RECOMMENDED["overrides"], effort_limits=RECOMMENDED["effort_limits"],
    )  # fmt: skip
    rec = tracking_metrics(rec_run)
    assert not rec["diverged"]
    assert sum(rec["rms_after_1s"]) < sum(literal["rms_after_1s"])
    assert np.all(np.abs(rec_run.tau_applied) <= np.array(RECOMMENDED["effort_limits"]) + 1e-12)


def test_cli_sim_writes_json(tmp_path, capsys):
    path = tmp_path / "run.json"
    rc = main(["sim", "--controller", "fotsmc_pid", "--friction", "none", "--duration", "0.5",
               "--set", "integral_init=surface", "--json", str(path)])  # fmt: skip
    assert rc == 0
    report = json.loads(path.read_text())
    assert {"rms", "rms_second_half", "peak_torque", "diverged", "settings"} <= set(report)
    assert report["settings"]["law_params"]["integral_init"] == "surface"
    assert report["diverged"] is False
    assert "RMS error" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--set", "lam=2.5"], "fotsmc_pid.lam = 2.5: allowed range is (1, 2)"),
        (["--set", "lam"], "expected NAME=VALUE"),
        (["--set", "Kz=1.0"], "unknown parameter"),
    ],
)
def test_cli_bad_parameter_is_one_line_exit_2(argv, match, capsys):
    assert main(["sim", "--duration", "0.01", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err


def test_cli_diverged_run_exits_1(capsys):
    assert main(["sim", "--duration", "0.5", "--accel-source", "soed"]) == 1
    assert "diverged" in capsys.readouterr().out


def test_paper_command_writes_report_json_and_figures(tmp_path):
    assert main(["paper", "--out", str(tmp_path), "--duration", "1.5"]) == 0
    text = (tmp_path / "paper_reproduction.md").read_text()
    assert "| **FOTSMC-PID**, paper | 0.0057 | 0.0036 | 0.0057 |" in text  # Table 2 beside ours
    assert "| **FOTSMC**, paper | 0.1369 | 0.0043 | 0.5980 |" in text  # Table 3
    assert "1.5 s per run" in text
    data = json.loads((tmp_path / "paper_reproduction.json").read_text())
    assert set(data["ours"]) == {"none", "stribeck"}
    assert set(data["ours"]["none"]) == {"fotsmc_pid", "fotsmc", "afontsmc"}
    pngs = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert len(pngs) == 6 and pngs[0] == "fig2_tracking_none.png"
    assert all((tmp_path / "figures" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


# --- the accel_estimator extension point ------------------------------------------------------


def _same_run(a: SimResult, b: SimResult) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("q", "qd", "tau_cmd"))


@pytest.mark.parametrize("law", ["fotsmc_pid", "fotsmc"])
def test_an_estimator_instance_replaces_the_one_accel_source_names(law):
    from tde_control.control.differentiator import BackwardDifference, PlantAcceleration

    default = simulate(law, "stribeck", 0.5)
    same = simulate(law, "stribeck", 0.5, accel_estimator=BackwardDifference(1e-3))
    assert _same_run(default, same)  # the estimator accel_source names, given as an instance
    assert default.settings["accel_estimator"] is None
    assert same.settings["accel_estimator"] == "backdiff"
    oracle = simulate(law, "stribeck", 0.5, accel_estimator=PlantAcceleration())
    by_name = simulate(law, "stribeck", 0.5, overrides={"accel_source": "true"})
    assert _same_run(oracle, by_name)  # the instance is the one used...
    assert not _same_run(oracle, default)  # ...and it is not the default


def test_a_user_estimator_is_called_once_per_step_after_a_reset():
    class Counting:
        name = "counting"

        def __init__(self):
            self.resets, self.updates = 0, 0

        def reset(self, q0, qd0):
            self.resets += 1
            self._qd = np.array(qd0)

        def update(self, q, qd, true_accel=None):
            self.updates += 1
            a, self._qd = (qd - self._qd) * (1.0 / 1e-3), np.array(qd)  # as BackwardDifference
            return a

    est = Counting()
    r = simulate("fotsmc_pid", "none", 0.2, accel_estimator=est)
    assert (est.resets, est.updates) == (1, len(r.t))
    assert _same_run(r, simulate("fotsmc_pid", "none", 0.2))  # it is a backward difference


@pytest.mark.parametrize("law", ["pd", "afontsmc"])
def test_a_law_without_tde_refuses_an_estimator(law):
    from tde_control.control.differentiator import BackwardDifference
    from tde_control.errors import ConfigError

    with pytest.raises(ConfigError, match="has no TDE"):
        simulate(law, "none", 0.1, accel_estimator=BackwardDifference(1e-3))


def test_payload_reaches_the_plant_and_zero_is_the_default_run():
    default = simulate("fotsmc_pid", "stribeck", 1.0)
    zero = simulate("fotsmc_pid", "stribeck", 1.0, payload=0.0)
    assert _same_run(default, zero)
    loaded = simulate("fotsmc_pid", "stribeck", 1.0, payload=2.5)
    assert loaded.success and loaded.settings["payload"] == 2.5
    assert not _same_run(default, loaded)


@pytest.mark.parametrize("payload", [0.0, 1.0, 2.5])
def test_holding_a_payload_takes_its_gravity_torque(payload):
    """Issue 23, item 10, against an independent expectation: holding the arm still (no
    friction), the model-free law settles on the torque that holds it, AKB's G plus the
    payload's ``m g dz/dq`` from a numerical Jacobian of the wrist centre (not the model's
    payload terms): a payload lost or halved on its way to the plant shows as m g dz/dq / 2
    (5 N m on joint 2 for 2.5 kg)."""
    q = np.array(PAPER_INITIAL_POSITION)
    r = simulate("fotsmc_pid", "none", 3.0, payload=payload, trajectory="hold")
    h = 1e-6
    dz = np.array([(wrist_centre(q + h * e)[2] - wrist_centre(q - h * e)[2]) / (2 * h)
                   for e in np.eye(3)])  # fmt: skip
    expected = Puma560().gravity(q) + payload * GRAVITY * dz
    np.testing.assert_allclose(r.tau_applied[-500:].mean(axis=0), expected, atol=0.05)


def test_cli_sim_takes_a_payload(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["sim", "--duration", "0.3", "--payload", "2.5", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["settings"]["payload"] == 2.5
    assert main(["sim", "--duration", "0.3", "--payload", "-1"]) == 2
    assert "payload = -1.0: must be a finite mass >= 0 (kg)" in capsys.readouterr().err


# --- loop settings: command latency, measurement noise, friction coefficients -----------------


def test_command_latency_is_a_fifo_of_commands_zeros_first():
    # The plain TDE takes a few steps of delay (the extrapolating one does not:
    # docs/deployment.md, latency tolerance).
    r = simulate(
        "fotsmc_pid", "stribeck", 0.5, command_latency_steps=3, overrides={"second_tde": False}
    )
    assert r.success, r.message
    np.testing.assert_array_equal(r.tau_applied[:3], np.zeros((3, 3)))
    np.testing.assert_array_equal(r.tau_applied[3:], r.tau_cmd[:-3])  # no limits: as sent
    assert r.settings["command_latency_steps"] == 3
    assert _same_run(simulate("fotsmc_pid", "stribeck", 0.5, command_latency_steps=0),
                     simulate("fotsmc_pid", "stribeck", 0.5))  # fmt: skip


def test_measurement_noise_is_seen_by_the_law_only_and_seeded():
    kw = {"noise_sd": (1e-4, 1e-3)}
    a = simulate("fotsmc_pid", "stribeck", 0.5, noise_seed=1, **kw)
    b = simulate("fotsmc_pid", "stribeck", 0.5, noise_seed=1, **kw)
    c = simulate("fotsmc_pid", "stribeck", 0.5, noise_seed=2, **kw)
    clean = simulate("fotsmc_pid", "stribeck", 0.5)
    assert _same_run(a, b) and not _same_run(a, c)  # the seed alone decides the draws
    np.testing.assert_array_equal(a.q[0], clean.q[0])  # the recorded state is the plant's
    assert not np.array_equal(a.tau_cmd[0], clean.tau_cmd[0])  # the law saw noise at k = 0
    assert _same_run(simulate("fotsmc_pid", "stribeck", 0.5, noise_sd=(0.0, 0.0)), clean)


def test_friction_scale_and_coefficients():
    strib = simulate("fotsmc", "stribeck", 0.5)
    assert _same_run(simulate("fotsmc", "stribeck", 0.5, friction_scale=1.0), strib)
    frictionless = simulate("fotsmc", "stribeck", 0.5, friction_scale=0.0)
    np.testing.assert_allclose(frictionless.q, simulate("fotsmc", "none", 0.5).q, atol=1e-12)
    doubled = simulate("fotsmc", "stribeck", 0.5, friction_scale=2.0)
    by_coefficients = simulate(
        "fotsmc", "stribeck", 0.5, friction_coefficients={"b0": 44.0, "b1": 2.0, "b2": 1.92}
    )
    assert _same_run(doubled, by_coefficients) and not _same_run(doubled, strib)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"command_latency_steps": -1}, "command_latency_steps"),
        ({"command_latency_steps": 1.5}, "command_latency_steps"),
        ({"noise_sd": (1e-3,)}, "noise_sd"),
        ({"noise_sd": (-1.0, 0.0)}, "noise_sd"),
        ({"friction_scale": -0.5}, "friction scale"),
        ({"friction_coefficients": {"mu": 1.0}}, "invalid parameters"),
        ({"friction_coefficients": {"psi1": 0.0}}, "psi1"),
    ],
)
def test_bad_loop_settings_are_refused(kwargs, match):
    from tde_control.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        simulate("fotsmc_pid", "stribeck", 0.1, **kwargs)


def test_friction_settings_need_stribeck():
    from tde_control.errors import ConfigError

    with pytest.raises(ConfigError, match="stribeck only"):
        simulate("fotsmc_pid", "none", 0.1, friction_scale=2.0)
    with pytest.raises(ConfigError, match="invalid parameters"):
        simulate("fotsmc_pid", "none", 0.1, friction_coefficients={"b0": 1.0})


def test_cli_sim_takes_the_loop_settings(tmp_path):
    out = tmp_path / "m.json"
    argv = ["sim", "--duration", "0.3", "--friction-scale", "2", "--noise", "1e-5", "1e-4",
            "--noise-seed", "7", "--latency", "1", "--set", "second_tde=false",
            "--q0", "0.0", "0.1", "0.0", "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    s = json.loads(out.read_text())["settings"]
    assert (s["friction_scale"], s["noise_sd"], s["noise_seed"], s["command_latency_steps"]) == (
        2.0, [1e-5, 1e-4], 7, 1,
    )  # fmt: skip
    assert s["q0"] == [0.0, 0.1, 0.0]


def test_the_command_line_wins_over_a_params_file_and_the_file_over_the_defaults(tmp_path):
    """A robot file with friction none, drive limits (20, 30, 40) and q0; ``--friction
    stribeck --effort-limits 97.6 186.4 89.4`` win over it (values that differ from the file's,
    so a file that won would fail: the precedence was tested with equal values only), and
    without them the file's values win over the defaults (stribeck, no limits)."""
    robot = tmp_path / "robot.yaml"
    robot.write_text(
        "plant:\n  ros__parameters:\n    friction: none\n    effort_limits: [20.0, 30.0, 40.0]\n"
        "    initial_position: [0.1, 0.2, 0.3]\n"
    )
    out = tmp_path / "sim.json"
    base = ["sim", "--params-file", str(robot), "--duration", "0.01", "--json", str(out)]
    assert main([*base, "--friction", "stribeck", "--effort-limits", "97.6", "186.4", "89.4"]) == 0
    settings = json.loads(out.read_text())["settings"]
    assert settings["friction"] == "stribeck"
    assert settings["effort_limits"] == [97.6, 186.4, 89.4]
    assert settings["q0"] == [0.1, 0.2, 0.3]  # not given: the file's
    assert main(base) == 0
    settings = json.loads(out.read_text())["settings"]
    assert settings["friction"] == "none" and settings["effort_limits"] == [20.0, 30.0, 40.0]
