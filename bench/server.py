"""Figures of the backend (``python -m server``), measured from outside like a console would.

Starts its own backend subprocess (real time, a free loopback port) and reports:

- ``cmd_ack_ms_p50`` / ``cmd_ack_ms_p99``: a jog's round trip, from a client's ``get`` to its
  reply [ms] (the holder's small position jogs, at 25 per second, each through the gate);
- ``cmd_ack_rejected_ms_p50``: the same for a command refused before the gate [ms];
- ``state_hz``: state samples per second at a subscriber, over 5 s;
- ``state_hz_under_flood``: the same while another process floods bad commands (``flood_hz``
  of them per second, sent without waiting for replies);
- ``gate_preview_hz``: gate previews received per second on ``magcap/gate/preview`` (during the
  state window and the flood), ``gate_preview_backend_ms_p50``: their compute time in the
  backend [ms].

``python -m bench.server --flood PORT SECONDS RATE_HZ`` is the flooding process.
"""

from __future__ import annotations

import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from server import protocol as proto
from server.zenoh_config import client_config

ROOT = Path(__file__).resolve().parents[1]
CLIENT = "bench"
JOGS = 300
JOG_HZ = 25.0
STATE_WINDOW_S = 5.0
FLOOD_HZ = 1500.0


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _round_trip_ms(session: zenoh.Session, key: str, payload: bytes) -> tuple[float, proto.Reply]:
    start = time.perf_counter()
    reply = session.get(key, payload=payload, timeout=5.0).recv()
    elapsed = (time.perf_counter() - start) * 1e3
    return elapsed, proto.decode_reply(reply.ok.payload)


def _state_hz(counter: list[int], seconds: float) -> float:
    n0 = counter[0]
    time.sleep(seconds)
    return (counter[0] - n0) / seconds


def flood(port: int, seconds: float, rate_hz: float) -> int:
    """Send bad commands at ``rate_hz`` for ``seconds`` without waiting; the number sent."""
    payloads = [
        (proto.cmd_key("jog"), b"\xff not json"),
        (proto.cmd_key("jog"), b'{"client": "flood", "seq": 1, "kind": "position",'
                               b' "frame": "world", "delta": [0, 0, 0.001]}'),
        (proto.cmd_key("target"), b'{"client": "flood", "seq": 2, "position": [1e400, 0, 0],'
                                  b' "heading": [0, 0, -1]}'),
        (proto.cmd_key("preset"), b'{"client": "flood", "seq": 3, "action": "start",'
                                  b' "name": "moonwalk"}'),
    ]  # fmt: skip
    session = zenoh.open(client_config(port))
    try:
        time.sleep(0.5)  # connected
        start, sent = time.monotonic(), 0
        while (now := time.monotonic()) - start < seconds:
            due = start + sent / rate_hz
            if now < due:
                time.sleep(due - now)
            key, payload = payloads[sent % len(payloads)]
            session.get(key, lambda _reply: None, payload=payload, timeout=2.0)
            sent += 1
        return sent
    finally:
        session.close()


def run() -> dict[str, float]:
    port = _free_port()
    log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - the backend writes it until the end
        prefix="bench-server-", suffix=".log", delete=False
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    backend = subprocess.Popen(
        [sys.executable, "-m", "server", "--port", str(port), "--log-level", "WARNING"],
        cwd=ROOT, stdout=log, stderr=log, env=env,
    )  # fmt: skip
    session = zenoh.open(client_config(port))
    counter = [0]

    def on_state(_sample: zenoh.Sample) -> None:
        counter[0] += 1

    try:
        alive = session.liveliness().declare_token(proto.alive_client_key(CLIENT))
        subscriber = session.declare_subscriber(proto.KEY_STATE, on_state)
        deadline = time.monotonic() + 60.0
        while counter[0] == 0:
            if time.monotonic() > deadline or backend.poll() is not None:
                raise RuntimeError(f"the backend did not start; see {log.name}")
            time.sleep(0.05)
        take = json.dumps({"client": CLIENT, "action": "take"}).encode()
        _, reply = _round_trip_ms(session, proto.cmd_key("lease"), take)
        if not reply.accepted:
            raise RuntimeError(f"could not take the lease: {reply.reason}")
        token = reply.token
        previews: list[float] = []

        def on_preview(sample: zenoh.Sample) -> None:
            previews.append(proto.decode_preview(sample.payload).compute_ms)

        preview_sub = session.declare_subscriber(proto.KEY_GATE_PREVIEW, on_preview)
        time.sleep(3.0)  # the capsule lifts off the floor and settles

        acks, refused = [], []
        for i in range(JOGS):
            dz = 0.0005 if i % 2 else -0.0005
            body = {"client": CLIENT, "seq": i, "token": token, "kind": "position",
                    "frame": "world", "delta": [0.0, 0.0, dz]}  # fmt: skip
            ms, reply = _round_trip_ms(session, proto.cmd_key("jog"), json.dumps(body).encode())
            if reply.accepted:
                acks.append(ms)
            other = dict(body, client="not-the-holder", token=None)
            ms, _ = _round_trip_ms(session, proto.cmd_key("jog"), json.dumps(other).encode())
            refused.append(ms)
            time.sleep(1.0 / JOG_HZ)

        state_hz = _state_hz(counter, STATE_WINDOW_S)
        t_preview0 = time.monotonic()
        previews.clear()

        sent: list[int] = []
        flooder = threading.Thread(
            target=lambda: sent.append(_flood_process(port, STATE_WINDOW_S + 1.5))
        )
        flooder.start()
        time.sleep(1.0)
        flooded_hz = _state_hz(counter, STATE_WINDOW_S)
        flooder.join()
        preview_hz = len(previews) / max(1e-9, time.monotonic() - t_preview0)
        del alive, subscriber, preview_sub
    finally:
        session.close()
        backend.terminate()
        backend.wait(10)
        log.close()
        os.unlink(log.name)
    return {
        "cmd_ack_ms_p50": statistics.median(acks),
        "cmd_ack_ms_p99": _percentile(acks, 0.99),
        "cmd_ack_rejected_ms_p50": statistics.median(refused),
        "cmd_acks_measured": len(acks),
        "state_hz": state_hz,
        "state_hz_under_flood": flooded_hz,
        "flood_hz": sent[0] / (STATE_WINDOW_S + 1.5) if sent else 0.0,
        "gate_preview_hz": preview_hz,
        "gate_preview_backend_ms_p50": statistics.median(previews) if previews else None,
    }


def _flood_process(port: int, seconds: float) -> int:
    """Run :func:`flood` in its own process (its own GIL, like another machine's console)."""
    out = subprocess.run(
        [sys.executable, "-m", "bench.server", "--flood", str(port), str(seconds), str(FLOOD_HZ)],
        cwd=ROOT, capture_output=True, text=True, check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    return int(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--flood":
        print(flood(int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])))
    else:
        print(json.dumps(run()))
