"""--foxglove-port: a WebSocket client speaking Foxglove's published protocol subscribes to the
live server and receives state and camera messages; bad options fail at start, clearly."""

from __future__ import annotations

import asyncio
import base64
import json
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import websockets

from server import protocol as proto
from tests.server.harness import ROOT, backend, free_port
from tests.server.mcap_reading import protobuf_class

pytestmark = pytest.mark.timeout(300)

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
"""What Foxglove's app offers: the SDK's server takes the first (the same messages as the
published ``foxglove.websocket.v1`` protocol; this SDK refuses a client offering only that)."""
MESSAGE_DATA = 0x01


def _run_apart(coro):
    """``asyncio.run(coro)`` on a thread of its own: this worker's thread may already run an
    event loop (Playwright's sync API, when the browser tests ran on the same worker)."""
    out: list = []
    errors: list[BaseException] = []

    def main() -> None:
        try:
            out.append(asyncio.run(coro))
        except BaseException as exc:  # noqa: BLE001 - re-raised on the test's thread
            errors.append(exc)

    thread = threading.Thread(target=main, daemon=True)
    thread.start()
    thread.join()
    if errors:
        raise errors[0]
    return out[0]


def _protobuf_class(channel: dict):
    """The message class of a protobuf channel, from the schema it advertises."""
    return protobuf_class(channel["schemaName"], base64.b64decode(channel["schema"]))


async def _receive(port: int, topics: list[str], wanted: dict[str, int], timeout_s: float):
    """Subscribe to ``topics``; the messages received by topic once ``wanted`` counts are met."""
    url = f"ws://127.0.0.1:{port}"
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        channels: dict[str, dict] = {}
        got: dict[str, list[bytes]] = {t: [] for t in topics}
        subscribed: dict[int, str] = {}

        async def run() -> None:
            while True:
                frame = await ws.recv()
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        for ch in msg["channels"]:
                            channels[ch["topic"]] = ch
                        new = [
                            {"id": len(subscribed) + k + 1, "channelId": channels[t]["id"]}
                            for k, t in enumerate(
                                t for t in topics if t in channels and t not in subscribed.values()
                            )
                        ]
                        for sub in new:
                            subscribed[sub["id"]] = next(
                                t for t, c in channels.items() if c["id"] == sub["channelId"]
                            )
                        if new:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    continue
                assert frame[0] == MESSAGE_DATA
                sub_id, _log_time_ns = struct.unpack_from("<IQ", frame, 1)
                got[subscribed[sub_id]].append(frame[13:])
                if all(len(got[t]) >= n for t, n in wanted.items()):
                    return

        await asyncio.wait_for(run(), timeout_s)
        return channels, got


def test_a_websocket_client_receives_state_and_camera(tmp_path: Path) -> None:
    fox_port = free_port()
    topics = ["/magcap/state", "/camera/image", "/joint_states", "/scene", "/camera/calibration"]
    wanted = {"/magcap/state": 20, "/camera/image": 2, "/joint_states": 20, "/scene": 1}
    with backend(tmp_path, "--foxglove-port", str(fox_port), "--camera-hz", "4"):
        channels, got = _run_apart(_receive(fox_port, topics, wanted, 120.0))
    assert channels["/camera/image"]["schemaName"] == "foxglove.CompressedImage"
    assert channels["/camera/image"]["encoding"] == "protobuf"
    assert channels["/magcap/state"]["schemaEncoding"] == "jsonschema"
    states = [proto.decode_state(m) for m in got["/magcap/state"]]
    assert [s.seq for s in states] == sorted(s.seq for s in states)
    image_cls = _protobuf_class(channels["/camera/image"])
    images = [image_cls.FromString(m) for m in got["/camera/image"]]
    assert all(i.format == "jpeg" and i.data[:2] == b"\xff\xd8" for i in images)
    joints = _protobuf_class(channels["/joint_states"]).FromString(got["/joint_states"][-1])
    assert len(joints.joints) == 6
    # A client that subscribes late is sent the static scene: the organ and the bodies.
    scene_cls = _protobuf_class(channels["/scene"])
    ids = {e.id for m in got["/scene"] for e in scene_cls.FromString(m).entities}
    assert {"organ", "capsule", "magnet"} <= ids


def _start_fails(tmp_path: Path, *args: str) -> str:
    """Run the backend with ``args``; it must exit 2 quickly, without a traceback; its log."""
    cmd = [sys.executable, "-m", "server", "--port", str(free_port()), "--no-camera", *args]
    done = subprocess.run(
        cmd, cwd=ROOT, capture_output=True, text=True, timeout=60, env={"PYTHONPATH": str(ROOT),
        "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    out = done.stdout + done.stderr
    assert done.returncode == 2, out
    assert "Traceback" not in out, out
    return out


def test_an_unwritable_recording_path_is_a_clear_error(tmp_path: Path) -> None:
    out = _start_fails(tmp_path, "--record", str(tmp_path / "missing" / "dir" / "run.mcap"))
    assert "cannot write the recording" in out and "run.mcap" in out


def test_replaying_a_file_that_is_not_mcap_is_a_clear_error(tmp_path: Path) -> None:
    fake = tmp_path / "notes.mcap"
    fake.write_text('{"wall_s": 0, "key": "magcap/state", "msg": {}}\n')
    out = _start_fails(tmp_path, "--replay", str(fake))
    assert "not an MCAP file" in out and "notes.mcap" in out


def test_a_foxglove_port_in_use_is_a_clear_error(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = _start_fails(tmp_path, "--foxglove-port", str(port))
    assert f"127.0.0.1:{port}" in out and "in use" in out
