"""Another arm in a real browser: a backend started with ``--arm panda`` (7 joints) is drawn and
read out by the console: the Readouts tab lists its seven joints by their URDF names with their
angles, and the W field takes seven weights, which the backend applies."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from server import protocol as proto
from tests.browser import harness as h
from tests.browser.conftest import Stack, start_stack, stop_stack

pytestmark = pytest.mark.timeout(420)
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def panda_stack(log_dir: Path) -> Iterator[Stack]:
    s = start_stack(log_dir, "console-panda", ("--arm", "panda", "--no-camera"))
    yield s
    stop_stack(s)


def test_the_pandas_seven_joints_are_read_out_and_weighted(
    browser: Any, panda_stack: Stack
) -> None:
    state = panda_stack.probe.wait_state(lambda s: s.arm == "panda", "a Panda's state")
    assert state.joint_names == PANDA_JOINTS and len(state.q) == 7
    page = h.open_console(browser, panda_stack.url)
    try:
        h.open_tab(page, "Readouts")
        for name in PANDA_JOINTS:
            page.get_by_text(name, exact=True).wait_for(timeout=h.ACTION_TIMEOUT_S * 1e3)
        # The angle beside the last joint is the state's (to the readout's 0.1°).
        row = page.locator("tr", has=page.get_by_text("panda_joint7", exact=True))
        shown = float(row.locator("td").nth(1).text_content().strip().rstrip("°"))
        latest = panda_stack.probe.wait_state(lambda s: True, "a state")
        assert shown == pytest.approx(math.degrees(latest.q[6]), abs=0.5)

        holder = h.take_control(page, panda_stack.probe)  # the lease is needed to apply
        h.open_tab(page, "Settings")
        field = h.text_input(page, "W per joint")
        field.fill("1, 1, 1, 1, 1, 1, 2")
        field.press("Enter")
        page.get_by_role("button", name="Apply settings").click()
        applied = panda_stack.probe.wait_state(
            lambda s: s.weights is not None and tuple(s.weights) == (1.0,) * 6 + (2.0,),
            "the seven weights applied",
            30.0,
        )
        assert applied.lease == holder
    finally:
        page.close()


def test_a_panda_state_is_well_formed_for_any_console(panda_stack: Stack) -> None:
    """The state carries what a console needs to draw another arm: its name, its base, the
    joints' names and limits (one per joint)."""
    s = panda_stack.probe.wait_state(lambda s: s.q_lower is not None, "a state with limits")
    assert s.arm == "panda" and s.arm_base is not None
    assert len(s.q_lower) == len(s.q_upper) == len(s.q) == 7
    assert isinstance(proto.decode_state(proto.encode(s)), proto.State)
