"""The Dask cluster of ``tde sweep`` and ``tde tune``: an existing scheduler, or an embedded one.

Either ``scheduler="tcp://HOST:PORT"`` (a cluster started with ``dask scheduler`` / ``dask
worker``), checked to be reachable before anything is written, or an embedded
``LocalCluster`` on 127.0.0.1 with ``workers`` single-threaded worker processes (default: one
per core) and no dashboard, closed by the caller with :func:`disconnect`.

Ctrl-C reaches every process of the terminal's group: the embedded cluster's worker processes
are started with SIGINT ignored, so only this process answers it (one line, exit 130), and
:func:`disconnect` after an interruption closes the cluster without the workers' and the
scheduler's log noise (their cancelled tasks and closed connections are the expected end).
:func:`completed` waits for the tasks' results so that a Ctrl-C lands in this package's code,
never inside Dask's ``sync``.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress
from typing import Any

from tde_control.errors import ConfigError

__all__ = ["check_reachable", "check_workers", "completed", "connect", "disconnect"]

CLOSE_TIMEOUT_S = 1.0


def check_reachable(address: str, timeout: float = 3.0) -> None:
    """One line, before any file is written, if nothing listens at ``tcp://host:port``."""
    if not address.startswith("tcp://"):
        raise ConfigError(f"--scheduler {address!r}: need tcp://HOST:PORT")
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as err:
        raise ConfigError(f"--scheduler {address}: unreachable ({err})") from None


def check_workers(workers: int | None) -> None:
    """A ConfigError unless ``workers`` is None or an integer >= 1."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ConfigError(f"--workers {workers!r}: need an integer >= 1")


def connect(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """A ``distributed.Client`` and the embedded ``LocalCluster`` (None for a given scheduler)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler, timeout=10), None
    n = workers or os.cpu_count() or 1
    with _children_ignore_sigint():
        # Workers log errors only: their warnings are the expected noise of a batched run
        # (an event loop busy in numpy, a task cancelled by Ctrl-C), not news for the user.
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.ERROR,
        )  # fmt: skip
    return Client(cluster), cluster


def completed(futures: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
    """``(future, result)`` of each of ``futures`` as it finishes; a task's error is raised.

    The results are fetched on the client's event loop (``as_completed(with_results=True)``)
    and this thread only waits on a condition, so a KeyboardInterrupt is raised here. Waiting
    with ``future.result()`` instead goes through ``distributed.utils.sync``, whose Ctrl-C path
    (distributed 2026.11) cancels a future it may not have created yet: tornado then logs a
    ``NameError`` traceback on stderr (in 8 of 300 interrupts of a ``result()`` call, and once
    in CI under ``tde tune``), not the one line an interrupted command prints."""
    from distributed import as_completed

    yield from as_completed(futures, with_results=True)


@contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """SIGINT ignored while the worker processes start: they inherit it (Python keeps an
    ignored SIGINT ignored), this process gets its handler back."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def disconnect(client: Any, cluster: Any, *, interrupted: bool = False) -> None:
    """Close the client and the embedded cluster (None: nothing to close); after an
    interruption quietly and within about :data:`CLOSE_TIMEOUT_S` each."""
    if interrupted:
        for name in ("distributed", "tornado", "asyncio"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        # The workers first, at once: a worker deep in a simulation answers no close request
        # before its task ends (seconds), and a task cancelled under a live worker logs a
        # warning. What they were computing is lost; what finished is on disk already.
        if cluster is not None:
            for child in multiprocessing.active_children():  # the embedded workers
                child.kill()
        for part in (cluster, client):
            if part is not None:
                with suppress(TimeoutError, OSError):
                    part.close(timeout=CLOSE_TIMEOUT_S)
        return
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()
