"""``--record FILE.mcap``: the MCAP file the Foxglove SDK writes, and reading it back.

Chunking. Messages go into zstd-compressed chunks of at most :data:`CHUNK_SIZE_BYTES`
(uncompressed), and the writer thread closes the current chunk every
:data:`FLUSH_INTERVAL_S` seconds (``MCAPWriter.flush``), whatever its size. A backend killed
with SIGKILL thus leaves a file whose complete chunks hold everything up to the last flush:
at most :data:`FLUSH_INTERVAL_S` of wall-clock time (plus what waited in the writer's queue)
is lost, and :func:`read_mcap_recording` reads such a file (it has no summary or footer) up to
its last complete record.

Replay. :func:`read_mcap_recording` returns the raw JSON channels of
:data:`server.foxglove_io.topics.REPLAYED_TOPICS` as the JSON-lines reader returns its lines
(:class:`server.recorder.RecordedMessage`, times relative to the first message), so that
``--replay`` paces and publishes both formats alike.
"""

from __future__ import annotations

import io
import logging
import struct
import time
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from server import protocol as proto
from server.foxglove_io.topics import METADATA_NAME, REPLAYED_TOPICS, zenoh_key
from server.recorder import RecordedMessage, RecordingError

log = logging.getLogger(__name__)

CHUNK_SIZE_BYTES = 1 << 20
"""Largest uncompressed chunk [bytes] (1 MiB); a flush closes a chunk sooner."""
FLUSH_INTERVAL_S = 1.0
"""The writer closes its chunk and flushes the file this often [s, wall clock]."""
MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first bytes of every MCAP file."""
PROFILE = "magcap"


def is_mcap_path(path: str | Path) -> bool:
    """Whether a ``--record`` file is to be MCAP (by its suffix, ``.mcap``)."""
    return Path(path).suffix.lower() == ".mcap"


def looks_like_mcap(path: str | Path) -> bool:
    """Whether a file begins with MCAP's magic bytes (False if it cannot be read)."""
    try:
        with Path(path).open("rb") as f:
            return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


class McapRecording:
    """An MCAP file being written on its own Foxglove context.

    Raises:
        RecordingError: The file cannot be created (a missing directory, no permission...).
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, str],
        *,
        flush_interval_s: float = FLUSH_INTERVAL_S,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
    ) -> None:
        self.path = Path(path)
        self.context = foxglove.Context()
        options = MCAPWriteOptions(
            compression=MCAPCompression.Zstd,
            profile=PROFILE,
            chunk_size=chunk_size_bytes,
            # One thread: the backend's control loop needs the other core.
            compression_threads=0,
        )
        try:
            # Probe with the OS's own error first: the SDK's message is terser.
            with self.path.open("ab"):
                pass
            self._writer = foxglove.open_mcap(
                self.path, allow_overwrite=True, context=self.context, writer_options=options
            )
        except OSError as exc:
            raise RecordingError(str(self.path), f"cannot write the recording: {exc}") from None
        except Exception as exc:  # the SDK's own error type (foxglove.FoxgloveError)
            raise RecordingError(str(self.path), f"cannot write the recording: {exc}") from None
        if metadata:
            self._writer.write_metadata(METADATA_NAME, metadata)
        self.flush_interval_s = flush_interval_s
        self._last_flush_s = time.monotonic()
        self.flushes = 0

    def poll(self, now_s: float) -> None:
        """Close the chunk and flush the file when :attr:`flush_interval_s` has passed."""
        if now_s - self._last_flush_s >= self.flush_interval_s:
            self._writer.flush()
            self._last_flush_s = now_s
            self.flushes += 1

    def close(self) -> None:
        """Finish the file (its summary and footer)."""
        self._writer.close()


def read_mcap_recording(path: str | Path) -> list[RecordedMessage]:
    """The replayable messages of an MCAP recording, in log-time order, checked like a
    JSON-lines recording's. A file cut short (a killed backend) is read up to its last
    complete record.

    Raises:
        RecordingError: The file is missing, is not MCAP, or a message is damaged.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(str(path), f"cannot read the recording: {exc}") from None
    if not data.startswith(MCAP_MAGIC):
        raise RecordingError(str(path), "not an MCAP file (its first bytes are not MCAP's)")
    channels: dict[int, str] = {}
    found: list[tuple[int, str, bytes]] = []
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                topic = channels.get(record.channel_id)
                if topic in REPLAYED_TOPICS:
                    found.append((record.log_time, topic, record.data))
    except (McapError, EOFError, ValueError, struct.error) as exc:
        # A file cut short: the complete records before the cut are good.
        log.warning("%s ends early (%s): read %d messages before", path, exc, len(found))
    found.sort(key=lambda item: item[0])
    decoders = {proto.KEY_STATE: proto.decode_state, proto.KEY_EVENTS: proto.decode_event}
    t0 = found[0][0] if found else 0
    messages = []
    for n, (log_time, topic, payload) in enumerate(found, start=1):
        key = zenoh_key(topic)
        try:
            decoders[key](payload)
        except proto.ProtocolError as exc:
            raise RecordingError(str(path), f"message {n} on {topic}: {exc}") from None
        messages.append(RecordedMessage((log_time - t0) * 1e-9, key, payload))
    return messages
