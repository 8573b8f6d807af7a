"""Reference trajectories (tde_control.control.trajectory): closed forms, analytic derivatives."""

import numpy as np
import pytest

from tde_control.control.trajectory import (
    HoldTrajectory,
    PaperTrajectory,
    SinusoidTrajectory,
    make_trajectory,
)
from tde_control.errors import ConfigError


def test_paper_trajectory_closed_form():
    """Paper section 6: qd1 = qd3 = 0.2cos(0.7t) + 0.2cos(0.5t-0.2), qd2 = 0.2cos(0.5t-0.2) - ..."""
    tr = PaperTrajectory()
    for t in (0.0, 1.3, 7.9, 20.0):
        a, b = 0.2 * np.cos(0.7 * t), 0.2 * np.cos(0.5 * t - 0.2)
        np.testing.assert_allclose(tr.evaluate(t).q, [a + b, b - a, a + b], rtol=1e-15)


@pytest.mark.parametrize(
    "traj",
    [
        PaperTrajectory(),
        SinusoidTrajectory(amplitude=(0.1, 0.2, 0.3), omega=(1.0, 2.0, 0.5), phase=(0, 1, 2)),
        HoldTrajectory(position=(0.1, -0.2, 0.3)),
    ],
)
def test_derivatives_match_finite_differences(traj):
    eps = 1e-5
    for t in (0.3, 4.0, 13.7):
        r = traj.evaluate(t)
        lo, hi = traj.evaluate(t - eps), traj.evaluate(t + eps)
        np.testing.assert_allclose((hi.q - lo.q) / (2 * eps), r.qd, atol=1e-9)
        np.testing.assert_allclose((hi.qd - lo.qd) / (2 * eps), r.qdd, atol=1e-9)


def test_factory_and_errors():
    assert make_trajectory("paper").name == "paper"
    hold = make_trajectory("hold", position=(1, 2, 3))
    np.testing.assert_array_equal(hold.evaluate(5).q, [1, 2, 3])
    with pytest.raises(ConfigError, match="valid: hold, paper, sinusoid"):
        make_trajectory("spline")
    with pytest.raises(ConfigError, match="position"):
        HoldTrajectory(position=(0.0, np.inf, 0.0))
    with pytest.raises(ConfigError, match="differ in length"):
        SinusoidTrajectory(amplitude=(1.0, 2.0))
