"""The gamepad node: a game controller's sticks become twists (``magcap/cmd/twist``).

:class:`GamepadNode` reads the controller (:class:`~app.gamepad.device.GamepadDevice`), shapes
the axes (:mod:`app.gamepad.mapping`) and speaks the protocol through the console's
:class:`~app.bus.Bus` (one Zenoh session, its liveliness token ``magcap/alive/client/<id>``, one
ordered sender thread). One :meth:`GamepadNode.poll` is one step: read the device, handle the
E-STOP and enabling buttons, send what is due. :meth:`GamepadNode.run` calls it at
:data:`POLL_HZ`; a test may call it itself (SDL's virtual joystick must be driven from the thread
that reads it).

The teach-pendant convention: nothing moves unless the enabling button is held. While it is held
and a stick is out of its dead zone, a twist goes out at once and is refreshed at the mapping's
``rate_hz`` (20 Hz by default, inside the backend's 0.25 s dead-man); when the sticks come back
to centre or the button is released, one zero twist stops the target and sending stops (a lost
zero twist is covered by the dead-man). The node takes the lease when the backend appears, and
again at a press of the enabling button if it has none. Every refusal is said on the terminal,
once per reason, in the backend's own words.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from app.bus import Bus, CommandResult
from app.gamepad.device import GamepadDevice, Inputs
from app.gamepad.mapping import Action, Mapping, Motion
from server import protocol as proto

POLL_HZ = 100.0
"""How often the controller is read [Hz]: a stick's first move goes out within 1 / POLL_HZ,
not within a refresh period."""
HISTORY = 1000
"""How many sent twists and refusals the node keeps for inspection."""


class NodeStatus(StrEnum):
    """Where the node is (what the terminal's last status line says)."""

    NO_CONTROLLER = "no game controller"
    NO_BACKEND = "waiting for the backend"
    NO_LEASE = "no lease"
    READY = "ready"
    DRIVING = "driving"


@dataclass(frozen=True)
class Twist:
    """A capsule-frame twist: linear (forward, right, up) [m/s], angular (roll, pitch, yaw)
    [rad/s]."""

    linear: tuple[float, float, float]
    angular: tuple[float, float, float]

    @property
    def is_zero(self) -> bool:
        return not (any(self.linear) or any(self.angular))


ZERO = Twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def twist_from_inputs(
    inputs: Inputs, mapping: Mapping, max_linear_m_s: float, max_angular_rad_s: float
) -> Twist:
    """The shaped, scaled twist the controller commands; each vector's norm is clipped to its
    limit (a diagonal deflection is no faster than a straight one, and never above the range the
    backend accepts)."""

    def value(motion: Motion) -> float:
        binding = mapping.axes[motion]
        raw = inputs.axis(binding.axis)
        return mapping.shaping.shape(-raw if binding.inverted else raw)

    up = value(Motion.UP) - value(Motion.DOWN)
    lin = _clip((value(Motion.FORWARD), value(Motion.RIGHT), up), 1.0)
    ang = _clip((0.0, value(Motion.PITCH), value(Motion.YAW)), 1.0)
    v = max_linear_m_s * mapping.shaping.linear_fraction
    w = max_angular_rad_s * mapping.shaping.angular_fraction
    return Twist(
        (lin[0] * v, lin[1] * v, lin[2] * v),
        (ang[0] * w, ang[1] * w, ang[2] * w),
    )


def _clip(vec: tuple[float, float, float], limit: float) -> tuple[float, float, float]:
    norm = math.sqrt(sum(x * x for x in vec))
    if norm <= limit:
        return vec
    return (vec[0] * limit / norm, vec[1] * limit / norm, vec[2] * limit / norm)


def _stderr(text: str) -> None:
    print(f"{time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)


class GamepadNode:
    """Controller → twists (see the module docstring).

    Args:
        bus: A started :class:`Bus` (``media=False`` suffices); its client id is the node's.
        device: The controller.
        mapping: Axes, buttons, shaping and refresh rate.
        say: Where terminal lines go (stderr, time-stamped, by default).
    """

    def __init__(
        self,
        bus: Bus,
        device: GamepadDevice,
        mapping: Mapping,
        *,
        say: Callable[[str], None] = _stderr,
    ) -> None:
        self.bus = bus
        self.device = device
        self.mapping = mapping
        self.client_id = bus.console_id
        self._say = say
        self._said: dict[str, str] = {}
        # Written by the bus's sender thread (a reply), read here: single reference swaps.
        self.token: str | None = None
        self._lease_pending = False
        self._backend_seen = False
        self._enable_was_held = False
        self._estop_was_held = False
        self._moving = False
        self._next_refresh_s = 0.0
        self.status = NodeStatus.NO_CONTROLLER
        self.sent: deque[Twist] = deque(maxlen=HISTORY)
        """The latest twists sent (zero twists included), newest last."""
        self.refusals: deque[CommandResult] = deque(maxlen=HISTORY)
        """The latest refused or unanswered commands, newest last."""

    # -- terminal ------------------------------------------------------------------------------

    def _tell(self, topic: str, text: str) -> None:
        """Say ``text`` unless it is what was last said on ``topic`` (no line per poll)."""
        if self._said.get(topic) != text:
            self._said[topic] = text
            self._say(text)

    def _set_status(self, status: NodeStatus, text: str) -> None:
        self.status = status
        self._tell("status", text)

    # -- the step ------------------------------------------------------------------------------

    def poll(self, now_s: float | None = None) -> NodeStatus:
        """One step: read the controller, act on its buttons, send the twist if one is due."""
        now_s = time.monotonic() if now_s is None else now_s
        inputs = self.device.read()
        if self.device.changed and self.device.name is not None:
            enable = self.mapping.buttons[Action.ENABLE]
            estop = self.mapping.buttons[Action.ESTOP]
            self._tell(
                "device", f"game controller: {self.device.name} (hold {enable} to drive, "
                f"{estop} = E-STOP)"
            )  # fmt: skip
        if inputs is None:
            self._stop("the controller is gone" if self._moving else None)
            ignored = self.device.ignored
            extra = f"; without a game-controller mapping, ignored: {', '.join(ignored)}"
            self._tell("device", "no game controller found: waiting for one to be plugged in"
                       + (extra if ignored else ""))  # fmt: skip
            self.status = NodeStatus.NO_CONTROLLER  # the device line above said it
            self._said.pop("status", None)
            self._enable_was_held = self._estop_was_held = False
            return self.status

        estop = inputs.held(self.mapping.buttons[Action.ESTOP])
        if estop and not self._estop_was_held:
            self._estop()
        self._estop_was_held = estop

        enable = inputs.held(self.mapping.buttons[Action.ENABLE])
        pressed = enable and not self._enable_was_held
        self._enable_was_held = enable

        if not self._backend_ready():
            return self.status
        if self.token is None:
            if pressed:
                self._take_lease()
            if self._lease_pending:
                self._set_status(NodeStatus.NO_LEASE, "taking the lease...")
            else:
                text = "no lease: press the enabling button to take it"
                self._set_status(NodeStatus.NO_LEASE, text)
            return self.status
        state = self.bus.state
        if state is not None and state.estop:
            self._tell("estop", "e-stop engaged: twists are refused until a reset (console)")
        elif state is not None:
            self._said.pop("estop", None)
        limits = (state.max_linear_speed, state.max_angular_speed) if state else (None, None)
        if limits[0] is None or limits[1] is None:
            self._set_status(NodeStatus.NO_BACKEND, "waiting for the backend's speed limits")
            return self.status
        if not enable:
            self._stop("the enabling button was released" if self._moving else None)
            self._set_status(NodeStatus.READY, "ready: hold the enabling button to drive")
            return self.status
        twist = twist_from_inputs(inputs, self.mapping, limits[0], limits[1])
        if twist.is_zero:
            self._stop("the sticks are centred" if self._moving else None)
        elif not self._moving or now_s >= self._next_refresh_s:
            period_s = 1.0 / self.mapping.rate_hz
            # On schedule, not from now: refreshes keep rate_hz whatever the poll's phase.
            late = now_s - self._next_refresh_s > period_s
            self._next_refresh_s = now_s if late or not self._moving else self._next_refresh_s
            self._next_refresh_s += period_s
            self._send_twist(twist, expires_s=period_s)
            self._moving = True
        self._set_status(NodeStatus.DRIVING, "enabled: driving")
        return self.status

    def run(self, stop: threading.Event, poll_hz: float = POLL_HZ) -> None:
        """Poll at ``poll_hz`` until ``stop`` is set, then :meth:`shutdown`."""
        period_s = 1.0 / poll_hz
        next_s = time.monotonic()
        try:
            while not stop.is_set():
                self.poll()
                next_s += period_s
                stop.wait(max(0.0, next_s - time.monotonic()))
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        """Stop the target and give the lease back (queued on the bus: ``Bus.close`` sends
        them before it closes)."""
        self._stop("the node stops" if self._moving else None)
        if self.token is not None:
            cmd = proto.LeaseCommand(
                client=self.client_id, action=proto.LeaseAction.RELEASE, token=self.token
            )
            self.bus.send(cmd)
            self.token = None

    # -- pieces ----------------------------------------------------------------------------------

    def _backend_ready(self) -> bool:
        if self.bus.sim_alive:
            if not self._backend_seen:
                self._backend_seen = True
                self._tell("backend", "backend connected")
                if self.token is None:
                    self._take_lease()
            return True
        if self._backend_seen:
            self._backend_seen = False
            self._tell("backend", "backend gone: its lease went with it; waiting for it")
        self._moving = False
        self.token = None
        self._set_status(NodeStatus.NO_BACKEND, "waiting for the backend")
        return False

    def _take_lease(self) -> None:
        if self._lease_pending:
            return
        self._lease_pending = True
        self._said.pop("lease", None)  # each attempt's answer is said, even a repeated one
        cmd = proto.LeaseCommand(client=self.client_id, action=proto.LeaseAction.TAKE)
        self.bus.send(cmd, self._on_lease)

    def _on_lease(self, result: CommandResult) -> None:
        self._lease_pending = False
        if result.accepted and result.reply is not None and result.reply.token:
            self.token = result.reply.token
            self._tell("lease", f"lease taken: you drive, as {self.client_id}")
            return
        self.refusals.append(result)
        self._tell("lease", f"lease refused: {result.reason}")

    def _estop(self) -> None:
        self._tell("estop", "E-STOP pressed: sent")
        cmd = proto.EstopCommand(client=self.client_id, seq=self.bus.next_seq())
        self.bus.send(cmd, self._on_estop)
        self._moving = False

    def _on_estop(self, result: CommandResult) -> None:
        if result.accepted:
            self._tell("estop", "E-STOP engaged: the arm holds still; reset it from the console")
        else:
            self.refusals.append(result)
            self._tell("estop", f"E-STOP NOT CONFIRMED: {result.reason}")

    def _stop(self, why: str | None) -> None:
        """One zero twist if the target was being driven (``why`` says why it stops)."""
        if not self._moving:
            return
        self._moving = False
        if self.token is not None:
            self._send_twist(ZERO, expires_s=None)  # a stop is never too late to send
        if why:
            self._tell("drive", f"stopped: {why}")

    def _send_twist(self, twist: Twist, *, expires_s: float | None) -> None:
        cmd = proto.TwistCommand(
            client=self.client_id,
            token=self.token,
            seq=self.bus.next_seq(),
            frame=proto.JogFrame.CAPSULE,
            linear=twist.linear,
            angular=twist.angular,
        )
        self.sent.append(twist)
        if not twist.is_zero:
            self._said.pop("drive", None)
        self.bus.send(cmd, self._on_twist, expires_s=expires_s)

    def _on_twist(self, result: CommandResult) -> None:
        if result.accepted:
            self._said.pop("twist", None)  # the next refusal is news again
            return
        self.refusals.append(result)
        code = result.reply.code if result.reply is not None else None
        if code is proto.RejectCode.NOT_LEASE_HOLDER:
            self.token = None
            self._moving = False
            self._tell("lease", f"lease lost ({result.reason}): press the enabling button to "
                       "take it again")  # fmt: skip
            return
        label = f" ({code})" if code is not None else ""
        self._tell("twist", f"twist refused{label}: {result.reason}")
