"""Rate control from the page: a held button (or key) drives ``magcap/cmd/twist``.

A held drive button sends a :class:`~server.protocol.TwistCommand` along the button's axis at a
fraction of the backend's speed limits (``State.max_linear_speed`` / ``max_angular_speed``),
re-sent every :data:`~server.protocol.TWIST_REFRESH_S` by the console's own thread (a busy
browser delivers its hold ticks late and irregularly; the backend's dead-man would starve on
them). The release sends a zero twist, which stops the target at once; a hold whose browser
went quiet (no tick for :data:`~app.jog.HOLD_GRACE_S`) is released the same way.

A button is a :class:`~app.jog.JogButton`: its axis and sign in the jog frame, the same that a
click jogs one step along. In the world frame the twist uses those axes as they are; the
capsule jog frame (x_c horizontal, y_c = z_c × x_c, z_c the heading: :mod:`sim.frames`) is
converted to the twist's driver frame (forward = z_c, right = −x_c, up = y_c:
:func:`sim.teleop.driver_axes`), whose angular part is (roll, pitch, yaw) with pitch about
right and yaw about −up.

:data:`PAD_BUTTONS` is the driver's pad: forward/back, left/right, up/down, pitch, yaw, in
the capsule frame, as an operator watching the camera thinks of them.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from app import jog
from server import protocol as proto
from sim.errors import OutOfRangeError

log = logging.getLogger(__name__)

SPEED_PERCENT_CHOICES = ("10", "25", "50", "100")
"""The operator's speed fraction [% of the backend's limits] (dropdown options)."""
DEFAULT_SPEED_PERCENT = "100"


def _pad(label: str, kind: proto.JogKind, axis: int, sign: int, hint: str) -> jog.JogButton:
    return jog.JogButton(label, kind, axis, sign, hint)


_P, _H = proto.JogKind.POSITION, proto.JogKind.HEADING
PAD_BUTTONS = (
    _pad("Forward", _P, 2, +1, "Move the target along the heading (into the camera view)"),
    _pad("Back", _P, 2, -1, "Move the target back, against the heading"),
    _pad("Left", _P, 0, +1, "Move the target to the camera's left"),
    _pad("Right", _P, 0, -1, "Move the target to the camera's right"),
    _pad("Up", _P, 1, +1, "Move the target up, as the camera sees it"),
    _pad("Down", _P, 1, -1, "Move the target down, as the camera sees it"),
    # Pitch up = a rotation about −x_c (the driver's right): the heading tips up.
    _pad("Pitch up", _H, 0, -1, "Tip the heading up"),
    _pad("Pitch down", _H, 0, +1, "Tip the heading down"),
    # Yaw right = a rotation about −y_c (the driver's −up): the heading turns right.
    _pad("Yaw left", _H, 1, +1, "Turn the heading left"),
    _pad("Yaw right", _H, 1, -1, "Turn the heading right"),
)
"""The driver's pad, in the capsule frame: a click jogs one step, a hold drives."""
PAD_FRAME = proto.JogFrame.CAPSULE


def twist_vectors(
    button: jog.JogButton, frame: proto.JogFrame, linear_m_s: float, angular_rad_s: float
) -> tuple[proto.Vec3, proto.Vec3]:
    """The twist's (linear, angular) vectors, in ``frame`` as ``TwistCommand`` reads it, that
    drive along ``button``'s jog-frame axis at the given speed (the module docstring)."""
    speed = linear_m_s if button.kind is proto.JogKind.POSITION else angular_rad_s
    v = list(button.delta(speed))
    zero = proto.vec3((0.0, 0.0, 0.0))
    if frame is proto.JogFrame.CAPSULE:
        # Position: (forward, right, up) = (v_z, −v_x, v_y). Heading: ω = w_x x_c + w_y y_c
        # = pitch·right − yaw·up, so (roll, pitch, yaw) = (w_z, −w_x, −w_y); roll (about the
        # heading) moves nothing and the backend ignores it.
        up = v[1] if button.kind is proto.JogKind.POSITION else -v[1]
        v = [v[2], -v[0], up]
    vec = proto.vec3(v)
    return (vec, zero) if button.kind is proto.JogKind.POSITION else (zero, vec)


@dataclass
class ActiveDrive:
    """One tab's held drive button, refreshed by :class:`TwistDriver` until released.

    Attributes:
        button: Which button.
        frame: The jog frame it drives in.
        fraction: The operator's speed fraction (0, 1].
        last_tick: ``time.monotonic()`` of the browser's latest hold tick.
    """

    button: jog.JogButton
    frame: proto.JogFrame
    fraction: float
    last_tick: float

    def same(self, button: jog.JogButton, frame: proto.JogFrame, fraction: float) -> bool:
        return (self.button, self.frame, self.fraction) == (button, frame, fraction)


Send = Callable[..., None]
"""``send(tab_id, command, what, expires_s=...)``: the console's command sender."""


class TwistDriver:
    """The held drives of every tab, and the thread that refreshes them.

    Args:
        state: The latest backend state (for the speed limits), or None.
        next_seq: A fresh, increasing sequence number.
        token_of: A tab's lease token.
        send: The console's sender (see :data:`Send`).
        refresh_s: The refresh period [s].
    """

    def __init__(
        self,
        state: Callable[[], proto.State | None],
        next_seq: Callable[[], int],
        token_of: Callable[[str], str | None],
        send: Send,
        refresh_s: float = proto.TWIST_REFRESH_S,
    ) -> None:
        self._state, self._next_seq, self._token_of, self._send = state, next_seq, token_of, send
        self.refresh_s = refresh_s
        self._drives: dict[str, ActiveDrive] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="twist-driver", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def active(self, tab_id: str) -> ActiveDrive | None:
        """The tab's held drive (None when it drives nothing)."""
        with self._lock:
            return self._drives.get(tab_id)

    def tick(
        self, tab_id: str, button: jog.JogButton, frame: proto.JogFrame, fraction: float
    ) -> None:
        """A hold tick of ``button``: start driving (at once) or keep driving."""
        now = time.monotonic()
        with self._lock:
            drive = self._drives.get(tab_id)
            fresh = drive is None or not drive.same(button, frame, fraction)
            if fresh:
                drive = self._drives[tab_id] = ActiveDrive(button, frame, fraction, now)
            drive.last_tick = now
        if fresh:  # the first twist at once; the thread paces the refreshes
            self._send_twist(tab_id, drive)

    def release(self, tab_id: str) -> None:
        """End the tab's drive with a zero twist (the target stops at once)."""
        with self._lock:
            drive = self._drives.pop(tab_id, None)
        if drive is not None:
            self._send_twist(tab_id, drive, zero=True)

    def _loop(self) -> None:
        while not self._stop.wait(self.refresh_s):
            now = time.monotonic()
            with self._lock:
                drives = list(self._drives.items())
            for tab_id, drive in drives:
                try:
                    if now - drive.last_tick > jog.HOLD_GRACE_S:
                        self.release(tab_id)
                    else:
                        self._send_twist(tab_id, drive)
                except Exception:  # one tab's failure must not stop the others' refreshes
                    log.exception("twist refresh for %s failed", tab_id)

    def _send_twist(self, tab_id: str, drive: ActiveDrive, *, zero: bool = False) -> None:
        state = self._state()
        lin = None if state is None else state.max_linear_speed
        ang = None if state is None else state.max_angular_speed
        if not zero and (lin is None or ang is None):
            return  # the backend has not said its limits: nothing sensible to command
        scale = 0.0 if zero else drive.fraction
        linear, angular = twist_vectors(
            drive.button, drive.frame, scale * (lin or 0.0), scale * (ang or 0.0)
        )
        cmd = proto.TwistCommand(
            client=tab_id,
            seq=self._next_seq(),
            token=self._token_of(tab_id),
            frame=drive.frame,
            linear=linear,
            angular=angular,
        )
        what = f"drive {drive.button.label}" + (" (stop)" if zero else "")
        # A refresh that waited past the twist's validity is worthless; the stop never is.
        self._send(tab_id, cmd, what, expires_s=None if zero else proto.TWIST_TIMEOUT_S)


def speed_fraction(choice: str) -> float:
    """A speed dropdown choice [%] as a fraction of the limits, in (0, 1]."""
    value = float(choice) / 100.0
    if not 0.0 < value <= 1.0:  # NaN fails this too
        raise OutOfRangeError("speed fraction", value, "(0, 1]")
    return value


__all__ = [
    "DEFAULT_SPEED_PERCENT",
    "PAD_BUTTONS",
    "PAD_FRAME",
    "SPEED_PERCENT_CHOICES",
    "ActiveDrive",
    "TwistDriver",
    "speed_fraction",
    "twist_vectors",
]
