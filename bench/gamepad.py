"""Figures of the gamepad node (``python -m app.gamepad``): a stick's move to the target's.

Starts its own backend subprocess (real time, a free loopback port), a real
:class:`~app.gamepad.node.GamepadNode` on SDL's virtual joystick
(:class:`~app.gamepad.virtual.VirtualPad`, read through the same SDL calls as a real controller)
and a separate subscriber session on ``magcap/state``. With the enabling button held and the
target still, the stick is pushed at a random moment between two of the node's polls (the node
polls at its own rate, as ``run`` does, so the wait for the next poll is counted), and the
latency runs to the first state sample at the subscriber whose target differs. The stick then
goes back to centre, and the next push goes the other way (the target stays where it was).
"""

from __future__ import annotations

import os
import random
import threading
import time

import numpy as np
import zenoh

from bench.backend import BenchBackend
from bench.timing import percentile
from server import protocol as proto
from server.zenoh_config import client_config

TRIALS = 40
SETTLE_S = 0.4
"""Stick centred this long before a push: the zero twist has stopped the target."""
TIMEOUT_S = 2.0

KEYS = {
    "gamepad_to_target_ms_p50": "a virtual joystick's stick push (enabling button held) to the "
    "target moving in state at a subscriber, the node polling at its rate (median) [ms]",
    "gamepad_to_target_ms_p95": "the same, 95th percentile [ms]",
    "gamepad_pushes_measured": "stick pushes measured",
}


class _Watch:
    """The latest target at a subscriber, and when it first changed after :meth:`arm`."""

    def __init__(self) -> None:
        self.target: np.ndarray | None = None
        self.count = 0
        self._armed: np.ndarray | None = None
        self.moved_at: float | None = None
        self.changed = threading.Event()

    def on_state(self, sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        state = proto.decode_state(sample.payload)
        target = np.asarray(state.target_position)
        self.target = target
        self.count += 1
        if self._armed is not None and np.linalg.norm(target - self._armed) > 1e-9:
            self._armed = None
            self.moved_at = now
            self.changed.set()

    def arm(self) -> None:
        self.moved_at = None
        self.changed.clear()
        self._armed = self.target


def run() -> dict[str, object]:
    """Every key of :data:`KEYS` (see the module docstring)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    with BenchBackend("gamepad") as backend:
        return _measure(backend)


def _measure(backend: BenchBackend) -> dict[str, object]:
    from app.bus import Bus
    from app.gamepad.device import GamepadDevice
    from app.gamepad.mapping import DEFAULT_MAPPING, Action, Axis
    from app.gamepad.node import POLL_HZ, GamepadNode, NodeStatus
    from app.gamepad.virtual import VirtualPad

    port = backend.port
    watch = _Watch()
    session = zenoh.open(client_config(port))
    subscriber = session.declare_subscriber(proto.KEY_STATE, watch.on_state)
    device = GamepadDevice()
    pad = VirtualPad()
    bus = Bus(client_config(port), "bench-gamepad", media=False)
    bus.start()
    lines: list[str] = []
    node = GamepadNode(bus, device, DEFAULT_MAPPING, say=lines.append)
    period_s = 1.0 / POLL_HZ
    failed = True
    try:

        def pump(seconds: float) -> None:
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                node.poll()
                time.sleep(period_s)

        deadline = time.monotonic() + 120.0
        while node.status is not NodeStatus.READY:
            if time.monotonic() > deadline or not backend.alive():
                raise RuntimeError(f"no lease or no backend ({lines[-3:]}); see {backend.log_name}")
            pump(0.1)
        pump(3.0)  # the capsule lifts off the floor and settles
        pad.set_button(DEFAULT_MAPPING.buttons[Action.ENABLE], True)
        latencies_ms: list[float] = []
        rng = random.Random(0)
        for trial in range(TRIALS):
            pad.set_axis(Axis.LEFTX, 0.0)
            pump(SETTLE_S)
            watch.arm()
            polled = time.perf_counter()
            node.poll()
            # The push lands at a random phase of the node's poll period.
            time.sleep(rng.uniform(0.0, period_s))
            pushed = time.perf_counter()
            pad.set_axis(Axis.LEFTX, 1.0 if trial % 2 == 0 else -1.0)
            end = pushed + TIMEOUT_S
            next_poll = polled + period_s
            while not watch.changed.is_set() and time.perf_counter() < end:
                time.sleep(max(0.0, next_poll - time.perf_counter()))
                node.poll()
                next_poll += period_s
            if watch.moved_at is not None:
                latencies_ms.append((watch.moved_at - pushed) * 1e3)
            pump(0.1)  # the pushes alternate: a short drive each way keeps the target in place
        pad.centre()
        pump(0.2)
        if not latencies_ms:
            raise RuntimeError(f"the target never moved; node said {lines[-5:]}")
        failed = False
        return {
            "gamepad_to_target_ms_p50": percentile(latencies_ms, 0.5),
            "gamepad_to_target_ms_p95": percentile(latencies_ms, 0.95),
            "gamepad_pushes_measured": len(latencies_ms),
        }
    finally:
        node.shutdown()
        bus.close()
        pad.detach()
        device.close()
        subscriber.undeclare()
        session.close()
        backend.keep_log = failed


if __name__ == "__main__":
    print(run())
