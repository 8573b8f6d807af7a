"""The compiler of the plants' numeric kernels: numba, nopython mode (issue 22).

One setting for every compiled kernel (:mod:`sim_plant.puma560`, :mod:`sim_plant.friction`,
:mod:`sim_plant.simulator`, :mod:`sim_plant.batch`): no fast-math, so the compiled code does the
arithmetic of the Python source in its order (no reassociation, no fused multiply-add) and calls
the C library's ``sin``, ``cos`` and ``exp`` as ``math`` does; a division by zero gives inf or
NaN as numpy does (the callers check finiteness) instead of raising. Compiled functions are
cached on disk beside the sources (``__pycache__``, or ``NUMBA_CACHE_DIR``), so only the first
import after a change of a kernel compiles it (a few seconds).
"""

from __future__ import annotations

import numba

__all__ = ["jit"]

jit = numba.njit(cache=True, nogil=True, error_model="numpy")
