"""What recording costs the backend: ``python -m server`` at speed 1 with and without
``--record FILE.mcap`` (the camera on in both), measured from outside.

For each run: the control loop's step time (the median of its last 2000 steps, which the
backend logs as it stops: the writer thread's share of the GIL shows there) and the state rate
at a subscriber (new content, :func:`server.protocol.is_new_content`, over :data:`WINDOW_S`);
while recording, also how many of the samples the subscriber saw are missing from the file.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from bench.timing import free_port
from server import protocol as proto
from server.foxglove_io.mcap_file import read_mcap_recording
from server.zenoh_config import client_config

ROOT = Path(__file__).resolve().parents[1]
SETTLE_S = 4.0
"""After the first state: the camera process starts, the capsule lifts off."""
WINDOW_S = 10.0
"""Measured this long (≈ the 2000 steps the loop keeps at 200 samples/s)."""
_STEP = re.compile(r"loop stopped: .* step ([0-9.]+) ms p50")

KEYS = {
    "record_off_tick_ms_p50": "the loop's step without recording, camera on (median) [ms]",
    "record_mcap_tick_ms_p50": "the same while recording MCAP (--record FILE.mcap) [ms]",
    "record_off_state_hz": "state samples of new content per second at a subscriber without "
    "recording, speed 1 [Hz]",
    "record_mcap_state_hz": "state samples of new content per second at a subscriber while "
    "recording MCAP, speed 1 [Hz]",
    "record_mcap_dropped": "samples the subscriber saw that the MCAP file lacks (0: no drop)",
}


def _run(record: Path | None) -> tuple[float, float, list[int]]:
    """One backend run: (its step p50 [ms], the state rate [Hz], seqs seen)."""
    port = free_port()
    cmd = [sys.executable, "-m", "server", "--port", str(port)]
    if record is not None:
        cmd += ["--record", str(record)]
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=log, stderr=log, env={**os.environ, "PYTHONPATH": str(ROOT)}
        )
        session = zenoh.open(client_config(port))
        seen: list[int] = []
        counter = [0]
        last: list[proto.State | None] = [None]

        def on_state(sample: zenoh.Sample) -> None:
            state = proto.decode_state(sample.payload)
            counter[0] += proto.is_new_content(last[0], state)
            last[0] = state
            seen.append(state.seq)

        try:
            subscriber = session.declare_subscriber(proto.KEY_STATE, on_state)
            deadline = time.monotonic() + 90.0
            while not seen:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("the backend did not start")
                time.sleep(0.05)
            time.sleep(SETTLE_S)
            n0, k0 = counter[0], len(seen)
            time.sleep(WINDOW_S)
            hz = (counter[0] - n0) / WINDOW_S
            window = seen[k0:]
            del subscriber
        finally:
            session.close()
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.seek(0)
        text = log.read().decode(errors="replace")
    match = _STEP.search(text)
    if match is None:
        raise RuntimeError("the backend did not log its step time")
    return float(match.group(1)), hz, window


def run() -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        off_ms, off_hz, _ = _run(None)
        path = Path(tmp) / "bench.mcap"
        on_ms, hz, window = _run(path)
        recorded = {
            proto.decode_state(bytes(m.msg)).seq
            for m in read_mcap_recording(path)
            if m.key == proto.KEY_STATE
        }
    return {
        "record_off_tick_ms_p50": off_ms,
        "record_mcap_tick_ms_p50": on_ms,
        "record_off_state_hz": off_hz,
        "record_mcap_state_hz": hz,
        "record_mcap_dropped": sum(seq not in recorded for seq in window),
    }
