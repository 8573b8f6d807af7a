"""What the tests that send SIGINT share (test_interrupts, test_sweep, test_tune, test_cluster).

A background job of a non-interactive shell starts with SIGINT ignored, and so does every
process it starts: Python then installs no KeyboardInterrupt handler, and a Ctrl-C sent by a
test would be ignored where a terminal's is not (the suite run as ``make test &`` failed every
SIGINT test that way).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


def interruptible() -> None:
    """``preexec_fn`` of a child the test interrupts: SIGINT to its default before exec, so
    that Python installs its KeyboardInterrupt handler, as in a terminal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextmanager
def python_sigint_handler() -> Iterator[None]:
    """Python's own SIGINT handler in this process for the block (then the previous one)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
