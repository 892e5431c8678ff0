"""The backend process's parts wired to Zenoh: session, token, publishers, queryable, liveliness.

:class:`Backend` owns one Zenoh session and declares:

- ``magcap/alive/starting`` while it starts (:func:`open_announcing`), then
  ``magcap/alive/sim``: the backend's liveliness token;
- publishers on ``magcap/state`` (the loop's samples), ``magcap/events`` (every decision) and
  ``magcap/gate/preview`` (the gate's verdict on each jog button, 4 Hz);
- one queryable on ``magcap/cmd/**``: each query is judged by :class:`CommandHandler` in the
  Zenoh callback thread and answered before the callback returns (``with query``), the event
  published after the reply so that it never delays the acknowledgement;
- a queryable on ``magcap/training/attempts``: a trainee's attempts from the records file
  (:mod:`server.training_query`), for consoles on any machine;
- a liveliness subscriber on ``magcap/alive/client/*`` (with history), feeding the lease;
- the camera relay: what the camera node publishes on ``magcap/node/*`` is put again on
  ``magcap/camera`` / ``magcap/coverage`` (:data:`server.protocol.CAMERA_RELAY`).

:func:`run_replay` is the ``--replay`` variant: the same token and publishers, the recorded
messages instead of the loop, and every command answered ``replaying``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from server import protocol as proto
from server import training_query
from server.commands import CommandHandler
from server.deadman import DeadMan
from server.drill_control import DrillControl
from server.lease import LeaseManager
from server.loop import ControlLoop, Pacing
from server.preset_factory import PresetFactory
from server.ratelimit import ClientRateLimiter, RateLimits
from server.recorder import RECORDED_KEYS, MessageSink, paced
from server.recordings import load_recording
from server.simlock import SimLock
from sim.simulation import Simulation
from sim.training.records import default_db_path

log = logging.getLogger(__name__)

_FALLBACK_REPLY_KEY = proto.KEY_CMD_PREFIX + "/invalid"
"""Reply key for a query whose own key cannot carry a reply (a wildcard)."""


STARTING_MESSAGE = (
    "backend starting: building the simulation and compiling its numba kernels "
    "(tens of seconds on the first run only; later runs load them from the cache)"
)
"""What the backend logs while ``magcap/alive/starting`` is declared."""


def open_announcing(config: zenoh.Config) -> tuple[zenoh.Session, Any]:
    """Open the backend's session and declare ``magcap/alive/starting`` at once, before the
    slow part of the start (the kernels' first compilation), and say so in the log.

    Returns:
        The session and the token (hand both to :class:`Backend`).
    """
    session = zenoh.open(config)
    try:
        token = session.liveliness().declare_token(proto.KEY_ALIVE_STARTING)
    except Exception:
        session.close()
        raise
    log.info("%s", STARTING_MESSAGE)
    return session, token


class Backend:
    """The simulation served over Zenoh; :meth:`run` blocks until :meth:`stop`."""

    def __init__(
        self,
        sim: Simulation,
        session: zenoh.Session,
        pacing: Pacing,
        *,
        limits: RateLimits | None = None,
        sinks: Sequence[MessageSink] = (),
        starting: Any = None,
        drills: DrillControl | None = None,
    ) -> None:
        """``session``: opened by the caller (see :func:`open_announcing`); ``starting``: the
        ``magcap/alive/starting`` token it declared, undeclared here once the backend serves;
        ``sinks``: recordings and live views, handed every message published and every command
        received (closed with the backend); ``drills``: the training drills (``--drill``'s, and
        those clients start), advanced every tick (closed with the backend); by default none
        runs until a client starts one, its attempts going to the default records file."""
        self.sim = sim
        self.lock = SimLock()
        self.lease = LeaseManager()
        self.deadman = DeadMan()
        self.presets = PresetFactory(sim.params)
        self.sinks = list(sinks)
        self.drills = drills or DrillControl(sim, default_db_path())
        self.handler = CommandHandler(
            sim,
            self.lock,
            self.lease,
            self.deadman,
            ClientRateLimiter(limits),
            self.presets,
            w_now=self._latest_w,
            drills=self.drills,
        )
        self.loop = ControlLoop(
            sim,
            self.lock,
            pacing,
            publish_state=self._publish_state,
            publish_events=self._publish_events,
            before_tick=self._before_tick,
            lease_holder=lambda: self.lease.holder,
            exam_status=self.handler.exam.status,
            drill_status=self.drills.status,
        )
        self._stop = threading.Event()
        self.session = session
        self._starting = starting
        self._state_pub = self.session.declare_publisher(proto.KEY_STATE)
        self._event_pub = self.session.declare_publisher(proto.KEY_EVENTS)
        self._relay_pubs = {
            src: self.session.declare_publisher(dst) for src, dst in proto.CAMERA_RELAY.items()
        }
        self._preview_pub = self.session.declare_publisher(proto.KEY_GATE_PREVIEW)
        self.handler.publish_preview = self._publish_preview
        self._declared: list[Any] = []

    # -- lifecycle ------------------------------------------------------------------------------

    def run(self) -> None:
        """Warm up, declare the queryable and the token, then run the loop until stopped."""
        self.presets.warm_up_in_background()
        self._warm_up()
        self.handler.exam.warm_up_in_background()  # after the kernels: it competes for the GIL
        self.drills.warm_up_in_background()
        liveliness = self.session.liveliness()
        self._declared = [
            liveliness.declare_subscriber(
                proto.KEY_ALIVE_CLIENTS, self._on_client_token, history=True
            ),
            self.session.declare_queryable(proto.KEY_CMD_ALL, self._on_query),
            self.session.declare_subscriber(proto.KEY_CAMERA_NODE_ALL, self._on_camera_node),
            self.session.declare_queryable(proto.KEY_TRAINING_ATTEMPTS, self._on_attempts_query),
            liveliness.declare_token(proto.KEY_ALIVE_SIM),
        ]
        if self._starting is not None:
            self._starting.undeclare()
            self._starting = None
        log.info("backend ready: serving %s", proto.KEY_CMD_ALL)
        try:
            self.loop.run(self._stop)
        finally:
            log.info("loop stopped: %s", self.loop.stats.summary(self.loop._clock()))
            log.info("commands: %s", self.handler.counts())

    def stop(self) -> None:
        """Ask :meth:`run` to return (safe from a signal handler or another thread)."""
        self._stop.set()

    def close(self) -> None:
        """Undeclare everything, close the session and the recording."""
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        self._declared = []
        try:
            self.session.close()
        finally:
            try:
                self.drills.close()
            except Exception:
                log.warning("closing the drill's records failed", exc_info=True)
            for sink in self.sinks:
                try:
                    sink.close()
                except Exception:
                    log.warning("closing a recording failed", exc_info=True)

    def _before_tick(self) -> list[proto.Event]:
        """At each period's start (under the lock): held jogs repeat, finished presets stop
        (the handler), then the drill advances on the state the period starts from."""
        events = self.handler.before_tick()
        self.drills.tick(self.lease.holder)
        return events

    def _latest_w(self) -> float | None:
        latest = self.loop.latest
        return None if latest is None else latest.w

    def _warm_up(self) -> None:
        """First calls of the gate and the step pay one-off costs (caches): pay them now."""
        sim = self.sim
        with self.lock.command():
            sim.gate_jog("position", "world", [0.0, 0.0, 0.0])  # a zero jog changes nothing

    # -- Zenoh callbacks ------------------------------------------------------------------------

    def _on_query(self, query: zenoh.Query) -> None:
        try:
            if self.sinks:
                received = b"" if query.payload is None else query.payload.to_bytes()
                for sink in self.sinks:
                    sink.record_command(str(query.key_expr), received)
            with query:  # the reply is final when the query is dropped: right here
                outcome = self.handler.handle(str(query.key_expr), query.payload)
                payload = proto.encode(outcome.reply)
                try:
                    query.reply(query.key_expr, payload)
                except Exception:  # e.g. a wildcard key, which cannot name a reply
                    query.reply(_FALLBACK_REPLY_KEY, payload)
            self._publish_events([outcome.event])
        except Exception:
            log.warning("could not answer a query on %s", query.key_expr, exc_info=True)

    def _on_attempts_query(self, query: zenoh.Query) -> None:
        """A trainee's attempts from the records file (:mod:`server.training_query`)."""
        try:
            with query:
                limiter = self.handler.limiter
                reply = training_query.answer(
                    query.payload, self.drills.db_path, lambda c: limiter.allow(f"query:{c}")
                )
                query.reply(query.key_expr, proto.encode(reply))
        except Exception:
            log.warning("could not answer a query on %s", query.key_expr, exc_info=True)

    def _on_camera_node(self, sample: zenoh.Sample) -> None:
        """Relay a camera node sample to its public key (payload and attachment unchanged)."""
        try:
            key = str(sample.key_expr)
            publisher = self._relay_pubs.get(key)
            if publisher is not None:
                publisher.put(sample.payload, attachment=sample.attachment)
                if self.sinks:
                    attachment = sample.attachment
                    extra = None if attachment is None else attachment.to_bytes()
                    payload = sample.payload.to_bytes()
                    for sink in self.sinks:
                        sink.record(proto.CAMERA_RELAY[key], payload, extra)
        except Exception:
            log.warning("relaying %s failed", sample.key_expr, exc_info=True)

    def _on_client_token(self, sample: zenoh.Sample) -> None:
        try:
            client = proto.client_from_alive_key(str(sample.key_expr))
            if client is None:
                return
            if sample.kind == zenoh.SampleKind.PUT:
                self.lease.token_appeared(client)
            else:
                event = self.handler.token_disappeared(client)
                if event is not None:
                    log.info("%s", event.reason)
                    self._publish_events([event])
        except Exception:
            log.exception("liveliness callback failed")

    # -- publication ----------------------------------------------------------------------------

    def _publish_state(self, state: proto.State) -> None:
        payload = proto.encode(state)
        self._state_pub.put(payload)
        for sink in self.sinks:
            sink.record(proto.KEY_STATE, payload)

    def _publish_preview(self, preview: proto.GatePreview) -> None:
        try:
            self._preview_pub.put(proto.encode(preview))
        except Exception:
            log.warning("publishing the gate preview failed", exc_info=True)

    def _publish_events(self, events: list[proto.Event]) -> None:
        self.drills.note_events(events)
        for event in events:
            payload = proto.encode(event)
            try:
                self._event_pub.put(payload)
            except Exception:
                log.warning("publishing an event failed", exc_info=True)
            for sink in self.sinks:
                sink.record(proto.KEY_EVENTS, payload)


def run_replay(
    path: str | Path,
    config: zenoh.Config,
    speed: float,
    stop: threading.Event,
    *,
    wait_for_subscriber: bool = True,
) -> int:
    """Publish a recording (JSON lines or MCAP) again at its pace; the number of messages
    published.

    With ``wait_for_subscriber`` the replay starts when a subscriber to ``magcap/state`` is
    connected (a console started after the replay would otherwise miss its beginning).

    Raises:
        RecordingError: The file is missing or damaged, or a ``.mcap`` file is not MCAP
            (checked before anything is published).
    """
    messages = load_recording(path)
    reason = f"replaying the recording {Path(path).name}: commands are not accepted"

    def on_query(query: zenoh.Query) -> None:
        try:
            with query:
                try:
                    name = proto.command_from_key(str(query.key_expr))
                    cmd = proto.decode_command(name, query.payload)
                    seq = cmd.seq
                except proto.ProtocolError as error:
                    seq = error.seq
                reply = proto.Reply.reject(seq, proto.RejectCode.REPLAYING, reason)
                query.reply(query.key_expr, proto.encode(reply))
        except Exception:
            log.warning("could not answer a query during replay", exc_info=True)

    session = zenoh.open(config)
    published = 0
    try:
        publishers = {key: session.declare_publisher(key) for key in RECORDED_KEYS}
        queryable = session.declare_queryable(proto.KEY_CMD_ALL, on_query)
        token = session.liveliness().declare_token(proto.KEY_ALIVE_SIM)
        if wait_for_subscriber:
            log.info("waiting for a subscriber to %s", proto.KEY_STATE)
            while not stop.is_set() and not _matching(publishers[proto.KEY_STATE]):
                stop.wait(0.02)
        log.info("replaying %d messages from %s at speed %g", len(messages), path, speed)
        for item in paced(messages, speed, stop):
            publishers[item.key].put(bytes(item.msg))
            published += 1
        token.undeclare()
        queryable.undeclare()
    finally:
        session.close()
    log.info("replay done: %d messages published", published)
    return published


def _matching(publisher: zenoh.Publisher) -> bool:
    """Whether a subscriber matches ``publisher`` (a bool, or an object with ``.matching``)."""
    status = publisher.matching_status
    return bool(getattr(status, "matching", status))
