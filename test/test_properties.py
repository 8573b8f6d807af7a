"""Property tests of the numerical core (hypothesis): finite in, finite out or a clear error.

- every law, from any finite state and reference, returns a finite torque or raises one of our
  errors (never NaN silently);
- the fractional operators (full and bounded memory) and the acceleration estimators never
  produce NaN from finite input.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tde_control.control.differentiator import make_accel_estimator
from tde_control.control.fractional import FRACTIONAL_MEMORIES, fractional_operator
from tde_control.control.laws import LAWS, make_law
from tde_control.control.trajectory import Reference
from tde_control.errors import TdeControlError

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
vec3 = st.lists(finite, min_size=3, max_size=3).map(np.array)
angles = st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3).map(np.array)


@settings(max_examples=40, deadline=None)
@given(
    law=st.sampled_from(sorted(LAWS)),
    samples=st.lists(st.tuples(angles, vec3, angles, vec3, vec3, vec3), min_size=1, max_size=6),
)
def test_any_finite_state_and_reference_gives_a_finite_torque(law, samples):
    controller = make_law(law)
    for q, qd, ref_q, ref_qd, ref_qdd, tau_prev in samples:
        try:
            tau = controller.step(q, qd, Reference(ref_q, ref_qd, ref_qdd), tau_prev)
        except TdeControlError:
            return  # a clear, documented error is an allowed outcome
        assert tau.shape == (3,)
        assert np.all(np.isfinite(tau)), (law, q, qd, tau)


@settings(max_examples=60, deadline=None)
@given(
    memory=st.sampled_from(sorted(FRACTIONAL_MEMORIES)),
    order=st.floats(-1.5, 1.5, allow_nan=False),
    caputo=st.booleans(),
    xs=st.lists(vec3, min_size=1, max_size=40),
)
def test_fractional_operators_stay_finite(memory, order, caputo, xs):
    try:
        op = fractional_operator(memory, order, 1e-3, 3, caputo=caputo)
    except TdeControlError as err:  # the clear error: bounded memory covers orders in (-1, 1)
        assert memory == "bounded" and not -1.0 < order < 1.0, err
        return
    for x in xs:
        assert np.all(np.isfinite(op.step(x)))
        assert np.all(np.isfinite(op.backward_difference()))


@settings(max_examples=60, deadline=None)
@given(
    source=st.sampled_from(["backdiff", "soed"]),
    signal=st.lists(st.tuples(vec3, vec3), min_size=1, max_size=40),
)
def test_acceleration_estimators_stay_finite(source, signal):
    est = make_accel_estimator(source, 1e-3)
    est.reset(signal[0][0], signal[0][1])
    for q, qd in signal:
        assert np.all(np.isfinite(est.update(q, qd)))
