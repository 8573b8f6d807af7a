"""Physics properties of the AKB PUMA 560 model (sim_plant.puma560).

Oracles: the reference table of DESIGN.md section 2 (values computed independently from the AKB
tables), numerical differentiation of M (Christoffel symbols, dM/dt), and the energy balance.
"""

import itertools

import numpy as np
import pytest

from sim_plant.puma560 import (
    GRAVITY,
    MASS_MATRIX_EIGENVALUE_BOUNDS,
    RATED_PAYLOAD,
    WRIST_KINEMATICS,
    Puma560,
    wrist_centre,
)
from sim_plant.simulator import Simulator
from tde_control.errors import ConfigError

MODEL = Puma560()
# The physics properties hold with the rated payload at the wrist centre as well.
MODELS = pytest.mark.parametrize(
    "model", [MODEL, Puma560(payload=RATED_PAYLOAD)], ids=["no_payload", "payload_2.5kg"]
)

# DESIGN.md section 2, "Reference values".
REFERENCE = [
    (
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        [[3.928, -0.110631, -0.134431], [-0.110631, 6.7734, 0.3244], [-0.134431, 0.3244, 1.1624]],
        (0.0, 0.0, 0.0),
        (0.0, -36.951, 0.249),
    ),
    (
        (0.1, 0.05, 0.1),
        (0.2, -0.1, 0.3),
        [
            [4.039075, -0.075232, -0.133488],
            [-0.075232, 6.848034, 0.361717],
            [-0.133488, 0.361717, 1.1624],
        ],
        (0.043012, -0.001874, -0.0199),
        (0.0, -38.121799, -1.019268),
    ),
]

RNG = np.random.default_rng(560)
STATES = [(RNG.uniform(-np.pi, np.pi, 3), RNG.uniform(-2.0, 2.0, 3)) for _ in range(20)]


@pytest.mark.parametrize(("q", "qd", "m_ref", "c_ref", "g_ref"), REFERENCE)
def test_reference_values(q, qd, m_ref, c_ref, g_ref):
    np.testing.assert_allclose(MODEL.mass_matrix(q), m_ref, atol=1e-6)
    np.testing.assert_allclose(MODEL.coriolis_torque(q, qd), c_ref, atol=1e-6)
    np.testing.assert_allclose(MODEL.coriolis_matrix(q, qd) @ np.array(qd), c_ref, atol=1e-6)
    np.testing.assert_allclose(MODEL.gravity(q), g_ref, atol=1e-6)


def test_gravity_holds_upper_arm_at_home():
    """DESIGN.md convention: holding the horizontal upper arm needs G2(0) = -36.951 N m."""
    assert MODEL.gravity((0.0, 0.0, 0.0))[1] == pytest.approx(-36.951, abs=1e-9)


def test_mass_matrix_symmetric_positive_definite_within_paper_bounds():
    """Assumption 1 (eq. 12): 1.083 <= eig M <= 7.754 over all q2, q3 (bounds rounded to 1e-3)."""
    lo, hi = MASS_MATRIX_EIGENVALUE_BOUNDS
    grid = np.linspace(-np.pi, np.pi, 73)
    eigs = []
    for q2, q3 in itertools.product(grid, grid):
        m = MODEL.mass_matrix((0.3, q2, q3))
        eigs.append(np.linalg.eigvalsh(m))
    eigs = np.array(eigs)
    assert eigs.min() >= lo - 1e-3
    assert eigs.max() <= hi + 1e-3
    # The bounds are tight: the grid gets within 1e-2 of both.
    assert eigs.min() < lo + 1e-2
    assert eigs.max() > hi - 1e-2


def test_motor_inertia_sets_the_tde_bound():
    """Without rotor inertia lambda_min(M) ~ 0.14 (DESIGN.md section 2), below alpha/2 = 0.385."""
    rigid = Puma560(motor_inertia=False)
    grid = np.linspace(-np.pi, np.pi, 37)
    lam_min = min(
        np.linalg.eigvalsh(rigid.mass_matrix((0.0, a, b))).min()
        for a, b in itertools.product(grid, grid)
    )
    assert 0.1 < lam_min < 0.2
    np.testing.assert_allclose(
        MODEL.mass_matrix((0, 0.3, -0.2)) - rigid.mass_matrix((0, 0.3, -0.2)),
        np.diag([1.14, 4.71, 0.827]),
        atol=1e-12,
    )


def _numeric_partials(q, eps=1e-6, model=MODEL):
    """dM/dq by central differences, shape (3, 3, 3) with [k, i, j] = dM_ij/dq_k."""
    q = np.asarray(q, float)
    out = np.zeros((3, 3, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = eps
        out[k] = (model.mass_matrix(q + dq) - model.mass_matrix(q - dq)) / (2 * eps)
    return out


@pytest.mark.parametrize(("q", "qd"), STATES[:8])
@MODELS
def test_coriolis_matrix_is_christoffel_of_numerical_mass_matrix(q, qd, model):
    d = _numeric_partials(q, model=model)
    c_num = np.zeros((3, 3))
    for i, j, k in itertools.product(range(3), repeat=3):
        c_num[i, j] += 0.5 * (d[k, i, j] + d[j, i, k] - d[i, j, k]) * qd[k]
    np.testing.assert_allclose(model.coriolis_matrix(q, qd), c_num, atol=1e-8)
    np.testing.assert_allclose(model.mass_matrix_partials(q), d, atol=1e-8)


@pytest.mark.parametrize(("q", "qd"), STATES)
@MODELS
def test_coriolis_torque_matches_matrix_and_mdot_minus_2c_is_skew(q, qd, model):
    np.testing.assert_allclose(
        model.coriolis_matrix(q, qd) @ qd, model.coriolis_torque(q, qd), atol=1e-12
    )
    eps = 1e-6  # dM/dt along the motion, numerically
    mdot = (model.mass_matrix(q + eps * qd) - model.mass_matrix(q - eps * qd)) / (2 * eps)
    n = mdot - 2.0 * model.coriolis_matrix(q, qd)
    np.testing.assert_allclose(n, -n.T, atol=1e-8)
    assert np.abs(n).max() > 1e-3  # non-trivial: the check would see a wrong C


@pytest.mark.parametrize(("q", "qd"), STATES[:5])
@MODELS
def test_gravity_is_gradient_of_potential_energy(q, qd, model):
    eps = 1e-6
    grad = [
        (model.potential_energy(q + eps * e) - model.potential_energy(q - eps * e)) / (2 * eps)
        for e in np.eye(3)
    ]
    np.testing.assert_allclose(grad, model.gravity(q), atol=1e-7)


@pytest.mark.parametrize(("q", "qd"), STATES)
@MODELS
def test_inverse_and_forward_dynamics_round_trip(q, qd, model):
    qdd = RNG.uniform(-10, 10, 3)
    ext = RNG.uniform(-5, 5, 3)
    tau = model.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(model.forward_dynamics(q, qd, tau), qdd, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(
        model.forward_dynamics(q, qd, tau + ext, external=ext), qdd, rtol=1e-10, atol=1e-10
    )
    # The Cramer solve agrees with a general solver.
    rhs = tau - model.coriolis_torque(q, qd) - model.gravity(q)
    np.testing.assert_allclose(np.linalg.solve(model.mass_matrix(q), rhs), qdd, atol=1e-10)


def test_model_does_not_depend_on_q1():
    q = np.array([0.0, 0.4, -0.7])
    qd = np.array([0.3, -0.2, 0.5])
    for q1 in (-2.0, 1.0, 3.0):
        q_shift = q + np.array([q1, 0.0, 0.0])
        np.testing.assert_array_equal(MODEL.mass_matrix(q_shift), MODEL.mass_matrix(q))
        tau = np.ones(3)
        np.testing.assert_array_equal(
            MODEL.forward_dynamics(q_shift, qd, tau), MODEL.forward_dynamics(q, qd, tau)
        )


# --- payload: a point mass at the wrist centre (DESIGN.md section 2) ---------------------------


def test_wrist_centre_in_the_models_conventions():
    k = WRIST_KINEMATICS
    # q = 0: upper arm along +x0, forearm up, shoulder offset along +y0.
    np.testing.assert_allclose(wrist_centre((0, 0, 0)), (k["a2"] + k["a3"], k["d_lat"], k["d4"]))
    # q2 > 0 lowers the upper arm (the wrist goes down); q3 = pi/2 stretches the forearm.
    assert wrist_centre((0, 0.3, 0))[2] < k["d4"]
    np.testing.assert_allclose(
        wrist_centre((0, 0, np.pi / 2)), (k["a2"] + k["d4"], k["d_lat"], -k["a3"]), atol=1e-12
    )


def _jacobian(q, eps=1e-6):
    q = np.asarray(q, float)
    return np.column_stack(
        [(wrist_centre(q + eps * e) - wrist_centre(q - eps * e)) / (2 * eps) for e in np.eye(3)]
    )


@pytest.mark.parametrize(("q", "qd"), STATES[:10])
def test_payload_terms_are_m_jt_j_and_m_g_dz_dq_of_the_wrist_centre(q, qd):
    """Independent of the derivation in puma560's docstring: the numerical Jacobian of the
    wrist-centre position gives the payload's mass matrix m J^T J and gravity m g dz/dq."""
    m = 1.7
    loaded = Puma560(payload=m)
    jac = _jacobian(q)
    np.testing.assert_allclose(
        loaded.mass_matrix(q) - MODEL.mass_matrix(q), m * jac.T @ jac, atol=1e-8
    )
    np.testing.assert_allclose(
        loaded.gravity(q) - MODEL.gravity(q), m * GRAVITY * jac[2], atol=1e-7
    )


def test_zero_payload_is_the_model_bit_for_bit():
    zero = Puma560(payload=0.0)
    for q, qd in STATES:
        np.testing.assert_array_equal(zero.mass_matrix(q), MODEL.mass_matrix(q))
        np.testing.assert_array_equal(zero.coriolis_torque(q, qd), MODEL.coriolis_torque(q, qd))
        np.testing.assert_array_equal(zero.gravity(q), MODEL.gravity(q))
        np.testing.assert_array_equal(
            zero.forward_dynamics(q, qd, (1.0, 2.0, 3.0)),
            MODEL.forward_dynamics(q, qd, (1.0, 2.0, 3.0)),
        )


def test_payload_positive_definite_and_heavier():
    loaded = Puma560(payload=RATED_PAYLOAD)
    grid = np.linspace(-np.pi, np.pi, 25)
    for q2, q3 in itertools.product(grid, grid):
        mp = loaded.mass_matrix((0.0, q2, q3))
        np.testing.assert_allclose(mp, mp.T, atol=0)
        extra = np.linalg.eigvalsh(mp - MODEL.mass_matrix((0.0, q2, q3)))
        assert extra.min() >= -1e-12  # m J^T J is positive semi-definite
        assert np.linalg.eigvalsh(mp).min() > 0.0
    # Holding the arm at home costs m g (a2 + a3) more on joint 2 (DESIGN.md: -4.037 m N m).
    k = WRIST_KINEMATICS
    assert loaded.gravity((0, 0, 0))[1] - MODEL.gravity((0, 0, 0))[1] == pytest.approx(
        -RATED_PAYLOAD * GRAVITY * (k["a2"] + k["a3"])
    )


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), True, "2"])
def test_bad_payload_is_refused(bad):
    with pytest.raises(ConfigError, match="payload"):
        Puma560(payload=bad)


def test_forward_dynamics_solves_with_the_mass_matrix():
    """The solver (cofactors of the upper triangle) against the matrix: the responses to unit
    torques at rest are the columns of M^-1, a symmetric matrix whose product with M is I.
    (The symmetry of M itself holds by construction: it is built from its upper triangle.)"""
    rng = np.random.default_rng(7)
    for q in rng.uniform(-np.pi, np.pi, (50, 3)):
        for model in (MODEL, Puma560(payload=2.0)):
            m = model.mass_matrix(q)
            g = model.gravity(q)
            inv = np.column_stack([model.forward_dynamics(q, np.zeros(3), g + e)
                                   for e in np.eye(3)])  # fmt: skip
            np.testing.assert_allclose(inv, inv.T, atol=1e-12)
            np.testing.assert_allclose(inv @ m, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("payload", [0.0, 2.5])
def test_work_done_by_the_torque_is_the_change_of_energy(payload):
    """Work-energy theorem along a simulated motion (the Simulator's RK4, no friction): the
    change of kinetic + potential energy equals the work of the applied torque, integral of
    q'^T tau dt (Simpson on the steps), to 1e-6 of the energy that moved. Independent of how
    ``kinetic_energy`` and ``potential_energy`` are written: a wrong M, G or C breaks it."""
    model = Puma560(payload=payload)
    sim = Simulator(model=model, h=1e-4, q0=(0.2, -0.3, 0.5))
    tau = np.array([5.0, -20.0, 3.0]) + model.gravity((0.2, -0.3, 0.5)) * 0.5
    energy = [model.kinetic_energy(sim.state.q, sim.state.qd) + model.potential_energy(sim.state.q)]
    power = [float(sim.state.qd @ tau)]
    for _ in range(4000):  # 0.4 s
        sim.step(tau)
        s = sim.state
        energy.append(model.kinetic_energy(s.q, s.qd) + model.potential_energy(s.q))
        power.append(float(s.qd @ tau))
    p = np.array(power)
    work = 1e-4 / 3 * (p[0] + p[-1] + 4 * p[1:-1:2].sum() + 2 * p[2:-1:2].sum())
    change = energy[-1] - energy[0]
    assert abs(change) > 0.1  # the motion did real work (J)
    assert change == pytest.approx(work, rel=1e-6)
