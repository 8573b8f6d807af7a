"""The Dask cluster of ``tde sweep`` and ``tde tune``: an existing scheduler, or an embedded one.

Either ``scheduler="tcp://HOST:PORT"`` (a cluster started with ``dask scheduler`` / ``dask
worker``), checked to be reachable before anything is written, or an embedded
``LocalCluster`` on 127.0.0.1 with ``workers`` single-threaded worker processes (default: one
per core) and no dashboard, closed by the caller with the client.
"""

from __future__ import annotations

import os
import socket
from typing import Any

from tde_control.errors import ConfigError

__all__ = ["check_reachable", "check_workers", "connect"]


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
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    )  # fmt: skip
    return Client(cluster), cluster
