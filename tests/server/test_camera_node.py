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


def test_node_renders_new_states_only_and_starts_a_new_exam_on_reset_or_restart() -> None:
    """In process: a Zenoh peer publishes states of known poses before a flat wall."""
    import msgspec

    from server.camera_node import CameraNode
    from server.zenoh_config import backend_config, client_config
    from sim.camera import MucosaScene
    from sim.frames import quaternion_z_to
    from tests.camera.standins import flat_wall
    from tests.server.harness import free_port
    from tests.server.test_protocol import example_state

    port = free_port()
    source = zenoh.open(backend_config(port))
    node_session = zenoh.open(client_config(port))
    wall = flat_wall(0.03, 0.3, cells=60)  # z = 30 mm, the capsule looks along +z
    node = CameraNode(MucosaScene(wall), node_session, 0.0)
    frames: list[proto.CameraFrame] = []
    reports: list[proto.CoverageReport] = []
    subs = [
        source.declare_subscriber(
            proto.KEY_CAMERA_NODE_CAMERA,
            lambda s: frames.append(proto.decode_camera_frame(s.attachment)),
        ),
        source.declare_subscriber(
            proto.KEY_CAMERA_NODE_COVERAGE,
            lambda s: reports.append(proto.decode_coverage(s.payload)),
        ),
    ]
    state_pub = source.declare_publisher(proto.KEY_STATE)
    event_pub = source.declare_publisher(proto.KEY_EVENTS)
    up = tuple(float(x) for x in quaternion_z_to(np.array([0.0, 0.0, 1.0])))

    def publish(seq: int, t: float, x_m: float) -> None:
        state = msgspec.structs.replace(
            example_state(seq), t=t, capsule_position=(x_m, 0.0, 0.0), capsule_orientation=up
        )
        state_pub.put(proto.encode(state))
        wait_for(lambda: node._latest is not None and node._latest.seq == seq, "the state", 5.0)

    def seen_x() -> np.ndarray:
        return wall.triangles_center[node.coverage.seen][:, 0]

    try:
        time.sleep(0.5)  # the sessions have met
        assert not node.step(report=True)  # nothing yet
        publish(1, 10.0, -0.1)
        assert node.step(report=True)
        assert not node.step(report=False)  # the same sample: no new frame
        wait_for(lambda: frames, "the frame at the source", 5.0)
        assert frames[-1].t == 10.0 and frames[-1].position == (-0.1, 0.0, 0.0)
        wait_for(lambda: reports, "a report", 5.0)
        assert node.coverage.total > 0 and seen_x().max() < 0.0  # the wall's −x part
        publish(2, 11.0, 0.1)
        node.step(report=False)
        assert seen_x().min() < 0.0 < seen_x().max()  # accumulated: both parts
        publish(3, 5.0, 0.1)  # the clock went back: a restarted backend
        node.step(report=True)
        assert seen_x().min() > 0.0  # only what this pose sees
        wait_for(lambda: reports[-1].exam_started_t == 5.0, "the new exam's report", 5.0)
        publish(4, 6.0, -0.1)
        event = proto.Event(
            t=6.0, client="op", command=proto.CommandName.RESET, seq=1, accepted=True,
            reason=None, code=None, w_now=None, w_predicted=None,
        )  # fmt: skip
        event_pub.put(proto.encode(event))
        wait_for(lambda: node._reset_pending.is_set(), "the reset event", 5.0)
        node.step(report=True)
        assert seen_x().max() < 0.0  # cleared, then this pose's view only
    finally:
        node.close()
        for sub in subs:
            sub.undeclare()
        node_session.close()
        source.close()
