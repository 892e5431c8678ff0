"""The backend killed and restarted while a client waits: a clean timeout, then service again."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import pytest

from server import protocol as proto
from tests.server.harness import READY_TIMEOUT_S, BackendProcess, Client, free_port, wait_for

pytestmark = pytest.mark.timeout(300)


def _all_threads_stopped(pid: int) -> bool:
    """Every thread of ``pid`` in the stopped state ("T" in /proc/PID/task/TID/stat)."""
    states = []
    for stat in Path(f"/proc/{pid}/task").glob("*/stat"):
        try:
            states.append(stat.read_text().rsplit(")", 1)[1].split()[0])
        except (OSError, IndexError):
            return False
    return bool(states) and all(state in ("T", "t") for state in states)


def test_client_survives_a_backend_kill_and_restart(tmp_path) -> None:
    port = free_port()
    first = BackendProcess(port, [], tmp_path / "first.log").start()
    second = None
    try:
        with Client(port, "patient") as c:
            c.wait_state(lambda s: True, READY_TIMEOUT_S)
            assert c.cmd("lease", action="take").accepted
            # Freeze the backend, so that a command is in flight when it dies.
            first.proc.send_signal(signal.SIGSTOP)
            # The stop is asynchronous: wait until every thread of the backend is stopped, or a
            # busy machine lets it answer the command below first.
            wait_for(lambda: _all_threads_stopped(first.proc.pid), "the backend to stop", 5.0)
            outcome: dict[str, object] = {}

            def wait_for_reply() -> None:
                start = time.monotonic()
                try:
                    outcome["replies"] = c.ask_raw(
                        "jog", b'{"client": "patient", "seq": 1, "kind": "position",'
                        b' "frame": "world", "delta": [0, 0, 0]}', timeout_s=3.0,
                    )  # fmt: skip
                except Exception as error:  # an error is fine too, as long as it is clean
                    outcome["error"] = error
                outcome["waited_s"] = time.monotonic() - start

            waiter = threading.Thread(target=wait_for_reply)
            waiter.start()
            time.sleep(0.3)
            first.kill()
            waiter.join(10.0)
            assert not waiter.is_alive(), "the get never returned"
            assert outcome["waited_s"] <= 3.5, outcome
            replies = outcome.get("replies", [])
            assert all(r.ok is None for r in replies), replies  # no acknowledgement from the dead
            # While it is down: a get times out cleanly.
            start = time.monotonic()
            assert [r for r in c.ask_raw("estop", b"{}", timeout_s=1.0) if r.ok] == []
            assert time.monotonic() - start < 2.0
            # Restarted on the same port: the client reconnects by itself and is served again.
            second = BackendProcess(port, [], tmp_path / "second.log").start()

            def served() -> proto.Reply | None:
                ok = [r for r in c.ask_raw("lease", b'{"client": "patient", "action": "take"}',
                                           timeout_s=1.0) if r.ok]  # fmt: skip
                return proto.decode_reply(ok[0].ok.payload) if ok else None

            reply = wait_for(served, "the restarted backend's reply", READY_TIMEOUT_S)
            assert reply.accepted  # a new backend: the lease was free again
            # States flow again, from the new backend (its lease holder is this client).
            n = len(c.states)
            wait_for(
                lambda: len(c.states) > n and c.latest().lease == "patient",
                "states from the restarted backend",
                10.0,
            )
    finally:
        first.kill()
        if second is not None:
            assert second.stop() == 0, second.log()
