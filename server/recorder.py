"""Session recording (``--record FILE``) and replay (``--replay FILE``).

A recording is JSON lines, one published message per line, in publication order::

    {"wall_s": 1.234567, "key": "magcap/state", "msg": {...the State...}}
    {"wall_s": 1.240001, "key": "magcap/events", "msg": {...the Event...}}

``wall_s`` is the wall-clock time of publication [s] since the recording started; ``msg`` is the
payload exactly as it went on the wire (the same bytes). Replay publishes every message again on
its key at its recorded pace (scaled by ``--speed``), declares the backend's liveliness token, and
answers every command with ``replaying``, so that a console can review a session as if live.

Writing goes through a queue to a writer thread: publishing threads (the loop, Zenoh callbacks)
never wait for the disk.

A ``.mcap`` file is written instead by :mod:`server.foxglove_io` (Foxglove's schemas, the
camera, the commands received); both are a :class:`MessageSink` to the backend, and
:func:`server.recordings.load_recording` reads either.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Protocol

import msgspec

from server import protocol as proto
from sim.errors import MagcapError

log = logging.getLogger(__name__)


class RecordingError(MagcapError):
    """A ``--replay`` file is missing or a line of it is not a recorded message, or a
    ``--record`` file cannot be written.

    Attributes:
        path: The file.
        problem: What is wrong, with the line number when one line is at fault.
    """

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


RECORDED_KEYS = (proto.KEY_STATE, proto.KEY_EVENTS)
"""The keys a recording holds."""
_STOP = object()


class MessageSink(Protocol):
    """What the backend hands every message it publishes or receives (never blocking)."""

    def record(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        """One message published on ``key`` (with its Zenoh attachment, if any)."""

    def record_command(self, key: str, payload: bytes) -> None:
        """One query received on ``key`` (a command), as it came."""

    def close(self) -> None:
        """Write what is queued and close."""


class Recorder:
    """Appends published states and events to a JSON-lines file (thread-safe, non-blocking);
    other keys and commands are not part of this format."""

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        try:
            self._file = self.path.open("wb")
        except OSError as exc:
            raise RecordingError(str(self.path), f"cannot write the recording: {exc}") from None
        self._clock = clock
        self._t0 = clock()
        self._queue: queue.SimpleQueue[object] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write_all, name="recorder", daemon=True)
        self._thread.start()
        self.written = 0

    def record(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        """Queue one message: ``payload`` is its JSON, as published on ``key``."""
        if key not in RECORDED_KEYS:
            return
        wall = self._clock() - self._t0
        head = b'{"wall_s":%.6f,"key":"%s","msg":' % (wall, key.encode())
        self._queue.put(head + payload + b"}\n")

    def record_command(self, key: str, payload: bytes) -> None:
        """Commands are not recorded in JSON lines (their events are)."""

    def close(self) -> None:
        """Write what is queued, then close the file."""
        self._queue.put(_STOP)
        self._thread.join(timeout=10.0)
        self._file.close()

    def _write_all(self) -> None:
        while True:
            line = self._queue.get()
            if line is _STOP:
                self._file.flush()
                return
            try:
                self._file.write(line)  # type: ignore[arg-type]
                self.written += 1
                if self._queue.empty():
                    self._file.flush()  # a killed backend loses at most what was in the queue
            except OSError:
                log.exception("writing the recording failed; recording stops")
                return


class RecordedMessage(msgspec.Struct, frozen=True):
    """One line of a recording."""

    wall_s: float
    """Wall-clock time of publication since the recording started [s]."""
    key: str
    """The key it was published on."""
    msg: msgspec.Raw
    """The payload, byte for byte."""


_LINE_DECODER = msgspec.json.Decoder(RecordedMessage)


def read_recording(path: str | Path) -> list[RecordedMessage]:
    """Every message of a recording, checked.

    Raises:
        RecordingError: The file is missing, or a line is not a recorded state or event.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(str(path), f"cannot read the recording: {exc}") from None
    messages = []
    for number, line in enumerate(data.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            item = _LINE_DECODER.decode(line)
            if item.key == proto.KEY_STATE:
                proto.decode_state(bytes(item.msg))
            elif item.key == proto.KEY_EVENTS:
                proto.decode_event(bytes(item.msg))
            else:
                raise proto.ProtocolError(proto.RejectCode.MALFORMED, f"unknown key {item.key!r}")
        except (msgspec.DecodeError, proto.ProtocolError) as exc:
            raise RecordingError(str(path), f"line {number}: {exc}") from None
        messages.append(item)
    return messages


def paced(
    messages: list[RecordedMessage],
    speed: float,
    stop: threading.Event,
    clock: Callable[[], float] = time.monotonic,
) -> Iterator[RecordedMessage]:
    """The messages, each yielded at its recorded time (divided by ``speed``) from now."""
    start = clock()
    first = messages[0].wall_s if messages else 0.0
    for item in messages:
        due = start + (item.wall_s - first) / speed
        while (left := due - clock()) > 0:
            if stop.wait(min(left, 0.05)):
                return
        if stop.is_set():
            return
        yield item
