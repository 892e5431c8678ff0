"""Median per-call time of a function, measured in batches so timer overhead stays negligible."""

from __future__ import annotations

import socket
import statistics
import time
from collections.abc import Callable


def median_us(fun: Callable[[], object], batch: int = 200, batches: int = 50) -> float:
    """Median over ``batches`` of the mean time of one call in a batch of ``batch`` calls [µs]."""
    fun()  # warm caches and lazy imports
    samples = []
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(batch):
            fun()
        samples.append((time.perf_counter() - start) / batch * 1e6)
    return statistics.median(samples)


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (for a backend the bench starts)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values`` by nearest rank."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]
