"""The controller's error history (tde_control.control.history): a ring of fixed memory."""

import numpy as np
import pytest

from tde_control.control.history import ErrorHistory
from tde_control.errors import ConfigError


def test_holds_everything_until_full_then_the_most_recent_in_order() -> None:
    h = ErrorHistory(100)
    rows = np.arange(250 * 3, dtype=float).reshape(250, 3)
    for k, row in enumerate(rows):
        h.append(row)
        n = min(k + 1, 100)
        if k in (0, 57, 99, 100, 101, 199, 249):
            np.testing.assert_array_equal(h.samples(), rows[k + 1 - n : k + 1])
            assert len(h) == n and h.appended == k + 1 and h.dropped == k + 1 - n


def test_memory_is_allocated_once_and_samples_are_copies() -> None:
    h = ErrorHistory(1000)
    nbytes = h.nbytes
    assert nbytes == 1000 * 3 * 8
    for k in range(5000):
        h.append(np.full(3, float(k)))
    assert h.nbytes == nbytes
    out = h.samples()
    out[:] = -1.0
    assert h.samples()[0, 0] == 4000.0


def test_clear_starts_a_new_run() -> None:
    h = ErrorHistory(10)
    for k in range(25):
        h.append(np.full(3, float(k)))
    h.clear()
    assert len(h) == 0 and h.samples().shape == (0, 3) and h.dropped == 0
    h.append(np.ones(3))
    np.testing.assert_array_equal(h.samples(), np.ones((1, 3)))


@pytest.mark.parametrize("capacity", [0, -5, 2.5, True])
def test_invalid_capacity_is_a_config_error(capacity) -> None:
    with pytest.raises(ConfigError, match="capacity"):
        ErrorHistory(capacity)
