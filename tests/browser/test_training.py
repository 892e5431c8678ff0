"""The *Training* tab in a real browser: a compass drill started from the tab (trainee id typed,
Start clicked) shows its timer running and its first target, and when it ends (nobody drives:
it fails at its 60 s limit, reached in 12 s on a backend at five times real time) the attempt
is listed, read from the backend's records file over Zenoh."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack

pytestmark = [pytest.mark.timeout(420), pytest.mark.realtime]
TRAINEE = "trainee-b'); DROP TABLE attempts;--"


@pytest.fixture(scope="module")
def training_stack(log_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    db = tmp_path_factory.mktemp("training") / "training.sqlite"
    args = ("--speed", "5", "--no-camera", "--training-db", str(db))
    s = start_stack(log_dir, "console-training", args)
    yield s
    stop_stack(s)


def drill_attr(page: Any, name: str) -> str | None:
    return page.evaluate(
        "n => { const e = document.getElementById('magcap-drill'); "
        "return e ? e.getAttribute(n) : null; }",
        name,
    )


def test_a_drill_started_from_the_tab_runs_and_its_attempt_is_listed_when_it_ends(
    browser: Any, training_stack: Stack
) -> None:
    page = h.open_console(browser, training_stack.url)
    probe = training_stack.probe
    try:
        h.take_control(page, probe)
        page.get_by_role("tab", name="Training", exact=True).click(force=True)
        trainee = h.text_input(page, "Trainee id")
        trainee.fill(TRAINEE)
        trainee.press("Enter")
        h.button(page, "Start drill").click(force=True)
        s = probe.wait_state(
            lambda s: s.drill is not None and s.drill.started and s.drill.trainee == TRAINEE,
            "the drill's clock to start",
            timeout_s=30.0,
        )
        page.wait_for_function(
            "() => { const e = document.getElementById('magcap-drill');"
            " return e && e.dataset.phase === 'running' && +e.dataset.elapsed > 0; }",
            timeout=30_000,
        )
        first = float(drill_attr(page, "data-elapsed"))
        page.wait_for_function(
            "t => +document.getElementById('magcap-drill').dataset.elapsed > t + 1",
            arg=first,
            timeout=30_000,
        )  # the timer runs
        shown = page.locator("#magcap-drill-target").text_content()
        assert shown in ("N", "E", "S", "W") and shown == s.drill.target_label
        page.wait_for_function(
            "() => document.getElementById('magcap-drill').dataset.phase === 'failed'",
            timeout=90_000,
        )
        attempt = probe.wait_state(lambda s: s.drill.done, "the drill's end").drill.attempt
        row = f'#magcap-attempts tr[data-id="{attempt}"][data-status="failed"]'
        page.wait_for_selector(row, timeout=h.ACTION_TIMEOUT_S * 1e3)
        assert "compass" in (page.locator(row).text_content() or "")
    finally:
        page.close()
