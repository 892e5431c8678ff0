"""A tiny stand-in for ``python -m server`` (protocol only), for the bus's unit tests.

It listens on a loopback port, declares ``magcap/alive/sim``, publishes a fixed state and
answers every command: jogs with a refusal of code ``gate`` when their delta's z is negative
(so tests see both outcomes), everything else with an acceptance.
"""

from __future__ import annotations

import threading
import time

import msgspec
import zenoh

from server import protocol as proto
from server.zenoh_config import backend_config
from tests.server.test_protocol import example_state

LINEAR_SPEED = 0.01
"""The speed limits the fake backend states [m/s, rad/s]."""
ANGULAR_SPEED = 0.5


class FakeBackend:
    """Start with :meth:`start`, stop with :meth:`stop` (or use it as a context manager)."""

    def __init__(self, port: int, rate_hz: float = 50.0) -> None:
        self.port = port
        self.period_s = 1.0 / rate_hz
        self.commands: list[tuple[proto.CommandName, object]] = []
        self._stop = threading.Event()

    def start(self) -> FakeBackend:
        self.session = zenoh.open(backend_config(self.port))
        self.token = self.session.liveliness().declare_token(proto.KEY_ALIVE_SIM)
        self.queryable = self.session.declare_queryable(proto.KEY_CMD_ALL, self._on_query)
        self.publisher = self.session.declare_publisher(proto.KEY_STATE)
        self.events = self.session.declare_publisher(proto.KEY_EVENTS)
        self._thread = threading.Thread(target=self._publish, daemon=True)
        self._thread.start()
        return self

    def _publish(self) -> None:
        seq = 0
        while not self._stop.is_set():
            seq += 1
            state = msgspec.structs.replace(
                example_state(seq), max_linear_speed=LINEAR_SPEED, max_angular_speed=ANGULAR_SPEED
            )
            self.publisher.put(proto.encode(state))
            time.sleep(self.period_s)

    def _on_query(self, query: zenoh.Query) -> None:
        name = proto.command_from_key(str(query.key_expr))
        cmd = proto.decode_command(name, query.payload)
        self.commands.append((name, cmd))
        seq = getattr(cmd, "seq", None)
        if isinstance(cmd, proto.JogCommand) and cmd.delta[2] < 0:
            reply = proto.Reply.reject(
                seq,
                proto.RejectCode.GATE,
                "w would fall below its threshold",
                w_now=1.0,
                w_predicted=0.2,
            )
        else:
            reply = proto.Reply.accept(seq)
        query.reply(query.key_expr, proto.encode(reply))
        self.events.put(proto.encode(proto.Event.of(0.0, name, cmd.client, reply)))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for entity in (self.token, self.queryable, self.publisher, self.events):
            entity.undeclare()
        self.session.close()

    def __enter__(self) -> FakeBackend:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
