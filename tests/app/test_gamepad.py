"""The gamepad node against SDL's virtual joystick and a real backend (real time, over Zenoh).

The virtual joystick goes through the same SDL calls as a real controller; the node is the real
one (its Bus, its lease, its twists); the test drives the pad and calls the node's ``poll`` from
one thread, at the node's own poll rate.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from app.bus import Bus  # noqa: E402 - SDL's environment first
from app.gamepad.device import GamepadDevice  # noqa: E402
from app.gamepad.mapping import DEFAULT_MAPPING, Action, Axis  # noqa: E402
from app.gamepad.node import POLL_HZ, GamepadNode, NodeStatus  # noqa: E402
from app.gamepad.virtual import VirtualPad  # noqa: E402
from server.zenoh_config import client_config  # noqa: E402
from tests.server.harness import Client, backend, levitating, wait_for  # noqa: E402

pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]
ENABLE = DEFAULT_MAPPING.buttons[Action.ENABLE]
ESTOP = DEFAULT_MAPPING.buttons[Action.ESTOP]


@pytest.fixture(scope="module")
def port(tmp_path_factory: pytest.TempPathFactory):
    """A real-time backend (the dead-man runs on the wall clock), capsule levitating."""
    with backend(tmp_path_factory.mktemp("gamepad")) as proc:
        with Client(proc.port, "watch", token=False) as watch:
            watch.wait_state(levitating, 60.0)
        yield proc.port
        assert proc.alive(), proc.log()


class Rig:
    """A node with its device, a virtual pad, an observer client and the node's terminal."""

    def __init__(self, port: int, client_id: str) -> None:
        self.lines: list[str] = []
        self.device = GamepadDevice()
        self.pad = VirtualPad()
        self.bus = Bus(client_config(port), client_id, media=False)
        self.bus.start()
        self.node = GamepadNode(self.bus, self.device, DEFAULT_MAPPING, say=self.lines.append)
        self.watch = Client(port, f"{client_id}-watch", token=False)

    def pump(self, seconds: float, until: Callable[[], object] | None = None) -> object:
        """Poll the node at its rate for ``seconds`` or until ``until()`` is truthy."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.node.poll()
            if until is not None and (result := until()):
                return result
            time.sleep(1.0 / POLL_HZ)
        return None

    def ready(self) -> None:
        """Lease taken, controller open, backend state known."""
        got = self.pump(20.0, lambda: self.node.status is NodeStatus.READY)
        assert got, (self.node.status, self.lines)

    def target(self) -> np.ndarray:
        return np.asarray(self.watch.wait_state(lambda s: True).target_position)

    def close(self) -> None:
        self.node.shutdown()
        self.bus.close()
        self.watch.close()
        self.pad.detach()
        self.device.close()


@pytest.fixture
def rig(port: int, request: pytest.FixtureRequest):
    r = Rig(port, f"pad-{request.node.name[:40]}".replace("[", "-").replace("]", ""))
    try:
        yield r
    finally:
        r.close()


def test_an_axis_drives_the_target_and_releasing_enable_stops_it(rig: Rig) -> None:
    rig.ready()
    assert any("lease taken" in line for line in rig.lines), rig.lines
    start = rig.target()
    rig.pad.set_axis(Axis.LEFTX, 1.0)  # right, full deflection
    rig.pump(0.5)
    assert np.linalg.norm(rig.target() - start) < 1e-6, "moved without the enabling button"
    assert not any(not t.is_zero for t in rig.node.sent)

    rig.pad.set_button(ENABLE, True)
    moved = rig.pump(5.0, lambda: np.linalg.norm(rig.target() - start) > 0.004)
    assert moved, (rig.lines, rig.watch.latest().teleop)
    state = rig.watch.latest()
    assert state.teleop is not None and state.teleop.active
    driving = [t for t in rig.node.sent if not t.is_zero]
    assert driving and all(t.linear[1] > 0 and t.linear[0] == t.linear[2] == 0 for t in driving)
    # Refreshed at the mapping's rate while driving (20 Hz: 9 to 11 in half a second), on the
    # node's own schedule: half a second of polls at POLL_HZ on an injected clock, so that what
    # is checked is the schedule, not how promptly a loaded machine runs the test's loop.
    n0, t0 = len(rig.node.sent), time.monotonic()
    for k in range(1, round(0.5 * POLL_HZ) + 1):
        rig.node.poll(now_s=t0 + k / POLL_HZ)
    assert 9 <= len(rig.node.sent) - n0 <= 11, len(rig.node.sent) - n0

    rig.pad.set_button(ENABLE, False)
    rig.node.poll()
    released = time.monotonic()
    assert rig.node.sent[-1].is_zero
    rig.pump(1.0)
    after = [np.asarray(s.target_position) for t, s in rig.watch.states if t > released + 0.3]
    assert len(after) > 10
    assert max(np.linalg.norm(p - after[0]) for p in after) < 1e-9, "still moving after 0.3 s"
    n = len(rig.node.sent)
    rig.pump(0.3)
    assert len(rig.node.sent) == n, "sent twists with the enabling button released"
    assert any("stopped: the enabling button was released" in line for line in rig.lines)


def test_the_dead_zone_holds_still(rig: Rig) -> None:
    rig.ready()
    rig.pad.set_button(ENABLE, True)
    rig.pad.set_axis(Axis.LEFTY, -0.12)  # inside the 15 % dead zone
    rig.pad.set_axis(Axis.RIGHTX, 0.1)
    rig.pad.set_axis(Axis.RIGHTTRIGGER, 0.14)
    rig.pump(0.3)
    t0 = time.monotonic()
    rig.pump(1.0)
    assert rig.node.status is NodeStatus.DRIVING  # enabled, yet nothing to send
    assert not rig.node.sent, rig.node.sent
    targets = [np.asarray(s.target_position) for t, s in rig.watch.states if t > t0]
    headings = [np.asarray(s.target_heading) for t, s in rig.watch.states if t > t0]
    assert len(targets) > 10
    assert max(np.linalg.norm(p - targets[0]) for p in targets) < 1e-9
    assert max(np.linalg.norm(h - headings[0]) for h in headings) < 1e-9
    # Out of the dead zone, the same axis drives (the test above could not pass by a dead node).
    start = rig.target()
    rig.pad.set_axis(Axis.RIGHTX, 0.8)  # yaw right
    assert rig.pump(5.0, lambda: rig.node.sent and not rig.node.sent[-1].is_zero)
    assert rig.node.sent[-1].angular[2] > 0
    rig.pump(0.3)
    assert np.linalg.norm(rig.target() - start) < 1e-9  # heading only


def test_estop_button_engages_the_estop_and_refusals_are_said(rig: Rig, port: int) -> None:
    rig.ready()
    rig.pad.set_button(ESTOP, True)
    rig.pump(0.1)
    rig.pad.set_button(ESTOP, False)
    state = rig.pump(5.0, lambda: (s := rig.watch.latest()) is not None and s.estop and s)
    assert state, rig.lines
    assert any("E-STOP engaged" in line for line in rig.lines), rig.lines
    # Driving now is refused, and the node says why in the backend's words.
    rig.pad.set_button(ENABLE, True)
    rig.pad.set_axis(Axis.LEFTX, 1.0)
    said = rig.pump(3.0, lambda: [x for x in rig.lines if x.startswith("twist refused")])
    assert said and "estop_active" in said[0], rig.lines
    rig.pad.centre()
    rig.pump(0.2)
    # Reset as the lease holder (the node's token), so the backend is clean for other tests.
    with Client(port, rig.node.client_id, token=False) as holder:
        holder.lease_token = rig.node.token
        assert holder.cmd("reset").accepted
        holder.wait_state(lambda s: not s.estop and levitating(s), 60.0)


def test_twists_scale_to_the_published_speed_limit(rig: Rig, port: int) -> None:
    rig.ready()
    with Client(port, rig.node.client_id, token=False) as holder:
        holder.lease_token = rig.node.token
        assert holder.cmd("config", max_linear_speed=0.004).accepted
        try:
            rig.pump(5.0, lambda: rig.watch.latest().max_linear_speed == pytest.approx(0.004))
            rig.pad.set_button(ENABLE, True)
            rig.pad.set_axis(Axis.LEFTX, 1.0)
            rig.pad.set_axis(Axis.RIGHTTRIGGER, 1.0)  # a diagonal: clipped to the limit
            state = rig.pump(
                5.0, lambda: (s := rig.watch.latest()).teleop and s.teleop.active and s
            )
            assert state, rig.lines
            sent = [t for t in rig.node.sent if not t.is_zero]
            assert np.linalg.norm(sent[-1].linear) == pytest.approx(0.004)
            assert sent[-1].linear[1] == pytest.approx(sent[-1].linear[2])
            assert np.linalg.norm(state.teleop.commanded_linear) == pytest.approx(0.004)
            rig.pad.centre()
            rig.pump(0.2)
        finally:
            assert holder.cmd("config", max_linear_speed=0.01).accepted


def test_lease_held_elsewhere_is_said(port: int, tmp_path: Path) -> None:
    with Client(port, "other-operator") as other:
        other.take_lease()
        r = Rig(port, "pad-lease")
        try:
            said = r.pump(10.0, lambda: [x for x in r.lines if x.startswith("lease refused")])
            assert said and "other-operator" in said[0], r.lines
            assert r.node.status is NodeStatus.NO_LEASE
            other.release_lease()
            r.pad.set_button(ENABLE, True)  # a press takes the lease that is now free
            got = r.pump(5.0, lambda: r.node.token is not None)
            assert got, r.lines
            wait_for(lambda: (s := r.watch.latest()) and s.lease == "pad-lease", "lease", 5.0)
        finally:
            r.close()


def test_no_controller_waits_and_says_so(port: int) -> None:
    device = GamepadDevice()
    bus = Bus(client_config(port), "pad-none", media=False)
    bus.start()
    lines: list[str] = []
    try:
        node = GamepadNode(bus, device, DEFAULT_MAPPING, say=lines.append)
        for _ in range(20):
            assert node.poll() is NodeStatus.NO_CONTROLLER
            time.sleep(0.01)
        assert lines == ["no game controller found: waiting for one to be plugged in"]
        with VirtualPad("late pad"):
            wait_for(lambda: node.poll() is not NodeStatus.NO_CONTROLLER, "the pad", 5.0)
            assert any("game controller: late pad" in line for line in lines), lines
        assert node.poll() is NodeStatus.NO_CONTROLLER  # unplugged again
        assert lines[-1].startswith("no game controller found")
        node.shutdown()
    finally:
        bus.close()
        device.close()
