"""The compiler of the numeric kernels: numba, nopython mode (issue 22).

One setting for every compiled kernel, the plant's (:mod:`sim_plant.puma560`,
:mod:`sim_plant.friction`, :mod:`sim_plant.simulator`, :mod:`sim_plant.batch`) and the control
laws' (:mod:`tde_control.control.laws.fotsmc_pid`, :mod:`tde_control.control.laws.fotsmc`) and
the engine's running metrics and step check (:mod:`tde_control.experiments.running_metrics`,
:mod:`tde_control.experiments.batch`): no fast-math, so the compiled code does the arithmetic
of the Python source in its order (no reassociation, no fused multiply-add) and calls the C
library's ``sin``, ``cos``, ``exp``, ``pow`` and ``tanh`` as ``math`` does; a division by zero
gives inf or NaN as numpy does (the callers check finiteness) instead of raising.

Compiled functions are cached on disk, so only the first process after a change of a kernel
compiles it (a few seconds). numba keys a cached function by the source of its own file only:
a kernel that calls one of another file (``rk4_step`` calls ``forward_acceleration``) would keep
running the old callee after that file changed. The cache therefore lives in a directory named
by a hash of every kernel file (:data:`KERNEL_FILES`, :func:`kernel_cache_dir`): a change of any
of them starts a fresh cache. ``NUMBA_CACHE_DIR``, when set, is the parent of that directory;
otherwise it is this package's ``__pycache__`` (or, where that is not writable, the user's
cache directory).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

import numba
import numpy as np

__all__ = ["KERNEL_FILES", "flat", "jit", "kernel_cache_dir"]

_ROOT = Path(__file__).resolve().parent.parent  # holds the tde_control and sim_plant packages

#: The files that define compiled kernels, relative to the directory of the two packages.
KERNEL_FILES = (
    "sim_plant/puma560.py",
    "sim_plant/friction.py",
    "sim_plant/simulator.py",
    "sim_plant/batch.py",
    "tde_control/control/laws/fotsmc_pid.py",
    "tde_control/control/laws/fotsmc.py",
    "tde_control/experiments/running_metrics.py",
    "tde_control/experiments/batch.py",
    "tde_control/compiled.py",
)


def kernel_cache_dir(parent: Path, sources: Iterable[Path]) -> Path:
    """The cache directory of the kernels defined in ``sources``: ``parent`` /
    ``kernels-<hash>``, the hash (SHA-256, 16 hex digits) of the files' names and contents."""
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return parent / f"kernels-{digest.hexdigest()[:16]}"


def _default_parent() -> Path:
    if numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR)
    here = Path(__file__).resolve().parent / "__pycache__"
    try:
        here.mkdir(exist_ok=True)
        if os.access(here, os.W_OK):
            return here
    except OSError:
        pass
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tde_control"


numba.config.CACHE_DIR = str(
    kernel_cache_dir(_default_parent(), (_ROOT / name for name in KERNEL_FILES))
)

jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@jit
def flat(x):  # type: ignore[no-untyped-def]
    """``x`` as a C-contiguous 1-D array (the array itself when it is one already): how a law's
    kernel reads states of shape (n,) or (B, n), strided views included, element by element."""
    return np.ascontiguousarray(x).reshape(x.size)
