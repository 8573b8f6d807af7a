"""Tests of tde_control.control.fractional (DESIGN.md 3.1; paper eqs. 4-5).

Oracles, as STYLE.md asks, each named where it is used:

* closed forms of DESIGN.md 3.1 (``D^r t^p = Gamma(p+1)/Gamma(p+1-r) t^(p-r)``,
  ``I^v t^p = Gamma(p+1)/Gamma(p+1+v) t^(p+v)``), which hold for the RL operator with lower
  terminal 0 of paper eqs. 4-5;
* a direct GL sum written here with its own weight loop and ``np.convolve`` (an O(N^2) code
  path that shares nothing with the module's reversed-slice matrix-vector product);
* ``differint`` (PyPI), an independent FFT-based Grünwald-Letnikov implementation;
* for bounded memory (issue 6), full memory itself, the reference of DESIGN.md 3.1.
"""

from __future__ import annotations

import math
import tracemalloc

import differint.differint as differint
import numpy as np
import pytest
from numpy.typing import NDArray

from tde_control.control.fractional import (
    FRACTIONAL_MEMORIES,
    BoundedGrunwaldLetnikov,
    GrunwaldLetnikov,
    fractional_operator,
    gl_tail_exponentials,
    gl_weights,
)
from tde_control.errors import ConfigError

ORDERS = (-1.0, -0.5, -0.1, 0.1, 0.5, 0.9)


def reference_weights(order: float, n: int) -> NDArray[np.float64]:
    """``(-1)^j binom(order, j)`` from the generalized binomial product, ``j = 0 .. n-1``."""
    weights = [1.0]
    for j in range(1, n):
        weights.append(weights[-1] * (j - 1 - order) / j)
    return np.array(weights)


def direct_gl(order: float, h: float, f: NDArray[np.float64]) -> NDArray[np.float64]:
    """GL sums ``h^-r sum_{j<=k} w_j f_{k-j}`` for every k; ``f`` has shape (N, channels)."""
    n = f.shape[0]
    weights = reference_weights(order, n)
    columns = [np.convolve(f[:, c], weights)[:n] for c in range(f.shape[1])]
    return h ** (-order) * np.stack(columns, axis=1)


def run(op: GrunwaldLetnikov, f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Push every row of ``f`` (shape (N, channels)) and return the results, shape (N, channels)."""
    return np.array([op.step(row) for row in f])


def run_backward_differences(op: GrunwaldLetnikov, f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Push every row of ``f`` and return ``backward_difference()`` after each push."""
    out = []
    for row in f:
        op.step(row)
        out.append(op.backward_difference())
    return np.array(out)


def powers_on_grid(h: float) -> NDArray[np.float64]:
    """Samples of ``t^0, t^1, t^2`` (three channels) at ``t_k = k h``, ``k = 0 .. 1/h``."""
    n = round(1.0 / h) + 1
    t = np.arange(n) * h
    return np.stack([np.ones(n), t, t**2], axis=1)


def closed_form_at_one(order: float) -> NDArray[np.float64]:
    """RL ``D^r t^p`` at t = 1 for p = 0, 1, 2: ``Gamma(p+1)/Gamma(p+1-r)`` (DESIGN.md 3.1)."""
    return np.array([math.gamma(p + 1) / math.gamma(p + 1 - order) for p in (0, 1, 2)])


# --- gl_weights ------------------------------------------------------------------------------


@pytest.mark.parametrize("order", [*ORDERS, -1.5, 0.0, 1.0, 2.0, 1.5])
def test_gl_weights_are_signed_generalized_binomials(order: float) -> None:
    """w_j = (-1)^j binom(r, j), with binom from the product prod_{i<j}(r - i) / j!."""
    n = 12
    expected = [
        (-1) ** j * math.prod(order - i for i in range(j)) / math.factorial(j) for j in range(n)
    ]
    np.testing.assert_allclose(gl_weights(order, n), expected, rtol=1e-14, atol=1e-300)


def test_gl_weights_integer_orders() -> None:
    """Integer orders give the finite differences and the running sum exactly."""
    np.testing.assert_array_equal(gl_weights(1.0, 5), [1.0, -1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(gl_weights(2.0, 5), [1.0, -2.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(gl_weights(0.0, 4), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(gl_weights(-1.0, 4), np.ones(4))
    assert gl_weights(0.5, 0).shape == (0,)
    np.testing.assert_array_equal(gl_weights(0.5, 1), [1.0])


def test_gl_weights_of_order_plus_one_are_differences() -> None:
    """w^(r+1)_j = w^(r)_j - w^(r)_{j-1}: the identity behind backward_difference()."""
    w = gl_weights(-0.1, 50)
    np.testing.assert_allclose(gl_weights(0.9, 50), np.diff(w, prepend=0.0), rtol=1e-13)


# --- accuracy against the closed forms ---------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
def test_closed_forms_of_power_functions_at_t1(order: float) -> None:
    """RL D^r t^p (r > 0) and I^-r t^p (r < 0) at t = 1 for p = 0, 1, 2, from the closed forms.

    GL is first-order accurate: the relative error at t is c h / t. For p = 0 the GL sum is
    h^-r Gamma(k+1-r) / (Gamma(1-r) Gamma(k+1)), whose asymptotics give c = r (r-1) / 2
    exactly, at most 1 in magnitude for |r| <= 1; measured at p = 2, |c| <= 1.5 at these orders.
    So 2 h is a bound with margin, while any wrong weight, scale or terminal gives an O(1) error.
    """
    h = 1e-3
    op = GrunwaldLetnikov(order, h, n_channels=3)
    result = run(op, powers_on_grid(h))[-1]
    expected = closed_form_at_one(order)
    np.testing.assert_array_less(np.abs(result / expected - 1.0), 2.0 * h)


@pytest.mark.parametrize("order", ORDERS)
def test_constant_leading_error_term_is_r_r_minus_1_over_2(order: float) -> None:
    """For f = 1 the relative error at t = 1 is r (r-1)/2 h + O(h^2) (Gamma-ratio asymptotics)."""
    h = 1e-3
    op = GrunwaldLetnikov(order, h, n_channels=1)
    result = run(op, np.ones((1001, 1)))[-1, 0]
    relative_error = result * math.gamma(1.0 - order) - 1.0
    assert relative_error == pytest.approx(order * (order - 1.0) / 2.0 * h, abs=h * h)


@pytest.mark.parametrize("order", [-0.5, 0.5, 0.9])
def test_first_order_convergence_in_h(order: float) -> None:
    """Halving h halves the error at t = 1 (ratio in [1.7, 2.3]) for t^0, t^1 and t^2."""
    errors = []
    for h in (1e-2, 5e-3):
        op = GrunwaldLetnikov(order, h, n_channels=3)
        errors.append(np.abs(run(op, powers_on_grid(h))[-1] - closed_form_at_one(order)))
    ratio = errors[0] / errors[1]
    assert np.all((ratio > 1.7) & (ratio < 2.3)), ratio


def test_caputo_derivative_of_affine_function() -> None:
    """Caputo D^r (2 + 3t) = 3 t^(1-r) / Gamma(2-r): the constant term is dropped (RL keeps it)."""
    order, h = 0.5, 1e-3
    t = np.arange(1001) * h
    f = (2.0 + 3.0 * t)[:, None]
    caputo = run(GrunwaldLetnikov(order, h, n_channels=1, caputo=True), f)[-1, 0]
    rl = run(GrunwaldLetnikov(order, h, n_channels=1), f)[-1, 0]
    expected_caputo = 3.0 / math.gamma(2.0 - order)
    expected_rl = expected_caputo + 2.0 / math.gamma(1.0 - order)
    assert caputo == pytest.approx(expected_caputo, rel=2.0 * h)
    assert rl == pytest.approx(expected_rl, rel=2.0 * h)


# --- the discrete operator itself --------------------------------------------------------------


@pytest.mark.parametrize("order", [-1.1, -0.1, 0.3, 0.9, 1.7])
def test_step_equals_direct_gl_sum(order: float) -> None:
    """Every J_k equals the direct GL sum (test's own weights and np.convolve) to rounding."""
    rng = np.random.default_rng(1)
    h = 1e-3
    f = rng.standard_normal((400, 3)) + 0.5
    expected = direct_gl(order, h, f)
    result = run(GrunwaldLetnikov(order, h, n_channels=3), f)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(result, expected, rtol=1e-12, atol=1e-13 * scale)


@pytest.mark.parametrize("order", [-1.0, -0.1, 0.1, 0.5, 0.9])
def test_backward_difference_equals_gl_of_order_plus_one(order: float) -> None:
    """(J_k - J_{k-1})/h with J_{-1} = 0 is the GL sum of order r + 1, to rounding.

    This is how the controllers read D^g S from the I^(1-g) S sequence (DESIGN.md 3.1).
    """
    rng = np.random.default_rng(2)
    h = 1e-3
    f = rng.standard_normal((500, 3)) + np.array([0.0, 1.0, -3.0])
    expected = direct_gl(order + 1.0, h, f)
    result = run_backward_differences(GrunwaldLetnikov(order, h, n_channels=3), f)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(result, expected, rtol=1e-12, atol=1e-13 * scale)


@pytest.mark.parametrize("order", [-0.5, 0.5, 0.9])
def test_agrees_with_differint(order: float) -> None:
    """Agreement with ``differint.differint.GL`` (PyPI differint 1.0), to rounding.

    Conventions of differint 1.0, checked in its source: ``GL(alpha, values, start, end, N)``
    takes the grid ``linspace(start, end, N)``, so its step is ``(end - start) / (N - 1)``; it
    convolves by FFT *without zero padding* (a circular convolution), so of the N values it
    returns only the last one is the GL sum at ``end`` (the others wrap around), and for odd N
    its output is one sample short. Hence: even N, our ``h = (end - start) / (N - 1)``, and we
    compare our J_k with its last value for several end points ``end = k h``.
    (``differint.GLpoint`` uses the step ``(end - start) / N`` and drops the first sample, a
    different discretisation, so it is not used.)
    """
    h = 1.0 / 255.0
    t = np.arange(256) * h
    f = 1.0 + np.sin(3.0 * t) + t**2
    ours = run(GrunwaldLetnikov(order, h, n_channels=1), f[:, None])[:, 0]
    for k in (63, 127, 255):
        theirs = differint.GL(order, f[: k + 1], 0.0, t[k], k + 1)[-1]
        assert ours[k] == pytest.approx(theirs, rel=1e-11)


def test_channels_do_not_mix() -> None:
    """Each channel of a 3-channel operator equals a 1-channel operator fed that channel alone;
    a channel fed zeros stays exactly zero whatever the others do."""
    rng = np.random.default_rng(3)
    f = rng.standard_normal((300, 3))
    f[:, 1] = 0.0
    result = run(GrunwaldLetnikov(0.7, 1e-3, n_channels=3), f)
    for c in range(3):
        alone = run(GrunwaldLetnikov(0.7, 1e-3, n_channels=1), f[:, c : c + 1])[:, 0]
        np.testing.assert_allclose(result[:, c], alone, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(result[:, 1], 0.0)
    assert np.max(np.abs(result[:, 0] - result[:, 2])) > 1.0


def test_reset_forgets_everything() -> None:
    """After reset() the operator behaves like a new one: no sample and no J_{k-1} survive."""
    rng = np.random.default_rng(4)
    op = GrunwaldLetnikov(-0.4, 1e-3, n_channels=3, initial_capacity=16)
    run(op, rng.standard_normal((100, 3)) + 5.0)
    op.reset()
    assert op.n_samples == 0
    np.testing.assert_array_equal(op.value, np.zeros(3))
    np.testing.assert_array_equal(op.backward_difference(), np.zeros(3))
    g = rng.standard_normal((50, 3))
    fresh = GrunwaldLetnikov(-0.4, 1e-3, n_channels=3)
    np.testing.assert_allclose(
        run_backward_differences(op, g), run_backward_differences(fresh, g), rtol=1e-13
    )
    np.testing.assert_allclose(op.value, fresh.value, rtol=1e-13)


def test_capacity_grows_beyond_initial_capacity() -> None:
    """Pushing far more samples than the initial capacity still gives the direct GL sums."""
    rng = np.random.default_rng(5)
    f = rng.standard_normal((300, 2))
    op = GrunwaldLetnikov(-0.3, 2e-3, n_channels=2, initial_capacity=3)
    result = run(op, f)
    assert op.n_samples == 300
    assert op.capacity >= 300
    expected = direct_gl(-0.3, 2e-3, f)
    np.testing.assert_allclose(result, expected, rtol=1e-12, atol=1e-13)


def test_value_and_n_samples_track_steps() -> None:
    """value is zeros before any step, then the last J_k; returned arrays are copies."""
    op = GrunwaldLetnikov(0.5, 1e-2, n_channels=3)
    np.testing.assert_array_equal(op.value, np.zeros(3))
    assert op.n_samples == 0
    first = op.step([1.0, 2.0, 3.0])
    first[:] = 99.0  # mutating a returned array must not change the operator
    second = op.step(np.array([1.0, 2.0, 3.0]))
    op.value[:] = -99.0  # nor must mutating the value
    assert op.n_samples == 2
    np.testing.assert_array_equal(op.value, second)
    expected = direct_gl(0.5, 1e-2, np.array([[1.0, 2.0, 3.0]] * 2))
    np.testing.assert_allclose(second, expected[-1], rtol=1e-14)
    np.testing.assert_allclose(
        op.backward_difference(), (expected[1] - expected[0]) / 1e-2, rtol=1e-13
    )


def test_caputo_is_rl_of_f_minus_f0() -> None:
    """caputo=True equals the RL operator applied to f - f(0), f(0) the first sample."""
    rng = np.random.default_rng(6)
    f = rng.standard_normal((200, 3)) + np.array([4.0, -2.0, 0.5])
    for order in (-0.5, 0.3, 0.9):
        caputo = run(GrunwaldLetnikov(order, 1e-3, n_channels=3, caputo=True), f)
        rl_shifted = run(GrunwaldLetnikov(order, 1e-3, n_channels=3), f - f[0])
        np.testing.assert_allclose(caputo, rl_shifted, rtol=1e-13, atol=1e-12)


def test_caputo_derivative_of_constant_is_zero_and_reset_recaptures_f0() -> None:
    """Caputo D^r of a constant is exactly zero (RL is not), also after reset() with another
    constant, which shows f(0) is captured again."""
    op = GrunwaldLetnikov(0.5, 1e-3, n_channels=3, caputo=True)
    out = run(op, np.full((100, 3), 2.5))
    np.testing.assert_array_equal(out, 0.0)
    np.testing.assert_array_equal(op.backward_difference(), 0.0)
    op.reset()
    np.testing.assert_array_equal(run(op, np.full((100, 3), -7.0)), 0.0)
    rl = run(GrunwaldLetnikov(0.5, 1e-3, n_channels=3), np.full((100, 3), 2.5))
    assert np.all(rl[-1] > 1.0)


def test_integer_orders() -> None:
    """Order 0 is the identity, order 1 the backward difference (f_{-1} = 0), order -1 the
    right-rectangle sum h sum_{i<=k} f_i."""
    rng = np.random.default_rng(7)
    h = 2e-3
    f = rng.standard_normal((200, 3))
    np.testing.assert_allclose(run(GrunwaldLetnikov(0.0, h), f), f, rtol=1e-15)
    backward = np.diff(f, axis=0, prepend=0.0) / h
    np.testing.assert_allclose(run(GrunwaldLetnikov(1.0, h), f), backward, rtol=1e-12)
    cumulative = h * np.cumsum(f, axis=0)
    np.testing.assert_allclose(run(GrunwaldLetnikov(-1.0, h), f), cumulative, rtol=1e-12)


def test_properties_report_configuration() -> None:
    """The read-only properties give back the constructor arguments."""
    op = GrunwaldLetnikov(-0.1, 1e-3, n_channels=2, caputo=True, initial_capacity=8)
    assert (op.order, op.h, op.n_channels, op.caputo, op.capacity) == (-0.1, 1e-3, 2, True, 8)
    assert "order=-0.1" in repr(op)


# --- error paths -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"h": 0.0}, r"h must be a finite real number > 0"),
        ({"h": -1e-3}, r"h must be a finite real number > 0"),
        ({"h": math.nan}, r"h must be a finite real number"),
        ({"h": math.inf}, r"h must be a finite real number"),
        ({"h": "0.001"}, r"h must be a finite real number"),
        ({"order": math.nan}, r"order must be a finite real number"),
        ({"order": -math.inf}, r"order must be a finite real number"),
        ({"order": True}, r"order must be a finite real number"),
        ({"n_channels": 0}, r"n_channels must be an integer >= 1"),
        ({"n_channels": 2.0}, r"n_channels must be an integer >= 1"),
        ({"n_channels": True}, r"n_channels must be an integer >= 1"),
        ({"caputo": "yes"}, r"caputo must be a bool"),
        ({"initial_capacity": 0}, r"initial_capacity must be an integer >= 1"),
        ({"order": 200.0, "h": 1e-3}, r"h \*\* -order is not representable"),
    ],
)
def test_invalid_constructor_arguments_raise_config_error(kwargs: dict, match: str) -> None:
    arguments = {"order": 0.5, "h": 1e-3, **kwargs}
    with pytest.raises(ConfigError, match=match):
        GrunwaldLetnikov(**arguments)


def test_config_error_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="h must be"):
        GrunwaldLetnikov(0.5, 0.0)


@pytest.mark.parametrize(
    ("sample", "match"),
    [
        ([1.0, 2.0], r"shape \(3,\), got shape \(2,\)"),
        ([[1.0, 2.0, 3.0]], r"shape \(3,\), got shape \(1, 3\)"),
        (1.0, r"shape \(3,\), got shape \(\)"),
        ([1.0, math.nan, 3.0], r"sample must be finite"),
        ([1.0, 2.0, -math.inf], r"sample must be finite"),
        (["a", "b", "c"], r"sample must be numeric"),
    ],
)
def test_invalid_samples_raise_and_leave_state_unchanged(sample: object, match: str) -> None:
    op = GrunwaldLetnikov(0.5, 1e-3, n_channels=3)
    op.step([1.0, 2.0, 3.0])
    before = op.value
    with pytest.raises(ValueError, match=match):
        op.step(sample)
    assert op.n_samples == 1
    np.testing.assert_array_equal(op.value, before)
    expected = direct_gl(0.5, 1e-3, np.tile([1.0, 2.0, 3.0], (2, 1)))[-1]
    np.testing.assert_allclose(op.step([1.0, 2.0, 3.0]), expected, rtol=1e-14)


@pytest.mark.parametrize(
    ("order", "n", "match"),
    [
        (math.nan, 5, r"order must be a finite real number"),
        (0.5, -1, r"n must be an integer >= 0"),
        (0.5, 2.5, r"n must be an integer >= 0"),
    ],
)
def test_gl_weights_invalid_arguments(order: float, n: int, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        gl_weights(order, n)


def test_load_equals_pushing_the_same_samples_one_by_one() -> None:
    """load() (bulk history, used to seed a law switched in mid-run) is bit-identical to k
    calls of step(), for RL and Caputo, across a capacity growth."""
    rng = np.random.default_rng(7)
    x = rng.normal(size=(300, 3))
    for caputo in (False, True):
        stepped = GrunwaldLetnikov(-0.1, 1e-3, 3, caputo=caputo, initial_capacity=8)
        loaded = GrunwaldLetnikov(-0.1, 1e-3, 3, caputo=caputo, initial_capacity=8)
        for row in x[:200]:
            stepped.step(row)
        loaded.load(x[:200])
        np.testing.assert_array_equal(loaded.value, stepped.value)
        np.testing.assert_array_equal(loaded.backward_difference(), stepped.backward_difference())
        for row in x[200:]:
            np.testing.assert_array_equal(loaded.step(row), stepped.step(row))
        assert loaded.n_samples == 300
    with pytest.raises(ValueError, match=r"shape \(k, 3\)"):
        loaded.load(np.zeros((4, 2)))


# --- bounded memory: exact recent weights + sum of exponentials (issue 6) ----------------------
#
# Oracles: the full-memory GrunwaldLetnikov (the reference of DESIGN.md 3.1), the direct GL sum
# and the closed forms above, gl_weights (cumulative product) and math.lgamma for the weights.

LAW_OPERATORS = {  # law: (order, caputo, channels) of its GL operator, default configuration
    "fotsmc_pid": (-0.1, False, 3),  # I^(1-g) S, g = 0.9; backward difference D^0.9 S
    "fotsmc": (0.1, False, 3),  # D^gamma sig(e, 1.9); backward difference D^1.1
    "afontsmc": (0.1, True, 6),  # D^a of x - x(0), x = (e, sig(e, 1.5)); D^(1+a)
}
BOUNDED_ORDERS = (-0.9, -0.5, -0.1, 0.1, 0.5, 0.9)


def paper_shaped_error(n: int, h: float = 1e-3) -> NDArray[np.float64]:
    """A tracking error e(t) (n, 3) with the shape of the paper runs (DESIGN.md 3.6-3.7).

    Why synthetic rather than a 60 s ``simulate`` run (~5-10 s): the error of the bounded
    operator is linear in the signal through tail sums ``sum_j |w_j - w~_j| |f_(k-j)|``, so
    what matters is the amplitude, the start-up value (it dominates the RL derivatives), the
    persistent offset (it dominates the integral, which never forgets), and the spectrum. This
    signal has them: the paper's e(0) = q0 - qd(0) = (-0.296, 0.054, -0.296) rad decaying
    algebraically (on S = 0, e' = -K sig(e, 1.9) gives ~t^(-1/0.9)), a residual tracking error
    at the trajectory's 0.5 and 0.7 rad/s, the 74 Hz TDE ringing decaying over ~1.5 s, and
    sensor-level noise. benchmarks/bench_fractional.py measures the real 60 s runs
    (docs/fractional_memory.md): the errors are of the same size.
    """
    t = np.arange(n)[:, None] * h
    e0 = np.array([-0.296, 0.054, -0.296])
    phase = np.array([0.0, 1.0, 2.0])
    transient = e0 / (1.0 + t / 0.3) ** 1.1
    residual = 5e-3 * np.sin(0.7 * t + phase) + 3e-3 * np.cos(0.5 * t - 0.2)
    ringing = 1e-3 * np.exp(-t / 1.5) * np.sin(2 * np.pi * 74.0 * t + phase)
    noise = 1e-6 * np.random.default_rng(11).standard_normal((n, 3))
    return transient + residual + ringing + noise


def law_operator_input(law: str, e: NDArray[np.float64], h: float = 1e-3) -> NDArray[np.float64]:
    """What the law feeds its GL operator (as its ``seed()``): S = e + K I_int (K = 30,
    lam = 1.9, left-rectangle I_int, I_int(0) = 0); sig(e, 1.9); (e, sig(e, 1.5))."""
    if law == "fotsmc_pid":
        sig_e = np.abs(e) ** 0.9 * e
        i_int = np.cumsum(np.vstack((np.zeros(3), h * sig_e)), axis=0)[:-1]
        return e + 30.0 * i_int
    if law == "fotsmc":
        return np.abs(e) ** 0.9 * e
    return np.hstack((e, np.sign(e) * np.abs(e) ** 1.5))


@pytest.fixture(scope="module")
def paper_signals() -> dict[str, NDArray[np.float64]]:
    """The operator input of each law over 60 s at 1 kHz (60,000 samples)."""
    e = paper_shaped_error(60_000)
    return {law: law_operator_input(law, e) for law in LAW_OPERATORS}


@pytest.mark.parametrize("law", list(LAW_OPERATORS))
def test_bounded_matches_full_memory_over_60_s_of_paper_signals(
    law: str, paper_signals: dict[str, NDArray[np.float64]]
) -> None:
    """Issue 6 target: |bounded - full| <= 1e-7 x the signal's scale over 60 s, for J and for
    its backward difference (J_k - J_{k-1})/h (which amplifies errors of J by 1/h = 1000).

    The scale is max |full-memory value|, both over the run and over t >= 1 s (after the RL
    start-up transient, which otherwise dominates the scale of the derivatives). Full memory is
    evaluated with ``load`` at checkpoints: every k < 2000, every 97th k, 400 consecutive k
    (every phase of the block fold), and the last k; bounded memory steps through all of them.
    Measured (docs/fractional_memory.md): about 1e-14 of the run's scale, <= 1e-10 after 1 s.
    """
    order, caputo, channels = LAW_OPERATORS[law]
    f = paper_signals[law]
    n = f.shape[0]
    bounded = BoundedGrunwaldLetnikov(order, 1e-3, channels, caputo=caputo)
    j_bounded, d_bounded = np.empty((n, channels)), np.empty((n, channels))
    for k, row in enumerate(f):
        j_bounded[k] = bounded.step(row)
        d_bounded[k] = bounded.backward_difference()
    spans = (np.arange(2000), np.arange(2000, n, 97), np.arange(30_000, 30_400), [n - 1])
    checkpoints = np.unique(np.concatenate(spans))
    full = GrunwaldLetnikov(order, 1e-3, channels, caputo=caputo, initial_capacity=n)
    j_full, d_full = np.empty((checkpoints.size, channels)), np.empty((checkpoints.size, channels))
    for i, k in enumerate(checkpoints):
        full.load(f[: k + 1])
        j_full[i], d_full[i] = full.value, full.backward_difference()
    late = checkpoints >= 1000
    for ours, reference in ((j_bounded[checkpoints], j_full), (d_bounded[checkpoints], d_full)):
        error = np.abs(ours - reference)
        assert error.max() <= 1e-7 * np.abs(reference).max()
        assert error[late].max() <= 1e-7 * np.abs(reference[late]).max()


def test_log_weight_reference_agrees_with_lgamma_and_cumulative_product() -> None:
    """The exact weights the fit is checked against (asymptotic series of ln Gamma ratios)
    agree with math.lgamma for j < 500 (a difference of two lgamma values ~ j ln j loses
    ~ j ln j ulps: 3e-12 at j = 2000) and with the cumulative product of gl_weights (which
    loses ~sqrt(j) ulps) up to j = 10^5."""
    from tde_control.control.fractional.bounded import _gl_weight_sign, _log_abs_gl_weight

    for order in BOUNDED_ORDERS:
        j = np.arange(32, 500, dtype=np.float64)
        lgamma = [math.lgamma(x - order) - math.lgamma(x + 1) - math.lgamma(-order) for x in j]
        # lgamma(500) ~ 2600: its ulp is 4.5e-13, so the lgamma side is good to ~2e-12.
        np.testing.assert_allclose(_log_abs_gl_weight(order, j), lgamma, rtol=0, atol=2.5e-12)
        weights = gl_weights(order, 100_000)
        big = np.arange(32, 100_000, dtype=np.float64)
        ours = _gl_weight_sign(order) * np.exp(_log_abs_gl_weight(order, big))
        np.testing.assert_allclose(ours, weights[32:], rtol=1e-12)


@pytest.mark.parametrize("order", BOUNDED_ORDERS)
def test_exponential_sum_meets_its_tolerance_on_the_weights_and_their_differences(
    order: float,
) -> None:
    """w~_j within 1e-10 of w_j (cumulative product, j < 10^6) and w~_j - w~_(j-1) within 1e-10
    of gl_weights(order + 1) (computed without cancellation), for j >= N0; 80-140 exponentials,
    all of the sign of w_j, the first of rate 0 (the lumped slow ones). The differences are
    checked for j < 20,000: subtracting two w~ of relative difference ~(1+r)/j loses
    ~j/(1+r) ulps (2e-11 there)."""
    fit = gl_tail_exponentials(order)
    assert fit.weight_error <= 1e-10 and fit.difference_error <= 1e-10
    assert 80 <= fit.rates.size <= 140
    assert fit.rates[0] == 0.0 and np.all(np.diff(fit.rates) > 0.0)
    assert np.all(np.sign(fit.coefficients) == np.sign(gl_weights(order, 2)[1]))
    n = 1_000_000
    rng = np.random.default_rng(12)
    j = np.unique(np.concatenate((np.arange(256, 6000), rng.integers(256, n, 3000))))
    np.testing.assert_allclose(fit.weights(j), gl_weights(order, n)[j], rtol=1.2e-10)
    j = j[(j > 256) & (j < 20_000)]
    differences = fit.weights(j) - fit.weights(j - 1)
    np.testing.assert_allclose(differences, gl_weights(order + 1.0, 20_000)[j], rtol=1e-10)


def test_exponential_sum_grows_with_horizon_and_accuracy_only_logarithmically() -> None:
    """M ~ ln(horizon) / step and step ~ 1 / ln(1/tol): a shorter horizon or a looser tolerance
    needs fewer exponentials; order 0 (the identity) none."""
    default = gl_tail_exponentials(-0.1).rates.size
    assert gl_tail_exponentials(-0.1, horizon=100_000).rates.size < default
    assert gl_tail_exponentials(-0.1, tolerance=1e-6).rates.size < default
    assert gl_tail_exponentials(-0.1, tolerance=1e-6).weight_error <= 1e-6
    assert gl_tail_exponentials(0.0).rates.size == 0


@pytest.mark.parametrize("order", BOUNDED_ORDERS)
def test_bounded_step_and_backward_difference_equal_direct_gl_sum(order: float) -> None:
    """Over 1500 samples (17 folds), J_k and (J_k - J_(k-1))/h equal the direct GL sums of
    orders r and r + 1 within 1e-9 of their scale."""
    rng = np.random.default_rng(13)
    h = 1e-3
    f = rng.standard_normal((1500, 3)) + np.array([0.0, 1.0, -3.0])
    op = BoundedGrunwaldLetnikov(order, h, n_channels=3)
    values, differences = [], []
    for row in f:
        values.append(op.step(row))
        differences.append(op.backward_difference())
    for result, r in ((np.array(values), order), (np.array(differences), order + 1.0)):
        expected = direct_gl(r, h, f)
        scale = np.max(np.abs(expected))
        np.testing.assert_allclose(result, expected, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("order", BOUNDED_ORDERS)
def test_bounded_closed_forms_of_power_functions_at_t1(order: float) -> None:
    """Same closed-form check as full memory: relative error <= 2 h at t = 1."""
    h = 1e-3
    result = run(BoundedGrunwaldLetnikov(order, h, n_channels=3), powers_on_grid(h))[-1]
    np.testing.assert_array_less(np.abs(result / closed_form_at_one(order) - 1.0), 2.0 * h)


def test_bounded_order_zero_is_the_identity() -> None:
    rng = np.random.default_rng(14)
    f = rng.standard_normal((800, 3))
    np.testing.assert_array_equal(run(BoundedGrunwaldLetnikov(0.0, 1e-3), f), f)


@pytest.mark.parametrize("order", [1e-9, -1e-12, 1e-17])
def test_bounded_tiny_orders_match_full_memory(order: float) -> None:
    """Orders near 0 (gamma near 1 in FOTSMC-PID): the tail fit holds (the difference weights
    come from the recurrence, not from lgamma near its pole at -1) and the operator matches
    full memory; found by the property test."""
    rng = np.random.default_rng(15)
    f = rng.standard_normal((1200, 3)) + 2.0
    bounded = run(BoundedGrunwaldLetnikov(order, 1e-3, n_channels=3), f)
    full = run(GrunwaldLetnikov(order, 1e-3, n_channels=3), f)
    np.testing.assert_allclose(bounded, full, rtol=0, atol=1e-12 * np.abs(full).max())
    assert gl_tail_exponentials(order).rates.size > 0


@pytest.mark.parametrize("order", [1e-18, -1e-300, 5e-324])
def test_bounded_orders_below_half_an_ulp_are_the_identity(order: float) -> None:
    """|r| (ln horizon + 1) < 2^-54: the tail is below half an ulp of w_0 x, an empty sum."""
    assert gl_tail_exponentials(order).rates.size == 0
    f = np.random.default_rng(16).standard_normal((600, 3))
    np.testing.assert_array_equal(run(BoundedGrunwaldLetnikov(order, 1e-3), f), f)


def test_bounded_memory_is_constant() -> None:
    """Buffers are fixed at construction: nbytes and every array shape stay the same after
    10,000 steps and after loading 100,000 samples (full memory grows)."""
    rng = np.random.default_rng(15)
    op = BoundedGrunwaldLetnikov(-0.1, 1e-3, n_channels=3)
    full = GrunwaldLetnikov(-0.1, 1e-3, n_channels=3)
    tracemalloc.start()
    nbytes, full_before = op.nbytes, full.nbytes
    for row in rng.standard_normal((10_000, 3)):
        op.step(row)
        full.step(row)
    assert op.nbytes == nbytes
    held = tracemalloc.get_traced_memory()[0]
    for row in rng.standard_normal((10_000, 3)):
        op.step(row)
    assert tracemalloc.get_traced_memory()[0] - held < 10_000  # no allocation that stays
    op.load(rng.standard_normal((100_000, 3)))
    assert op.nbytes == nbytes
    tracemalloc.stop()
    assert nbytes < 400_000
    assert full.nbytes > 8 * full_before


@pytest.mark.parametrize(("order", "caputo"), [(-0.1, False), (0.1, False), (0.1, True)])
def test_bounded_load_is_bit_identical_to_stepping(order: float, caputo: bool) -> None:
    """load(k samples) gives the state of k steps, bit for bit, at every kind of k: before the
    first fold, at and around folds (N0 + B = 320, then every B = 64), and later; stepping on
    afterwards stays identical."""
    rng = np.random.default_rng(16)
    x = rng.normal(size=(1700, 3)) + 0.5
    ks = (0, 1, 2, 3, 255, 256, 257, 319, 320, 321, 322, 383, 384, 385, 386, 1000, 1500)
    for k in ks:
        stepped = BoundedGrunwaldLetnikov(order, 1e-3, 3, caputo=caputo)
        loaded = BoundedGrunwaldLetnikov(order, 1e-3, 3, caputo=caputo)
        for row in x[:k]:
            stepped.step(row)
        loaded.step(x[5])  # load replaces whatever was there
        loaded.load(x[:k])
        assert loaded.n_samples == k
        np.testing.assert_array_equal(loaded.value, stepped.value)
        np.testing.assert_array_equal(loaded.backward_difference(), stepped.backward_difference())
        for row in x[k : k + 200]:
            np.testing.assert_array_equal(loaded.step(row), stepped.step(row))
            np.testing.assert_array_equal(
                loaded.backward_difference(), stepped.backward_difference()
            )
    with pytest.raises(ValueError, match=r"shape \(k, 3\)"):
        loaded.load(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="finite"):
        loaded.load(np.full((4, 3), np.nan))


def test_bounded_reset_is_bit_identical_to_a_new_operator() -> None:
    """Determinism: after reset() (also for Caputo, which recaptures f(0)) the outputs equal a
    fresh operator's bit for bit, and two operators fed the same samples agree bit for bit."""
    rng = np.random.default_rng(17)
    for caputo in (False, True):
        op = BoundedGrunwaldLetnikov(-0.1, 1e-3, 3, caputo=caputo)
        run(op, rng.standard_normal((2000, 3)) + 5.0)
        op.reset()
        assert op.n_samples == 0
        np.testing.assert_array_equal(op.value, np.zeros(3))
        np.testing.assert_array_equal(op.backward_difference(), np.zeros(3))
        g = rng.standard_normal((1000, 3))
        fresh = BoundedGrunwaldLetnikov(-0.1, 1e-3, 3, caputo=caputo)
        np.testing.assert_array_equal(
            run_backward_differences(op, g), run_backward_differences(fresh, g)
        )
        np.testing.assert_array_equal(op.value, fresh.value)


def test_bounded_caputo_is_rl_of_f_minus_f0() -> None:
    rng = np.random.default_rng(18)
    f = rng.standard_normal((700, 3)) + np.array([4.0, -2.0, 0.5])
    caputo = run(BoundedGrunwaldLetnikov(0.1, 1e-3, 3, caputo=True), f)
    shifted = run(BoundedGrunwaldLetnikov(0.1, 1e-3, 3), f - f[0])
    np.testing.assert_allclose(caputo, shifted, rtol=1e-13, atol=1e-12)
    constant = run(BoundedGrunwaldLetnikov(0.1, 1e-3, 3, caputo=True), np.full((700, 3), 2.5))
    np.testing.assert_array_equal(constant, 0.0)


def test_bounded_properties_and_returned_arrays_are_copies() -> None:
    op = BoundedGrunwaldLetnikov(-0.1, 1e-3, n_channels=2, caputo=True, window=128, block=32)
    assert (op.order, op.h, op.n_channels, op.caputo, op.window, op.block) == (
        -0.1, 1e-3, 2, True, 128, 32,
    )  # fmt: skip
    assert op.n_exponentials == op.exponential_sum.rates.size
    assert "window=128" in repr(op) and "block=32" in repr(op)
    first = op.step([1.0, 2.0])
    first[:] = 99.0
    op.value[:] = -99.0
    np.testing.assert_array_equal(op.value, np.zeros(2))  # Caputo: f - f(0) = 0 at k = 0
    assert op.n_samples == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"order": 1.0}, r"order must be in \(-1, 1\) for bounded memory"),
        ({"order": -1.0}, r"order must be in \(-1, 1\)"),
        ({"order": 1.5}, r"order must be in \(-1, 1\)"),
        ({"order": math.nan}, r"order must be a finite real number"),
        ({"h": 0.0}, r"h must be a finite real number > 0"),
        ({"n_channels": 0}, r"n_channels must be an integer >= 1"),
        ({"caputo": "yes"}, r"caputo must be a bool"),
        ({"window": 16}, r"window must be an integer >= 32"),
        ({"block": 0}, r"block must be an integer >= 1"),
        ({"tolerance": 0.1}, r"tolerance must be in \[1e-14, 1e-2\)"),
        ({"tolerance": 1e-16}, r"tolerance must be in"),
        ({"horizon": 256}, r"horizon must be an integer >= 257"),
    ],
)
def test_bounded_invalid_arguments_raise_config_error(kwargs: dict, match: str) -> None:
    arguments = {"order": 0.5, "h": 1e-3, **kwargs}
    with pytest.raises(ConfigError, match=match):
        BoundedGrunwaldLetnikov(**arguments)


@pytest.mark.parametrize(
    ("sample", "match"),
    [
        ([1.0, 2.0], r"shape \(3,\), got shape \(2,\)"),
        ([1.0, math.nan, 3.0], r"sample must be finite"),
        (["a", "b", "c"], r"sample must be numeric"),
    ],
)
def test_bounded_invalid_samples_raise_and_leave_state_unchanged(
    sample: object, match: str
) -> None:
    op = BoundedGrunwaldLetnikov(0.5, 1e-3, n_channels=3)
    reference = BoundedGrunwaldLetnikov(0.5, 1e-3, n_channels=3)
    op.step([1.0, 2.0, 3.0])
    reference.step([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=match):
        op.step(sample)
    assert op.n_samples == 1
    np.testing.assert_array_equal(op.step([1.0, 2.0, 3.0]), reference.step([1.0, 2.0, 3.0]))


def test_fractional_memory_registry_and_factory() -> None:
    assert dict(FRACTIONAL_MEMORIES) == {
        "full": GrunwaldLetnikov, "bounded": BoundedGrunwaldLetnikov,
    }  # fmt: skip
    full = fractional_operator("full", -0.1, 1e-3, 3, initial_capacity=64)
    assert isinstance(full, GrunwaldLetnikov) and full.capacity == 64
    bounded = fractional_operator("bounded", 0.1, 1e-3, 6, caputo=True)
    assert isinstance(bounded, BoundedGrunwaldLetnikov) and bounded.caputo
    with pytest.raises(ConfigError, match=r"fractional memory 'short' is unknown; valid: full"):
        fractional_operator("short", 0.1, 1e-3)


# --- the laws with fractional_memory = bounded vs full -----------------------------------------


@pytest.mark.parametrize("law", list(LAW_OPERATORS))
def test_laws_select_the_operator_by_fractional_memory(law: str) -> None:
    """The default configuration (config/controllers.yaml) is bounded; full selects the
    reference; any other value is rejected with the allowed ones."""
    from tde_control.control.laws import make_law

    assert make_law(law).params["fractional_memory"] == "bounded"
    assert isinstance(make_law(law)._gl, BoundedGrunwaldLetnikov)
    full = make_law(law, overrides={"fractional_memory": "full"})
    assert isinstance(full._gl, GrunwaldLetnikov)
    with pytest.raises(ConfigError, match=rf"{law}\.fractional_memory = 'short'.*full, bounded"):
        make_law(law, overrides={"fractional_memory": "short"})


@pytest.mark.parametrize("law", list(LAW_OPERATORS))
def test_laws_with_bounded_memory_command_the_torques_of_full_memory(law: str) -> None:
    """Closed loop, 2 s, Stribeck friction: the commanded torques of bounded and full memory
    differ by at most 1e-6 N m (measured: <= 3e-9 N m over 3 s, on torques of up to 1e5 N m
    at the RL start-up), and the joint positions by at most 1e-12 rad."""
    from tde_control.experiments.sim import simulate

    full = simulate(law, "stribeck", 2.0, overrides={"fractional_memory": "full"})
    bounded = simulate(law, "stribeck", 2.0, overrides={"fractional_memory": "bounded"})
    assert full.success and bounded.success
    assert np.max(np.abs(bounded.tau_cmd - full.tau_cmd)) <= 1e-6
    assert np.max(np.abs(bounded.q - full.q)) <= 1e-12
