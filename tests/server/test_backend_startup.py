"""The real backend says that it is starting (compiling its kernels) before it serves."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh

from server import protocol as proto
from server.backend import STARTING_MESSAGE
from server.zenoh_config import client_config
from tests.server.harness import BackendProcess, free_port, wait_for

pytestmark = pytest.mark.timeout(120)


def test_the_starting_token_comes_before_the_backend_token_and_goes_after(tmp_path) -> None:
    port = free_port()
    seen: list[tuple[str, str, float]] = []
    lock = threading.Lock()

    def on_token(sample: zenoh.Sample) -> None:
        with lock:
            seen.append((str(sample.key_expr), str(sample.kind), time.monotonic()))

    # The watcher dials the port before the backend listens there: it sees every token live.
    session = zenoh.open(client_config(port))
    backend = BackendProcess(port, [], tmp_path / "backend.log")
    try:
        sub = session.liveliness().declare_subscriber(proto.KEY_ALIVE_ALL, on_token, history=True)
        backend.start()
        wait_for(
            lambda: any(k == proto.KEY_ALIVE_SIM for k, _, _ in seen), "the backend token", 90.0
        )
        wait_for(lambda: len(seen) >= 3, "the starting token's end")
        with lock:
            events = [(k, kind) for k, kind, _ in seen]
        put, delete = str(zenoh.SampleKind.PUT), str(zenoh.SampleKind.DELETE)
        assert events[:3] == [
            (proto.KEY_ALIVE_STARTING, put),
            (proto.KEY_ALIVE_SIM, put),
            (proto.KEY_ALIVE_STARTING, delete),
        ], events
        assert STARTING_MESSAGE in backend.log()  # what `make run` prints
        del sub
    finally:
        backend.stop()
        session.close()
