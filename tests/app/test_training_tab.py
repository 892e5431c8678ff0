"""The Training tab's content: the live line in each phase, the attempts list, the CUSUM
curve's columns (a worked example) and the reference beside the trainee's best."""

from __future__ import annotations

import numpy as np
import pytest

from app.drill_reference import DrillReference, ReferenceRun
from app.training_tab import (
    ATTEMPTS_SHOWN,
    attempts_html,
    clock_text,
    cusum_data,
    drill_phase,
    drill_status_html,
    reference_html,
    trials,
)
from server import protocol as proto
from sim.training.cusum import CusumParameters

DrillName = proto.DrillName
Status = proto.AttemptStatus


def status(**changes: object) -> proto.DrillStatus:
    base = {
        "name": DrillName.COMPASS, "trainee": "<b>alice</b>", "seed": 0, "elapsed_s": 12.34,
        "limit_s": 60.0, "found": 1, "total": 4, "target_position": (0.0, 0.075, 0.2),
        "done": False, "passed": None, "started": True, "target_label": "E", "attempt": 5,
    }  # fmt: skip
    return proto.DrillStatus(**{**base, **changes})


def attempt(k: int, st: Status, drill: DrillName = DrillName.COMPASS) -> proto.AttemptRecord:
    ended = st is not Status.STARTED
    return proto.AttemptRecord(
        id=k, drill=drill, seed=0, status=st, completed=st is Status.PASSED,
        time_s=30.0 + k if ended else None, score=50.0 if ended else None,
        found=4 if ended else None, total=4 if ended else None,
        started_at="2026-12-22T10:00:00+00:00", ended_at=None,
    )  # fmt: skip


def test_the_live_line_in_each_phase() -> None:
    assert clock_text(72.25) == "1:12.2" and clock_text(5.0) == "0:05.0"
    assert drill_phase(None) == "none" and 'data-phase="none"' in drill_status_html(None)
    running = drill_status_html(status())
    assert 'data-phase="running"' in running and 'data-elapsed="12.34"' in running
    assert '<b id="magcap-drill-target">E</b>' in running and "0:12.3" in running
    assert "1/4" in running and "&lt;b&gt;alice&lt;/b&gt;" in running, "the id escaped"
    waiting = status(started=False, waiting_for="home", attempt=None)
    assert drill_phase(waiting) == "waiting" and "goes home first" in drill_status_html(waiting)
    for d, phase in [
        (status(done=True, passed=True), "passed"),
        (status(done=True, passed=False), "failed"),
        (status(aborted=True), "aborted"),
    ]:
        assert drill_phase(d) == phase and f'data-phase="{phase}"' in drill_status_html(d)


def test_the_list_shows_the_latest_attempts_newest_first() -> None:
    assert 'data-count="0"' in attempts_html([], 0)
    rows = [attempt(k, Status.PASSED) for k in range(1, 15)] + [attempt(15, Status.STARTED)]
    text = attempts_html(rows, 40)
    assert text.count("<tr data-id=") == ATTEMPTS_SHOWN and "15 of 40 attempts" in text
    assert text.index('data-id="15"') < text.index('data-id="14"')
    assert 'data-id="5"' not in text and 'data-status="started"' in text


def test_the_cusum_columns_are_the_worked_example() -> None:
    """p0 0.1, p1 0.2, α 0.05, β 0.2: s = ln(0.9/0.8) / (ln 2 + ln(0.9/0.8)) = 0.14525; fail,
    pass, pass, fail → 0.85476, 0.70951, 0.56427, 1.41902 (hand-computed)."""
    params = CusumParameters()
    sts = [Status.FAILED, Status.PASSED, Status.ABORTED, Status.PASSED, Status.FAILED]
    rows = [attempt(k, st) for k, st in enumerate(sts, start=1)]
    rows.append(attempt(9, Status.FAILED, DrillName.NUMBERS))
    mine = trials(rows, DrillName.COMPASS)
    assert [a.id for a in mine] == [1, 2, 4, 5], "aborted and other drills are not trials"
    x, y, h0, h1 = cusum_data(mine, params)
    assert list(x) == [0, 1, 2, 3, 4]
    assert y == pytest.approx([0.0, 0.85476, 0.70951, 0.56427, 1.41902], abs=1e-5)
    assert np.all(h0 == pytest.approx(-1.921, abs=1e-3)) and np.all(
        h1 == pytest.approx(3.419, abs=1e-3)
    )


def test_the_reference_is_shown_beside_the_trainees_best() -> None:
    ref = DrillReference(
        {(DrillName.COMPASS, 0): ReferenceRun(DrillName.COMPASS, 0, True, 40.7, 79.1)}, "x"
    )
    mine = [attempt(1, Status.PASSED), attempt(2, Status.FAILED), attempt(3, Status.PASSED)]
    text = reference_html(DrillName.COMPASS, 4, ref, mine)
    assert '<b id="magcap-reference-time">40.7 s</b>' in text and "(seed 0)" in text
    assert "best 31.0 s" in text and "last pass 33.0 s" in text
    assert "none" in reference_html(DrillName.NUMBERS, 0, ref, [])
    assert "no pass yet" in reference_html(DrillName.COMPASS, 0, ref, [attempt(1, Status.FAILED)])
