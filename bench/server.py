"""Figures of the backend (``python -m server``), measured from outside like a console would.

Starts its own backend subprocess (real time, a free loopback port) and reports :data:`KEYS`:
jog round trips (the holder's small position jogs, 25 per second, each through the gate, and
the same refused before the gate), the state rate as new content at a subscriber
(:func:`server.protocol.is_new_content`) over 5 s, and the same while another process floods
bad commands (``flood_hz`` of them per second, sent without waiting for replies), and the gate
previews on ``magcap/gate/preview`` (their rate over the state window, their compute time).
Beside them, the transport's own floor: the same round trip to a bare process whose queryable
answers at once, at the jogs' pace (``zenoh_echo_ms_p50``; a process that wakes from idle for
each query pays it whatever it computes).

``python -m bench.server --flood PORT SECONDS RATE_HZ`` is the flooding process,
``python -m bench.server --echo PORT`` the bare answering one.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from bench.backend import BenchBackend
from bench.timing import free_port, percentile
from server import protocol as proto
from server.zenoh_config import backend_config, client_config

ROOT = Path(__file__).resolve().parents[1]
CLIENT = "bench"
JOGS = 300
JOG_HZ = 25.0
PREVIEWED_JOGS = 40
PREVIEWED_GAP_S = 0.6
"""Between previewed jogs: the arm arrives (≈ 0.1–0.3 s) and the backend previews from there."""
STATE_WINDOW_S = 5.0
FLOOD_HZ = 1500.0
ECHO_KEY = "magcap/bench/echo"
ECHO_REPLY = b'{"seq": 1, "accepted": true}'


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


def echo(port: int) -> None:
    """Answer every query on :data:`ECHO_KEY` at once, until stdin closes."""
    session = zenoh.open(backend_config(port))
    try:
        queryable = session.declare_queryable(
            ECHO_KEY, lambda query: query.reply(query.key_expr, ECHO_REPLY)
        )
        print("ready", flush=True)
        sys.stdin.read()
        queryable.undeclare()
    finally:
        session.close()


def echo_round_trips(token: str, rounds: int = JOGS) -> dict[str, float]:
    """Round trips to :func:`echo` in its own process, at the jogs' pace and payload size."""
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.server", "--echo", str(port)],
        cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    try:
        if proc.stdout is None or proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the echo process did not start")
        session = zenoh.open(client_config(port))
        try:
            payload = json.dumps(_jog_body(token, 1, 0.0005)).encode()
            deadline = time.monotonic() + 10.0
            while not list(session.get(ECHO_KEY, payload=payload, timeout=1.0)):
                if time.monotonic() > deadline:
                    raise RuntimeError("the echo process never answered")
            trips = []
            for _ in range(rounds):
                time.sleep(1.0 / JOG_HZ)
                start = time.perf_counter()
                reply = session.get(ECHO_KEY, payload=payload, timeout=5.0).recv()
                trips.append((time.perf_counter() - start) * 1e3)
                if reply.ok is None:
                    raise RuntimeError(f"the echo failed: {reply.err}")
        finally:
            session.close()
    finally:
        try:
            proc.communicate(timeout=10)  # stdin closes: the echo process ends
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return {"zenoh_echo_ms_p50": statistics.median(trips)}


KEYS = {
    "cmd_ack_ms_p50": "jog round trip, client get to reply, through the gate (median) [ms]",
    "cmd_ack_ms_p99": "the same, 99th percentile [ms]",
    "cmd_ack_rejected_ms_p50": "round trip of a jog refused before the gate (median) [ms]",
    "cmd_acks_measured": "accepted jogs measured",
    "zenoh_echo_ms_p50": "the transport's floor: the same round trip to a bare process that "
    "answers at once, at the jogs' pace (median) [ms]",
    "cmd_ack_previewed_ms_p50": "round trip of an accepted jog the gate preview had judged, as "
    "a console's click after the arm arrived (median) [ms]",
    "state_hz": "state samples of new content per second at a subscriber, speed 1 [Hz]",
    "state_hz_under_flood": "the same while another process floods bad commands [Hz]",
    "flood_hz": "bad commands per second the flooding process sent",
    "gate_preview_hz": "gate previews per second at a subscriber (magcap/gate/preview) [Hz]",
    "gate_preview_backend_ms_p50": "a preview's compute time in the backend, memo hits of an "
    "unchanged basis included (median) [ms]",
}


def run() -> dict[str, object]:
    """Every key of :data:`KEYS`; a phase that fails leaves its keys null and says why in
    ``server_error`` (the other phases still report)."""
    with BenchBackend("server") as backend:
        return _measure(backend)


def _measure(backend: BenchBackend) -> dict[str, object]:
    out: dict[str, object] = dict.fromkeys(KEYS)
    errors: list[str] = []
    port = backend.port
    session = zenoh.open(client_config(port))
    counter = [0]
    last: list[proto.State | None] = [None]

    def on_state(sample: zenoh.Sample) -> None:
        state = proto.decode_state(sample.payload)
        counter[0] += proto.is_new_content(last[0], state)
        last[0] = state

    def phase(name: str, measure) -> None:
        try:
            out.update(measure())
        except Exception as exc:  # noqa: BLE001 - reported, and the next phase still runs
            errors.append(f"{name}: {type(exc).__name__}: {exc}")

    failed = False
    try:
        alive = session.liveliness().declare_token(proto.alive_client_key(CLIENT))
        subscriber = session.declare_subscriber(proto.KEY_STATE, on_state)
        deadline = time.monotonic() + 90.0
        while counter[0] == 0:
            if time.monotonic() > deadline or not backend.alive():
                raise RuntimeError(f"the backend did not start; see {backend.log_name}")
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
        phase("jogs", lambda: _jog_round_trips(session, token))
        phase("previewed jogs", lambda: _previewed_round_trips(session, token))
        phase("echo", lambda: echo_round_trips(token))
        previews.clear()
        t_preview0 = time.monotonic()
        phase("state", lambda: {"state_hz": _state_hz(counter, STATE_WINDOW_S)})
        phase(
            "preview",
            lambda: {
                "gate_preview_hz": len(previews) / (time.monotonic() - t_preview0),
                "gate_preview_backend_ms_p50": statistics.median(previews),
            },
        )
        phase("flood", lambda: _under_flood(port, counter))
        del alive, subscriber, preview_sub
    except Exception as exc:  # noqa: BLE001 - the start failed: every key stays null
        errors.append(f"start: {type(exc).__name__}: {exc}")
        failed = True
    finally:
        session.close()
        backend.keep_log = failed
    if errors:
        out["server_error"] = "; ".join(errors)
    return out


def _jog_body(token: str, seq: int, dz_m: float) -> dict[str, object]:
    """The holder's world-frame position jog of ``dz_m`` along z."""
    return {"client": CLIENT, "seq": seq, "token": token, "kind": "position", "frame": "world",
            "delta": [0.0, 0.0, dz_m]}  # fmt: skip


def _jog_round_trips(session: zenoh.Session, token: str) -> dict[str, float]:
    acks, refused = [], []
    for i in range(JOGS):
        body = _jog_body(token, i, 0.0005 if i % 2 else -0.0005)
        ms, reply = _round_trip_ms(session, proto.cmd_key("jog"), json.dumps(body).encode())
        if reply.accepted:
            acks.append(ms)
        other = dict(body, client="not-the-holder", token=None)
        ms, _ = _round_trip_ms(session, proto.cmd_key("jog"), json.dumps(other).encode())
        refused.append(ms)
        time.sleep(1.0 / JOG_HZ)
    if len(acks) < JOGS // 2:
        raise RuntimeError(f"only {len(acks)} of {JOGS} jogs were accepted")
    return {
        "cmd_ack_ms_p50": statistics.median(acks),
        "cmd_ack_ms_p99": percentile(acks, 0.99),
        "cmd_ack_rejected_ms_p50": statistics.median(refused),
        "cmd_acks_measured": len(acks),
    }


def _previewed_round_trips(session: zenoh.Session, token: str) -> dict[str, float]:
    """Jogs at the step the preview judges, each once the arm has arrived (the console's case:
    the operator clicks a button the preview has marked)."""
    step = 0.0005
    body = {"client": CLIENT, "seq": 0, "token": token, "frame": "world",
            "position_step": step, "heading_step": math.radians(5.0)}  # fmt: skip
    _, reply = _round_trip_ms(session, proto.cmd_key("preview"), json.dumps(body).encode())
    if not reply.accepted:
        raise RuntimeError(f"preview request refused: {reply.reason}")
    acks = []
    for i in range(PREVIEWED_JOGS):
        time.sleep(PREVIEWED_GAP_S)
        body = _jog_body(token, JOGS + i, step if i % 2 else -step)
        ms, reply = _round_trip_ms(session, proto.cmd_key("jog"), json.dumps(body).encode())
        if reply.accepted:
            acks.append(ms)
    if len(acks) < PREVIEWED_JOGS // 2:
        raise RuntimeError(f"only {len(acks)} of {PREVIEWED_JOGS} previewed jogs were accepted")
    return {"cmd_ack_previewed_ms_p50": statistics.median(acks)}


def _under_flood(port: int, counter: list[int]) -> dict[str, float]:
    sent: list[int] = []
    errors: list[BaseException] = []

    def flood_thread() -> None:
        try:
            sent.append(_flood_process(port, STATE_WINDOW_S + 1.5))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            errors.append(exc)

    flooder = threading.Thread(target=flood_thread)
    flooder.start()
    time.sleep(1.0)
    flooded_hz = _state_hz(counter, STATE_WINDOW_S)
    flooder.join()
    if errors:
        raise errors[0]
    return {"state_hz_under_flood": flooded_hz, "flood_hz": sent[0] / (STATE_WINDOW_S + 1.5)}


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
    elif len(sys.argv) == 3 and sys.argv[1] == "--echo":
        echo(int(sys.argv[2]))
    else:
        print(json.dumps(run()))
