"""The console's Zenoh side: state in, commands out, liveliness both ways.

:class:`Bus` owns one Zenoh session and keeps, for the rest of the console:

- the latest :class:`~server.protocol.State` from ``magcap/state`` (decoded in Zenoh's callback
  thread, read by the UI loop without locks: a single reference swap);
- the latest camera frame (``magcap/camera``: JPEG bytes and their :class:`CameraFrame`) and
  coverage report (``magcap/coverage``), the same way;
- whether the backend is alive, from its liveliness token ``magcap/alive/sim``, or still
  starting (``magcap/alive/starting``);
- which consoles are alive (``magcap/alive/client/*``), for the observer count;
- the console's own liveliness tokens (one for the process, one per browser tab);
- a command sender: commands are queued and sent as Zenoh queries by one worker thread, so a
  slow or absent backend never blocks a GUI callback, and commands keep their order.

Every command gets a fresh sequence number (:meth:`Bus.next_seq`); the reply (or the absence of
one) comes back as a :class:`CommandResult` to the callback given with the command.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import itertools
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import zenoh

from server import protocol as proto

log = logging.getLogger(__name__)

REPLY_TIMEOUT_S = 2.0
"""How long a command waits for its reply before it counts as unanswered [s]."""
STALE_STATE_S = 1.0
"""With no state for this long [s], a live backend is shown as silent."""


class ConnectionStatus(StrEnum):
    """What the console knows about the backend."""

    CONNECTED = "connected"
    """The backend's liveliness token is present and state is arriving."""
    SILENT = "connected, no state"
    """The token is present but no state arrived for :data:`STALE_STATE_S`."""
    STARTING = "backend starting: compiling (first run only)"
    """No backend token yet, but a backend's ``magcap/alive/starting``: it is compiling its
    kernels (tens of seconds the first time on a machine)."""
    DISCONNECTED = "disconnected"
    """No backend liveliness token."""

    @property
    def serving(self) -> bool:
        """Whether a backend is up and answering (connected, with or without state)."""
        return self is ConnectionStatus.CONNECTED or self is ConnectionStatus.SILENT


@dataclass(frozen=True)
class CommandResult:
    """The outcome of one command.

    Attributes:
        name: Which command.
        command: The message that was sent.
        reply: The backend's reply, None when none came.
        error: Why there is no reply (timeout, backend down), None when there is one.
        rtt_s: Time from sending to the reply (or to giving up) [s].
    """

    name: proto.CommandName
    command: Any
    reply: proto.Reply | None
    error: str | None
    rtt_s: float

    @property
    def accepted(self) -> bool:
        """True only for a reply that says accepted."""
        return self.reply is not None and self.reply.accepted

    @property
    def reason(self) -> str:
        """Human-readable reason of a refusal (or of the missing reply)."""
        if self.reply is not None:
            return self.reply.reason or ("accepted" if self.reply.accepted else "refused")
        return self.error or "no reply"


ResultCallback = Callable[[CommandResult], None]


@dataclass
class _Pending:
    name: proto.CommandName
    command: Any
    on_result: ResultCallback | None
    queued_at: float
    expires_s: float | None


class Bus:
    """One Zenoh session for the console (see the module docstring).

    Args:
        config: The session's config (``server.zenoh_config.client_config``).
        console_id: This console's client id (its process-level liveliness token).
        reply_timeout_s: How long a command waits for its reply [s].
        media: Subscribe to the camera, coverage and gate preview too (the web console); False
            for a node that only drives and reads state (the gamepad), which then never receives
            the camera's JPEG stream.
    """

    def __init__(
        self,
        config: zenoh.Config,
        console_id: str,
        reply_timeout_s: float = REPLY_TIMEOUT_S,
        *,
        media: bool = True,
    ) -> None:
        proto.alive_client_key(console_id)  # validates the id before anything is opened
        self.console_id = console_id
        self.reply_timeout_s = reply_timeout_s
        self.media = media
        self._config = config
        self._session: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._tokens: dict[str, Any] = {}
        self._tokens_lock = threading.Lock()
        # Seq numbers start at the wall clock in µs so that a restarted console never reuses
        # the seq numbers of its previous run (a backend may treat old seqs as replays).
        self._seq = itertools.count(time.time_ns() // 1000)
        self._seq_lock = threading.Lock()
        self._queue: queue.Queue[_Pending | None] = queue.Queue()
        self._worker: threading.Thread | None = None
        # Reads (a trainee's attempts) get their own thread: a slow one never holds back a
        # command (an e-stop) queued behind it.
        self._reads = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="bus-read")
        self._state_listeners: list[Callable[[proto.State], None]] = []
        self._event_listeners: list[Callable[[proto.Event], None]] = []
        self._alive_listeners: list[Callable[[bool], None]] = []

        self.state: proto.State | None = None
        """The latest state sample (None before the first)."""
        self.state_received_at: float = 0.0
        """``time.monotonic()`` when :attr:`state` arrived."""
        self.state_count: int = 0
        """How many state samples arrived since start."""
        self.sim_alive: bool = False
        """Whether the backend's liveliness token is present."""
        self.sim_starting: bool = False
        """Whether a backend's ``magcap/alive/starting`` token is present."""
        self.alive_clients: set[str] = set()
        """Client ids whose liveliness tokens are present (this console's included)."""
        self.bad_samples: int = 0
        """State or event samples that failed to decode (logged once each kind)."""
        self.state_arrived = threading.Event()
        """Set at each state sample; the UI loop waits on it and clears it."""
        self.camera: tuple[bytes, proto.CameraFrame] | None = None
        """The latest camera frame: JPEG bytes and what it shows (None before the first)."""
        self.camera_count: int = 0
        """How many camera frames arrived since start."""
        self.coverage: proto.CoverageReport | None = None
        """The latest coverage report (None before the first)."""
        self.preview: proto.GatePreview | None = None
        """The latest gate preview (``magcap/gate/preview``), None before the first."""

    # ---------------------------------------------------------------------------------------
    # Life cycle
    # ---------------------------------------------------------------------------------------

    def start(self) -> None:
        """Open the session, subscribe, declare the console's token and start the sender."""
        self._session = session = zenoh.open(self._config)
        live = session.liveliness()
        if self.media:
            self._declared += [
                session.declare_subscriber(proto.KEY_CAMERA, self._on_camera_sample),
                session.declare_subscriber(proto.KEY_COVERAGE, self._on_coverage_sample),
                session.declare_subscriber(proto.KEY_GATE_PREVIEW, self._on_preview_sample),
            ]
        self._declared += [
            session.declare_subscriber(proto.KEY_STATE, self._on_state_sample),
            session.declare_subscriber(proto.KEY_EVENTS, self._on_event_sample),
            live.declare_subscriber(proto.KEY_ALIVE_SIM, self._on_sim_token, history=True),
            live.declare_subscriber(
                proto.KEY_ALIVE_STARTING, self._on_starting_token, history=True
            ),
            live.declare_subscriber(proto.KEY_ALIVE_CLIENTS, self._on_client_token, history=True),
        ]
        self.declare_client(self.console_id)
        self._worker = threading.Thread(target=self._send_loop, name="bus-sender", daemon=True)
        self._worker.start()

    def close(self) -> None:
        """Stop the sender, drop the tokens and close the session (idempotent).

        Closing explicitly matters: a Zenoh session left open keeps its threads, and the
        interpreter then hangs at exit.
        """
        if self._worker is not None:
            self._queue.put(None)
            self._worker.join(timeout=self.reply_timeout_s + 1.0)
            self._worker = None
        self._reads.shutdown(wait=False, cancel_futures=True)
        session, self._session = self._session, None
        if session is None:
            return
        with self._tokens_lock:
            tokens, self._tokens = list(self._tokens.values()), {}
        for entity in [*tokens, *self._declared]:
            # An entity already gone with a closing session has nothing left to free.
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared = []
        session.close()

    def __enter__(self) -> Bus:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------------------------------
    # Liveliness
    # ---------------------------------------------------------------------------------------

    def declare_client(self, client_id: str) -> None:
        """Declare the liveliness token ``magcap/alive/client/<client_id>`` (a browser tab's)."""
        key = proto.alive_client_key(client_id)
        with self._tokens_lock:
            if client_id in self._tokens or self._session is None:
                return
            self._tokens[client_id] = self._session.liveliness().declare_token(key)

    def undeclare_client(self, client_id: str) -> None:
        """Drop the token of ``client_id`` (the backend then knows that tab is gone)."""
        with self._tokens_lock:
            token = self._tokens.pop(client_id, None)
        if token is not None:
            token.undeclare()

    @property
    def status(self) -> ConnectionStatus:
        """Connection status from the backend's token and the age of the latest state."""
        if not self.sim_alive:
            return ConnectionStatus.STARTING if self.sim_starting else ConnectionStatus.DISCONNECTED
        if self.state is None or time.monotonic() - self.state_received_at > STALE_STATE_S:
            return ConnectionStatus.SILENT
        return ConnectionStatus.CONNECTED

    # ---------------------------------------------------------------------------------------
    # Listeners (called from Zenoh's threads: keep them short)
    # ---------------------------------------------------------------------------------------

    def on_state(self, listener: Callable[[proto.State], None]) -> None:
        """Call ``listener(state)`` for each state sample."""
        self._state_listeners.append(listener)

    def on_event(self, listener: Callable[[proto.Event], None]) -> None:
        """Call ``listener(event)`` for each ``magcap/events`` record."""
        self._event_listeners.append(listener)

    def on_alive(self, listener: Callable[[bool], None]) -> None:
        """Call ``listener(alive)`` when the backend's token appears or disappears."""
        self._alive_listeners.append(listener)

    def _on_state_sample(self, sample: zenoh.Sample) -> None:
        try:
            state = proto.decode_state(sample.payload)
        except proto.ProtocolError as exc:
            self._bad_sample("state", exc)
            return
        self.state = state
        self.state_received_at = time.monotonic()
        self.state_count += 1
        self.state_arrived.set()
        for listener in self._state_listeners:
            listener(state)

    def _on_event_sample(self, sample: zenoh.Sample) -> None:
        try:
            event = proto.decode_event(sample.payload)
        except proto.ProtocolError as exc:
            self._bad_sample("event", exc)
            return
        for listener in self._event_listeners:
            listener(event)

    def _on_camera_sample(self, sample: zenoh.Sample) -> None:
        try:
            frame = proto.decode_camera_frame(sample.attachment)
        except proto.ProtocolError as exc:
            self._bad_sample("camera", exc)
            return
        self.camera = (sample.payload.to_bytes(), frame)
        self.camera_count += 1

    def _on_coverage_sample(self, sample: zenoh.Sample) -> None:
        try:
            self.coverage = proto.decode_coverage(sample.payload)
        except proto.ProtocolError as exc:
            self._bad_sample("coverage", exc)

    def _on_preview_sample(self, sample: zenoh.Sample) -> None:
        try:
            self.preview = proto.decode_preview(sample.payload)
        except proto.ProtocolError as exc:
            self._bad_sample("preview", exc)

    def _bad_sample(self, kind: str, exc: proto.ProtocolError) -> None:
        self.bad_samples += 1
        if self.bad_samples == 1:  # one line, not one per sample at 50 Hz
            log.warning("undecodable %s sample (further ones counted silently): %s", kind, exc)

    def _on_sim_token(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        if alive == self.sim_alive:
            return
        self.sim_alive = alive
        log.info("backend %s", "alive" if alive else "gone")
        for listener in self._alive_listeners:
            listener(alive)

    def _on_starting_token(self, sample: zenoh.Sample) -> None:
        self.sim_starting = sample.kind == zenoh.SampleKind.PUT
        if self.sim_starting:
            log.info("backend starting: compiling its kernels (long on the first run only)")

    def _on_client_token(self, sample: zenoh.Sample) -> None:
        client = proto.client_from_alive_key(str(sample.key_expr))
        if client is None:
            return
        if sample.kind == zenoh.SampleKind.PUT:
            self.alive_clients.add(client)
        else:
            self.alive_clients.discard(client)

    # ---------------------------------------------------------------------------------------
    # Commands
    # ---------------------------------------------------------------------------------------

    def next_seq(self) -> int:
        """A fresh sequence number (unique in this process, increasing)."""
        with self._seq_lock:
            return next(self._seq)

    def send(
        self,
        command: Any,
        on_result: ResultCallback | None = None,
        *,
        expires_s: float | None = None,
    ) -> None:
        """Queue ``command`` (a protocol command struct) for sending; never blocks.

        Args:
            command: The message; its type picks the key ``magcap/cmd/<name>``.
            on_result: Called with the :class:`CommandResult` from the sender thread.
            expires_s: Drop the command, without a result, if it waited longer than this in the
                queue [s]: a held jog's refresh is worthless once late (the dead-man has fired).
        """
        name = proto.COMMAND_NAMES[type(command)]
        self._queue.put(_Pending(name, command, on_result, time.monotonic(), expires_s))

    def _send_loop(self) -> None:
        while (item := self._queue.get()) is not None:
            waited = time.monotonic() - item.queued_at
            if item.expires_s is not None and waited > item.expires_s:
                continue
            result = self._query(item)
            if item.on_result is not None:
                try:
                    item.on_result(result)
                except Exception:  # a UI bug must not kill the sender
                    log.exception("command result callback failed")

    def query_attempts(
        self,
        query: proto.AttemptsQuery,
        on_reply: Callable[[proto.AttemptsReply | None, str | None], None],
    ) -> None:
        """Ask the backend for a trainee's attempts (``magcap/training/attempts``); never
        blocks. ``on_reply(reply, None)``, or ``(None, why)`` without an answer, from the
        reading thread."""

        def ask() -> None:
            reply, error = self._ask_attempts(query)
            try:
                on_reply(reply, error)
            except Exception:
                log.exception("attempts callback failed")

        with contextlib.suppress(RuntimeError):  # closing: nobody waits for the answer
            self._reads.submit(ask)

    def _ask_attempts(
        self, query: proto.AttemptsQuery
    ) -> tuple[proto.AttemptsReply | None, str | None]:
        session = self._session
        if session is None:
            return None, "console is shutting down"
        if not self.sim_alive:
            return None, "backend disconnected"
        try:
            for reply in session.get(
                proto.KEY_TRAINING_ATTEMPTS,
                payload=proto.encode(query),
                timeout=self.reply_timeout_s,
            ):
                if reply.ok is None:
                    continue
                try:
                    return proto.decode_attempts_reply(reply.ok.payload), None
                except proto.ProtocolError as exc:
                    return None, f"undecodable reply: {exc}"
        except zenoh.ZError as exc:
            return None, f"query failed: {exc}"
        return None, f"no reply within {self.reply_timeout_s:g} s"

    def _query(self, item: _Pending) -> CommandResult:
        t0 = time.monotonic()

        def result(reply: proto.Reply | None, error: str | None) -> CommandResult:
            return CommandResult(item.name, item.command, reply, error, time.monotonic() - t0)

        session = self._session
        if session is None:
            return result(None, "console is shutting down")
        if not self.sim_alive:
            # No query at all: it would only wait out its timeout.
            return result(None, "backend disconnected")
        try:
            replies = session.get(
                proto.cmd_key(item.name),
                payload=proto.encode(item.command),
                timeout=self.reply_timeout_s,
            )
            for reply in replies:
                if reply.ok is None:
                    continue
                try:
                    return result(proto.decode_reply(reply.ok.payload), None)
                except proto.ProtocolError as exc:
                    return result(None, f"undecodable reply: {exc}")
        except zenoh.ZError as exc:
            return result(None, f"query failed: {exc}")
        return result(None, f"no reply within {self.reply_timeout_s:g} s")


__all__ = ["REPLY_TIMEOUT_S", "STALE_STATE_S", "Bus", "CommandResult", "ConnectionStatus"]
