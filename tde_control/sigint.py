"""Ctrl-C held across a step that an interrupt must not cut, then raised.

``tde sweep`` and ``tde tune`` end on Ctrl-C with one line and their finished work kept; a few
steps break when a KeyboardInterrupt is raised inside them: Optuna's journal writes (its file
lock, one between its rename and unlink of the lock file ended ``tde tune`` with a
FileNotFoundError and exit 1) and Dask's blocking calls (``distributed.utils.sync``: an interrupt
in it can make tornado log a NameError traceback, cluster.completed). Inside
:func:`sigint_held` a SIGINT is noted, and raised as KeyboardInterrupt when the block ends.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["sigint_held", "sigint_noted"]


@contextmanager
def sigint_noted() -> Iterator[list[int]]:
    """Note, not raise, a SIGINT inside the block: the list yielded gets one entry per SIGINT.
    Only where Python's own SIGINT handler is installed, in the main thread; elsewhere the
    interrupt is left as it is (and the list stays empty)."""
    caught: list[int] = []
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield caught
        return
    signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        yield caught
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@contextmanager
def sigint_held() -> Iterator[None]:
    """Hold a SIGINT until the block ends, then raise KeyboardInterrupt (:func:`sigint_noted`)."""
    with sigint_noted() as caught:
        yield
    if caught:
        raise KeyboardInterrupt
