"""The console's bus against a protocol-only fake backend: state, liveliness, commands."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from app.bus import Bus, CommandResult, ConnectionStatus
from server import protocol as proto
from server.zenoh_config import client_config
from tests.app.fake_backend import FakeBackend
from tests.server.harness import READY_TIMEOUT_S, BackendProcess
from tests.server.test_zenoh_config import free_port, wait_for


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def bus(port: int) -> Iterator[Bus]:
    b = Bus(client_config(port), "console-unit", reply_timeout_s=2.0)
    b.start()
    yield b
    b.close()


def send_and_wait(bus: Bus, command: object) -> CommandResult:
    done = threading.Event()
    results: list[CommandResult] = []

    def on_result(result: CommandResult) -> None:
        results.append(result)
        done.set()

    bus.send(command, on_result)
    assert done.wait(10.0), "no command result"
    return results[0]


def test_state_and_liveliness(bus: Bus, port: int) -> None:
    assert bus.status is ConnectionStatus.DISCONNECTED
    with FakeBackend(port):
        wait_for(lambda: bus.status is ConnectionStatus.CONNECTED, "connected")
        wait_for(lambda: bus.state_count > 5, "state samples")
        assert bus.state is not None and bus.state.w == pytest.approx(15.2)
        wait_for(lambda: "console-unit" in bus.alive_clients, "our own token seen")
    wait_for(lambda: bus.status is ConnectionStatus.DISCONNECTED, "disconnected")


def test_commands_get_replies_and_refusals(bus: Bus, port: int) -> None:
    with FakeBackend(port) as backend:
        wait_for(lambda: bus.sim_alive, "the backend")
        up = proto.JogCommand(
            client="console-unit.0",
            seq=bus.next_seq(),
            kind=proto.JogKind.POSITION,
            frame=proto.JogFrame.WORLD,
            delta=(0.0, 0.0, 0.001),
        )
        ok = send_and_wait(bus, up)
        assert ok.accepted and ok.reply is not None and ok.reply.seq == up.seq
        down = proto.JogCommand(
            client="console-unit.0",
            seq=bus.next_seq(),
            kind=proto.JogKind.POSITION,
            frame=proto.JogFrame.WORLD,
            delta=(0.0, 0.0, -0.001),
        )
        refused = send_and_wait(bus, down)
        assert not refused.accepted
        assert refused.reply is not None and refused.reply.code is proto.RejectCode.GATE
        assert "threshold" in refused.reason and refused.reply.w_predicted == pytest.approx(0.2)
        assert [c.seq for _, c in backend.commands] == [up.seq, down.seq]


def test_commands_without_a_backend_fail_fast(bus: Bus) -> None:
    result = send_and_wait(bus, proto.EstopCommand(client="console-unit.0", seq=bus.next_seq()))
    assert result.reply is None and not result.accepted
    assert "disconnected" in result.reason
    assert result.rtt_s < 0.5


def test_seq_numbers_increase_and_tab_tokens_come_and_go(bus: Bus) -> None:
    seqs = [bus.next_seq() for _ in range(5)]
    assert seqs == sorted(seqs) and len(set(seqs)) == 5
    bus.declare_client("console-unit.7")
    wait_for(lambda: "console-unit.7" in bus.alive_clients, "the tab's token")
    bus.undeclare_client("console-unit.7")
    wait_for(lambda: "console-unit.7" not in bus.alive_clients, "the tab's token to go")


def test_bad_console_id_is_refused() -> None:
    from sim.errors import InvalidInputError

    with pytest.raises(InvalidInputError):
        Bus(client_config(free_port()), "not a valid id")


def test_a_starting_backend_is_shown_as_starting_then_connected(
    bus: Bus, port: int, tmp_path
) -> None:
    """The real backend: its start (the kernels' compilation) is told, not "disconnected"."""
    assert bus.status is ConnectionStatus.DISCONNECTED
    seen: list[ConnectionStatus] = []
    backend = BackendProcess(port, [], tmp_path / "backend.log").start()
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S  # a hang detector
        while bus.status is not ConnectionStatus.CONNECTED and time.monotonic() < deadline:
            if not seen or seen[-1] is not bus.status:
                seen.append(bus.status)
            time.sleep(0.01)
        seen.append(bus.status)
    finally:
        backend.stop()
    assert ConnectionStatus.STARTING in seen, (seen, backend.log())
    assert seen[-1] is ConnectionStatus.CONNECTED, seen
    assert seen.index(ConnectionStatus.STARTING) < seen.index(ConnectionStatus.CONNECTED)
    # The text the console's status line shows meanwhile.
    assert ConnectionStatus.STARTING.value == "backend starting: compiling (first run only)"
    wait_for(lambda: bus.status is ConnectionStatus.DISCONNECTED, "disconnected after the stop")
