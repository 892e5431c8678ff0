"""The capsule camera as its own process: state in, JPEG frames and coverage out.

``python -m server.camera_node`` (started by ``python -m server`` as a child, ``--no-camera``
to leave it out) subscribes to ``magcap/state`` and ``magcap/events`` and publishes (on its own
keys ``magcap/node/*``, which the backend relays: :data:`server.protocol.CAMERA_RELAY`):

- ``magcap/camera``: one JPEG per frame at ``--rate-hz`` (12 by default), rendered from the true
  capsule pose of the latest state sample (:mod:`sim.camera.render`); the Zenoh attachment is a
  :class:`server.protocol.CameraFrame` (sim time, the pose rendered from, field of view, size);
- ``magcap/coverage``: a :class:`server.protocol.CoverageReport` at ``--coverage-hz`` (2 by
  default): total and per-landmark fractions since the exam began, and the seen faces.

Every frame's pose also updates the coverage (:func:`sim.camera.visibility.visible_faces`). An
accepted ``reset`` (seen on ``magcap/events``) or a backend restart (its clock going back)
clears the coverage and starts a new exam.

Why a process: rendering costs milliseconds of numpy and Embree a frame (``python -m bench``);
in the backend's process it would hold the GIL against the control loop and the command
callbacks. Here it runs on its own interpreter and the backend only pays for one more state
subscriber and the relay (a Zenoh callback that puts the bytes again, ≈ 14 times a second). It
exits when its parent (the backend) is gone.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from server import protocol as proto
from server.process import configure_logging, stop_on_signals
from server.zenoh_config import DEFAULT_PORT, client_config
from sim.camera import (
    CapsuleCameraRenderer,
    Coverage,
    FisheyeCamera,
    MucosaScene,
    ViewingLimits,
    camera_pose,
    encode_jpeg,
    visible_faces,
)
from sim.camera.beacons import Beacon
from sim.errors import MagcapError
from sim.scene import Scene
from sim.training.drills import COMPASS_TOLERANCE_M, DrillName

log = logging.getLogger("server.camera")


def compass_beacons(drill: proto.DrillStatus | None) -> tuple[Beacon, ...]:
    """The compass drill's current point as the camera draws it, or none (another drill, or
    done): a sphere the size of the reach tolerance."""
    if drill is None or drill.name != DrillName.COMPASS or drill.target_position is None:
        return ()
    return (Beacon(np.asarray(drill.target_position), COMPASS_TOLERANCE_M),)


NICENESS = 5
"""The node lowers its scheduling priority by this much: on a busy machine the control loop
goes first, the frames wait."""


@dataclass(frozen=True)
class CameraSettings:
    """How often the node renders and reports.

    Attributes:
        rate_hz: Frames per wall-clock second.
        coverage_hz: Coverage reports per wall-clock second.
        jpeg_quality: JPEG quality, 1..95.
    """

    rate_hz: float = 12.0
    coverage_hz: float = 2.0
    jpeg_quality: int = 85


class CameraNode:
    """Renders the latest state's capsule pose and keeps the exam's coverage.

    Args:
        scene: The mesh the camera sees (stomach or tank), with its landmark labels.
        scene_name: Its name, reported with the coverage.
        session: An open Zenoh session (the node declares its subscribers and publishers on it).
        lens_offset_m: The lens' distance ahead of the capsule's centre [m].
        camera: The optics (156°, 160 × 160 by default).
        limits: When a face counts as seen.
        settings: Rates.
    """

    def __init__(
        self,
        scene: MucosaScene,
        session: zenoh.Session,
        lens_offset_m: float,
        *,
        scene_name: Scene | None = None,
        camera: FisheyeCamera | None = None,
        limits: ViewingLimits | None = None,
        settings: CameraSettings | None = None,
    ) -> None:
        self.scene = scene
        self.scene_name = scene_name
        self.renderer = CapsuleCameraRenderer(scene, camera)
        self.limits = ViewingLimits() if limits is None else limits
        self.settings = CameraSettings() if settings is None else settings
        self.coverage = Coverage(scene)
        self.lens_offset_m = float(lens_offset_m)
        self.frames = 0
        self.render_ms: list[float] = []
        self._latest: proto.State | None = None
        self._last_rendered_seq = -1
        self._last_t = -np.inf
        self._reset_pending = threading.Event()
        self._exam_started_t: float | None = None
        self._decals_seed: int | None = None
        self._session = session
        self._camera_pub = session.declare_publisher(proto.KEY_CAMERA_NODE_CAMERA)
        self._coverage_pub = session.declare_publisher(proto.KEY_CAMERA_NODE_COVERAGE)
        self._subs = [
            session.declare_subscriber(proto.KEY_STATE, self._on_state),
            session.declare_subscriber(proto.KEY_EVENTS, self._on_event),
        ]

    # -- inputs (Zenoh callback threads) --------------------------------------------------------

    def _on_state(self, sample: zenoh.Sample) -> None:
        try:
            self._latest = proto.decode_state(sample.payload)
        except proto.ProtocolError as error:
            log.warning("ignored a state sample: %s", error.reason)

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = proto.decode_event(sample.payload)
        except proto.ProtocolError:
            return
        if event.accepted and event.command is proto.CommandName.RESET:
            self._reset_pending.set()

    # -- the loop -------------------------------------------------------------------------------

    def run(self, stop: threading.Event, parent_pid: int | None = None) -> None:
        """Render and report until ``stop`` is set (or the parent process is gone)."""
        period = 1.0 / self.settings.rate_hz
        report_every = max(1, round(self.settings.rate_hz / self.settings.coverage_hz))
        start = time.monotonic()
        k = 0
        while not stop.is_set():
            if parent_pid is not None and os.getppid() != parent_pid:
                log.info("the backend is gone: stopping")
                return
            k += 1
            due = start + k * period
            now = time.monotonic()
            if due < now - 5 * period:  # far behind (a busy machine): do not run back to back
                start, k = now, 0
            elif not stop.wait(max(0.0, due - now)):
                self.step(report=k % report_every == 0)

    def step(self, *, report: bool) -> bool:
        """One frame from the latest state (and a coverage report); False if no new state."""
        state = self._latest
        if self._reset_pending.is_set() or (state is not None and state.t < self._last_t - 1e-9):
            self._reset_pending.clear()
            self.coverage.reset()
            self._exam_started_t = None
            report = True
        if state is None or state.seq == self._last_rendered_seq:
            if report and state is not None:
                self._publish_coverage(state.t)
            return False
        self._last_rendered_seq, self._last_t = state.seq, state.t
        self._follow_drill(state.drill)
        if self._exam_started_t is None:
            self._exam_started_t = state.t
        start = time.perf_counter()
        pose = camera_pose(
            np.asarray(state.capsule_position),
            np.asarray(state.capsule_orientation),
            self.lens_offset_m,
        )
        frame = self.renderer.render(pose)
        self.coverage.add(visible_faces(self.scene, pose, self.limits))
        jpeg = encode_jpeg(frame.image, self.settings.jpeg_quality)
        self.render_ms.append((time.perf_counter() - start) * 1e3)
        del self.render_ms[:-1000]
        cam = self.renderer.camera
        info = proto.CameraFrame(
            t=state.t,
            seq=self.frames,
            position=proto.vec3(state.capsule_position),
            orientation=state.capsule_orientation,
            lens_position=proto.vec3(pose.origin_m),
            fov_deg=cam.fov_deg,
            width=cam.width_px,
            height=cam.height_px,
            heading_sacrificed=state.heading_sacrificed,
            w=state.w,
            w_threshold=state.w_threshold,
        )
        self._camera_pub.put(jpeg, attachment=proto.encode(info))
        self.frames += 1
        if report:
            self._publish_coverage(state.t)
        return True

    def _follow_drill(self, drill: proto.DrillStatus | None) -> None:
        """The numbers drill's markers painted on the wall (:mod:`sim.camera.decals`) while it
        runs in the stomach: the same seed places the same markers as the backend's drill. The
        compass drill's current point drawn as a beacon in the fluid (:mod:`sim.camera.beacons`),
        its radius the reach tolerance."""
        self.renderer.beacons = compass_beacons(drill)
        seed = None
        if drill is not None and drill.name == "numbers" and self.scene_name is Scene.STOMACH:
            seed = drill.seed
        if seed == self._decals_seed:
            return
        self._decals_seed = seed
        if seed is None:
            self.renderer.decals = ()
            return
        from sim.params import load_params
        from sim.training.drills import make_drill
        from sim.training.markers import marker_decals

        drill_ = make_drill(drill.name, seed, load_params(), np.zeros(3))
        self.renderer.decals = marker_decals(drill_.markers)
        log.info("numbers drill, seed %d: %d markers on the wall", seed, len(drill_.markers))

    def _publish_coverage(self, t: float) -> None:
        started = t if self._exam_started_t is None else self._exam_started_t
        report = proto.CoverageReport(
            t=t,
            total=self.coverage.total,
            landmarks=self.coverage.landmarks(),
            complete=self.coverage.complete(),
            exam_started_t=started,
            scene=self.scene_name,
            faces=self.scene.n_faces,
            seen=proto.pack_face_mask(self.coverage.seen),
            working_distance_m=self.limits.working_distance_m,
            max_incidence_deg=self.limits.max_incidence_deg,
        )
        self._coverage_pub.put(proto.encode(report))

    def close(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m server.camera_node", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--zenoh-config", metavar="FILE", help="JSON5 Zenoh config")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="the backend's port")
    parser.add_argument(
        "--scene",
        choices=[s.value for s in Scene],
        default=Scene.TANK.value,
        help="what the camera sees (tank)",
    )
    parser.add_argument("--rate-hz", type=float, default=CameraSettings.rate_hz)
    parser.add_argument("--coverage-hz", type=float, default=CameraSettings.coverage_hz)
    parser.add_argument("--size", type=int, default=160, help="image width and height [px]")
    parser.add_argument("--parent-pid", type=int, help="exit when this process is gone")
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    if not 0.1 <= args.rate_hz <= 60.0:
        parser.error("--rate-hz must be in [0.1, 60]")
    if not 0.1 <= args.coverage_hz <= args.rate_hz:
        parser.error("--coverage-hz must be in [0.1, --rate-hz]")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    configure_logging(args.log_level)
    os.nice(NICENESS)
    stop = stop_on_signals()
    from sim.camera.scenes import camera_scene  # the mesh: a second or so to build
    from sim.params import load_params

    try:
        params = load_params()
        scene = camera_scene(args.scene, params)
        config = client_config(args.port, args.zenoh_config)
        camera = FisheyeCamera(width_px=args.size, height_px=args.size)
    except MagcapError as error:
        log.error("%s", error)
        return 2
    session = zenoh.open(config)
    settings = CameraSettings(rate_hz=args.rate_hz, coverage_hz=args.coverage_hz)
    node = CameraNode(
        scene,
        session,
        0.5 * params.capsule.length_m,
        scene_name=Scene(args.scene),
        camera=camera,
        settings=settings,
    )
    log.info(
        "camera ready: %s scene, %d faces, %d × %d px at %g Hz",
        args.scene,
        scene.n_faces,
        camera.width_px,
        camera.height_px,
        args.rate_hz,
    )
    try:
        node.run(stop, parent_pid=args.parent_pid)
    finally:
        if node.render_ms:
            ms = sorted(node.render_ms)
            log.info("camera: %d frames, %.1f ms p50 a frame", node.frames, ms[len(ms) // 2])
        node.close()
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
