"""The compiler of the numeric kernels: numba, nopython mode (issue 22), loaded when a run
needs it (issue 29).

One setting for every compiled kernel, the plant's (:mod:`sim_plant.puma560`,
:mod:`sim_plant.friction`, :mod:`sim_plant.simulator`, :mod:`sim_plant.batch`) and the control
laws' (:mod:`tde_control.control.laws.fotsmc_pid`, :mod:`tde_control.control.laws.fotsmc`) and
the engine's running metrics and step check (:mod:`tde_control.experiments.running_metrics`,
:mod:`tde_control.experiments.batch`): no fast-math, so the compiled code does the arithmetic
of the Python source in its order (no reassociation, no fused multiply-add) and calls the C
library's ``sin``, ``cos``, ``exp``, ``pow`` and ``tanh`` as ``math`` does; a division by zero
gives inf or NaN as numpy does (the callers check finiteness) instead of raising.

Until :func:`compile_kernels` a kernel runs as the Python function it is, bit for bit the same
(numba is not even imported: a short run, a test or a node's start does not pay its ~0.8 s of
import and loading); the batched engine compiles for runs of :data:`COMPILE_AFTER_STEPS` steps
and more, the nodes in the background from their start (:func:`compile_kernels_in_background`).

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

import functools
import hashlib
import os
import threading
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "COMPILE_AFTER_STEPS",
    "KERNEL_FILES",
    "Kernel",
    "compile_kernels",
    "compile_kernels_in_background",
    "flat",
    "jit",
    "kernel_cache_dir",
    "kernels_compiled",
    "kernels_state",
    "numba_module",
    "wait_for_kernels",
]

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

#: A run of at least this many steps (runs x steps in a batch) makes the engine compile the
#: kernels before it starts: below it the kernels run as Python, which costs less than loading
#: numba and the cached machine code (about 0.8 s a process; docs/PERFORMANCE.md, start-up).
COMPILE_AFTER_STEPS = 500


def kernel_cache_dir(parent: Path, sources: Iterable[Path]) -> Path:
    """The cache directory of the kernels defined in ``sources``: ``parent`` /
    ``kernels-<hash>``, the hash (SHA-256, 16 hex digits) of the files' names and contents."""
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return parent / f"kernels-{digest.hexdigest()[:16]}"


def _default_parent(numba: Any) -> Path:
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


@functools.cache
def numba_module() -> Any:
    """numba, imported and its cache directory set on first use (the import costs ~0.3 s)."""
    import numba

    numba.config.CACHE_DIR = str(
        kernel_cache_dir(_default_parent(numba), (_ROOT / name for name in KERNEL_FILES))
    )
    return numba


_KERNELS: list[Kernel] = []
_compiled = False  # whether compile_kernels has run in this process
_lock = threading.Lock()


class Kernel:
    """A numeric kernel: its Python function until :func:`compile_kernels`, then the same
    source compiled by numba (nopython, cached). The two give the same bits (no fast-math:
    the compiled code does the source's arithmetic in its order and calls the C library's
    ``sin``, ``cos``, ``exp``, ``pow`` and ``tanh`` as ``math`` does; test/test_compiled.py), so
    a process that switches mid-run changes nothing but the speed.

    A kernel that calls another one by its global name is compiled with the other's numba
    function (``_numba_type_``: numba types this object as that dispatcher)."""

    def __init__(self, py_func: Callable[..., Any]) -> None:
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self._dispatcher: Any = None
        self._example: tuple[Any, ...] | None = None  # the arguments of the first call
        self._impl: Callable[..., Any] = self._record
        _KERNELS.append(self)
        if _compiled:
            self._impl = self.dispatcher

    def _record(self, *args: Any) -> Any:
        """The first call as Python: its arguments' types are what :func:`compile_kernels`
        loads the machine code for."""
        self._example = args
        self._impl = self.py_func
        return self.py_func(*args)

    @property
    def dispatcher(self) -> Any:
        """The numba function of this kernel (created on first use, not compiled yet)."""
        if self._dispatcher is None:
            self._dispatcher = numba_module().njit(cache=True, nogil=True, error_model="numpy")(
                self.py_func
            )
        return self._dispatcher

    @property
    def _numba_type_(self) -> Any:
        return numba_module().typeof(self.dispatcher)

    def __call__(self, *args: Any) -> Any:
        return self._impl(*args)


def jit(py_func: Callable[..., Any]) -> Kernel:
    """Mark ``py_func`` as a kernel (:class:`Kernel`)."""
    return Kernel(py_func)


def kernels_compiled() -> bool:
    """Whether the kernels run compiled in this process."""
    return _compiled


def compile_kernels() -> None:
    """Run every kernel compiled from now on in this process: numba imported and, for each
    kernel already called, its machine code for the types of that call loaded from the cache
    (or compiled) before the kernel switches to it; others compile on their first call.
    Idempotent; thread-safe (a kernel switches only once its code is loaded, so a call from
    another thread meanwhile runs the Python function)."""
    global _compiled
    with _lock:
        if _compiled:
            return
        numba = numba_module()
        for kernel in list(_KERNELS):
            dispatcher = kernel.dispatcher
            if kernel._example is not None:
                dispatcher.compile(tuple(numba.typeof(a) for a in kernel._example))
                kernel._example = None  # (its arrays need not be kept)
            kernel._impl = dispatcher
        _compiled = True


_background: threading.Thread | None = None


def compile_kernels_in_background() -> None:
    """:func:`compile_kernels` in a thread of its own: a node is ready at once and steps with
    the Python kernels (the same bits, slower) until the compiled ones are loaded (~0.8 s)."""
    global _background
    with _lock:
        if _compiled or _background is not None:
            return
        _background = threading.Thread(
            target=compile_kernels, name="tde_control-compile", daemon=True
        )
        _background.start()


def compiling_in_background() -> bool:
    """Whether :func:`compile_kernels_in_background`'s thread is still loading numba."""
    return _background is not None and _background.is_alive()


def wait_for_kernels(timeout: float | None = None) -> bool:
    """Wait for :func:`compile_kernels_in_background` (if started); whether the kernels are
    compiled now. A node calls it before it exits, so that the interpreter does not end while
    numba is loading in that thread."""
    if _background is not None:
        _background.join(timeout)
    return _compiled


def kernels_state() -> str:
    """How this process runs its kernels: ``compiled``, ``loading`` (numba being loaded in the
    background, the Python kernels meanwhile) or ``python``; a node reports it on
    ``/diagnostics`` as ``kernels``."""
    if _compiled:
        return "compiled"
    return "loading" if compiling_in_background() else "python"


@jit
def flat(x):  # type: ignore[no-untyped-def]
    """``x`` as a C-contiguous 1-D array (the array itself when it is one already): how a law's
    kernel reads states of shape (n,) or (B, n), strided views included, element by element."""
    return np.ascontiguousarray(x).reshape(x.size)
