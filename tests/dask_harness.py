"""A real Dask cluster for tests: a ``LocalCluster`` of process workers on 127.0.0.1 only."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

from dask.distributed import Client, LocalCluster


@contextlib.contextmanager
def loopback_cluster(n_workers: int = 2) -> Iterator[LocalCluster]:
    """``n_workers`` spawned worker processes of one thread each; scheduler on a free port.

    Started as someone else's cluster would be (not by :mod:`sim.experiments.executor`): the
    workers get Dask's own pre-spawn environment only, not the executor's thread settings.
    """
    with LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,  # no dashboard; its health/metrics routes:
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # loopback, free port
        silence_logs=logging.ERROR,
    ) as cluster:
        yield cluster


def worker_pids(cluster: LocalCluster) -> set[int]:
    """The process ids of the cluster's worker processes."""
    import os

    with Client(cluster, set_as_default=False) as client:
        return set(client.run(os.getpid).values())
