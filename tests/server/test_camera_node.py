"""The camera node behind the real backend: frames of the published pose, coverage, reset."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zenoh

from server import protocol as proto
from sim.camera import decode_jpeg
from tests.server.harness import Client, backend, levitating, wait_for

pytestmark = pytest.mark.timeout(240)


class CameraWatcher:
    """Subscribes to ``magcap/camera`` and ``magcap/coverage`` on a client's session."""

    def __init__(self, session: zenoh.Session) -> None:
        self.frames: list[tuple[bytes, proto.CameraFrame]] = []
        self.reports: list[proto.CoverageReport] = []
        self._lock = threading.Lock()
        self._subs = [
            session.declare_subscriber(proto.KEY_CAMERA, self._on_frame),
            session.declare_subscriber(proto.KEY_COVERAGE, self._on_report),
        ]

    def _on_frame(self, sample: zenoh.Sample) -> None:
        info = proto.decode_camera_frame(sample.attachment)
        with self._lock:
            self.frames.append((sample.payload.to_bytes(), info))

    def _on_report(self, sample: zenoh.Sample) -> None:
        report = proto.decode_coverage(sample.payload)
        with self._lock:
            self.reports.append(report)


def test_frames_show_the_published_pose_and_coverage_resets(tmp_path) -> None:
    with backend(tmp_path) as proc, Client(proc.port, "operator") as op:
        cam = CameraWatcher(op.session)
        wait_for(lambda: len(cam.frames) >= 5, "camera frames", 60.0)
        jpeg, info = cam.frames[-1]
        image = decode_jpeg(jpeg)
        assert image.shape == (info.height, info.width, 3) == (160, 160, 3)
        assert info.fov_deg == 156.0
        # the frame was rendered from a state that was published: same t, same pose
        s = wait_for(
            lambda: next((s for _, s in reversed(list(op.states)) if s.t == info.t), None),
            f"the state of t = {info.t} the frame was rendered from",
            5.0,
        )
        assert info.position == s.capsule_position and info.orientation == s.capsule_orientation
        heading = np.asarray(s.capsule_heading)
        lens = np.asarray(info.lens_position) - np.asarray(info.position)
        np.testing.assert_allclose(lens, 0.012 * heading, atol=1e-9)  # the dome's apex
        assert image.mean() > 5.0  # the tank's walls, lit

        # Coverage: at the hover the floor is beyond the working distance; 30 mm lower it is not.
        op.take_lease()
        op.wait_state(levitating, 60.0)
        before = wait_for(lambda: cam.reports and cam.reports[-1], "a coverage report", 10.0)
        assert before.scene == "tank" and before.landmarks == {}
        home = op.latest().target_position
        low = [home[0], home[1], home[2] - 0.03]
        assert op.cmd("target", position=low, heading=[0.0, 0.0, -1.0]).accepted
        seen = wait_for(
            lambda: cam.reports[-1].total > 0.002 and cam.reports[-1], "coverage growing", 60.0
        )
        mask = proto.unpack_face_mask(seen.seen, seen.faces)
        assert mask.sum() > 20
        # back at the hover nothing is within reach: the exam's coverage stays, until reset
        assert op.cmd("target", position=list(home), heading=[0.0, 0.0, -1.0]).accepted
        op.wait_state(lambda s: s.tracking_error_m < 0.002 and s.target_position == home, 60.0)
        kept = cam.reports[-1]
        assert kept.total >= seen.total and kept.exam_started_t == seen.exam_started_t
        n_reports, t_reset = len(cam.reports), op.latest().t
        assert op.cmd("reset").accepted
        cleared = wait_for(
            lambda: next((r for r in cam.reports[n_reports:] if r.exam_started_t >= t_reset), None),
            "a report of the new exam",
            10.0,
        )
        assert cleared.total == 0.0
        assert not proto.unpack_face_mask(cleared.seen, cleared.faces).any()
        time.sleep(0.5)
        assert proc.alive()


def test_no_camera_flag_leaves_the_camera_out(tmp_path) -> None:
    with backend(tmp_path, "--no-camera") as proc, Client(proc.port, "watcher") as c:
        cam = CameraWatcher(c.session)
        c.wait_sim_time(1.0)
        time.sleep(1.0)
        assert cam.frames == [] and "starting the camera process" not in proc.log()
