"""The backend's Foxglove output: what it publishes and receives, as Foxglove channels.

:class:`FoxgloveSink` takes what the backend publishes (state, events, camera frames,
coverage) and every command it receives, queues them (the loop and the Zenoh callbacks never
wait), and in its own thread logs on every output's channels (:class:`ChannelSet`):

- the Zenoh payloads unchanged, on their raw topics (what a replay publishes again);
- made from each state sample: ``/joint_states``, ``/tf``, ``/magcap/metrics``, and the
  field lines (``/scene``) at :attr:`SinkSettings.field_lines_hz`;
- from each event: ``/log``; from each camera frame: ``/camera/image``, its calibration and
  the camera's transform; from each coverage report: the coverage tint (``/scene``, at most
  :attr:`SinkSettings.coverage_hz`); from each command: ``/magcap/commands``, less its token.

At start it sends the static scene (the organ, the capsule and magnet bodies), and with the
first camera frame the camera's calibration (from the frame's own size and field of view); a
live output sends them again to each client that subscribes.

Each message is encoded once for all outputs (an MCAP file and the live server each have
their own Foxglove context, so that what only a new live client needs stays out of the file).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import msgspec

from server import protocol as proto
from server.foxglove_io import convert
from server.foxglove_io import scene as fscene
from server.foxglove_io.channels import ChannelSet
from server.foxglove_io.records import received_command
from server.foxglove_io.topics import (
    TOPIC_CAMERA_CALIBRATION,
    TOPIC_CAMERA_IMAGE,
    TOPIC_CAMERA_INFO,
    TOPIC_COMMANDS,
    TOPIC_COVERAGE,
    TOPIC_EVENTS,
    TOPIC_JOINTS,
    TOPIC_LOG,
    TOPIC_METRICS,
    TOPIC_SCENE,
    TOPIC_STATE,
    TOPIC_TF,
)
from sim.arm.frame_tree import ArmFrames
from sim.arm.model import ArmMagnet
from sim.camera.optics import FisheyeCamera
from sim.foxglove_messages import joint_states
from sim.params import Params

log = logging.getLogger(__name__)

_STOP = object()
_ENCODE = msgspec.json.Encoder().encode


class Output(Protocol):
    """Where the channels go: an MCAP file or the live server, each on its own context."""

    context: Any

    def poll(self, now_s: float) -> None:
        """Called by the writer thread at least every 0.1 s (a file flushes from here)."""

    def close(self) -> None: ...


@dataclass(frozen=True)
class SinkSettings:
    """Rates of the derived channels that need not follow every sample.

    Attributes:
        field_lines_hz: Field line updates per wall-clock second (0: none).
        coverage_hz: Coverage tint updates at most this often [Hz] (0: none).
    """

    field_lines_hz: float = 5.0
    coverage_hz: float = 1.0


class FoxgloveSink:
    """Foxglove channels fed from the backend's messages (thread-safe, non-blocking).

    Args:
        params: The run's parameters (bodies' sizes, the actuator's moment).
        arm: The arm (its kinematic model; the sink does its own forward kinematics).
        scene_mesh: A function building the organ's mesh (:class:`scene.OrganMesh`), called
            in the writer thread (it takes a moment); None for no organ.
        outputs: The outputs (each with its context).
        clock_ns: Wall clock [ns since the epoch] dating each message as it is queued.
    """

    def __init__(
        self,
        params: Params,
        arm: ArmMagnet,
        *,
        outputs: list[Output],
        scene_mesh: Callable[[], fscene.OrganMesh] | None = None,
        settings: SinkSettings | None = None,
        clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.params = params
        self.settings = settings or SinkSettings()
        self._arm_frames = ArmFrames(arm, params.arm.flange_frame)
        self._joint_names = [str(n) for n in arm.model.names[1:]]
        self._scene_mesh = scene_mesh
        self._camera: FisheyeCamera | None = None
        self._clock_ns = clock_ns
        self.outputs = outputs
        self._sets = [ChannelSet(o.context) for o in outputs]
        self._organ: fscene.OrganMesh | None = None
        self._static: list[tuple[str, bytes]] = []
        self._static_lock = threading.Lock()
        self._last_field_ns = 0
        self._last_coverage_ns = 0
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.written = 0
        self.failed = 0
        self._thread = threading.Thread(target=self._run, name="foxglove-sink", daemon=True)
        self._thread.start()

    # -- inputs (any thread) --------------------------------------------------------------------

    def record(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        """Queue one published message (its payload and, for a camera frame, attachment)."""
        self._queue.put((self._clock_ns(), key, bytes(payload), attachment))

    def record_command(self, key: str, payload: bytes) -> None:
        """Queue one command as received (its token is dropped in the writer thread)."""
        self._queue.put((self._clock_ns(), None, bytes(payload), key))

    def resend_static(self, set_index: int) -> None:
        """Log the static messages again on one output (a live client just subscribed)."""
        with self._static_lock:
            static = list(self._static)
        ns = self._clock_ns()
        for topic, data in static:
            self._sets[set_index].log(topic, data, ns)

    def close(self) -> None:
        """Write what is queued, then close every output."""
        self._queue.put(_STOP)
        self._thread.join(timeout=30.0)
        log.info("Foxglove output: %d messages handled, %d failed", self.written, self.failed)
        for channels in self._sets:
            channels.close()
        for output in self.outputs:
            try:
                output.close()
            except Exception:
                log.warning("closing a Foxglove output failed", exc_info=True)

    # -- the writer thread ----------------------------------------------------------------------

    def _run(self) -> None:
        self._send_static()
        while True:
            try:
                item = self._queue.get(timeout=0.1)
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            if item is not None:
                try:
                    self._handle(*item)
                    self.written += 1
                except Exception:
                    self.failed += 1
                    if self.failed <= 10 or self.failed % 100 == 0:
                        log.warning("a message could not be recorded", exc_info=True)
            now = time.monotonic()
            for output in self.outputs:
                output.poll(now)

    def _log(self, topic: str, data: bytes, ns: int) -> None:
        for channels in self._sets:
            channels.log(topic, data, ns)

    def _wanted(self, topic: str) -> bool:
        return any(channels.wanted(topic) for channels in self._sets)

    def _send_static(self) -> None:
        ns = self._clock_ns()
        if self._scene_mesh is not None:
            try:
                self._organ = self._scene_mesh()
            except Exception:
                log.warning("the organ's mesh could not be built: none drawn", exc_info=True)
        self._add_static(
            TOPIC_SCENE, fscene.static_scene(self._organ, self.params, ns).encode(), ns
        )

    def _add_static(self, topic: str, data: bytes, ns: int) -> None:
        """Log a message that holds until replaced, and keep it for new live subscribers."""
        with self._static_lock:
            self._static = [(t, d) for t, d in self._static if t != topic] + [(topic, data)]
        self._log(topic, data, ns)

    def _handle(self, ns: int, key: str | None, payload: bytes, extra: Any) -> None:
        if key is None:  # a command; ``extra`` is its key
            self._log(TOPIC_COMMANDS, _ENCODE(received_command(extra, payload)), ns)
        elif key == proto.KEY_STATE:
            self._on_state(ns, payload)
        elif key == proto.KEY_EVENTS:
            self._log(TOPIC_EVENTS, payload, ns)
            self._log(TOPIC_LOG, convert.event_log(proto.decode_event(payload), ns).encode(), ns)
        elif key == proto.KEY_CAMERA:
            self._on_camera(ns, payload, extra)
        elif key == proto.KEY_COVERAGE:
            self._on_coverage(ns, payload)

    def _on_state(self, ns: int, payload: bytes) -> None:
        self._log(TOPIC_STATE, payload, ns)
        state = proto.decode_state(payload)
        if self._wanted(TOPIC_JOINTS):
            joints = joint_states(self._joint_names, state.q, ns)
            self._log(TOPIC_JOINTS, joints.encode(), ns)
        if self._wanted(TOPIC_TF):
            self._log(TOPIC_TF, convert.state_transforms(state, self._arm_frames, ns).encode(), ns)
        if self._wanted(TOPIC_METRICS):
            self._log(TOPIC_METRICS, _ENCODE(convert.metrics(state)), ns)
        hz = self.settings.field_lines_hz
        if hz > 0 and ns - self._last_field_ns >= 1e9 / hz and self._wanted(TOPIC_SCENE):
            self._last_field_ns = ns
            moment = self.params.actuator.dipole_moment_a_m2
            self._log(TOPIC_SCENE, fscene.field_lines(state, moment, ns).encode(), ns)

    def _on_camera(self, ns: int, jpeg: bytes, attachment: bytes | None) -> None:
        if attachment is None:
            return
        self._log(TOPIC_CAMERA_INFO, attachment, ns)
        frame = proto.decode_camera_frame(attachment)
        camera = self._camera
        if camera is None or (camera.fov_deg, camera.width_px, camera.height_px) != (
            frame.fov_deg,
            frame.width,
            frame.height,
        ):
            camera = self._camera = FisheyeCamera(
                fov_deg=frame.fov_deg, width_px=frame.width, height_px=frame.height
            )
            calibration = convert.camera_calibration(camera, ns).encode()
            self._add_static(TOPIC_CAMERA_CALIBRATION, calibration, ns)
        self._log(TOPIC_TF, convert.camera_transform(frame, ns).encode(), ns)
        self._log(TOPIC_CAMERA_IMAGE, convert.camera_image(jpeg, ns).encode(), ns)

    def _on_coverage(self, ns: int, payload: bytes) -> None:
        self._log(TOPIC_COVERAGE, payload, ns)
        hz = self.settings.coverage_hz
        if self._organ is None or hz <= 0 or ns - self._last_coverage_ns < 1e9 / hz:
            return
        self._last_coverage_ns = ns
        tint = fscene.coverage_tint(self._organ, proto.decode_coverage(payload), ns)
        if tint is not None:
            self._log(TOPIC_SCENE, tint.encode(), ns)
