"""The sensor model (issue 32, item 1): encoder quantisation, differenced and filtered velocity,
delay and noise, against closed forms; one run of a batch equal to the run alone; the same
measurements through ``simulate``, robot files, sweeps and ``tde sim --sensor``; the bad-input
table. (The plant node's sensor equals the in-process one: test/ros/test_loop.py.)"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest

from sim_plant.sensor import IDEAL, Sensor, SensorSettings, sensor_profile, sensor_settings
from tde_control.cli import main
from tde_control.errors import ConfigError
from tde_control.experiments.batch import LoopRun, simulate_batch
from tde_control.experiments.robot_config import read_robot_config
from tde_control.experiments.sim import simulate, tracking_metrics
from tde_control.experiments.sweep_spec import load_sweep_spec

H = 1e-3
ENCODER = SensorSettings(encoder_resolution=1e-3, velocity_source="difference")


def _measure(settings: SensorSettings, q: np.ndarray, qd: np.ndarray | None = None, seed=0):
    """The measurements of one run over the samples of q (K, n)."""
    qd = np.zeros_like(q) if qd is None else qd
    sensor = Sensor([settings], [seed], q.shape[1], H)
    out = [sensor.measure(k, q[k][None], qd[k][None]) for k in range(len(q))]
    return np.array([m[0][0] for m in out]), np.array([m[1][0] for m in out])


def test_the_ideal_sensor_returns_the_plant_state_itself():
    q, qd = np.ones((2, 3)), np.zeros((2, 3))
    seen_q, seen_qd = Sensor([IDEAL, IDEAL], [0, 1], 3, H).measure(0, q, qd)
    assert seen_q is q and seen_qd is qd


def test_quantised_positions_are_counts_of_the_resolution_with_a_seeded_phase():
    r = np.array([1e-3, 2e-3, 5e-4])
    q = np.linspace(-0.05, 0.05, 20001)[:, None] * np.ones(3)  # a fine ramp
    settings = SensorSettings(encoder_resolution=tuple(r))
    sensor = Sensor([settings], [7], 3, H)
    phase = sensor.phase[0]
    assert np.all((phase >= 0.0) & (phase < r))
    measured, _ = _measure(settings, q, seed=7)
    counts = (measured + phase) / r
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)  # whole counts
    assert np.all(np.abs(measured - q) <= r / 2 + 1e-15)  # within half a count
    assert np.all(np.diff(measured, axis=0) >= 0.0)  # monotonic in q
    for j in range(3):  # 0.1 rad of travel crosses 0.1 / r count edges
        levels = len(np.unique(np.round((measured[:, j] + phase[j]) / r[j])))
        assert abs(levels - (0.1 / r[j] + 1)) <= 1
    other = Sensor([settings], [8], 3, H).phase[0]
    assert not np.allclose(other, phase)  # the phase comes from the seed
    np.testing.assert_array_equal(Sensor([settings], [7], 3, H).phase[0], phase)


def test_differenced_velocity_on_a_ramp_is_the_closed_form():
    """q = v t: unquantised, the difference is v from the second sample on (0 at the first);
    quantised, the counts over a whole window give v to a count / window."""
    v = np.array([0.3, -0.7, 1.1])
    t = np.arange(2000) * H
    q = t[:, None] * v
    _, qd = _measure(SensorSettings(velocity_source="difference"), q)
    assert np.all(qd[0] == 0.0)
    np.testing.assert_allclose(qd[1:], np.broadcast_to(v, qd[1:].shape), rtol=1e-9)
    _, qd_q = _measure(ENCODER, q)
    window = qd_q[1:].mean(axis=0)
    np.testing.assert_allclose(window, v, atol=1e-3 / (1999 * H) + 1e-12)
    steps = np.unique(np.round(qd_q[1:] * H / 1e-3))
    assert set(steps) <= {-2.0, -1.0, 0.0, 1.0, 2.0}  # whole counts per sample: the jumps


def test_filtered_velocity_is_the_first_order_low_pass():
    """A constant slope d through the low-pass from 0: v_k = d (1 - (1 - a)^k) from k = 1
    (the difference is 0 at the first sample), a = 1 - exp(-2 pi fc h); its lag is its time
    constant in samples plus half a sample of the difference."""
    fc = 30.0
    a = 1.0 - math.exp(-2.0 * math.pi * fc * H)
    settings = SensorSettings(velocity_source="filtered", velocity_cutoff_hz=fc)
    v = 0.5
    q = (np.arange(400) * H * v)[:, None]
    _, qd = _measure(settings, q)
    k = np.arange(400)
    expected = np.where(k >= 1, v * (1.0 - (1.0 - a) ** np.maximum(k, 0)), 0.0)
    np.testing.assert_allclose(qd[:, 0], expected, rtol=1e-9, atol=1e-15)
    assert settings.lag_steps(H) == pytest.approx(0.5 + (1.0 - a) / a)
    assert ENCODER.lag_steps(H) == 0.5 and IDEAL.lag_steps(H) == 0.0


def test_delay_shows_the_measurement_of_n_steps_before():
    q = np.arange(10.0)[:, None] * np.ones(2) * 1e-3
    qd = np.arange(10.0)[:, None] * np.ones(2)
    seen_q, seen_qd = _measure(SensorSettings(delay_steps=3), q, qd)
    np.testing.assert_array_equal(seen_q[3:], q[:-3])
    np.testing.assert_array_equal(seen_qd[3:], qd[:-3])
    np.testing.assert_array_equal(seen_q[:3], np.repeat(q[:1], 3, 0))  # the first until then


def test_noise_is_the_stream_of_noise_seed_step_by_step():
    """standard_normal(2 n) per step from default_rng(seed), q then q' (the noise of every
    run before issue 32), across the block boundary of 1024 steps."""
    n, steps, sd = 3, 1100, (1e-4, 1e-3)
    q, qd = np.zeros((steps, n)), np.zeros((steps, n))
    seen_q, seen_qd = _measure(replace(IDEAL, noise_sd=sd), q, qd, seed=11)
    rng = np.random.default_rng(11)
    z = np.array([rng.standard_normal(2 * n) for _ in range(steps)])
    np.testing.assert_array_equal(seen_q, sd[0] * z[:, :n])
    np.testing.assert_array_equal(seen_qd, sd[1] * z[:, n:])


def test_a_run_of_a_batch_measures_what_it_measures_alone():
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0.0, 1e-4, (300, 2)), axis=0)
    qd = rng.normal(0.0, 1.0, (300, 2))
    runs = [IDEAL, ENCODER, replace(ENCODER, velocity_source="filtered", velocity_cutoff_hz=50.0,
            delay_steps=2, noise_sd=(1e-5, 1e-2)), replace(IDEAL, delay_steps=1)]  # fmt: skip
    seeds = [1, 2, 3, 4]
    batch = Sensor(runs, seeds, 2, H)
    together = [batch.measure(k, np.stack([q[k]] * 4), np.stack([qd[k]] * 4))
                for k in range(300)]  # fmt: skip
    for i, (settings, seed) in enumerate(zip(runs, seeds, strict=True)):
        alone_q, alone_qd = _measure(settings, q, qd, seed)
        np.testing.assert_array_equal([m[0][i] for m in together], alone_q)
        np.testing.assert_array_equal([m[1][i] for m in together], alone_qd)


def test_the_engine_runs_each_sensor_as_simulate_does():
    """simulate_batch over three sensors equals simulate with each (the traces bit for bit),
    and the encoder reproduces issue 32's measurement: the command chatters (~49 N m per
    sample on the PUMA) while the RMS stays that of the ideal sensor."""
    common = {"overrides": {"second_tde": False}, "effort_limits": [97.6, 186.4, 89.4]}
    sensors = [IDEAL, sensor_profile("encoder_1e-4"), sensor_profile("encoder_1e-4_filtered")]
    batch = simulate_batch([LoopRun(sensor=s, **common) for s in sensors], "fotsmc_pid", 3.0,
                           record=(0, 1, 2))  # fmt: skip
    for i, s in enumerate(sensors):
        alone = simulate("fotsmc_pid", "stribeck", 3.0, sensor=s, **common)
        np.testing.assert_array_equal(batch.traces[i].tau_cmd, alone.tau_cmd)
    ideal, encoder = (tracking_metrics(batch.traces[i]) for i in (0, 1))
    assert max(ideal["chattering_after_1s"]) < 0.5
    assert max(encoder["chattering_after_1s"]) > 20.0
    assert sum(encoder["rms"]) == pytest.approx(sum(ideal["rms"]), rel=0.05)
    assert "sensor" not in batch.traces[0].settings
    assert batch.traces[1].settings["sensor"] == {
        "encoder_resolution": 1e-4, "velocity_source": "difference",
        "velocity_cutoff_hz": None, "sensor_delay_steps": 0}  # fmt: skip


def test_robot_files_sweeps_and_tde_sim_take_a_sensor(tmp_path, capsys):
    robot = tmp_path / "arm.yaml"
    robot.write_text("/**/plant:\n  ros__parameters:\n    sensor: encoder_1e-4\n"
                     "    sensor_delay_steps: 1\n")  # fmt: skip
    kwargs = read_robot_config(robot).simulate_kwargs()
    assert kwargs["sensor"] == replace(sensor_profile("encoder_1e-4"), delay_steps=1)
    spec = tmp_path / "sweep.yaml"
    spec.write_text("controller: fotsmc_pid\nduration: 0.1\n"
                    "grid:\n  sensor: [ideal, encoder_1e-4, absolute_17bit]\n")  # fmt: skip
    runs = load_sweep_spec(spec).runs
    assert [r.loop_run().sensor for r in runs] == [
        IDEAL, sensor_profile("encoder_1e-4"), sensor_profile("absolute_17bit")]  # fmt: skip
    out = tmp_path / "sim.json"
    assert main(["sim", "--duration", "0.5", "--no-second-tde", "--sensor", "encoder_1e-5",
                 "--json", str(out)]) == 0  # fmt: skip
    settings = json.loads(out.read_text())["settings"]
    assert settings["sensor"]["encoder_resolution"] == 1e-5
    # --sensor replaces the file's profile; the file's own keys still apply
    assert main(["sim", "--duration", "0.2", "--no-second-tde", "--params-file", str(robot),
                 "--sensor", "ideal", "--json", str(out)]) == 0  # fmt: skip
    assert json.loads(out.read_text())["settings"]["sensor"]["sensor_delay_steps"] == 1
    assert json.loads(out.read_text())["settings"]["sensor"]["encoder_resolution"] is None
    capsys.readouterr()


@pytest.mark.parametrize(
    ("profile", "keys", "match"),
    [
        ("encoder1e-4", {}, "not a profile of config/sensors.yaml; did you mean 'encoder_1e-4'"),
        (None, {"encoder_resolution": 0.0}, "must be > 0 rad per count"),
        (None, {"encoder_resolution": [1e-4, 1e-4]}, "one number or one per joint (3)"),
        (None, {"velocity_source": "filter"}, "did you mean 'filtered'"),
        (None, {"velocity_source": "filtered"}, "needs a cutoff in (0, 500) Hz"),
        (None, {"velocity_source": "filtered", "velocity_cutoff_hz": 500.0}, "Nyquist"),
        (None, {"velocity_cutoff_hz": 30.0}, "only with velocity_source filtered"),
        (None, {"sensor_delay_steps": -1}, "must be an integer >= 0"),
        (None, {"sensor_delay_steps": 1.5}, "must be an integer >= 0"),
        (None, {"encoder_resolution": "fine"}, "must be a number"),
    ],
)  # fmt: skip
def test_bad_sensors_are_one_line(profile, keys, match):
    with pytest.raises(ConfigError, match=re.escape(match)) as err:
        sensor_settings(profile, keys).check(3, H)
    assert "\n" not in str(err.value)


def test_a_bad_sensor_in_a_sweep_names_its_key(tmp_path):
    spec = tmp_path / "sweep.yaml"
    spec.write_text("controller: fotsmc_pid\nduration: 0.1\nset:\n  velocity_source: diff\n")
    with pytest.raises(ConfigError, match=r"sweep spec: set\.velocity_source: velocity_source"):
        load_sweep_spec(spec)
