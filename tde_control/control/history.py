"""Fixed-capacity history of the tracking error, to seed a law switched in mid-run.

A law switched in (or re-initialised after a state timeout) is seeded with the error history
since the start of the run (``ControlLaw.seed``), so that its integral and fractional memories
are those it would have had. Kept in full, that history grows by 24 bytes a sample, 86 MB an
hour at 1 kHz; this ring keeps the most recent ``capacity`` samples in memory allocated (and
touched) once, so the controller's memory stays constant (docs/reliability.md, long runs). A
switch after more than ``capacity`` samples is seeded from the last ``capacity`` only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tde_control.errors import ConfigError

__all__ = ["ErrorHistory"]


class ErrorHistory:
    """The last ``capacity`` error samples of ``n_channels`` channels, oldest first on read.

    Examples
    --------
    >>> h = ErrorHistory(3, n_channels=1)
    >>> for k in range(5):
    ...     h.append(np.array([float(k)]))
    >>> h.samples().ravel().tolist(), len(h), h.dropped
    ([2.0, 3.0, 4.0], 3, 2)
    """

    def __init__(self, capacity: int, n_channels: int = 3) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ConfigError(f"history capacity {capacity!r} must be an integer >= 1 (samples)")
        self.capacity = capacity
        self._buffer = np.empty((capacity, n_channels))
        self._buffer.fill(0.0)  # touch every page now: the resident size does not grow later
        self._count = 0  # samples appended since the last clear()

    def __len__(self) -> int:
        return min(self._count, self.capacity)

    @property
    def appended(self) -> int:
        """Samples appended since :meth:`clear` (held or not)."""
        return self._count

    @property
    def dropped(self) -> int:
        """Samples appended since :meth:`clear` that are no longer held (the oldest)."""
        return max(0, self._count - self.capacity)

    @property
    def nbytes(self) -> int:
        return self._buffer.nbytes

    def clear(self) -> None:
        self._count = 0

    def append(self, e: NDArray[np.float64]) -> None:
        self._buffer[self._count % self.capacity] = e
        self._count += 1

    def samples(self) -> NDArray[np.float64]:
        """The held samples, oldest first (a new array)."""
        if self._count <= self.capacity:
            return self._buffer[: self._count].copy()
        start = self._count % self.capacity
        return np.concatenate((self._buffer[start:], self._buffer[:start]))
