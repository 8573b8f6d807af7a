"""Time delay estimation of the lumped unknown dynamics (paper eqs. 14, 29, 31; DESIGN.md 3.3).

Paper eq. 14 writes the robot as ``q'' = tau / alpha + Mlump(q, q', q'')`` with a constant TDE
gain ``alpha`` (eq. 13: the ``-alpha q'`` printed there means ``-alpha q''``, DESIGN.md 3.3), so
that ``Mlump = q'' - tau / alpha`` collects everything unknown. With the control period ``h``,
the TDE delay ``psi = h`` and a zero-order hold, the torque ``tau(j)`` is applied over step
``j = [t_j, t_{j+1}]`` and produces the acceleration ``a(j)`` over that step, hence::

    Mlump(j) = a(j) - tau(j) / alpha
    Mhat(k)  = Mlump(k-1)                          # eq. 29
    zeta_hat(k) = Mlump(k-1) - Mlump(k-2)          # eq. 31

The paper's second TDE (eq. 31) estimates the residual ``zeta = Mlump - Mhat`` by its own
delayed value, ``zeta_hat(k) = zeta(k-1) = Mlump(k-1) - Mhat(k-1) = Mlump(k-1) - Mlump(k-2)``
(DESIGN.md 3.3; the paper's ``zeta~`` in eq. 31 means ``zeta_hat``). ``Mhat + zeta_hat`` is
therefore the linear extrapolation ``2 Mlump(k-1) - Mlump(k-2)``.

Cold start (DESIGN.md 3.3): ``q'(-h) = q'(0)`` and ``tau(-h) = 0``, so the first push, at
``k = 0``, is ``Mlump(-1) = 0`` and ``Mhat(0) = 0`` (this holds when the caller passes the
``a(-1) = 0`` returned by a freshly reset
:class:`~tde_control.control.differentiator.BackwardDifference` and ``tau(-1) = 0``; the
estimator stores what it is given). ``Mlump(-1)`` is not a measurement, so
``zeta_hat(0) = zeta_hat(1) = 0``: the difference needs two real past steps, ``Mlump(0)`` and
``Mlump(1)``, and is first formed at ``k = 2``.

Stability of the TDE loop (checked in ``test/test_tde.py``). Take a 1-DOF plant
``m a_k = tau_k + n`` (``a_k`` the acceleration over step ``k``, ``n`` constant) under
``tau_k = alpha (u - Mhat(k) - zeta_hat(k))`` with ``u`` constant, and let ``c = 1 - alpha/m``.
Since ``Mlump(j) = (1/m - 1/alpha) tau_j + n/m``:

* plain TDE (``zeta_hat = 0``): ``tau_k = c tau_{k-1} + alpha (u - n/m)``, stable iff ``|c| < 1``,
  i.e. ``0 < alpha < 2 m``;
* extrapolating TDE: ``tau_k = 2 c tau_{k-1} - c tau_{k-2} + alpha (u - n/m)``, characteristic
  polynomial ``z^2 - 2 c z + c``. The Jury conditions ``|c| < 1``, ``1 - 2c + c > 0`` and
  ``1 + 2c + c > 0`` give ``-1/3 < c < 1``, i.e. ``0 < alpha < (4/3) m``.

Both have the fixed point ``tau = m u - n``, i.e. ``a = u``: the TDE cancels ``n`` exactly. For a
robot, ``m`` is replaced by the smallest eigenvalue of the inertia matrix (the worst direction),
see :func:`tde_stability_bound`; the lightly damped root of ``z^2 - 2cz + c`` is the ringing of
DESIGN.md 3.7.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.errors import ConfigError

__all__ = [
    "TimeDelayEstimator",
    "tde_gain_margin",
    "tde_gains_for_margin",
    "tde_stability_bound",
]


class TimeDelayEstimator:
    """TDE of paper eq. 29 (``Mhat = Mlump(k-1)``) plus the second, extrapolating TDE of eq. 31.

    The second TDE reduces exactly to ``zeta_hat = Mlump(k-1) - Mlump(k-2)`` (DESIGN.md 3.3);
    see the module docstring for the derivation, the cold start and the stability limits
    ``alpha < 2 lambda_min`` (plain) and ``alpha < (4/3) lambda_min`` (extrapolating).

    Parameters
    ----------
    alpha : float or array_like of shape (n_joints,) or (B, n_joints)
        TDE gain (paper ``alpha``, a constant diagonal matrix given by its diagonal), > 0.
        Unit kg m^2 (torque per acceleration). With shape (B, n_joints) the estimator runs B
        independent loops at once (the batched engine): every array below then has that
        shape, and each run's arithmetic is element-wise, independent of the others.
    second_tde : bool, optional
        Form the extrapolating estimate ``zeta_hat`` (default True); when False it is zero.
    n_joints : int, optional
        Number of joints (default 3).

    Examples
    --------
    >>> import numpy as np
    >>> tde = TimeDelayEstimator(alpha=0.5, n_joints=1)
    >>> tde.update(np.zeros(1), np.zeros(1))      # k = 0: Mlump(-1) = 0
    (array([0.]), array([0.]))
    >>> tde.update(np.array([2.0]), np.array([0.5]))  # k = 1: Mlump(0) = 2 - 0.5/0.5
    (array([1.]), array([0.]))
    >>> tde.update(np.array([4.0]), np.array([1.0]))  # k = 2: Mlump(1) = 2
    (array([2.]), array([1.]))
    """

    def __init__(
        self, alpha: float | ArrayLike, second_tde: bool = True, n_joints: int = 3
    ) -> None:
        if isinstance(n_joints, bool) or not isinstance(n_joints, int | np.integer) or n_joints < 1:
            raise ConfigError(f"'n_joints' = {n_joints!r} is invalid: must be an integer >= 1")
        if not isinstance(second_tde, bool | np.bool_):
            raise ConfigError(f"'second_tde' = {second_tde!r} is invalid: must be True or False")
        self.n_joints = int(n_joints)
        self.second_tde = bool(second_tde)
        self.alpha = _alpha_vector(alpha, self.n_joints)
        self._inv_alpha = 1.0 / self.alpha
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next :meth:`update` is step ``k = 0`` (cold start)."""
        self._mlump = np.zeros(self.alpha.shape)
        self._pushed = 0

    def update(
        self, accel_prev: NDArray[np.float64], tau_prev: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Push ``Mlump(k-1) = accel_prev - tau_prev / alpha``; return ``(Mhat, zeta_hat)``.

        Parameters
        ----------
        accel_prev : ndarray, shape (n_joints,)
            ``a(k-1)``, the acceleration estimate over step ``k-1`` in rad/s^2 (at ``k = 0``
            the cold-start value, normally zeros).
        tau_prev : ndarray, shape (n_joints,)
            ``tau(k-1)``, the torque applied over step ``k-1`` in N m (zeros at ``k = 0``).
            Pass the *applied* torque when the drives saturate (DESIGN.md 3.7).

        Returns
        -------
        Mhat : ndarray, shape (n_joints,)
            ``Mlump(k-1)`` (eq. 29), rad/s^2.
        zeta_hat : ndarray, shape (n_joints,)
            ``Mlump(k-1) - Mlump(k-2)`` (eq. 31); zeros when ``second_tde`` is False or fewer
            than two real past steps exist (``k < 2``).

        Notes
        -----
        Inputs are not validated (1 kHz real-time path). Both outputs are new arrays.
        """
        mlump = accel_prev - tau_prev * self._inv_alpha
        self._pushed += 1
        if self.second_tde and self._pushed >= 3:  # Mlump(k-2) is Mlump(0) or later
            zeta_hat = mlump - self._mlump
        else:
            zeta_hat = np.zeros(self.alpha.shape)
        self._mlump = mlump
        return mlump.copy(), zeta_hat

    @property
    def mlump(self) -> NDArray[np.float64]:
        """Last pushed ``Mlump`` (zeros after :meth:`reset`), a copy, shape ``(n_joints,)``."""
        return self._mlump.copy()


def _alpha_vector(alpha: float | ArrayLike, n_joints: int) -> NDArray[np.float64]:
    """Check ``alpha`` (scalar, per joint or per run and joint, finite, > 0); return it with
    shape (n_joints,) or (B, n_joints)."""
    message = (
        f"'alpha' = {alpha!r} is invalid: must be a finite number > 0 or a vector of "
        f"{n_joints} such numbers (or B such vectors, shape (B, {n_joints}))"
    )
    if isinstance(alpha, bool):
        raise ConfigError(message)
    try:
        array = np.array(alpha, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ConfigError(message) from err
    if array.shape == ():
        array = np.full(n_joints, float(array))
    if array.shape[-1:] != (n_joints,) or array.ndim > 2:
        raise ConfigError(message)
    if not np.all(np.isfinite(array)) or np.any(array <= 0.0):
        raise ConfigError(message)
    return array


def tde_stability_bound(lambda_min: float, second_tde: bool) -> float:
    """Largest stable TDE gain ``alpha`` for an inertia with smallest eigenvalue ``lambda_min``.

    ``2 lambda_min`` for the plain TDE, ``(4/3) lambda_min`` for the extrapolating TDE; the
    derivation on a 1-DOF plant is in the module docstring (DESIGN.md 3.3). The bound is strict:
    at ``alpha`` equal to it a root of the torque recursion lies on the unit circle (``z = -1``).

    Parameters
    ----------
    lambda_min : float
        Smallest eigenvalue of the inertia matrix ``M(q)`` over the workspace, kg m^2 (> 0).
    second_tde : bool
        Whether the extrapolating (second) TDE is used.

    Returns
    -------
    float
        The supremum of the stable ``alpha``, kg m^2.

    Raises
    ------
    ConfigError
        If ``lambda_min`` is not a finite number > 0.

    Examples
    --------
    >>> tde_stability_bound(1.5, second_tde=False)
    3.0
    >>> tde_stability_bound(1.5, second_tde=True)
    2.0
    """
    try:
        value = float(lambda_min)
    except (TypeError, ValueError) as err:
        raise ConfigError(
            f"'lambda_min' = {lambda_min!r} is invalid: must be a finite number > 0"
        ) from err
    if isinstance(lambda_min, bool) or not math.isfinite(value) or value <= 0.0:
        raise ConfigError(f"'lambda_min' = {lambda_min!r} is invalid: must be a finite number > 0")
    return (4.0 / 3.0) * value if second_tde else 2.0 * value


def tde_gain_margin(
    mass_matrices: ArrayLike, alpha: ArrayLike, second_tde: bool, limit: float | None = None
) -> float:
    """By how much the per-joint TDE gains ``alpha`` could be scaled and stay stable: > 1 is
    stable, < 1 unstable, for the inertia matrices ``mass_matrices`` (K, n, n) sampled over the
    workspace.

    The multi-joint form of :func:`tde_stability_bound`: with ``A = diag(alpha)`` the TDE
    error recursion is ``c = I - M^-1 A``, stable when the eigenvalues of ``M^-1 A`` lie in
    (0, 2) (plain) or (0, 4/3) (extrapolating), i.e. when
    ``lambda_min(A^-1/2 M A^-1/2) > 1/2`` (resp. 3/4). The margin is the worst sample of
    ``lambda_min(A^-1/2 M A^-1/2)`` times 2 (resp. 4/3); for equal gains it is
    ``tde_stability_bound(lambda_min(M)) / alpha``. ``limit``: the largest stable
    ``alpha / m`` of the loop in place of 2 (resp. 4/3), for a loop whose sensor or
    estimator lags (:func:`~tde_control.control.lag.tde_gain_limit`).
    """
    m = np.asarray(mass_matrices, dtype=float)
    a = np.asarray(alpha, dtype=float)
    if m.ndim != 3 or m.shape[1:] != (a.size, a.size) or np.any(a <= 0.0):
        raise ConfigError(
            f"tde_gain_margin: {m.shape} inertia samples for {a.size} gains > 0 are inconsistent"
        )
    scale = 1.0 / np.sqrt(a)
    worst = float(np.linalg.eigvalsh(m * scale[:, None] * scale[None, :]).min())
    if worst <= 0.0:
        return 0.0
    return tde_stability_bound(worst, second_tde) if limit is None else limit * worst


def tde_gains_for_margin(mass_matrices: ArrayLike, margin: float, second_tde: bool) -> NDArray:
    """Per-joint TDE gains whose :func:`tde_gain_margin` over ``mass_matrices`` (K, n, n) is
    ``margin``: each joint's smallest sampled inertia ``min_k M_jj`` (the shape: a joint's own
    inertia is what its gain estimates), scaled as a whole. The margin scales as the inverse
    of the gains, so one division gives it exactly."""
    m = np.asarray(mass_matrices, dtype=float)
    if not margin > 0:
        raise ConfigError(f"tde_gains_for_margin: margin {margin!r} must be > 0")
    shape = np.diagonal(m, axis1=1, axis2=2).min(axis=0)
    if np.any(shape <= 0.0):
        raise ConfigError("tde_gains_for_margin: a joint without inertia has no TDE gain")
    return shape * tde_gain_margin(m, shape, second_tde) / margin
