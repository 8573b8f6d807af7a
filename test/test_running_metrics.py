"""Metrics on the fly (RunningMetrics) equal the metrics of the full traces.

Four in-process runs of different laws, one with drive limits and one that diverges (and is
frozen while the others go on), are fed sample by sample as one batch; every metric must equal
``tracking_metrics`` (RMS windows, peaks, divergence) and ``compute_metrics`` (chattering,
settling) of each run's full traces, or a direct numpy count (saturated fraction), to rounding:
the running sums add in time order where numpy's mean sums pairwise.
"""

from __future__ import annotations

import numpy as np
import pytest

from tde_control.analysis.metrics import compute_metrics
from tde_control.errors import ConfigError
from tde_control.experiments.running_metrics import RunningMetrics
from tde_control.experiments.sim import simulate, tracking_metrics

LIMITS = np.array([97.6, 186.4, 89.4])
DURATION = 3.0


@pytest.fixture(scope="module")
def runs():
    return [
        simulate("fotsmc_pid", "stribeck", DURATION, effort_limits=LIMITS),
        simulate("fotsmc", "none", DURATION),
        simulate("fotsmc_pid", "none", DURATION, overrides={"alpha": [3.0] * 3}),  # diverges
        simulate("pd", "stribeck", DURATION),
    ]


@pytest.fixture(scope="module")
def online(runs):
    rm = RunningMetrics(len(runs), DURATION, effort_limits=LIMITS)
    n = max(len(r.t) for r in runs)
    t = runs[0].t  # the longest: every run samples at the same times
    for k in range(n):
        active = np.array([k < len(r.t) for r in runs])
        pick = [min(k, len(r.t) - 1) for r in runs]

        def stack(field, pick=pick):
            return np.stack([getattr(r, field)[i] for r, i in zip(runs, pick, strict=True)])

        e = stack("q") - stack("ref_q")
        rm.update(float(t[k]), e, stack("tau_cmd"), stack("tau_applied"), active)
    at = [np.nan if r.diverged_at is None else r.diverged_at for r in runs]
    return rm.result(at)


def test_the_batch_has_a_diverged_run(runs, online):
    assert [r.success for r in runs] == [True, True, False, True]
    np.testing.assert_array_equal(online["diverged"], [False, False, True, False])
    assert online["diverged_at"][2] == runs[2].diverged_at


def test_rms_windows_and_peaks_equal_tracking_metrics(runs, online):
    for i, r in enumerate(runs):
        m = tracking_metrics(r)
        for key in ("rms", "rms_second_half", "rms_after_1s", "rms_after_2s"):
            np.testing.assert_allclose(online[key][i], m[key], rtol=1e-12, err_msg=f"{key} {i}")
        assert online["rms_sum"][i] == pytest.approx(m["rms_sum"], rel=1e-12)
        np.testing.assert_allclose(online["peak_torque"][i], m["peak_torque"], rtol=0)
        np.testing.assert_allclose(online["peak_applied"][i], m["peak_applied"], rtol=0)


def test_chattering_and_settling_equal_compute_metrics(runs, online):
    for i, r in enumerate(runs):
        full = compute_metrics(r.t, r.error, r.tau_cmd, DURATION)
        np.testing.assert_allclose(
            online["chattering_index"][i], full["chattering_index"], rtol=1e-12
        )
        np.testing.assert_array_equal(online["settling_time"][i], full["settling_time"])
    settle = online["settling_time"]
    assert np.isfinite(settle).any() and np.isnan(settle).any()  # both cases are checked


def test_saturated_fraction_counts_commands_beyond_the_limits(runs, online):
    for i, r in enumerate(runs):
        beyond = np.any(np.abs(r.tau_cmd) > LIMITS, axis=1)
        assert online["saturated_fraction"][i] == pytest.approx(beyond.mean(), rel=1e-15)
    assert 0 < online["saturated_fraction"][0] < 0.5  # the limited run saturates at start-up


def test_late_peak_and_limit_ratio_count_only_t_after_late_from(runs, online):
    """peak_torque_late is the max |command| over t >= 0.5 s (a direct numpy max of the
    traces), and late_limit_ratio its largest ratio to the limits over the joints."""
    for i, r in enumerate(runs):
        late = r.t >= 0.5
        if not late.any():  # the diverged run stops before 0.5 s
            assert np.isnan(online["peak_torque_late"][i]).all()
            assert np.isnan(online["late_limit_ratio"][i])
            continue
        peak = np.nanmax(np.where(np.isfinite(r.tau_cmd[late]), np.abs(r.tau_cmd[late]), np.nan), 0)
        np.testing.assert_array_equal(online["peak_torque_late"][i], peak)
        assert online["late_limit_ratio"][i] == np.max(peak / LIMITS)
    whole = online["peak_torque"][0] / LIMITS
    assert np.max(whole) > 1.0 > online["late_limit_ratio"][0]  # saturates at start-up only
    assert np.isnan(RunningMetrics(1, 1.0).result()["late_limit_ratio"]).all()  # no limits


def test_memory_does_not_grow_with_the_steps():
    rm = RunningMetrics(1000, 20.0)
    before = sum(a.nbytes for a in vars(rm).values() if isinstance(a, np.ndarray))
    z = np.zeros((1000, 3))
    for k in range(200):
        rm.update(k * 1e-3, z, z, z)
    after = sum(a.nbytes for a in vars(rm).values() if isinstance(a, np.ndarray))
    assert before == after < 2_000_000  # ~0.5 MB for 1,000 runs, whatever the duration


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"runs": 0}, "runs"), ({"duration": 0.0}, "duration"), ({"band": -1.0}, "band")],
)
def test_bad_arguments(kwargs, match):
    args = {"runs": 2, "duration": 1.0, **kwargs}
    with pytest.raises(ConfigError, match=match):
        RunningMetrics(args.pop("runs"), args.pop("duration"), **args)
