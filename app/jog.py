"""Jog buttons: what each one commands, and telling a click from a press-and-hold.

A click jogs once by the chosen step. Holding a button drives the target continuously
(:mod:`app.drive`: a twist, refreshed by the console, stopped by a zero twist at the release).
viser's ``GuiButtonHandle.on_hold`` fires at pointer-down and then every :data:`HOLD_TICK_S`
while the button stays pressed. From the third tick on (so that a plain click never starts a
hold), once the ticks as the console receives them span :data:`HOLD_MIN_SPAN_S` (a busy browser
or socket delivers a short press's ticks in a burst, which is no hold), the press is a hold.
The click that the browser fires on release ends it, and is swallowed (a hold adds no step).

Known limit, in viser's browser client: every panel input goes through one 50 ms throttled
sender with a single slot, so a message queued behind another in the same window is replaced
by the next one. A fast double click (hold tick, click, hold tick, click) reaches the console as
one click; the console cannot see the one lost (measured: 16 of 16 machine double clicks, none
of 16 at a human's pace on an idle machine, 3 of 20 with two CPU burners).

A hold whose release never arrives (released outside the page, tab gone) ends
:data:`HOLD_GRACE_S` after the browser's latest tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from server import protocol as proto

POSITION_STEPS_MM = ("0.5", "1", "2", "5")
"""Position step choices [mm] (dropdown options, strings as viser shows them)."""
HEADING_STEPS_DEG = ("1", "2", "5", "10")
"""Heading step choices [deg]."""
DEFAULT_POSITION_STEP_MM = "1"
DEFAULT_HEADING_STEP_DEG = "5"

HOLD_TICK_S = proto.HOLD_REFRESH_S
"""Interval of the browser's hold callbacks [s]."""
HOLD_START_TICKS = 3
"""A press becomes a hold at its third tick (held ≥ 2 ticks ≈ 200 ms); a click is shorter."""
HOLD_GAP_S = 0.6
"""Ticks further apart than this belong to different presses [s] (generous: see above)."""
HOLD_MIN_SPAN_S = 0.75 * (HOLD_START_TICKS - 1) * HOLD_TICK_S
"""A press becomes a hold only once its ticks, as the console receives them, span this long
[s]: a busy browser or socket delivers a short press's ticks in a burst, which is no hold."""
HOLD_GRACE_S = 0.45
"""A hold ends this long after the browser's latest tick [s], if no release came first (a
busy page's ticks come late by a few hundred ms: a shorter grace would stutter the drive)."""


@dataclass(frozen=True)
class JogButton:
    """One jog button: its label and the unit delta it commands.

    Attributes:
        label: Button text (``+X`` ... or ``Pitch +`` ...).
        kind: Position or heading jog.
        axis: Index of the axis (0, 1, 2) of the chosen frame.
        sign: +1 or −1.
        hint: Tooltip.
    """

    label: str
    kind: proto.JogKind
    axis: int
    sign: int
    hint: str

    def delta(self, step: float) -> proto.Vec3:
        """The jog's delta for ``step`` (m for position, rad for heading), frame axes."""
        out = [0.0, 0.0, 0.0]
        out[self.axis] = self.sign * step
        return proto.vec3(out)


def _button(spec: proto.JogButtonSpec) -> JogButton:
    name = "xyz"[spec.axis]
    what = (
        f"Move the target along {spec.sign:+d}{name}"
        if spec.kind is proto.JogKind.POSITION
        else f"Rotate the target heading about {'+' if spec.sign > 0 else '-'}{name}"
    )
    return JogButton(spec.label, spec.kind, spec.axis, spec.sign, what)


POSITION_BUTTONS = tuple(_button(b) for b in proto.JOG_BUTTONS if b.kind is proto.JogKind.POSITION)
"""The position jog buttons, labelled exactly ``+X`` ... ``-Z`` (the protocol's list, which
the backend's gate preview evaluates too)."""

HEADING_BUTTONS = tuple(_button(b) for b in proto.JOG_BUTTONS if b.kind is proto.JogKind.HEADING)
"""The heading jog buttons: pitch about the frame's x axis, yaw about its y axis, turn about
its z axis (in the capsule frame z is the heading: the capsule's roll is not controlled)."""


def step_si(kind: proto.JogKind, choice: str) -> float:
    """A dropdown choice in SI units: mm → m for position, degrees → rad for heading."""
    value = float(choice)
    return value * 1e-3 if kind is proto.JogKind.POSITION else math.radians(value)


class HoldTracker:
    """Tells presses from holds for one button, from the hold ticks and the click."""

    def __init__(self) -> None:
        self._ticks = 0
        self._first_tick = -math.inf
        self._last_tick = -math.inf

    def tick(self, now: float) -> bool:
        """A hold tick at ``now`` [s] (monotonic); True when the press is a hold (drive)."""
        if now - self._last_tick > HOLD_GAP_S:
            self._ticks = 0  # a new press
            self._first_tick = now
        self._ticks += 1
        self._last_tick = now
        return self._held()

    def _held(self) -> bool:
        span = self._last_tick - self._first_tick
        return self._ticks >= HOLD_START_TICKS and span >= HOLD_MIN_SPAN_S

    def click(self, now: float) -> bool:
        """The button's click at ``now``; True when it is a plain click (jog one step)."""
        # A click after a hold ends that hold, however late it comes: a release that the busy
        # browser delivered after a gap is never a step the operator did not ask for.
        was_hold = self._held()
        self._ticks = 0
        self._last_tick = -math.inf  # the click ends the press: the next tick starts a new one
        return not was_hold


__all__ = [
    "DEFAULT_HEADING_STEP_DEG",
    "DEFAULT_POSITION_STEP_MM",
    "HEADING_BUTTONS",
    "HEADING_STEPS_DEG",
    "HOLD_GRACE_S",
    "HOLD_START_TICKS",
    "HOLD_TICK_S",
    "POSITION_BUTTONS",
    "POSITION_STEPS_MM",
    "HoldTracker",
    "JogButton",
    "step_si",
]
