"""Opening the backend's Foxglove outputs from its options (``--record FILE.mcap``,
``--foxglove-port``), and the run's metadata that the file keeps."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import time
from pathlib import Path

from server.foxglove_io.live import LiveServer
from server.foxglove_io.mcap_file import McapRecording
from server.foxglove_io.scene import organ_mesh
from server.foxglove_io.sink import FoxgloveSink, Output, SinkSettings
from server.foxglove_io.topics import STATIC_TOPICS

ROOT = Path(__file__).resolve().parents[2]


def run_metadata(settings: dict[str, object]) -> dict[str, str]:
    """The run's version, scene, seed and settings, as MCAP metadata (strings only)."""
    try:
        version = importlib.metadata.version("magcap")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    out = {
        "version": version,
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "settings": json.dumps(settings, sort_keys=True, default=str),
    }
    commit = _git_commit()
    if commit:
        out["git_commit"] = commit
    for name in ("scene", "seed", "field", "speed", "state_hz", "w_threshold"):
        if settings.get(name) is not None:
            out[name] = str(settings[name])
    return out


def _git_commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5.0,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def open_outputs(
    *, record: str | Path | None, port: int | None, host: str, metadata: dict[str, str]
) -> list[Output]:
    """The MCAP file and/or the live server, opened now (before the slow start of the
    simulation, so that a bad path or a taken port is said at once).

    Raises:
        RecordingError: The file cannot be written.
        FoxgloveServerError: The live server cannot listen there.
    """
    outputs: list[Output] = []
    if record is not None:
        outputs.append(McapRecording(record, metadata))
    if port is not None:
        try:
            outputs.append(LiveServer(port, host))
        except Exception:
            for output in outputs:
                output.close()
            raise
    return outputs


def open_sink(
    sim,
    outputs: list[Output],
    *,
    camera_scene: str | None,
    settings: SinkSettings | None = None,
) -> FoxgloveSink:
    """The sink feeding ``outputs`` from ``sim``'s run (its parameters, its arm); the organ
    drawn is the mesh the camera sees (``camera_scene``; None for none)."""
    scene = None if camera_scene is None else (lambda: organ_mesh(camera_scene, sim.params))
    sink = FoxgloveSink(sim.params, sim.arm, outputs=outputs, scene_mesh=scene, settings=settings)
    for index, output in enumerate(outputs):
        if isinstance(output, LiveServer):
            output.on_subscribe = lambda topic, i=index: (
                sink.resend_static(i) if topic in STATIC_TOPICS else None
            )
    return sink
