"""Control laws (tde_control.control.laws): the shared contract over every entry of LAWS, and the
discrete-time identities of FOTSMC-PID (paper eqs. 26-31, DESIGN.md 3.3)."""

import numpy as np
import pytest

from sim_plant.friction import StribeckFriction
from sim_plant.simulator import Simulator
from tde_control.control.laws import LAWS, make_law
from tde_control.control.trajectory import PaperTrajectory, Reference

TRAJ = PaperTrajectory()


def _closed_loop(law, steps, friction=None, record=None):
    """Run ``law`` on the plant; returns torques (steps, 3) and optionally per-step terms."""
    sim = Simulator(friction=friction) if friction is not None else Simulator()
    taus = np.empty((steps, 3))
    tau_prev = np.zeros(3)
    for k in range(steps):
        st = sim.state
        taus[k] = law.step(st.q, st.qd, TRAJ.evaluate(st.t), tau_prev)
        if record is not None:
            record.append((law.terms, TRAJ.evaluate(st.t)))
        tau_prev = sim.step(taus[k])
    return taus


@pytest.mark.parametrize("name", list(LAWS))
def test_contract_finite_torque_and_deterministic_reset(name):
    law = make_law(name)
    assert law.name == name
    first = _closed_loop(law, 600, StribeckFriction())
    assert first.shape == (600, 3)
    assert np.all(np.isfinite(first))
    law.reset()
    again = _closed_loop(law, 600, StribeckFriction())
    np.testing.assert_array_equal(first, again)  # reset forgets everything: bit-identical
    np.testing.assert_array_equal(first, _closed_loop(make_law(name), 600, StribeckFriction()))


@pytest.mark.parametrize("name", list(LAWS))
def test_contract_zero_error_at_rest_on_hold(name):
    """On a constant reference met exactly, a TDE law's first torque is zero (cold start:
    Mhat(0) = 0); the model-based law commands exactly gravity."""
    law = make_law(name)
    q = np.array([0.1, 0.05, 0.1])
    ref = Reference(q.copy(), np.zeros(3), np.zeros(3))
    tau = law.step(q, np.zeros(3), ref)
    if name == "afontsmc":
        from sim_plant.puma560 import Puma560

        np.testing.assert_allclose(tau, Puma560().gravity(q), atol=1e-12)
    else:
        np.testing.assert_allclose(tau, 0.0, atol=1e-12)


def test_fotsmc_pid_second_tde_is_the_reduced_eq31():
    """zeta_hat(k) = Kd^-1 Spid'(k-1) - alpha^-1 tau_aug(k-1) (eq. 31, with eq. 24 evaluated
    with the acceleration estimate a(k-1)) equals Mlump(k-1) - Mlump(k-2) to rounding."""
    law = make_law("fotsmc_pid")
    p = {k: np.array(v) if isinstance(v, tuple) else v for k, v in law.params.items()}
    record = []
    _closed_loop(law, 400, StribeckFriction(), record)
    checked = 0
    for k in range(3, 400):
        prev, ref_prev = record[k - 1]
        cur, _ = record[k]
        a_prev = cur.accel_prev  # a(k-1), estimated at step k
        abs_e = np.abs(prev.e)
        e_acc = a_prev - ref_prev.qdd  # error acceleration (eq. 24's "q''")
        spid_dot = (
            p["Kp"] * prev.sd
            + p["Ki"] * prev.dgs
            + p["Kd"] * (e_acc + p["lam"] * p["K"] * abs_e ** (p["lam"] - 1) * prev.ed)
        )
        zeta_eq31 = spid_dot / p["Kd"] - prev.tau_aug / p["alpha"]
        np.testing.assert_allclose(cur.zeta_hat, zeta_eq31, rtol=1e-9, atol=1e-9)
        checked += 1
    assert checked == 397
    assert np.abs(record[200][0].zeta_hat).max() > 1e-6  # non-trivial


def test_fotsmc_pid_eq30_holds_in_discrete_time():
    """Spid'(k) = Kd (alpha^-1 tau_aug(k) + zeta~(k)) with zeta~ = Mlump(k) - Mhat(k) (eq. 30)."""
    law = make_law("fotsmc_pid")
    p = {k: np.array(v) if isinstance(v, tuple) else v for k, v in law.params.items()}
    record = []
    _closed_loop(law, 300, None, record)
    for k in range(1, 299):
        cur, ref = record[k]
        nxt, _ = record[k + 1]
        mlump_k = nxt.mhat  # Mlump(k), formed at step k+1
        e_acc = nxt.accel_prev - ref.qdd  # a(k), estimated at step k+1
        lhs = (
            p["Kp"] * cur.sd
            + p["Ki"] * cur.dgs
            + p["Kd"] * (e_acc + p["lam"] * p["K"] * np.abs(cur.e) ** (p["lam"] - 1) * cur.ed)
        )
        rhs = p["Kd"] * (cur.tau_aug / p["alpha"] + mlump_k - cur.mhat)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


def test_fotsmc_pid_cold_start_sequence():
    """DESIGN.md 3.3: Mhat(0) = 0; zeta_hat(0) = zeta_hat(1) = 0; I_int(0) = 0 so S(0) = e(0)."""
    law = make_law("fotsmc_pid")
    record = []
    _closed_loop(law, 3, None, record)
    t0, _ = record[0]
    np.testing.assert_array_equal(t0.mhat, 0.0)
    np.testing.assert_array_equal(t0.zeta_hat, 0.0)
    np.testing.assert_array_equal(record[1][0].zeta_hat, 0.0)
    assert np.abs(record[2][0].zeta_hat).max() > 0.0
    np.testing.assert_array_equal(t0.s, t0.e)
    surface = make_law("fotsmc_pid", overrides={"integral_init": "surface"})
    rec2 = []
    _closed_loop(surface, 1, None, rec2)
    np.testing.assert_allclose(rec2[0][0].s, 0.0, atol=1e-15)


def test_fotsmc_pid_uses_applied_torque_when_given():
    """The TDE pairs a(k-1) with the torque actually applied (saturation-aware)."""
    law = make_law("fotsmc_pid")
    q = np.array([0.1, 0.05, 0.1])
    ref = TRAJ.evaluate(0.0)
    law.step(q, np.zeros(3), ref)
    applied = np.array([5.0, -7.0, 2.0])
    law.step(q, np.zeros(3), TRAJ.evaluate(0.001), tau_prev=applied)
    np.testing.assert_allclose(law.terms.mhat, -applied / 0.77, rtol=1e-12)


@pytest.mark.parametrize("name", ["fotsmc_pid", "fotsmc"])
def test_seeded_law_continues_as_if_it_had_run_from_the_start(name):
    """reset(previous) + seed(error history) at sample 600: from sample 602 on (once the second
    TDE has two real past samples) the torque is bit-identical to an uninterrupted run."""
    from tde_control.control.laws.base import PreviousSample

    steps, k0 = 900, 600
    sim = Simulator(friction=StribeckFriction())
    law = make_law(name)
    states, taus, errors, applied = [], [], [], [np.zeros(3)]
    for _ in range(steps):
        st = sim.state
        ref = TRAJ.evaluate(st.t)
        states.append((st.q, st.qd, ref))
        errors.append(st.q - ref.q)
        taus.append(law.step(st.q, st.qd, ref, applied[-1]))
        applied.append(sim.step(taus[-1]))
    seeded = make_law(name)
    seeded.reset(PreviousSample(states[k0 - 1][1], applied[k0]))
    seeded.seed(np.array(errors[:k0]))
    for k in range(k0, steps):
        q, qd, ref = states[k]
        tau = seeded.step(q, qd, ref, applied[k])
        if k >= k0 + 2:  # before, zeta_hat is still zero (it needs two real past samples)
            np.testing.assert_array_equal(tau, taus[k])
