"""Held motions and their dead-man: a held jog repeats, a twist drives, each control tick until
its refreshes stop.

A twist (``magcap/cmd/twist``) is held the same way: each refresh replaces its velocities (a
joystick's axes change continuously), and it drives the target at every control tick until no
refresh has arrived for :data:`DEADMAN_S`.

A console holding a jog key sends the jog with ``hold: true`` and re-sends it every
:data:`server.protocol.HOLD_REFRESH_S` (0.1 s) while the key is down. The first such jog is gated
and applied at once, like a one-shot jog; then the loop applies the same delta once per control
tick (so the delta is "per control period": at 25 Hz a 0.4 mm delta moves the target 10 mm/s).
A re-sent jog with the same kind, frame and delta only refreshes the hold; another delta replaces
it. When no refresh has arrived for :data:`DEADMAN_S` of wall-clock time the repetition stops.

:data:`DEADMAN_S` is the protocol's 0.25 s minus a margin for one tick and the state publication,
so that a console sees the target stop within 0.25 s of its last refresh. Wall-clock time, not
simulated time: the dead-man is about the operator's hand, whatever ``--speed`` says.

Not thread-safe on its own: the command path and the loop use it under the simulation lock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from server.protocol import HOLD_TIMEOUT_S, JogCommand, JogFrame, JogKind, TwistCommand, Vec3

DEADMAN_MARGIN_S = 0.05
"""Part of the protocol's hold timeout kept for the last tick and its publication [s]."""
DEADMAN_S = HOLD_TIMEOUT_S - DEADMAN_MARGIN_S
"""A held jog stops when its last refresh is older than this [s] (wall clock)."""


@dataclass
class HeldJog:
    """One active held jog.

    Attributes:
        client: The holder that sent it.
        kind, frame, delta: The jog, applied once per control tick (delta in m or rad).
        seq: ``seq`` of the latest refresh (reported when the hold ends).
        refreshed_s: Monotonic wall time of the latest refresh [s].
        w_now, w_predicted: The gate's figures at the latest repetition.
        repeats: Repetitions applied by the loop so far.
    """

    client: str
    kind: JogKind
    frame: JogFrame
    delta: Vec3
    seq: int
    refreshed_s: float
    w_now: float | None = None
    w_predicted: float | None = None
    repeats: int = 0

    def same_jog(self, cmd: JogCommand) -> bool:
        return (
            cmd.client == self.client
            and cmd.kind is self.kind
            and cmd.frame is self.frame
            and tuple(cmd.delta) == tuple(self.delta)
        )


@dataclass
class HeldTwist:
    """The active twist.

    Attributes:
        client: The holder that sent it.
        frame, linear, angular: The latest refresh's twist (m/s, rad/s).
        seq: ``seq`` of the latest refresh.
        refreshed_s: Monotonic wall time of the latest refresh [s].
        skip_tick: The twist's first increment was applied as it arrived: the next tick, in the
            same control period, applies none.
    """

    client: str
    frame: JogFrame
    linear: Vec3
    angular: Vec3
    seq: int
    refreshed_s: float
    skip_tick: bool = True


class DeadMan:
    """The one active held motion, a jog or a twist (only the lease holder can have one), with
    its timeout."""

    def __init__(
        self, timeout_s: float = DEADMAN_S, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.timeout_s = timeout_s
        self._clock = clock
        self.active: HeldJog | HeldTwist | None = None

    def refresh(self, cmd: JogCommand) -> HeldJog | None:
        """Extend the active hold when ``cmd`` repeats it; None when it does not."""
        held = self.active
        if isinstance(held, HeldJog) and held.same_jog(cmd) and not self._expired(held):
            held.refreshed_s = self._clock()
            held.seq = cmd.seq
            return held
        return None

    def start(self, cmd: JogCommand, w_now: float | None, w_predicted: float | None) -> HeldJog:
        """Make ``cmd`` (already gated and applied once) the active hold."""
        self.active = HeldJog(
            client=cmd.client,
            kind=cmd.kind,
            frame=cmd.frame,
            delta=cmd.delta,
            seq=cmd.seq,
            refreshed_s=self._clock(),
            w_now=w_now,
            w_predicted=w_predicted,
        )
        return self.active

    def twist(self, cmd: TwistCommand) -> HeldTwist:
        """Start the twist ``cmd``, or refresh the active one with its velocities."""
        held = self.active
        if isinstance(held, HeldTwist) and held.client == cmd.client and not self._expired(held):
            held.frame, held.linear, held.angular = cmd.frame, cmd.linear, cmd.angular
            held.seq, held.refreshed_s = cmd.seq, self._clock()
            return held
        self.active = HeldTwist(
            cmd.client, cmd.frame, cmd.linear, cmd.angular, cmd.seq, self._clock()
        )
        return self.active

    def due(self) -> HeldJog | HeldTwist | None:
        """The hold to repeat at this tick; drops (and returns None for) an expired one."""
        held = self.active
        if held is not None and self._expired(held):
            self.active = None
            return None
        return held

    def cancel(self, client: str | None = None) -> HeldJog | HeldTwist | None:
        """End the active hold (only ``client``'s when given); the hold ended, if any."""
        held = self.active
        if held is not None and (client is None or held.client == client):
            self.active = None
            return held
        return None

    def _expired(self, held: HeldJog | HeldTwist) -> bool:
        return self._clock() - held.refreshed_s > self.timeout_s
