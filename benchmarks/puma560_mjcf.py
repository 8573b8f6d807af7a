"""The MJCF PUMA against AKB's explicit model (issue 20, item 5); writes ``docs/puma560_mjcf.md``.

``python benchmarks/puma560_mjcf.py [--out docs]`` (about 30 s).

``models/puma560_3dof.xml`` is the rigid-body arm of AKB's own link table (modified DH, masses,
centres of mass, principal inertias; links 4-6 welded to link 3), in the built-in model's
conventions. MuJoCo computes its exact M(q) and bias (``mj_fullM``, ``mj_rne``); AKB's explicit
model (``sim_plant/puma560.py``) is a sum of constants times trigonometric products. Three
measurements:

1. **Structure.** Each entry of MuJoCo's M(q) (armature removed) and G(q), fitted by least squares
   over the trigonometric products AKB's entry has (:data:`TERMS`), leaves a residual at rounding
   level: the exact model of this arm has no term that AKB's form lacks, and the coefficients
   AKB ties together (M12 and M13, M22 and 2 M23 and M11, G2 and G3) are tied in MuJoCo too.
2. **Constants.** Each fitted coefficient beside AKB's value (the sum of AKB constants that
   multiplies that product), with the bound that rounding AKB's constants to their published
   digits allows (half a unit in the last digit of each, summed). The coefficients outside that
   bound are the terms where AKB's table 5 and AKB's link table disagree.
3. **Explained.** The largest relative difference between the two models over 500 random states,
   as published and with only the terms outside rounding replaced by the MJCF's: what is left
   is rounding.

Then the paper's FOTSMC-PID run (both friction cases, 20 s) on both plants, RMS per joint.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim_plant import puma560
from sim_plant.mujoco_plant import MujocoModel
from sim_plant.plants import load_plant_model
from tde_control.experiments.sim import simulate, tracking_metrics

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "puma560_3dof.xml"
PAPER_Q0 = (0.1, 0.05, 0.1)  # paper section 6
STATES = 500
SEED = 5

Trig = tuple[NDArray[np.float64], ...]  # (S2, C2, S3, C3, S23, C23), arrays of the states


@dataclass(frozen=True)
class Term:
    """One trigonometric product of one entry of AKB's M or G and the constants it carries."""

    entry: str  # "M11" .. "M33", "G2", "G3"
    product: str
    basis: Callable[[Trig], NDArray[np.float64]]
    constants: dict[str, float]  # AKB constant name -> multiplier


def _t(entry: str, product: str, basis: Callable, **constants: float) -> Term:
    return Term(entry, product, basis, constants)


def _one(t: Trig) -> NDArray[np.float64]:
    return np.ones_like(t[0])


# AKB eqs. (A1), (A3) as DESIGN.md section 2 writes them, grouped by product (Im* excluded:
# they are MuJoCo's armature, set to the same values).
TERMS: tuple[Term, ...] = (
    _t("M11", "1", _one, I1=1),
    _t("M11", "C2^2", lambda t: t[1] ** 2, I3=1),
    _t("M11", "S23^2", lambda t: t[4] ** 2, I7=1, I21=1, I15=2),
    _t("M11", "S23 C23", lambda t: t[4] * t[5], I10=1, I22=2),
    _t("M11", "S2 C2", lambda t: t[0] * t[1], I11=1),
    _t("M11", "C2 S23", lambda t: t[1] * t[4], I5=2, I16=2),
    _t("M11", "C2 C23", lambda t: t[1] * t[5], I12=2),
    _t("M12", "S2", lambda t: t[0], I4=1),
    _t("M12", "C2", lambda t: t[1], I9=1),
    _t("M12", "C23", lambda t: t[5], I8=1, I18=-1),
    _t("M12", "S23", lambda t: t[4], I13=1),
    _t("M13", "C23", lambda t: t[5], I8=1, I18=-1),
    _t("M13", "S23", lambda t: t[4], I13=1),
    _t("M22", "1", _one, I2=1, I6=1, I21=1, I15=2),
    _t("M22", "S3", lambda t: t[2], I5=2, I16=2),
    _t("M22", "C3", lambda t: t[3], I12=2),
    _t("M23", "1", _one, I6=1, I21=1, I15=2),
    _t("M23", "S3", lambda t: t[2], I5=1, I16=1),
    _t("M23", "C3", lambda t: t[3], I12=1),
    _t("M33", "1", _one, I6=1, I21=1, I15=2),
    _t("G2", "C2", lambda t: t[1], g1=1),
    _t("G2", "S2", lambda t: t[0], g3=1),
    _t("G2", "S23", lambda t: t[4], g2=1, g5=1),
    _t("G2", "C23", lambda t: t[5], g4=1),
    _t("G3", "S23", lambda t: t[4], g2=1, g5=1),
    _t("G3", "C23", lambda t: t[5], g4=1),
)
ENTRIES = ("M11", "M12", "M13", "M22", "M23", "M33", "G2", "G3")
INDEX = {"M11": (0, 0), "M12": (0, 1), "M13": (0, 2), "M22": (1, 1), "M23": (1, 2)}
INDEX |= {"M33": (2, 2), "G2": 1, "G3": 2}

AKB_CONSTANTS = {**puma560.AKB_INERTIA, **puma560.AKB_GRAVITY}


def half_unit(value: float) -> float:
    """Half a unit in the last published digit of ``value`` (its shortest repr): 1.43 -> 0.005."""
    text = repr(abs(value))
    if "e" in text:
        mantissa, exponent = text.split("e")
        decimals = len(mantissa.partition(".")[2]) - int(exponent)
    else:
        decimals = len(text.partition(".")[2])
    return 0.5 * 10.0**-decimals


def term(entry: str, product: str) -> Term:
    """The term of :data:`TERMS` on ``product`` in ``entry``."""
    return next(t for t in TERMS if (t.entry, t.product) == (entry, product))


def akb_value(term: Term) -> float:
    return sum(k * AKB_CONSTANTS[name] for name, k in term.constants.items())


def rounding_bound(term: Term) -> float:
    return sum(abs(k) * half_unit(AKB_CONSTANTS[name]) for name, k in term.constants.items())


def random_states(n: int = STATES, seed: int = SEED) -> tuple[NDArray, NDArray]:
    """``n`` states: q uniform in [-pi, pi]^3, q' uniform in [-2, 2]^3 rad/s."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-math.pi, math.pi, (n, 3)), rng.uniform(-2.0, 2.0, (n, 3))


def trig(q: NDArray[np.float64]) -> Trig:
    q2, q3 = q[:, 1], q[:, 2]
    return np.sin(q2), np.cos(q2), np.sin(q3), np.cos(q3), np.sin(q2 + q3), np.cos(q2 + q3)


def mjcf_samples(model: MujocoModel, q: NDArray) -> dict[str, NDArray[np.float64]]:
    """Each entry of MuJoCo's M (armature removed) and G at the states ``q``."""
    arm = np.diag(model.armature())
    masses = np.array([model.mass_matrix(x) - arm for x in q])
    gravity = np.array([model.gravity(x) for x in q])
    out = {}
    for entry in ENTRIES:
        index = INDEX[entry]
        out[entry] = gravity[:, index] if entry.startswith("G") else masses[:, index[0], index[1]]
    return out


@dataclass(frozen=True)
class Fit:
    term: Term
    mjcf: float  # the fitted coefficient of the exact model
    akb: float
    bound: float  # what rounding AKB's constants allows

    @property
    def outside(self) -> bool:
        return abs(self.mjcf - self.akb) > self.bound


def fit_terms(model: MujocoModel, q: NDArray) -> tuple[list[Fit], dict[str, float]]:
    """The exact model's coefficient of every term of :data:`TERMS` and, per entry, the largest
    residual of the fit (how much of the entry AKB's products cannot represent)."""
    samples, basis = mjcf_samples(model, q), trig(q)
    fits, residuals = [], {}
    for entry in ENTRIES:
        terms = [t for t in TERMS if t.entry == entry]
        a = np.stack([t.basis(basis) for t in terms], axis=1)
        coef, *_ = np.linalg.lstsq(a, samples[entry], rcond=None)
        residuals[entry] = float(np.abs(a @ coef - samples[entry]).max())
        fits += [
            Fit(t, float(c), akb_value(t), rounding_bound(t))
            for t, c in zip(terms, coef, strict=True)
        ]
    return fits, residuals


def correction(fits: list[Fit], q: NDArray) -> tuple[NDArray, NDArray]:
    """dM (n, 3, 3) and dG (n, 3) of the terms outside rounding (MJCF value - AKB value)."""
    basis = trig(q)
    d_mass, d_gravity = np.zeros((len(q), 3, 3)), np.zeros((len(q), 3))
    for fit in (f for f in fits if f.outside):
        value = (fit.mjcf - fit.akb) * fit.term.basis(basis)
        index = INDEX[fit.term.entry]
        if fit.term.entry.startswith("G"):
            d_gravity[:, index] += value
        else:
            i, j = index
            d_mass[:, i, j] += value
            if i != j:
                d_mass[:, j, i] += value
    return d_mass, d_gravity


def _christoffel_torque(fits: list[Fit], q: NDArray, qd: NDArray, h: float = 1e-6) -> NDArray:
    """C(q, q') q' of the correction dM, from its partial derivatives (central differences)."""
    partial = np.zeros((len(q), 3, 3, 3))  # [:, k, i, j] = d dM_ij / d q_k
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        partial[:, k] = (correction(fits, q + step)[0] - correction(fits, q - step)[0]) / (2 * h)
    # c_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) q'_j q'_k
    first = np.einsum("nkij,nj,nk->ni", partial, qd, qd)
    second = np.einsum("nijk,nj,nk->ni", partial, qd, qd)
    return first - 0.5 * second


def relative_differences(fits: list[Fit], model: MujocoModel, q: NDArray, qd: NDArray) -> dict:
    """Largest ||dM||_2 / ||M||_2 and ||d bias|| / ||bias|| over the states, AKB as published and
    with the terms outside rounding corrected."""
    akb = puma560.Puma560()
    d_mass, d_gravity = correction(fits, q)
    d_bias = _christoffel_torque(fits, q, qd) + d_gravity
    worst = {"mass": 0.0, "bias": 0.0, "mass_corrected": 0.0, "bias_corrected": 0.0}
    for n, (x, v) in enumerate(zip(q, qd, strict=True)):
        m_mj, b_mj = model.mass_matrix(x), model.bias(x, v)
        m_akb = akb.mass_matrix(x)
        b_akb = akb.coriolis_torque(x, v) + akb.gravity(x)
        norm_m, norm_b = np.linalg.norm(m_mj, 2), np.linalg.norm(b_mj)
        pairs = (
            ("mass", np.linalg.norm(m_mj - m_akb, 2) / norm_m),
            ("bias", np.linalg.norm(b_mj - b_akb) / norm_b),
            ("mass_corrected", np.linalg.norm(m_mj - m_akb - d_mass[n], 2) / norm_m),
            ("bias_corrected", np.linalg.norm(b_mj - b_akb - d_bias[n]) / norm_b),
        )
        for key, value in pairs:
            worst[key] = max(worst[key], float(value))
    return worst


def paper_runs(duration: float = 20.0) -> dict:
    """The paper's FOTSMC-PID run (its gains) on the built-in plant and on the MJCF, both cases."""
    mjcf = load_plant_model(str(MODEL))
    q0 = PAPER_Q0  # the model file's default is its zero pose; the paper starts here
    out = {}
    for friction in ("none", "stribeck"):
        for plant, model in (("AKB explicit (built-in)", "puma560"), ("MJCF (MuJoCo)", mjcf)):
            m = tracking_metrics(simulate("fotsmc_pid", friction, duration, model=model, q0=q0))
            out[f"{friction}|{plant}"] = {
                k: m[k] for k in ("rms", "rms_after_2s", "peak_torque", "diverged")
            }
    return out


def _g(value: float) -> str:
    return f"{value:.5g}"


def render(fits: list[Fit], residuals: dict, worst: dict, runs: dict) -> str:
    lines = [
        "# The MJCF PUMA against AKB's explicit model",
        "",
        "Generated by `python benchmarks/puma560_mjcf.py` (issue 20, item 5); checked by",
        "`test/test_puma560_mjcf.py`. `models/puma560_3dof.xml` is the rigid-body arm of AKB's",
        "link table (links 4-6 welded to link 3), in the built-in model's conventions; MuJoCo",
        "computes its exact M(q) and bias. The built-in plant is AKB's explicit model",
        "(`sim_plant/puma560.py`), which the paper simulates. Both carry AKB's motor and",
        "drive-train inertias (1.14, 4.71, 0.827) kg m^2 (the MJCF as armature).",
        "",
        f"## Over {STATES} random states (q in [-pi, pi]^3, q' in [-2, 2]^3 rad/s, seed {SEED})",
        "",
        "| largest relative difference | M(q) (2-norm) | bias C(q, q') q' + G(q) |",
        "|---|---|---|",
        f"| AKB as published vs MJCF | {worst['mass']:.2%} | {worst['bias']:.2%} |",
        f"| AKB with the terms outside rounding (below) taken from the MJCF | "
        f"{worst['mass_corrected']:.3%} | {worst['bias_corrected']:.3%} |",
        "",
        "**Structure.** Every entry of the exact model is a combination of the trigonometric",
        "products AKB's entry has: fitting each entry over them leaves at most "
        f"{max(residuals.values()):.1e} (kg m^2 or N m), with AKB's ties (M12 and M13, M22 =",
        "2 x M23's varying part = M11's C2 S23 / C2 C23 coefficients, G3 = G2's S23 / C23 part)",
        "holding in MuJoCo as well. With the wrist locked at zero, AKB's 1 % abbreviation drops",
        "no product from these entries; it only rounds the constants.",
        "",
        "**Constants.** Each coefficient (kg m^2 for M, N m for G): the exact one (MJCF), AKB's",
        "(the sum of table-5 constants on that product) and what rounding AKB's constants to",
        "their published digits allows (half a unit in the last digit of each, summed).",
        "",
        "| entry | product | AKB constants | AKB | MJCF | difference | rounding allows | |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in fits:
        names = " + ".join(
            (f"{k:g} {n}" if k != 1 else n) for n, k in f.term.constants.items()
        ).replace("+ -1 ", "- ")
        flag = "**outside**" if f.outside else ""
        lines.append(
            f"| {f.term.entry} | {f.term.product} | {names} | {_g(f.akb)} | {_g(f.mjcf)} "
            f"| {f.mjcf - f.akb:+.3g} | {f.bound:.2g} | {flag} |"
        )
    outside = [f for f in fits if f.outside]
    diff = {(f.term.entry, f.term.product): f.mjcf - f.akb for f in fits}
    g_relative = diff["G2", "S23"] / akb_value(term("G2", "S23"))
    lines += [
        "",
        f"{len(outside)} of {len(fits)} coefficients lie outside rounding: "
        + ", ".join(f"{f.term.entry} {f.term.product}" for f in outside)
        + ". Three AKB constants make nearly all of the difference: I1 "
        f"({diff['M11', '1']:+.3f}) and I3 ({diff['M11', 'C2^2']:+.3f}), joint 1's inertia (the",
        "constant and the C2^2 part: link 1's Izz, link 2's inertia about the vertical, the mass",
        "carried at a2), and the rigid constant I6 + I21 + 2 I15 of M22, M23 and M33 "
        f"({diff['M33', '1']:+.4f}: link 3",
        "and the wrist about the elbow axis). Then g2 + g5, the first moment of link 3 and the",
        f"wrist ({diff['G2', 'S23']:+.4f} N m, {g_relative:.2%}, "
        "three times what rounding allows), and, just",
        f"outside, I7 + I21 + 2 I15 ({diff['M11', 'S23^2']:+.2g}) and I13 "
        f"({diff['M12', 'S23']:+.2g}): differences of the size of the",
        "terms AKB's 1 % significance criterion drops. In these, AKB's table 5 is not what AKB's",
        "link table gives; together they are the whole difference (the table's second row:",
        "with only the outside terms taken from the MJCF, rounding is all that is left).",
        "Which table is right for the real arm these numbers cannot say; the paper (and our",
        "built-in plant) use table 5.",
        "",
        "## The paper's FOTSMC-PID run on both plants",
        "",
        "Paper gains, 20 s, the paper's reference and initial state; RMS position error (rad).",
        "",
        "| friction | plant | RMS whole run (joints 1-3) | RMS t >= 2 s | peak torque (N m) |",
        "|---|---|---|---|---|",
    ]
    for key, m in runs.items():
        friction, plant = key.split("|")
        case = "none (Case 1)" if friction == "none" else "Stribeck (Case 2)"
        lines.append(
            f"| {case} | {plant} | {', '.join(f'{v:.4g}' for v in m['rms'])} "
            f"| {', '.join(f'{v:.4g}' for v in m['rms_after_2s'])} "
            f"| {', '.join(f'{v:.0f}' for v in m['peak_torque'])} |"
        )
    lines += [
        "",
        "The law is model-free: the RMS errors agree to three or four significant digits on",
        "the two plants. The peak torque, in the first steps (where the command is about M",
        "times the law's acceleration), grows with M11 (+9 % at q = 0 on the MJCF).",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    args = parser.parse_args()
    model = MujocoModel(MODEL)
    q, qd = random_states()
    fits, residuals = fit_terms(model, q)
    worst = relative_differences(fits, model, q, qd)
    runs = paper_runs()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "puma560_mjcf.md").write_text(render(fits, residuals, worst, runs))
    results = {"worst": worst, "residuals": residuals, "runs": runs}
    (args.out / "puma560_mjcf.json").write_text(json.dumps(results, indent=1) + "\n")
    print((args.out / "puma560_mjcf.md").read_text())


if __name__ == "__main__":
    main()
