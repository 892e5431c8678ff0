"""The progress bar: counts, percent and time left, one line per update off a terminal."""

from __future__ import annotations

import io

from sim.experiments.progress import ProgressBar


def test_progress_bar_counts_to_100_percent() -> None:
    stream = io.StringIO()
    bar = ProgressBar(4, total_cost=10.0, stream=stream)
    for cost in (7.0, 1.0, 1.0, 1.0):
        bar.advance(cost)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4  # not a terminal: one line per update
    assert "1/4 runs" in lines[0] and "25.0%" in lines[0]
    assert "4/4 runs" in lines[-1] and "100.0%" in lines[-1] and "left 0:00" in lines[-1]


def test_a_note_goes_on_its_own_line() -> None:
    stream = io.StringIO()
    bar = ProgressBar(2, total_cost=2.0, stream=stream, unit="exams")
    bar.advance()
    bar.note("run 1 failed: spec")
    bar.advance()
    assert stream.getvalue().splitlines()[1:] == ["run 1 failed: spec", bar.line()]
    assert "2/2 exams" in bar.line()
