"""Explicit dynamic model of the first three joints of the PUMA 560 (wrist locked).

Armstrong, Khatib & Burdick, "The explicit dynamic model and inertial parameters of the PUMA 560
arm", IEEE ICRA 1986 (the model the paper's section 6 cites as [39]), with joints 4-6 held at 0
and, by default, the motor/drive inertias added on the diagonal. The paper's equation of motion
(eq. 10) is ``M(q) q'' + C(q, q') q' + G(q) + F(q') + tau_d = tau``; friction ``F`` and disturbance
``tau_d`` live in :mod:`sim_plant.friction` and :mod:`sim_plant.disturbance` and enter
:meth:`Puma560.forward_dynamics` through ``external``.

Conventions (DESIGN.md section 2): at q = 0 the upper arm is horizontal and the forearm points
straight up; q2 > 0 lowers the upper arm; ``G`` is the torque the motors must supply to hold the
arm still (``G2(0) = -36.951 N m``). Arrays are joint vectors of shape (3,), SI units.

Payload (not in the paper; robustness studies): a point mass ``m`` at the wrist centre, whose
position in the model's own conventions (DESIGN.md section 2, AKB's kinematics a2 = 0.4318 m,
a3 = -0.0203 m, d4 = 0.4331 m, lateral offset 0.1501 m) is :func:`wrist_centre`. It adds
``m J^T J`` to M (J = dp/dq), its Christoffel terms to C and ``m g dz/dq`` to G. With
``r = a2 C2 + a3 C23 + d4 S23`` (reach), ``z = -a2 S2 - a3 S23 + d4 C23`` (height),
``r3 = dr/dq3 = -a3 S23 + d4 C23`` and ``z3 = dz/dq3 = -a3 C23 - d4 S23`` (and dr/dq2 = z,
dz/dq2 = -r), the terms have AKB's structure, so they add to the same coefficients::

    M11 += m (r^2 + d^2)   M12 += -m d z   M13 += -m d r3
    M22 += m (r^2 + z^2)   M23 += m (z r3 - r z3)   M33 += m (r3^2 + z3^2)
    b112 += 2 m r z   b113 += 2 m r r3   b123 += -2 m d z3   b223 += 2 m (z z3 + r r3)
    c12 += m d r      G2 += -m g r     G3 += m g z3

derived here (DESIGN.md marks them as such); ``test/test_puma560.py`` checks them against a
numerical Jacobian of :func:`wrist_centre`, and checks symmetry, positive definiteness,
skew(M' - 2C), G = dP/dq, energy conservation and the ID/FD round trip with a payload. A zero
payload is today's model exactly (the terms are not evaluated).

All entries are computed on floats by kernels compiled with numba (:mod:`tde_control.compiled`,
issue 22): one implementation of each equation, called from the methods below, from the RK4
step of the single plant (:func:`~sim_plant.simulator.rk4_step`) and, run by run, from the
batched engine's (:class:`~sim_plant.batch.BatchSimulator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.compiled import jit
from tde_control.errors import ConfigError

__all__ = [
    "AKB_GRAVITY",
    "AKB_INERTIA",
    "AKB_MOTOR_INERTIA",
    "MASS_MATRIX_EIGENVALUE_BOUNDS",
    "RATED_PAYLOAD",
    "WRIST_KINEMATICS",
    "Puma560",
    "forward_acceleration",
    "wrist_centre",
]

# Inertial constants of AKB 1986, table 5 (kg m^2). I14, I17, I19, I20 involve the wrist only.
AKB_INERTIA: dict[str, float] = {
    "I1": 1.43, "I2": 1.75, "I3": 1.38, "I4": 0.69, "I5": 0.372, "I6": 0.333, "I7": 0.298,
    "I8": -0.134, "I9": 0.0238, "I10": -0.0213, "I11": -0.0142, "I12": -0.011, "I13": -0.00379,
    "I15": 0.00125, "I16": 0.00124, "I18": 0.000431, "I21": -0.0001, "I22": -0.000058,
}  # fmt: skip
# Motor and drive-train inertias reflected to joints 1-3, AKB 1986 table 5 (kg m^2).
AKB_MOTOR_INERTIA: tuple[float, float, float] = (1.14, 4.71, 0.827)
# Gravity constants of AKB 1986, table 6 (N m).
AKB_GRAVITY: dict[str, float] = {"g1": -37.2, "g2": -8.44, "g3": 1.02, "g4": 0.249, "g5": -0.0282}
# AKB's kinematics (DESIGN.md section 2): a2, a3, d4 and the lateral shoulder offset d2 + d3 (m).
WRIST_KINEMATICS: dict[str, float] = {"a2": 0.4318, "a3": -0.0203, "d4": 0.4331, "d_lat": 0.1501}
RATED_PAYLOAD = 2.5  # kg, the PUMA 560's rated payload
GRAVITY = 9.81  # m/s^2
# Bounds on the eigenvalues of M over all q2, q3 with motor inertia (paper Assumption 1, eq. 12).
MASS_MATRIX_EIGENVALUE_BOUNDS: tuple[float, float] = (1.083, 7.754)

# The same constants as module-level floats: name lookups are much cheaper than dict lookups in
# the kernels below, which run four times per RK4 step.
(I1, I2, I3, I4, I5, I6, I7, I8, I9, I10, I11, I12, I13, I15, I16, I18, I21, I22) = (
    AKB_INERTIA[f"I{i}"] for i in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 15, 16, 18, 21, 22)
)
g1, g2, g3, g4, g5 = (AKB_GRAVITY[f"g{i}"] for i in range(1, 6))
_A2, _A3, _D4, _DLAT = (WRIST_KINEMATICS[k] for k in ("a2", "a3", "d4", "d_lat"))


def wrist_centre(q: ArrayLike) -> NDArray[np.float64]:
    """Position (m) of the wrist centre relative to the shoulder, z up (DESIGN.md section 2)."""
    q1, q2, q3 = (float(v) for v in np.asarray(q, float))
    r = _A2 * math.cos(q2) + _A3 * math.cos(q2 + q3) + _D4 * math.sin(q2 + q3)
    z = -_A2 * math.sin(q2) - _A3 * math.sin(q2 + q3) + _D4 * math.cos(q2 + q3)
    c1, s1 = math.cos(q1), math.sin(q1)
    return np.array((r * c1 - _DLAT * s1, r * s1 + _DLAT * c1, z))


@jit
def _payload_geometry(trig: tuple[float, ...]) -> tuple[float, float, float, float]:
    """(r, z, r3, z3) of the module docstring: reach, height and their q3 derivatives."""
    S2, C2, _, _, S23, C23 = trig
    r3 = -_A3 * S23 + _D4 * C23
    z3 = -_A3 * C23 - _D4 * S23
    return _A2 * C2 + _A3 * C23 + _D4 * S23, -_A2 * S2 - _A3 * S23 + _D4 * C23, r3, z3


@jit
def _trig(q2: float, q3: float) -> tuple[float, ...]:
    """(S2, C2, S3, C3, S23, C23) of DESIGN.md section 2 (the model does not depend on q1)."""
    q23 = q2 + q3
    return math.sin(q2), math.cos(q2), math.sin(q3), math.cos(q3), math.sin(q23), math.cos(q23)


@jit
def _geometry(trig: tuple[float, ...], m: float) -> tuple[float, float, float, float]:
    """The payload's geometry when there is a payload (zeros, never read, when ``m == 0``)."""
    return _payload_geometry(trig) if m != 0.0 else (0.0, 0.0, 0.0, 0.0)


# Groupings of the AKB constants that multiply the same trigonometric product (derived once
# from the tables above; the kernels then cost a few multiplications each).
_S23SQ = I7 + I21 + 2.0 * I15  # S23^2 in M11; S23 C23 (times 2) in dM11/dq
_S23C23 = I10 + 2.0 * I22  # S23 C23 in M11; (1 - 2 S23^2) in dM11/dq
_I5_16 = I5 + I16  # S23 C2, S3, C223 and C2 C23 terms
_I8_18 = I8 - I18  # C23 in M12, M13
_M23_CONST = I6 + I21 + 2.0 * I15  # also the rigid part of M33
_M22_CONST = I2 + _M23_CONST


@jit
def _mass_entries(
    trig: tuple[float, ...],
    motor: tuple[float, float, float],
    m: float,
    geometry: tuple[float, float, float, float],
) -> tuple[float, float, float, float, float, float]:
    """Upper triangle (M11, M12, M13, M22, M23, M33) of the inertia matrix, AKB eq. (A1).

    M11 = Im1 + I1 + I3 C2^2 + I7 S23^2 + I10 S23 C23 + I11 S2 C2 + I21 S23^2
          + 2 (I5 C2 S23 + I12 C2 C23 + I15 S23^2 + I16 C2 S23 + I22 S23 C23)
    M12 = I4 S2 + I8 C23 + I9 C2 + I13 S23 - I18 C23,  M13 = I8 C23 + I13 S23 - I18 C23
    M22 = Im2 + I2 + I6 + I21 + 2 (I5 S3 + I12 C3 + I15 + I16 S3)
    M23 = I5 S3 + I6 + I12 C3 + I16 S3 + I21 + 2 I15,  M33 = Im3 + I6 + I21 + 2 I15
    """
    S2, C2, S3, C3, S23, C23 = trig
    m11 = (
        motor[0] + I1 + I3 * C2 * C2 + _S23SQ * S23 * S23 + _S23C23 * S23 * C23
        + I11 * S2 * C2 + 2.0 * (_I5_16 * C2 * S23 + I12 * C2 * C23)
    )  # fmt: skip
    m13 = _I8_18 * C23 + I13 * S23
    m12 = m13 + I4 * S2 + I9 * C2
    m23 = _I5_16 * S3 + I12 * C3 + _M23_CONST
    m22 = motor[1] + _M22_CONST + 2.0 * (_I5_16 * S3 + I12 * C3)
    m33 = motor[2] + _M23_CONST
    if m != 0.0:  # the payload's m J^T J (module docstring)
        r, z, r3, z3 = geometry
        m11 += m * (r * r + _DLAT * _DLAT)
        m12 -= m * _DLAT * z
        m13 -= m * _DLAT * r3
        m22 += m * (r * r + z * z)
        m23 += m * (z * r3 - r * z3)
        m33 += m * (r3 * r3 + z3 * z3)
    return m11, m12, m13, m22, m23, m33


@jit
def _mass_partials(
    trig: tuple[float, ...], m: float, geometry: tuple[float, float, float, float]
) -> tuple[float, float, float, float, float]:
    """The AKB Coriolis coefficients (b112, b113, b123, b223, c12) of DESIGN.md section 2.

    They are exactly the non-zero partial derivatives of M:
    dM11/dq2 = b112, dM11/dq3 = b113, dM12/dq2 = c12, dM12/dq3 = dM13/dq2 = dM13/dq3 = b123/2,
    dM22/dq3 = b223, dM23/dq3 = b223/2 (M does not depend on q1).
    """
    S2, C2, S3, C3, S23, C23 = trig
    C223 = C2 * C23 - S2 * S23  # cos(2 q2 + q3)
    S223 = S2 * C23 + C2 * S23  # sin(2 q2 + q3)
    one_m_2s23 = 1.0 - 2.0 * S23 * S23
    common = 2.0 * _S23SQ * S23 * C23 + _S23C23 * one_m_2s23
    b112 = (
        common - 2.0 * I3 * S2 * C2 + 2.0 * (_I5_16 * C223 - I12 * S223)
        + I11 * (1.0 - 2.0 * S2 * S2)
    )  # fmt: skip
    b113 = common + 2.0 * C2 * (_I5_16 * C23 - I12 * S23)
    b123 = 2.0 * (I13 * C23 - _I8_18 * S23)
    b223 = 2.0 * (_I5_16 * C3 - I12 * S3)
    c12 = I4 * C2 - I9 * S2 + I13 * C23 - _I8_18 * S23
    if m != 0.0:  # the partials of the payload's mass matrix, in the same coefficients
        r, z, r3, z3 = geometry
        b112 += 2.0 * m * r * z
        b113 += 2.0 * m * r * r3
        b123 -= 2.0 * m * _DLAT * z3
        b223 += 2.0 * m * (z * z3 + r * r3)
        c12 += m * _DLAT * r
    return b112, b113, b123, b223, c12


@jit
def _coriolis_vector(
    partials: tuple[float, float, float, float, float], v1: float, v2: float, v3: float
) -> tuple[float, float, float]:
    """C(q, q') q' of AKB eq. (A2): ``B [q1'q2', q1'q3', q2'q3'] + Cc [q1'^2, q2'^2, q3'^2]``."""
    b112, b113, b123, b223, c12 = partials
    tau1 = b112 * v1 * v2 + b113 * v1 * v3 + b123 * v2 * v3 + c12 * v2 * v2 + 0.5 * b123 * v3 * v3
    tau2 = b223 * v2 * v3 - 0.5 * b112 * v1 * v1 + 0.5 * b223 * v3 * v3
    tau3 = -0.5 * b113 * v1 * v1 - 0.5 * b223 * v2 * v2
    return tau1, tau2, tau3


@jit
def _gravity(
    trig: tuple[float, ...], m: float, geometry: tuple[float, float, float, float]
) -> tuple[float, float, float]:
    """G(q) of AKB eq. (A3), plus the payload's ``m g dz/dq``."""
    S2, C2, _, _, S23, C23 = trig
    tau3 = g2 * S23 + g4 * C23 + g5 * S23
    if m == 0.0:
        return 0.0, g1 * C2 + g3 * S2 + tau3, tau3
    r, _, _, z3 = geometry
    return 0.0, g1 * C2 + g3 * S2 + tau3 - m * GRAVITY * r, tau3 + m * GRAVITY * z3


@jit
def _solve_symmetric3(
    mm: tuple[float, float, float, float, float, float], b1: float, b2: float, b3: float
) -> tuple[float, float, float]:
    """Solve M x = b for symmetric positive definite 3x3 M given by its upper triangle."""
    m11, m12, m13, m22, m23, m33 = mm
    # Cofactors of the symmetric matrix (adjugate is symmetric too).
    a11 = m22 * m33 - m23 * m23
    a12 = m13 * m23 - m12 * m33
    a13 = m12 * m23 - m13 * m22
    a22 = m11 * m33 - m13 * m13
    a23 = m12 * m13 - m11 * m23
    a33 = m11 * m22 - m12 * m12
    inv_det = 1.0 / (m11 * a11 + m12 * a12 + m13 * a13)
    return (
        (a11 * b1 + a12 * b2 + a13 * b3) * inv_det,
        (a12 * b1 + a22 * b2 + a23 * b3) * inv_det,
        (a13 * b1 + a23 * b2 + a33 * b3) * inv_det,
    )


@jit
def forward_acceleration(
    q2: float, q3: float, v1: float, v2: float, v3: float,
    r1: float, r2: float, r3: float, motor: tuple[float, float, float], m: float,
) -> tuple[float, float, float]:  # fmt: skip
    """Forward dynamics ``M^-1 (rhs - C q' - G)`` with ``rhs = tau - F - tau_d`` (paper eq. 10;
    only q2 and q3 enter: the model does not depend on q1). The compiled kernel of
    :meth:`Puma560.forward_dynamics` and of the RK4 integrator
    (:func:`~sim_plant.simulator.rk4_step`), ``motor`` the diagonal drive inertias and ``m``
    the payload (kg)."""
    trig = _trig(q2, q3)
    geo = _geometry(trig, m)  # once for M, C and G
    c = _coriolis_vector(_mass_partials(trig, m, geo), v1, v2, v3)
    g = _gravity(trig, m, geo)
    return _solve_symmetric3(
        _mass_entries(trig, motor, m, geo), r1 - c[0] - g[0], r2 - c[1] - g[1], r3 - c[2] - g[2]
    )


@jit
def _inverse_dynamics_rows(
    q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64],
    motor: tuple[float, float, float], m: float,
) -> NDArray[np.float64]:  # fmt: skip
    """``M q'' + C q' + G`` of each row of (B, 3) arrays."""
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        trig = _trig(q[i, 1], q[i, 2])
        geo = _geometry(trig, m)
        m11, m12, m13, m22, m23, m33 = _mass_entries(trig, motor, m, geo)
        c = _coriolis_vector(_mass_partials(trig, m, geo), qd[i, 0], qd[i, 1], qd[i, 2])
        g = _gravity(trig, m, geo)
        a1, a2, a3 = qdd[i, 0], qdd[i, 1], qdd[i, 2]
        out[i, 0] = m11 * a1 + m12 * a2 + m13 * a3 + c[0] + g[0]
        out[i, 1] = m12 * a1 + m22 * a2 + m23 * a3 + c[1] + g[1]
        out[i, 2] = m13 * a1 + m23 * a2 + m33 * a3 + c[2] + g[2]
    return out


@dataclass(frozen=True)
class Puma560:
    """Rigid-body dynamics of PUMA 560 joints 1-3 (AKB 1986), paper eq. 10 without F and tau_d.

    Parameters
    ----------
    motor_inertia : bool
        Add the motor/drive inertias (1.14, 4.71, 0.827) kg m^2 to the diagonal of M (default).
        Without them lambda_min(M) is about 0.14 kg m^2 and the paper's TDE gain alpha = 0.77 is
        unstable (the TDE needs alpha < 2 lambda_min(M); DESIGN.md section 2).
    payload : float
        Point mass at the wrist centre (kg, >= 0; default 0; rated 2.5), module docstring.
    """

    motor_inertia: bool = True
    n_joints: int = 3
    payload: float = 0.0

    def __post_init__(self) -> None:
        m = self.payload
        if isinstance(m, bool) or not isinstance(m, int | float) or not 0.0 <= m < math.inf:
            raise ConfigError(f"payload = {m!r}: must be a finite mass >= 0 (kg)")
        object.__setattr__(self, "payload", float(m))

    @property
    def motor(self) -> tuple[float, float, float]:
        """The drive inertias on the diagonal of M (kg m^2; zeros without motor inertia)."""
        return AKB_MOTOR_INERTIA if self.motor_inertia else (0.0, 0.0, 0.0)

    def _terms(self, q: ArrayLike) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The trigonometric terms and the payload geometry at ``q`` (shape (3,))."""
        v = np.asarray(q, float)
        trig = _trig(float(v[1]), float(v[2]))
        return trig, _geometry(trig, self.payload)

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Inertia matrix M(q), shape (3, 3), symmetric positive definite (kg m^2)."""
        trig, geo = self._terms(q)
        m11, m12, m13, m22, m23, m33 = _mass_entries(trig, self.motor, self.payload, geo)
        return np.array(((m11, m12, m13), (m12, m22, m23), (m13, m23, m33)))

    def mass_matrix_partials(self, q: ArrayLike) -> NDArray[np.float64]:
        """dM/dq, shape (3, 3, 3): element ``[k, i, j]`` is dM_ij / dq_k (analytic)."""
        trig, geo = self._terms(q)
        b112, b113, b123, b223, c12 = _mass_partials(trig, self.payload, geo)
        d = np.zeros((3, 3, 3))
        h = 0.5 * b123
        d[1] = ((b112, c12, h), (c12, 0.0, 0.0), (h, 0.0, 0.0))
        d[2] = ((b113, h, h), (h, b223, 0.5 * b223), (h, 0.5 * b223, 0.0))
        return d

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """Coriolis/centrifugal matrix C(q, q') in Christoffel form, shape (3, 3).

        ``C_ij = sum_k c_ijk q'_k`` with ``c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2``,
        so ``C @ qd`` is the Coriolis/centrifugal torque and ``dM/dt - 2 C`` is skew-symmetric.
        """
        d = self.mass_matrix_partials(q)
        v = np.asarray(qd, float)
        return 0.5 * (
            np.einsum("kij,k->ij", d, v)
            + np.einsum("jik,k->ij", d, v)
            - np.einsum("ijk,k->ij", d, v)
        )

    def coriolis_torque(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """C(q, q') q' (N m), evaluated directly from the AKB coefficients."""
        trig, geo = self._terms(q)
        v = np.asarray(qd, float)
        partials = _mass_partials(trig, self.payload, geo)
        return np.array(_coriolis_vector(partials, float(v[0]), float(v[1]), float(v[2])))

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torque G(q) (N m): what the motors supply to hold the arm still."""
        trig, geo = self._terms(q)
        return np.array(_gravity(trig, self.payload, geo))

    def potential_energy(self, q: ArrayLike) -> float:
        """Potential energy P(q) (J) with dP/dq = G(q); P is zero at q2 = q3 = 0 up to g1, g2
        (and, with a payload, ``m g z`` of the wrist centre's height)."""
        trig, geo = self._terms(q)
        S2, C2, _, _, S23, C23 = trig
        p = g1 * S2 - g3 * C2 - (g2 + g5) * C23 + g4 * S23
        if self.payload:
            p += self.payload * GRAVITY * geo[1]
        return p

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Kinetic energy q'^T M(q) q' / 2 (J)."""
        v = np.asarray(qd, float)
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Torque ``M q'' + C q' + G`` (N m) that produces acceleration ``qdd`` (rigid model).

        Joint vectors of shape (3,), or (B, 3) for B runs (the compiled kernel, row by row)."""
        q, qd, qdd = np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)
        shape = q.shape
        if not shape == qd.shape == qdd.shape:
            shape = np.broadcast_shapes(q.shape, qd.shape, qdd.shape)
            q, qd, qdd = (np.broadcast_to(x, shape) for x in (q, qd, qdd))
        q, qd, qdd = (np.ascontiguousarray(x).reshape(-1, 3) for x in (q, qd, qdd))
        return _inverse_dynamics_rows(q, qd, qdd, self.motor, self.payload).reshape(shape)

    def forward_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, external: ArrayLike = 0.0
    ) -> NDArray[np.float64]:
        """Acceleration ``M^-1 (tau - C q' - G - external)`` (rad/s^2).

        ``external`` collects the remaining terms of paper eq. 10, ``F(q') + tau_d``.
        """
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        rhs = np.broadcast_to(np.asarray(tau, float) - np.asarray(external, float), (3,))
        return np.array(forward_acceleration(
            float(q[1]), float(q[2]), float(qd[0]), float(qd[1]), float(qd[2]),
            float(rhs[0]), float(rhs[1]), float(rhs[2]), self.motor, self.payload,
        ))  # fmt: skip
