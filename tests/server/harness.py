"""Helpers for the backend tests: the real ``python -m server`` as a subprocess, and clients.

Every backend listens on a free loopback port with the settings of server.zenoh_config, and
every client dials that port; multicast scouting is disabled.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from server import protocol as proto
from server.zenoh_config import client_config

ROOT = Path(__file__).resolve().parents[2]
#: How long a backend may take to publish its first state: a hang detector, not a claim on start-up
#: time (4–5 s on a quiet machine, 35 s and more under the parallel test phase's load).
READY_TIMEOUT_S = 120.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_for(predicate: Callable[[], Any], what: str, timeout_s: float = 15.0) -> Any:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if result := predicate():
            return result
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class BackendProcess:
    """``python -m server`` on ``port`` with extra arguments; stderr goes to a log file."""

    def __init__(self, port: int, args: list[str], log_path: Path) -> None:
        self.port = port
        self.args = args
        self.log_path = log_path
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> BackendProcess:
        cmd = [sys.executable, "-m", "server", *self.args]
        if "--zenoh-config" not in self.args:
            cmd += ["--port", str(self.port)]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        with self.log_path.open("ab") as log:
            self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=log, env=env)
        return self

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def kill(self) -> None:
        self.stop(signal.SIGKILL)


@contextmanager
def backend(tmp_path: Path, *args: str, port: int | None = None) -> Iterator[BackendProcess]:
    """A running backend (ready: its first state reached a client); stopped on exit."""
    port = port or free_port()
    proc = BackendProcess(port, list(args), tmp_path / f"backend-{port}.log").start()
    try:
        with Client(port, "probe", token=False) as probe:
            try:
                probe.wait_state(lambda s: True, READY_TIMEOUT_S)
            except AssertionError:
                raise AssertionError(f"backend never published state:\n{proc.log()}") from None
        yield proc
    finally:
        code = proc.stop()
        assert code in (0, -signal.SIGKILL, None), f"backend exit {code}:\n{proc.log()}"


def watch_replay(
    path: Path, tmp_path: Path, n_states: int, n_events: int, timeout_s: float = 60.0
) -> tuple[list[tuple[float, proto.State]], list[proto.Event]]:
    """``python -m server --replay path`` watched by a client until it has seen ``n_states``
    states and ``n_events`` events and the replay has ended; what the client saw (states with
    their arrival times). The replay refuses commands (``replaying``): checked on the way."""
    port = free_port()
    with Client(port, "reviewer", token=False) as viewer:
        replay = BackendProcess(port, ["--replay", str(path)], tmp_path / "replay.log").start()
        try:
            wait_for(lambda: viewer.states, "the replay's first state", 30.0)
            reply = viewer.ask("lease", {"client": "reviewer", "action": "take"})
            assert not reply.accepted and reply.code == proto.RejectCode.REPLAYING
            wait_for(lambda: len(viewer.states) >= n_states, "every replayed state", timeout_s)
            wait_for(lambda: len(viewer.events) >= n_events, "every replayed event", 5.0)
            assert replay.proc.wait(10.0) == 0, replay.log()
        finally:
            replay.stop()
        return list(viewer.states), list(viewer.events)


class Client:
    """A console stand-in: a Zenoh session, a liveliness token, state and event subscribers."""

    def __init__(
        self,
        port: int,
        client_id: str,
        *,
        token: bool = True,
        config: zenoh.Config | None = None,
        keep: int = 20000,
    ) -> None:
        self.id = client_id
        self.session = zenoh.open(config or client_config(port))
        self.token = (
            self.session.liveliness().declare_token(proto.alive_client_key(client_id))
            if token
            else None
        )
        # Zenoh's callback thread appends while the test reads: both go through the lock, and
        # readers get a copy (iterating a deque another thread appends to raises).
        self._states: deque[tuple[float, proto.State]] = deque(maxlen=keep)
        self._events: deque[proto.Event] = deque(maxlen=keep)
        self._lock = threading.Lock()
        self._subs = [
            self.session.declare_subscriber(proto.KEY_STATE, self._on_state),
            self.session.declare_subscriber(proto.KEY_EVENTS, self._on_event),
        ]
        self._seq = 0
        self.received = 0
        """States received so far (``states`` keeps only the latest ``keep``)."""
        self.lease_token: str | None = None
        """The token of the lease this client took (sent with its lease-gated commands)."""

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        with suppress(Exception):
            self.session.close()

    def _on_state(self, sample: zenoh.Sample) -> None:
        state = proto.decode_state(sample.payload)
        with self._lock:
            self._states.append((time.monotonic(), state))
            self.received += 1

    def _on_event(self, sample: zenoh.Sample) -> None:
        event = proto.decode_event(sample.payload)
        with self._lock:
            self._events.append(event)

    @property
    def states(self) -> list[tuple[float, proto.State]]:
        """A copy of the received states as ``(monotonic arrival [s], State)``, oldest first."""
        with self._lock:
            return list(self._states)

    @property
    def events(self) -> list[proto.Event]:
        """A copy of the received events, oldest first."""
        with self._lock:
            return list(self._events)

    # -- state ----------------------------------------------------------------------------------

    def latest(self) -> proto.State | None:
        with self._lock:
            return self._states[-1][1] if self._states else None

    def wait_state(self, predicate: Callable[[proto.State], Any], timeout_s: float = 15.0):
        def check() -> proto.State | None:
            s = self.latest()
            return s if s is not None and predicate(s) else None

        return wait_for(check, "a state matching the predicate", timeout_s)

    def wait_sim_time(self, dt_s: float, timeout_s: float = 30.0) -> proto.State:
        """Wait until the simulated clock has advanced ``dt_s`` [s] from now."""
        t0 = self.wait_state(lambda s: True).t
        return self.wait_state(lambda s: s.t >= t0 + dt_s, timeout_s)

    # -- commands -------------------------------------------------------------------------------

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def ask_raw(self, name: str, payload: bytes | None, timeout_s: float = 5.0) -> list[Any]:
        """Every reply (ok or err) to one query on ``magcap/cmd/<name>``."""
        kwargs = {} if payload is None else {"payload": payload}
        return list(self.session.get(f"{proto.KEY_CMD_PREFIX}/{name}", timeout=timeout_s, **kwargs))

    def ask(self, name: str, payload: bytes | dict | msgspec.Struct, timeout_s: float = 5.0):
        """The decoded reply to one command (exactly one reply expected)."""
        if isinstance(payload, dict):
            payload = json.dumps(payload).encode()
        elif isinstance(payload, msgspec.Struct):
            payload = proto.encode(payload)
        replies = self.ask_raw(name, payload, timeout_s)
        assert len(replies) == 1, f"expected one reply, got {replies}"
        assert replies[0].ok is not None, f"error reply: {replies[0].err}"
        return proto.decode_reply(replies[0].ok.payload)

    def cmd(self, command: str, /, **fields: Any) -> proto.Reply:
        """Send a command as this client, with the next ``seq`` (unless given) and the lease
        token it holds (unless ``token`` is given; ``token=None`` sends none)."""
        body = {"client": self.id, **fields}
        if command != "lease" or "seq" in fields:
            body.setdefault("seq", self.next_seq())
        gated = command not in ("estop", "lease") or fields.get("action") == "release"
        if gated and "token" not in fields and self.lease_token is not None:
            body["token"] = self.lease_token
        if body.get("token", 0) is None:
            del body["token"]
        reply = self.ask(command, body)
        if "seq" in body:
            assert reply.seq == body["seq"], (reply, body)
        return reply

    def take_lease(self) -> None:
        reply = wait_for(
            lambda: (r := self.cmd("lease", action="take")).accepted and r, "the lease", 10.0
        )
        assert reply.accepted and reply.token
        self.lease_token = reply.token
        self.wait_state(lambda s: s.lease == self.id, 5.0)

    def release_lease(self) -> None:
        assert self.cmd("lease", action="release").accepted
        self.lease_token = None

    def jog(self, kind: str, delta: tuple[float, float, float], **fields: Any) -> proto.Reply:
        return self.cmd(
            "jog", kind=kind, frame=fields.pop("frame", "world"), delta=list(delta), **fields
        )


def levitating(state: proto.State) -> bool:
    """The capsule is off the floor and near its target (the loop holds it)."""
    return state.tracking_error_m < 0.003 and state.localization.status == "ok"
