"""AFONTSMC, the reconstructed comparison law (tde_control.control.laws.afontsmc; docs/afontsmc.md).

Where the numbers come from: the torque bound is the PUMA 560's joint torque limits (the
``effort_limits`` of ``tde_control.experiments.paper.RECOMMENDED``); the chattering bound and the
error bounds are set against the measurements of docs/afontsmc.md (20 s table, reproduced there by a
script); the operator identities are checked against independent ``GrunwaldLetnikov`` sums.
"""

import itertools

import numpy as np
import pytest

import tde_control.control.laws.afontsmc as afontsmc_module
from sim_plant.friction import StribeckFriction
from sim_plant.puma560 import Puma560
from sim_plant.simulator import Simulator
from tde_control.control.fractional import GrunwaldLetnikov
from tde_control.control.laws import make_law
from tde_control.control.laws.afontsmc import Afontsmc
from tde_control.control.parameters import load_law_params
from tde_control.control.trajectory import PaperTrajectory, Reference
from tde_control.errors import ConfigError
from tde_control.experiments.sim import simulate

# PUMA 560 joint torque limits (N m), joints 1-3: what its drives can deliver.
DRIVE_LIMITS = np.array([97.6, 186.4, 89.4])
# Chattering index bound (N m per sample, i.e. kN m/s at 1 kHz). A torque that followed the
# reference smoothly moves by ~0.001-0.08 N m per sample here (docs/afontsmc.md); 1 N m per
# sample on average is a 1000 N m/s slew, sweeping the drive range several times a second.
CHATTER_BOUND = 1.0
LITERAL_3_5 = {"gm": 0.5, "fractional": "rl", "fractional_torque": "rl"}  # DESIGN.md 3.5


def chattering_index(tau, t, t0=1.0):
    """Mean |tau_k - tau_(k-1)| per joint (N m per sample) over ``t_k >= t0``.

    ``t0 = 1 s`` leaves the start-up out, so the index measures chattering, not the start-up
    torque (which the peak-torque test covers).
    """
    return np.abs(np.diff(tau, axis=0)[t[1:] >= t0]).mean(axis=0)


def _window_rms(result, lo, hi):
    m = (result.t >= lo) & (result.t < hi)
    return np.sqrt(np.mean(result.error[m] ** 2, axis=0))


def _closed_loop(law, steps, friction=None):
    """Run ``law`` on the plant; returns torques (steps, 3) and khat (steps, 3)."""
    sim = Simulator(friction=friction) if friction is not None else Simulator()
    traj = PaperTrajectory()
    taus, khat = np.empty((steps, 3)), np.empty((steps, 3))
    tau_prev = np.zeros(3)
    for k in range(steps):
        st = sim.state
        taus[k] = law.step(st.q, st.qd, traj.evaluate(st.t), tau_prev)
        khat[k] = law.terms.khat
        tau_prev = sim.step(taus[k])
    return taus, khat


@pytest.fixture(scope="module")
def runs():
    """3 s closed-loop runs of the default law, without and with Stribeck friction."""
    return {fr: simulate("afontsmc", friction=fr, duration=3.0) for fr in ("none", "stribeck")}


def test_defaults_are_table1_and_the_adopted_reconstruction():
    p = load_law_params("afontsmc", Afontsmc.SPECS)
    assert p["k1"] == (50.0,) * 3 and p["k2"] == (10.0,) * 3 and p["K"] == (10.0,) * 3
    assert p["order"] == 0.1
    assert (p["gm"], p["phi"], p["fractional"], p["fractional_torque"]) == (
        1.5, 1.0, "rl", "caputo",
    )  # fmt: skip
    assert "RECONSTRUCTION" in afontsmc_module.__doc__
    assert "RECONSTRUCTION" in Afontsmc.__doc__


@pytest.mark.parametrize("friction", ["none", "stribeck"])
def test_torque_is_finite_and_within_the_drive_limits(runs, friction):
    result = runs[friction]
    assert result.success, result.message
    assert np.all(np.isfinite(result.tau_cmd))
    peak = np.abs(result.tau_cmd).max(axis=0)
    assert np.all(peak < DRIVE_LIMITS), peak  # measured ~(54, 41, 16) / (33, 65, 27) N m


@pytest.mark.parametrize("friction", ["none", "stribeck"])
def test_default_does_not_chatter(runs, friction):
    result = runs[friction]
    assert np.all(chattering_index(result.tau_cmd, result.t) < CHATTER_BOUND)


def test_literal_design_3_5_fails_both_bounds():
    """The literal law (gm = 0.5, RL everywhere) chatters and spikes: the bounds can fail."""
    result = simulate("afontsmc", friction="none", duration=3.0, overrides=LITERAL_3_5)
    assert np.all(chattering_index(result.tau_cmd, result.t) > 100.0 * CHATTER_BOUND)
    assert np.all(np.abs(result.tau_cmd[0]) > 100.0 * DRIVE_LIMITS)  # t^(-1-a) at k = 0


def test_rl_torque_terms_alone_give_the_start_up_spike():
    """gm = 1.5 cures the chattering, not the spike: that is the RL D^(1+a) of e(0)."""
    result = simulate("afontsmc", friction="none", duration=0.01,
                      overrides={"fractional_torque": "rl"})  # fmt: skip
    assert np.abs(result.tau_cmd[0]).max() > 1e4


def test_tracking_error_decreases(runs):
    free = runs["none"]
    windows = [_window_rms(free, lo, hi) for lo, hi in ((0, 0.5), (0.5, 1), (1, 2), (2, 3))]
    for before, after in itertools.pairwise(windows):
        assert np.all(after < before)
    assert np.all(np.abs(free.error[free.t >= 2.5]) < 0.01)
    stribeck = runs["stribeck"]
    assert np.all(_window_rms(stribeck, 2, 3) < 0.2 * _window_rms(stribeck, 0, 0.5))
    assert np.all(np.abs(stribeck.error[stribeck.t >= 2.5]) < 0.01)


def test_caputo_surface_leaves_the_initial_error():
    """DESIGN.md 3.7 holds here: e = e(0), e' = 0 satisfies the Caputo surface."""
    result = simulate("afontsmc", friction="none", duration=2.0,
                      overrides={"fractional": "caputo"})  # fmt: skip
    e0 = result.error[0]
    np.testing.assert_allclose(result.error[-1], e0, rtol=0.02)


def test_khat_is_non_negative_and_non_decreasing():
    law = make_law("afontsmc")
    _, khat = _closed_loop(law, 1500, StribeckFriction())
    np.testing.assert_array_equal(khat[0], 0.0)  # khat(0) = 0
    assert np.all(khat >= 0.0)
    assert np.all(np.diff(khat, axis=0) >= 0.0)
    assert np.all(khat[-1] > 0.0)


def test_reset_gives_bit_identical_reruns():
    law = make_law("afontsmc")
    first, k1 = _closed_loop(law, 800, StribeckFriction())
    law.reset()
    assert law.terms is None
    again, k2 = _closed_loop(law, 800, StribeckFriction())
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(k1, k2)


@pytest.mark.parametrize("torque", ["caputo", "rl"])
def test_operators_match_independent_grunwald_letnikov_sums(torque):
    """s uses RL D^a; tau uses the chosen D^(1+a) (caputo: memory of x - x(0)) exactly."""
    h = 1e-3
    law = make_law("afontsmc", h, overrides={"fractional_torque": torque})
    p = law.params
    k1, k2, rate = (np.array(p[n]) for n in ("k1", "k2", "K"))
    rl = GrunwaldLetnikov(p["order"], h, 6)
    torque_op = GrunwaldLetnikov(p["order"], h, 6, caputo=torque == "caputo")
    model = Puma560()
    khat = np.zeros(3)
    ref = Reference(np.zeros(3), np.zeros(3), np.zeros(3))
    for k in range(300):
        t = k * h
        q = np.array([0.2 + np.sin(3 * t), -0.1 + 0.5 * t, 0.3 * np.cos(2 * t)])
        qd = np.array([3 * np.cos(3 * t), 0.5, -0.6 * np.sin(2 * t)])
        x = np.concatenate((q, np.sign(q) * np.abs(q) ** p["gm"]))
        d_a = rl.step(x)
        torque_op.step(x)
        d_1a = torque_op.backward_difference()
        tau = law.step(q, qd, ref)
        s = qd + k1 * d_a[:3] + k2 * d_a[3:]
        np.testing.assert_allclose(law.terms.s, s, rtol=1e-10, atol=1e-10)
        v = -k1 * d_1a[:3] - k2 * d_1a[3:] - khat * np.tanh(s / p["phi"])
        np.testing.assert_allclose(tau, model.inverse_dynamics(q, qd, v), rtol=1e-9, atol=1e-8)
        khat = khat + h * rate * np.abs(s)


def test_hold_at_zero_error_commands_gravity():
    q = np.array([0.1, 0.05, 0.1])
    tau = make_law("afontsmc").step(q, np.zeros(3), Reference(q.copy(), np.zeros(3), np.zeros(3)))
    np.testing.assert_allclose(tau, Puma560().gravity(q), atol=1e-12)


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("gm", 2.0, r"afontsmc\.gm = 2\.0: allowed range is \(0, 2\)"),
        ("gm", 0.0, r"afontsmc\.gm"),
        ("phi", 0.0, r"afontsmc\.phi"),
        ("K", -10.0, r"afontsmc\.K = -10\.0"),
        ("k2", [10.0, 10.0], r"afontsmc\.k2"),
        ("order", 1.0, r"afontsmc\.order"),
        ("fractional", "grunwald", r"afontsmc\.fractional = 'grunwald'.*one of rl, caputo"),
        ("fractional_torque", "gl", r"afontsmc\.fractional_torque = 'gl'.*one of rl, caputo"),
        ("khat_max", 50.0, r"afontsmc: unknown parameter\(s\) khat_max"),
    ],
)
def test_invalid_parameters_raise_config_error_naming_them(name, value, match):
    with pytest.raises(ConfigError, match=match):
        make_law("afontsmc", overrides={name: value})
