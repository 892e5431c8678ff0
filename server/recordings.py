"""Which recording format a file is: JSON lines (``server.recorder``) or MCAP
(``server.foxglove_io``), for ``--record`` and ``--replay``."""

from __future__ import annotations

from pathlib import Path

from server.foxglove_io.mcap_file import is_mcap_path, looks_like_mcap, read_mcap_recording
from server.recorder import RecordedMessage, read_recording


def load_recording(path: str | Path) -> list[RecordedMessage]:
    """The replayable messages of a recording: MCAP when the file is named ``.mcap`` or begins
    as MCAP does, JSON lines otherwise.

    Raises:
        RecordingError: The file is missing or damaged; a ``.mcap`` file that is not MCAP.
    """
    if is_mcap_path(path) or looks_like_mcap(path):
        return read_mcap_recording(path)
    return read_recording(path)
