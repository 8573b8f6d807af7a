"""The MJCF PUMA (models/puma560_3dof.xml, AKB's link table) against AKB's explicit model.

MuJoCo computes the exact rigid-body dynamics of the arm; ``sim_plant/puma560.py`` is AKB's
abbreviated closed form, which the paper simulates. The analysis is
``benchmarks/puma560_mjcf.py`` (it writes docs/puma560_mjcf.md); these tests hold its claims.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sim_plant.mujoco_plant import MujocoModel
from sim_plant.puma560 import Puma560, wrist_centre
from tde_control.experiments.sim import simulate, tracking_metrics

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
try:
    import puma560_mjcf as analysis
finally:
    sys.path.pop(0)


@pytest.fixture(scope="module")
def model():
    return MujocoModel(analysis.MODEL)


@pytest.fixture(scope="module")
def states():
    return analysis.random_states()  # 500 states, fixed seed


@pytest.fixture(scope="module")
def fits(model, states):
    return analysis.fit_terms(model, states[0])


def test_the_mjcf_has_the_built_in_models_kinematics_and_motor_inertia(model):
    """Conventions first: MuJoCo's wrist centre (the origin of link 4) is the built-in model's
    (q = 0 upper arm along +x, forearm up, q2 > 0 lowers, 0.1501 m offset to +y)."""
    m = mujoco.MjModel.from_xml_path(str(analysis.MODEL))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (50, 3)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.body("link4").xpos, wrist_centre(q), atol=1e-12)
    np.testing.assert_array_equal(model.armature(), (1.14, 4.71, 0.827))  # AKB table 5
    assert model.joint_names == ("joint1", "joint2", "joint3")


def test_the_exact_model_has_exactly_the_products_of_akbs_form(fits):
    """Each entry of MuJoCo's M and G is a combination of AKB's trigonometric products for that
    entry (and AKB's ties between entries hold): the 1 % abbreviation drops no product here."""
    fit, residuals = fits
    assert max(residuals.values()) < 1e-9, residuals
    by_term = {(f.term.entry, f.term.product): f.mjcf for f in fit}
    for tied in (("M12", "M13", "C23"), ("M12", "M13", "S23"), ("G2", "G3", "S23")):
        assert by_term[tied[0], tied[2]] == pytest.approx(by_term[tied[1], tied[2]], abs=1e-12)
    assert by_term["M22", "S3"] == pytest.approx(2 * by_term["M23", "S3"], abs=1e-12)
    assert by_term["M11", "C2 S23"] == pytest.approx(by_term["M22", "S3"], abs=1e-12)
    assert by_term["M11", "C2 C23"] == pytest.approx(by_term["M22", "C3"], abs=1e-12)
    assert by_term["M23", "1"] == pytest.approx(by_term["M33", "1"], abs=1e-12)


def test_the_terms_outside_rounding_are_the_documented_ones(fits):
    """The AKB constants that AKB's link table does not give to their published digits; the
    doc names these (I1, I3, I6 + I21 + 2 I15, g2 + g5, and just outside I7 group and I13)."""
    outside = {(f.term.entry, f.term.product) for f in fits[0] if f.outside}
    assert outside == {
        ("M11", "1"), ("M11", "C2^2"), ("M11", "S23^2"), ("M12", "S23"), ("M13", "S23"),
        ("M22", "1"), ("M23", "1"), ("M33", "1"), ("G2", "S23"), ("G3", "S23"),
    }  # fmt: skip
    assert analysis.half_unit(1.43) == 0.005 and analysis.half_unit(-0.000058) == 5e-7


def test_the_outside_terms_explain_the_whole_difference(model, states, fits):
    """With the outside terms taken from the MJCF, AKB's M differs from MuJoCo's, entry by
    entry at every state, by no more than rounding AKB's other constants allows; as published
    it differs by several per cent."""
    q, qd = states
    fit = fits[0]
    d_mass, _ = analysis.correction(fit, q)
    basis = analysis.trig(q)
    akb = Puma560()
    for n, x in enumerate(q):
        diff = model.mass_matrix(x) - akb.mass_matrix(x) - d_mass[n]
        for entry, (i, j) in ((e, analysis.INDEX[e]) for e in analysis.ENTRIES[:6]):
            allowed = sum(
                f.bound * abs(f.term.basis(tuple(b[n : n + 1] for b in basis))[0])
                for f in fit
                if f.term.entry == entry and not f.outside
            )
            assert abs(diff[i, j]) <= allowed + 1e-12, (entry, x)
    worst = analysis.relative_differences(fit, model, q, qd)
    assert worst["mass"] > 0.05 and worst["bias"] > 0.05  # as published: several per cent
    assert worst["mass_corrected"] < 1e-3 and worst["bias_corrected"] < 5e-3


def test_the_paper_run_tracks_alike_on_both_plants():
    """FOTSMC-PID with the paper's gains, friction and start on the MJCF: RMS per joint within
    1 % of the built-in plant's over a short run (docs/puma560_mjcf.md has the 20 s runs)."""
    runs = [
        tracking_metrics(simulate("fotsmc_pid", "stribeck", 3.0, model=m, q0=analysis.PAPER_Q0))
        for m in ("puma560", str(analysis.MODEL))
    ]
    np.testing.assert_allclose(runs[1]["rms"], runs[0]["rms"], rtol=0.01)
    assert not runs[1]["diverged"]
