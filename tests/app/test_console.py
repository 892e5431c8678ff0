"""The console's glue without a browser: refusals logged once, held jogs paced and ended."""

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
from tests.app.fake_backend import FakeBackend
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


def test_a_hold_is_refreshed_by_the_console_until_released(setup) -> None:
    console, backend = setup
    console.hold_tick(TAB, UP, 0.001, proto.JogFrame.WORLD)
    time.sleep(0.35)
    console.hold_tick(TAB, UP, 0.001, proto.JogFrame.WORLD)  # the browser's next, late tick
    time.sleep(0.3)
    console.end_hold(TAB, UP)
    held = [c for c in jogs(backend) if c.hold]
    assert len(held) >= 5, "refreshes should come every 0.1 s, browser ticks or not"
    assert all(c.delta == jog.held_delta(UP, 0.001, 25.0) for c in held)
    # A refresh queued before the release is sent or dropped within its expiry; after that,
    # nothing more comes.
    time.sleep(proto.HOLD_TIMEOUT_S)
    n = len(jogs(backend))
    time.sleep(0.4)
    assert len(jogs(backend)) == n, "no refresh after the release"


def test_a_hold_whose_browser_went_quiet_expires(setup) -> None:
    console, backend = setup
    console.hold_tick(TAB, UP, 0.001, proto.JogFrame.WORLD)
    time.sleep(jog.HOLD_GRACE_S + 0.3)
    n = len(jogs(backend))
    time.sleep(0.4)
    assert len(jogs(backend)) == n
