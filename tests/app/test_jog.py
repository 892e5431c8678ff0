"""Jog buttons: deltas in SI units, and telling a click from a hold."""

from __future__ import annotations

import math

import pytest

from app import jog
from server import protocol as proto


def test_position_buttons_are_labelled_exactly() -> None:
    assert [b.label for b in jog.POSITION_BUTTONS] == ["+X", "-X", "+Y", "-Y", "+Z", "-Z"]


@pytest.mark.parametrize("button", jog.POSITION_BUTTONS, ids=lambda b: b.label)
def test_position_deltas(button: jog.JogButton) -> None:
    delta = button.delta(jog.step_si(button.kind, "2"))
    expected = [0.0, 0.0, 0.0]
    expected[button.axis] = button.sign * 0.002
    assert delta == pytest.approx(tuple(expected))


def test_heading_steps_are_radians_about_x_and_y() -> None:
    pitch, yaw = jog.HEADING_BUTTONS[0], jog.HEADING_BUTTONS[2]
    assert pitch.kind is proto.JogKind.HEADING
    assert pitch.delta(jog.step_si(pitch.kind, "10")) == pytest.approx((math.radians(10), 0, 0))
    assert yaw.delta(jog.step_si(yaw.kind, "10")) == pytest.approx((0, math.radians(10), 0))


def test_the_buttons_are_the_protocol_list() -> None:
    """The console's buttons and the backend's preview come from one list."""
    labels = [b.label for b in (*jog.POSITION_BUTTONS, *jog.HEADING_BUTTONS)]
    assert labels == [b.label for b in proto.JOG_BUTTONS] and len(labels) == 12


def test_a_click_is_not_a_hold() -> None:
    tracker = jog.HoldTracker()
    assert not tracker.tick(0.0)  # pointer down
    assert tracker.click(0.08)  # released quickly: one step


def test_a_hold_is_told_from_a_click_and_swallows_its_click() -> None:
    tracker = jog.HoldTracker()
    sent = [tracker.tick(0.1 * k) for k in range(10)]
    assert sent[: jog.HOLD_START_TICKS - 1] == [False] * (jog.HOLD_START_TICKS - 1)
    assert all(sent[jog.HOLD_START_TICKS - 1 :])
    assert not tracker.click(0.95)  # the click ending a hold adds no step
    # The next, separate press starts afresh.
    assert not tracker.tick(1.2)
    assert tracker.click(1.25)


def test_a_lost_release_does_not_leak_into_the_next_press() -> None:
    tracker = jog.HoldTracker()
    for k in range(5):
        tracker.tick(0.1 * k)
    # No click came (released outside the page); a new press a second later is a new press.
    assert not tracker.tick(1.5)
    assert tracker.click(1.55)


def test_a_late_release_of_a_hold_adds_no_step() -> None:
    # The click ending a hold reached the console well after the last tick (a browser that
    # stalled): it still ends the hold, it is not a step.
    tracker = jog.HoldTracker()
    assert tracker.tick(0.0) is False
    assert any(tracker.tick(0.1 * k) for k in range(1, 10))
    assert not tracker.click(0.9 + 2 * jog.HOLD_GAP_S)


def test_ticks_delivered_in_a_burst_are_no_hold() -> None:
    # A busy browser or socket delivers a short press's ticks together: still a click.
    tracker = jog.HoldTracker()
    assert not any(tracker.tick(1.0 + 0.001 * k) for k in range(jog.HOLD_START_TICKS))
    assert tracker.click(1.1)


def test_a_press_right_after_a_click_counts_its_own_ticks() -> None:
    tracker = jog.HoldTracker()
    assert not tracker.tick(0.0)
    assert not tracker.tick(0.1)
    assert tracker.click(0.15)
    # The next press, 0.1 s later, delivered in a burst: no hold either.
    assert not any(tracker.tick(0.25 + 0.001 * k) for k in range(jog.HOLD_START_TICKS))
    assert tracker.click(0.3)
