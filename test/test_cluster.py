"""What ``tde sweep`` and ``tde tune`` share to end cleanly on Ctrl-C: the Dask wait of
tde_control/experiments/cluster.py and the held SIGINT of tde_control/sigint.py."""

from __future__ import annotations

import os
import signal
import threading
import time

import distributed.utils
import pytest
from child_signals import python_sigint_handler  # test/child_signals.py
from distributed import Client

from tde_control.experiments.cluster import completed
from tde_control.sigint import sigint_held


@pytest.fixture(scope="module")
def client():
    with Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as c:
        yield c


@pytest.fixture
def main_thread_syncs(monkeypatch) -> list[str]:
    """The names of the functions this (main) thread ran through ``distributed.utils.sync``,
    the wait whose Ctrl-C path logs a NameError (cluster.completed)."""
    calls: list[str] = []
    original = distributed.utils.sync

    def recording(loop, func, *args, **kwargs):
        if threading.current_thread() is threading.main_thread():
            calls.append(getattr(func, "__name__", repr(func)))
        return original(loop, func, *args, **kwargs)

    monkeypatch.setattr(distributed.utils, "sync", recording)
    return calls


def _square(x: int) -> int:
    return x * x


def _fail(x: int) -> int:
    raise ValueError(f"task {x} failed")


def test_completed_gives_every_result_and_waits_outside_dask_sync(client, main_thread_syncs):
    futures = {client.submit(_square, i, pure=False): i for i in range(6)}
    got = {futures[future]: result for future, result in completed(futures)}
    assert got == {i: i * i for i in range(6)}
    assert main_thread_syncs == []
    # The recording sees what the waits it replaces do: result() goes through sync.
    next(iter(futures)).result()
    assert main_thread_syncs != []


def test_completed_raises_a_tasks_error(client):
    futures = [client.submit(_square, 2, pure=False), client.submit(_fail, 3, pure=False)]
    with pytest.raises(ValueError, match="task 3 failed"):
        for _ in completed(futures):
            pass


def test_a_sigint_inside_sigint_held_is_raised_when_the_block_ends():
    """The block runs to its end through a SIGINT; the KeyboardInterrupt comes after it, and
    Python's own handler is back (a block without a SIGINT raises nothing)."""
    finished = []
    with python_sigint_handler():  # (a background job starts with SIGINT ignored)
        with pytest.raises(KeyboardInterrupt), sigint_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs in this (main) thread
            finished.append(True)
        assert finished == [True]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        with sigint_held():
            pass
