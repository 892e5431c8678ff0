"""Jog buttons: what each one commands, and press-and-hold.

A click jogs once by the chosen step. Holding a button moves continuously: viser's
``GuiButtonHandle.on_hold`` fires at pointer-down and then every :data:`HOLD_TICK_S` while the
button stays pressed. From the third tick on (so that a plain click never starts a hold), once
the ticks as the console receives them span :data:`HOLD_MIN_SPAN_S` (a busy browser or socket
delivers a short press's ticks in a burst, which is no hold), the console sends a *held* jog
(``hold=true``), which the backend repeats at each control step until its refreshes stop (the
backend's dead-man, ``HOLD_TIMEOUT_S`` = 0.25 s). The held jog that starts a hold never expires
in the sender's queue (later refreshes do): the click ending the press is swallowed, so without
it the press would move nothing.

Known limit, in viser's browser client: every panel input goes through one 50 ms throttled
sender with a single slot, so a message queued behind another in the same window is replaced
by the next one. A fast double click (hold tick, click, hold tick, click) reaches the console as
one click; the console cannot see the one lost (measured: 16 of 16 machine double clicks, none
of 16 at a human's pace on an idle machine, 3 of 20 with two CPU burners).

The console, not the browser, paces the refreshes (every ``HOLD_REFRESH_S``): a busy browser
(software rendering) delivers its ticks late and irregularly, which would starve the dead-man.
A hold stays alive for :data:`HOLD_GRACE_S` after the browser's latest tick, and ends at once
with the click that the browser fires on release; that click is swallowed, so a hold does not
add one more step.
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
"""Interval of the hold callbacks (and so of held-jog refreshes) [s]."""
HOLD_START_TICKS = 3
"""A press becomes a hold at its third tick (held ≥ 2 ticks ≈ 200 ms); a click is shorter."""
HOLD_GAP_S = 0.6
"""Ticks further apart than this belong to different presses [s] (generous: see above)."""
HOLD_MIN_SPAN_S = 0.75 * (HOLD_START_TICKS - 1) * HOLD_TICK_S
"""A press becomes a hold only once its ticks, as the console receives them, span this long
[s]: a busy browser or socket delivers a short press's ticks in a burst, which is no hold."""
HOLD_GRACE_S = 0.45
"""A hold ends this long after the browser's latest tick [s], if no release came first."""
HOLD_STEPS_PER_S = 2.0
"""While held, a button moves this many of its steps per second."""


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


def held_delta(button: JogButton, step: float, control_rate_hz: float) -> proto.Vec3:
    """The delta a held jog repeats at each control step, for ``step`` in SI units, at the
    backend's control rate (``State.control_rate_hz``: the backend says it)."""
    return button.delta(step * HOLD_STEPS_PER_S / control_rate_hz)


@dataclass
class ActiveHold:
    """A held jog button of one tab, refreshed by the console until it ends.

    Attributes:
        button: Which button.
        step: The step it moves by per ``1 / HOLD_STEPS_PER_S`` s (SI units).
        frame: The jog frame.
        last_tick: ``time.monotonic()`` of the browser's latest hold tick.
        last_sent: ``time.monotonic()`` of the latest held jog sent.
    """

    button: JogButton
    step: float
    frame: proto.JogFrame
    last_tick: float
    last_sent: float = -math.inf

    def due(self, now: float) -> bool:
        """Whether a refresh should be sent at ``now``."""
        return now - self.last_sent >= proto.HOLD_REFRESH_S

    def expired(self, now: float) -> bool:
        """Whether the browser stopped ticking (released out of sight, tab gone)."""
        return now - self.last_tick > HOLD_GRACE_S


class HoldTracker:
    """Tells presses from holds for one button, from the hold ticks and the click."""

    def __init__(self) -> None:
        self._ticks = 0
        self._first_tick = -math.inf
        self._last_tick = -math.inf

    def tick(self, now: float) -> bool:
        """A hold tick at ``now`` [s] (monotonic); True when a held jog should be sent."""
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
        was_hold = self._held() and now - self._last_tick <= HOLD_GAP_S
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
    "HOLD_STEPS_PER_S",
    "HOLD_TICK_S",
    "POSITION_BUTTONS",
    "POSITION_STEPS_MM",
    "ActiveHold",
    "HoldTracker",
    "JogButton",
    "held_delta",
    "step_si",
]
