"""What the backend and the camera node do alike as processes: log to stderr, stop on a signal."""

from __future__ import annotations

import logging
import signal
import sys
import threading
from collections.abc import Callable

log = logging.getLogger(__name__)


def configure_logging(level: str) -> None:
    """Log records at ``level`` and above to stderr, with time, level and logger name."""
    logging.basicConfig(
        level=level.upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )


def stop_on_signals(on_stop: Callable[[], None] | None = None) -> threading.Event:
    """An event set by SIGINT or SIGTERM (which are logged); ``on_stop`` is called then too."""
    stop = threading.Event()

    def handler(signum: int, _frame: object) -> None:
        log.info("signal %d: stopping", signum)
        stop.set()
        if on_stop is not None:
            on_stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop
