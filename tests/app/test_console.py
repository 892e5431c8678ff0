"""The console's glue without a browser: refusals logged once, held drives paced and ended."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
import viser

from app import jog
from app.bus import Bus
from app.console import Console
from server import protocol as proto
from server.zenoh_config import client_config
from sim.params import Params
from tests.app.fake_backend import LINEAR_SPEED, FakeBackend
from tests.server.test_zenoh_config import free_port, wait_for

TAB = "console-unit.0"
DOWN = jog.POSITION_BUTTONS[5]  # -Z: the fake backend refuses it (code gate)
UP = jog.POSITION_BUTTONS[4]


@pytest.fixture
def setup(params: Params) -> Iterator[tuple[Console, FakeBackend]]:
    port = free_port()
    backend = FakeBackend(port).start()
    bus = Bus(client_config(port), "console-unit")
    bus.start()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    console = Console(server, bus, params)
    console.start()
    try:
        wait_for(lambda: bus.sim_alive and bus.state is not None, "the fake backend")
        yield console, backend
    finally:
        console.stop()
        server.stop()
        bus.close()
        backend.stop()


def jogs(backend: FakeBackend) -> list[proto.JogCommand]:
    return [c for n, c in backend.commands if n is proto.CommandName.JOG]


def test_a_refusal_is_logged_with_its_reason_and_w(setup) -> None:
    console, backend = setup
    console.jog(TAB, DOWN, 0.001, proto.JogFrame.WORLD)
    refusal = wait_for(lambda: console.refusals and console.refusals[-1], "the refusal")
    assert refusal.what == "jog -Z" and refusal.client == TAB
    assert refusal.code is proto.RejectCode.GATE and "threshold" in refusal.reason
    assert refusal.w_text() == "w now 1 → predicted 0.2"
    console.jog(TAB, UP, 0.001, proto.JogFrame.WORLD)  # accepted: nothing logged
    wait_for(lambda: len(jogs(backend)) == 2, "the second jog")
    time.sleep(0.2)
    assert len(console.refusals) == 1


def twists(backend: FakeBackend) -> list[proto.TwistCommand]:
    return [c for n, c in backend.commands if n is proto.CommandName.TWIST]


def test_a_held_drive_is_refreshed_by_the_console_and_stopped_by_a_zero_twist(setup) -> None:
    console, backend = setup
    console.drive_tick(TAB, UP, proto.JogFrame.WORLD, 0.5)
    time.sleep(0.35)
    console.drive_tick(TAB, UP, proto.JogFrame.WORLD, 0.5)  # the browser's next, late tick
    time.sleep(0.3)
    console.end_drive(TAB)
    stop = wait_for(
        lambda: (t := twists(backend)) and not any(t[-1].linear) and t[-1], "the zero twist"
    )
    driving = twists(backend)[:-1]
    # 0.65 s at TWIST_REFRESH_S (0.05 s): 13 refreshes on an idle machine; a loaded one drops
    # some of them (their validity passed in the queue), never most.
    assert len(driving) >= 6, "refreshes should come every 0.05 s, browser ticks or not"
    assert all(c.linear == (0.0, 0.0, 0.5 * LINEAR_SPEED) for c in driving)
    assert all(c.angular == (0.0, 0.0, 0.0) and c.frame is proto.JogFrame.WORLD for c in driving)
    seqs = [c.seq for c in twists(backend)]
    assert seqs == sorted(set(seqs)), "seq must increase"
    assert stop.angular == (0.0, 0.0, 0.0)
    n = len(twists(backend))
    time.sleep(0.4)
    assert len(twists(backend)) == n, "nothing after the stop"
    assert console.driver.active(TAB) is None


def test_a_drive_whose_browser_went_quiet_stops_with_a_zero_twist(setup) -> None:
    console, backend = setup
    console.drive_tick(TAB, UP, proto.JogFrame.WORLD, 1.0)
    time.sleep(jog.HOLD_GRACE_S + 0.3)
    last = twists(backend)[-1]
    assert last.linear == (0.0, 0.0, 0.0), "the expired drive ends with a stop"
    n = len(twists(backend))
    time.sleep(0.4)
    assert len(twists(backend)) == n
