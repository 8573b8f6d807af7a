"""RK4 plant simulator (sim_plant.simulator): energy, saturation, divergence, tracking."""

import numpy as np
import pytest

from sim_plant.disturbance import make_disturbance
from sim_plant.friction import StribeckFriction
from sim_plant.puma560 import Puma560
from sim_plant.simulator import PAPER_INITIAL_POSITION, Simulator
from tde_control.control.trajectory import PaperTrajectory
from tde_control.errors import ConfigError, PlantDivergedError

MODEL = Puma560()


def _energy(sim, model=MODEL):
    st = sim.state
    return model.kinetic_energy(st.q, st.qd) + model.potential_energy(st.q)


def test_defaults_are_the_papers_initial_state():
    sim = Simulator()
    np.testing.assert_array_equal(sim.state.q, PAPER_INITIAL_POSITION)
    np.testing.assert_array_equal(sim.state.qd, np.zeros(3))
    assert sim.t == 0.0


@pytest.mark.parametrize("payload", [0.0, 2.5])
def test_energy_conserved_without_friction_and_torque(payload):
    """Free swing for 10 s: RK4 at 1 ms keeps the total energy to ~1e-11 of its swing, with the
    rated payload at the wrist centre too."""
    model = Puma560(payload=payload)
    sim = Simulator(model=model, q0=(0.1, 0.5, 0.3))
    e0 = _energy(sim, model)
    energies = []
    kinetic = []
    for _ in range(10_000):
        sim.step(np.zeros(3))
        energies.append(_energy(sim, model))
        kinetic.append(model.kinetic_energy(sim.state.q, sim.state.qd))
    scale = max(kinetic)  # energy exchanged between kinetic and potential
    assert scale > 1.0  # the arm really swings
    assert np.max(np.abs(np.array(energies) - e0)) < 1e-8 * scale
    assert sim.t == pytest.approx(10.0, abs=1e-12)


def test_energy_dissipated_with_stribeck_friction():
    """Energy never rises above its running minimum beyond the RK4/sgn chatter at stiction.

    With the literal discontinuous sgn of eq. 11, a step in which a velocity crosses zero can gain
    at most ~1e-5 J numerically (measured: 2.6e-5 J in 10 s); without that, E is non-increasing.
    """
    sim = Simulator(q0=(0.1, 0.5, 0.3), friction=StribeckFriction())
    energies = [_energy(sim)]
    for _ in range(10_000):
        sim.step(np.zeros(3))
        energies.append(_energy(sim))
    e = np.array(energies)
    running_min = np.minimum.accumulate(e)
    assert np.max(e - running_min) < 1e-4
    assert e[-1] < e[0] - 10.0  # a real loss: the arm falls and friction takes the energy
    assert np.all(np.diff(e[:200]) <= 1e-12)  # strictly dissipative while sliding


def test_power_balance_with_torque():
    """dE/dt = q'^T (tau - F): the work of a constant torque appears as energy."""
    sim = Simulator(q0=(0.0, 0.2, -0.1))
    tau = np.array([3.0, -30.0, 2.0])
    e0 = _energy(sim)
    q0 = sim.state.q
    for _ in range(500):
        sim.step(tau)
    work = tau @ (sim.state.q - q0)  # constant torque: work = tau . dq
    assert _energy(sim) - e0 == pytest.approx(work, rel=1e-8, abs=1e-10)


def test_follows_paper_trajectory_under_inverse_dynamics_feedforward():
    """Exact M q'' + C q' + G of the reference, held over each step (sampled at mid-step)."""
    traj = PaperTrajectory()
    r0 = traj.evaluate(0.0)
    sim = Simulator(q0=r0.q, qd0=r0.qd)
    errors = []
    for k in range(1000):
        r = traj.evaluate((k + 0.5) * sim.h)
        sim.step(MODEL.inverse_dynamics(r.q, r.qd, r.qdd))
        errors.append(np.abs(sim.state.q - traj.evaluate(sim.t).q).max())
    assert max(errors) < 1e-6  # open loop (unstable arm): only a short horizon is meaningful


def test_effort_limits_saturate_and_report_applied_torque():
    sim = Simulator(effort_limits=(50.0, 100.0, 20.0))
    applied = sim.step(np.array([80.0, -30.0, -500.0]))
    np.testing.assert_array_equal(applied, [50.0, -30.0, -20.0])
    np.testing.assert_array_equal(sim.applied_torque, [50.0, -30.0, -20.0])
    assert sim.saturated_steps == 1
    sim.step(np.array([1.0, 1.0, 1.0]))
    assert sim.saturated_steps == 1
    # Same motion as a plant given the clipped torque directly.
    a = Simulator(effort_limits=10.0)
    b = Simulator()
    for _ in range(50):
        a.step(np.array([100.0, -100.0, 5.0]))
        b.step(np.array([10.0, -10.0, 5.0]))
    np.testing.assert_array_equal(a.state.q, b.state.q)


def test_bad_commands_are_rejected_and_nothing_applied():
    sim = Simulator()
    before = sim.state
    for bad in ([1.0, 2.0], [np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0]):
        with pytest.raises(ValueError, match="3 finite numbers"):
            sim.step(np.array(bad))
    assert sim.t == 0.0
    np.testing.assert_array_equal(sim.state.q, before.q)


def test_non_finite_state_raises_not_propagates():
    sim = Simulator()
    with pytest.raises(PlantDivergedError, match="non-finite") as info:
        for _ in range(100):
            sim.step(np.full(3, 1e300))
    assert info.value.t > 0.0
    assert np.all(np.isfinite(sim.state.q))


def test_deterministic_and_reset():
    def run(sim):
        out = []
        for k in range(300):
            out.append(sim.step(np.array([np.sin(k * 0.01), -37.0, 0.3])))
        return sim.state.q, np.array(out)

    kwargs = {"friction": StribeckFriction(), "disturbance": make_disturbance("sinusoid")}
    sim = Simulator(**kwargs)
    q1, tau1 = run(sim)
    q2, tau2 = run(Simulator(**kwargs))
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(tau1, tau2)
    sim.reset(PAPER_INITIAL_POSITION, (0, 0, 0))
    q3, _ = run(sim)
    np.testing.assert_array_equal(q1, q3)


def test_acceleration_oracle_is_forward_dynamics_at_step_start():
    sim = Simulator(friction=StribeckFriction())
    st = sim.state
    tau = np.array([2.0, -35.0, 1.0])
    sim.step(tau)
    expected = MODEL.forward_dynamics(st.q, st.qd, tau, StribeckFriction().torque(st.qd))
    np.testing.assert_allclose(sim.acceleration, expected, rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"h": 0.0}, "h = 0.0"),
        ({"effort_limits": (1.0, -1.0, 1.0)}, "effort_limits"),
        ({"effort_limits": (1.0, 2.0)}, "effort_limits"),
        ({"q0": (0.0, np.nan, 0.0)}, "q0"),
    ],
)
def test_invalid_configuration(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Simulator(**kwargs)
