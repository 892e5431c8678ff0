"""A one-line progress bar for a batch of runs (runs done, percent, elapsed, time left)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


class ProgressBar:
    """A one-line bar on ``stream``: runs done of total, percent, elapsed and time left.

    On a terminal the line is redrawn in place; otherwise (a log, a pipe) each update is a
    new line. The time left is the elapsed time scaled by the remaining share of the work,
    weighted by each run's expected cost.
    """

    def __init__(
        self, total: int, total_cost: float, stream: TextIO | None = None, width=28, unit="runs"
    ):
        self.total, self.total_cost = total, max(total_cost, 1e-9)
        self.stream, self.width, self.unit = stream or sys.stderr, width, unit
        self.done, self.done_cost = 0, 0.0
        self.start = time.perf_counter()
        self._tty = bool(getattr(stream, "isatty", lambda: False)())

    def advance(self, cost: float = 1.0) -> None:
        self.done += 1
        self.done_cost += cost
        self.draw()

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        elapsed = time.perf_counter() - self.start
        work = min(1.0, self.done_cost / self.total_cost)
        left = elapsed * (1.0 - work) / work if work > 0 else math.nan
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        return (
            f"[{bar}] {self.done}/{self.total} {self.unit} {100 * frac:5.1f}% "
            f"elapsed {_clock(elapsed)} left {_clock(left)}"
        )

    def draw(self) -> None:
        end = "\n" if (not self._tty or self.done == self.total) else ""
        self.stream.write(("\r" if self._tty else "") + self.line() + end)
        self.stream.flush()

    def note(self, text: str) -> None:
        """A line above the bar (e.g. a failed run), then the bar again."""
        self.stream.write(("\r\x1b[K" if self._tty else "") + text + "\n")
        if self._tty:
            self.draw()
        self.stream.flush()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
