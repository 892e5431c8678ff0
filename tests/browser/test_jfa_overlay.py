"""The jfa-map overlay (issue: the paper's Figs. 3–4 in the console) in a real browser."""

from __future__ import annotations

import re
from typing import Any

import pytest

from tests.browser import harness as h
from tests.browser.conftest import Stack


def jfa_text(page: Any) -> str:
    return page.evaluate(
        "() => { const e = document.getElementById('magcap-jfa'); return e ? e.textContent : ''; }"
    )


def test_the_map_slice_is_computed_in_the_background_and_shown(page: Any, stack: Stack) -> None:
    h.open_tab(page, "Gate")
    assert jfa_text(page).startswith("map off")
    page.get_by_label("Show J̃_FA map", exact=True).click()
    # The page keeps updating while the map computes in its own process.
    seq_before = stack.probe.wait_state(lambda s: True, "any state").seq
    page.wait_for_function(
        "() => (document.getElementById('magcap-jfa') || {}).textContent?.startsWith('map ')"
        " && document.getElementById('magcap-jfa').textContent !== 'map off'",
        timeout=h.ACTION_TIMEOUT_S * 1e3,
    )
    page.wait_for_function(
        "() => (document.getElementById('magcap-jfa') || {}).textContent?.startsWith('map shown')",
        timeout=90_000,
    )
    text = jfa_text(page)
    shown = re.search(r"yz plane for ĥ = \[(?P<h>[^\]]*)\]: (?P<pct>\S+) % of the", text)
    assert shown is not None, text
    # The slice of the target's heading, with the share of it near the singularity.
    heading = [float(x) for x in shown["h"].split(",")]
    assert heading == pytest.approx(stack.probe.state.target_heading, abs=0.006), text
    assert 0.0 <= float(shown["pct"]) < 20.0, text
    assert stack.probe.wait_state(lambda s: s.seq > seq_before + 10, "states flowing").seq
    page.get_by_label("Show J̃_FA map", exact=True).click()
    page.wait_for_function(
        "() => (document.getElementById('magcap-jfa') || {}).textContent === 'map off'",
        timeout=h.ACTION_TIMEOUT_S * 1e3,
    )
