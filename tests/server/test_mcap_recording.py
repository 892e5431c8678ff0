"""--record FILE.mcap read back as an outside program would (the ``mcap`` reader and Foxglove's
protobuf decoders), against a JSON-lines recording of the same seeded run; the file a killed
backend leaves; --replay of an MCAP file."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from server import protocol as proto
from server.foxglove_io.mcap_file import FLUSH_INTERVAL_S, read_mcap_recording
from server.recorder import read_recording
from server.zenoh_config import client_config
from tests.server.harness import Client, backend, free_port, wait_for, watch_replay
from tests.server.mcap_reading import read, world_pose

pytestmark = pytest.mark.timeout(300)

FOXGLOVE_SCHEMAS = {
    "/joint_states": "foxglove.JointStates",
    "/tf": "foxglove.FrameTransforms",
    "/camera/image": "foxglove.CompressedImage",
    "/camera/calibration": "foxglove.CameraCalibration",
    "/scene": "foxglove.SceneUpdate",
}
JSON_SCHEMAS = {
    "/magcap/state": "magcap.State",
    "/magcap/metrics": "magcap.Metrics",
    "/magcap/camera": "magcap.CameraFrame",
}
AFTER_COMMANDS = {
    "/log": "foxglove.Log",
    "/magcap/events": "magcap.Event",
    "/magcap/commands": "magcap.ReceivedCommand",
    "/magcap/coverage": "magcap.CoverageReport",
}


class CameraWatcher:
    """Counts the camera frames and coverage reports the backend relays."""

    def __init__(self, port: int) -> None:
        self.frames = 0
        self.reports = 0
        self._session = zenoh.open(client_config(port))
        self._subs = [
            self._session.declare_subscriber(proto.KEY_CAMERA, self._on_frame),
            self._session.declare_subscriber(proto.KEY_COVERAGE, self._on_report),
        ]

    def _on_frame(self, _sample: zenoh.Sample) -> None:
        self.frames += 1

    def _on_report(self, _sample: zenoh.Sample) -> None:
        self.reports += 1

    def close(self) -> None:
        self._session.close()


def test_mcap_equals_a_jsonl_recording_of_the_same_seeded_free_run(tmp_path: Path) -> None:
    from sim.camera import CapsuleCameraRenderer, FisheyeCamera, camera_pose, encode_jpeg
    from sim.camera.scenes import camera_scene
    from sim.params import load_params

    mcap_path, jsonl_path = tmp_path / "run.mcap", tmp_path / "run.jsonl"
    common = ("--free-run", "--seed", "7")
    port = free_port()
    watcher = CameraWatcher(port)
    try:
        with (
            backend(tmp_path, *common, "--camera-hz", "6", "--record", str(mcap_path), port=port),
            Client(port, "watch", token=False) as c,
        ):
            c.wait_state(lambda s: s.t >= 4.0, 120.0)
            wait_for(lambda: watcher.frames >= 6, "six camera frames", 120.0)
    finally:
        watcher.close()
    rec = read(mcap_path)
    end_t = proto.decode_state(rec.messages["/magcap/state"][-1][2]).t
    with (
        backend(tmp_path, *common, "--no-camera", "--record", str(jsonl_path)) as proc,
        Client(proc.port, "watch", token=False) as c,
    ):
        c.wait_state(lambda s: s.t >= end_t, 300.0)

    for topic, name in {**FOXGLOVE_SCHEMAS, **JSON_SCHEMAS}.items():
        assert rec.schemas.get(topic) == name, (topic, rec.schemas)
    assert rec.encodings["/tf"] == "protobuf" and rec.encodings["/magcap/state"] == "json"
    meta = rec.metadata["magcap"]
    assert meta["seed"] == "7" and meta["scene"] == "tank" and meta["version"]
    assert json.loads(meta["settings"])["free_run"] is True

    reference = {
        s.seq: s
        for s in (
            proto.decode_state(bytes(i.msg))
            for i in read_recording(jsonl_path)
            if i.key == proto.KEY_STATE
        )
    }
    states = {ns: proto.decode_state(raw) for ns, _, raw in rec.messages["/magcap/state"]}
    joints = {ns: m for ns, m, _ in rec.messages["/joint_states"]}
    frames = {
        ns: m.transforms
        for ns, m, _ in rec.messages["/tf"]
        if any(t.child_frame_id == "capsule" and t.parent_frame_id == "world" for t in m.transforms)
    }
    assert set(joints) == set(states) == set(frames)  # each sample: its joints and its frames
    compared = 0
    for ns, state in states.items():
        ref = reference.get(state.seq)
        if ref is None:  # the free runs published different samples (wall-clock throttle)
            continue
        compared += 1
        assert [j.position for j in joints[ns].joints] == list(ref.q)
        assert [j.name for j in joints[ns].joints][0] == "shoulder_pan_joint"
        cap = next(t for t in frames[ns] if t.child_frame_id == "capsule")
        assert [cap.translation.x, cap.translation.y, cap.translation.z] == list(
            ref.capsule_position
        )
        w, x, y, z = ref.capsule_orientation
        assert (cap.rotation.w, cap.rotation.x, cap.rotation.y, cap.rotation.z) == (w, x, y, z)
        magnet, rot = world_pose(frames[ns], "magnet")  # through base, every link, the flange
        np.testing.assert_allclose(magnet, ref.magnet_position, atol=1e-9)
        np.testing.assert_allclose(rot[:, 2], ref.magnet_dipole, atol=1e-9)
        target, trot = world_pose(frames[ns], "target")
        np.testing.assert_allclose(target, ref.target_position, atol=1e-12)
        np.testing.assert_allclose(trot[:, 2], ref.target_heading, atol=1e-9)
    assert compared >= 20, f"only {compared} samples in common"

    # Camera frames: each JPEG is the one rendered from its sample's pose. The sample is the
    # file's own (the camera renders what was published), the JSON-lines run's where both runs
    # published it; the two are equal (above), so the frames are the reference run's too.
    params = load_params()
    renderer = CapsuleCameraRenderer(camera_scene("tank", params), FisheyeCamera())
    own = {s.t: s for s in states.values()}
    by_t = {s.t: s for s in reference.values()}
    infos = [proto.decode_camera_frame(raw) for _, _, raw in rec.messages["/magcap/camera"]]
    images = [m for _, m, _ in rec.messages["/camera/image"]]
    assert len(infos) == len(images) >= 6
    assert all(m.format == "jpeg" and m.frame_id == "camera" for m in images)
    for info, image in zip(infos, images, strict=True):
        sample = by_t.get(info.t) or own[info.t]
        assert list(info.position) == list(sample.capsule_position)
        pose = camera_pose(
            np.asarray(sample.capsule_position),
            np.asarray(sample.capsule_orientation),
            0.5 * params.capsule.length_m,
        )
        assert encode_jpeg(renderer.render(pose).image, 85) == image.data
    lens = [
        t for _, m, _ in rec.messages["/tf"] for t in m.transforms if t.child_frame_id == "camera"
    ]
    assert len(lens) == len(images) and all(t.parent_frame_id == "capsule" for t in lens)
    for t in lens:  # the lens, ahead of the capsule's centre on its axis
        offset = [t.translation.x, t.translation.y, t.translation.z]
        np.testing.assert_allclose(offset, [0, 0, 0.5 * params.capsule.length_m], atol=1e-12)
    calib = rec.messages["/camera/calibration"][0][1]
    assert calib.distortion_model == "kannala_brandt" and (calib.width, calib.height) == (160, 160)


def test_commands_events_and_replay_of_an_mcap_recording(tmp_path: Path) -> None:
    path = tmp_path / "session.mcap"
    port = free_port()
    watcher = CameraWatcher(port)
    try:
        with (
            backend(tmp_path, "--record", str(path), "--camera-hz", "4", port=port),
            Client(port, "recorded") as c,
        ):
            c.take_lease()
            token = c.lease_token
            assert c.jog("position", (0.0, 0.0, 0.001)).accepted
            assert not c.jog("position", (0.5, 0.0, 0.0)).accepted
            wait_for(lambda: watcher.frames >= 2 and watcher.reports >= 1, "the camera", 120.0)
            c.release_lease()
            c.wait_sim_time(0.2)
    finally:
        watcher.close()
    assert token

    rec = read(path)
    for topic, name in {**FOXGLOVE_SCHEMAS, **JSON_SCHEMAS, **AFTER_COMMANDS}.items():
        assert rec.schemas.get(topic) == name, (topic, rec.schemas)
    # The token never reaches the file: not in any message, decoded or raw.
    for topic, items in rec.messages.items():
        for _, value, raw in items:
            assert token.encode() not in raw and token not in str(value), topic
    commands = [m for _, m, _ in rec.messages["/magcap/commands"]]
    jogs = [m for m in commands if m["key"] == "magcap/cmd/jog"]
    assert [j["body"]["delta"] for j in jogs] == [[0.0, 0.0, 0.001], [0.5, 0.0, 0.0]]
    assert all(j["had_token"] and "token" not in j["body"] for j in jogs)
    logs = [m for _, m, _ in rec.messages["/log"] if "recorded" in m.message]
    assert [m.level for m in logs] == [2, 2, 3, 2]  # INFO, INFO, WARNING (refused), INFO
    assert "refused" in logs[2].message

    items = read_mcap_recording(path)
    states = [proto.decode_state(bytes(i.msg)) for i in items if i.key == proto.KEY_STATE]
    events = [proto.decode_event(bytes(i.msg)) for i in items if i.key == proto.KEY_EVENTS]
    assert len(states) > 200 and [s.seq for s in states] == sorted(s.seq for s in states)
    span = items[-1].wall_s - items[0].wall_s

    seen, seen_events = watch_replay(path, tmp_path, len(states), len(events))
    assert [s for _, s in seen] == states  # sample by sample
    assert [e for e in seen_events if e.client == "recorded"] == [
        e for e in events if e.client == "recorded"
    ]
    played = seen[-1][0] - seen[0][0]
    assert played == pytest.approx(span, rel=0.2)


def test_a_killed_backend_leaves_an_mcap_readable_to_its_last_flush(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    seen: list[tuple[float, float]] = []  # (monotonic arrival, t) of every state at a client
    with (
        backend(tmp_path, "--record", str(path), "--no-camera") as proc,
        Client(proc.port, "watch", token=False) as c,
    ):
        c.wait_sim_time(4.0)
        proc.stop(signal.SIGKILL)
        killed_at = time.monotonic()
        seen = [(arrival, s.t) for arrival, s in c.states]
    items = read_mcap_recording(path)  # no summary, no footer: read record by record
    states = [proto.decode_state(bytes(i.msg)) for i in items if i.key == proto.KEY_STATE]
    assert len(states) > 100
    last_seen = max(t for arrival, t in seen if arrival <= killed_at)
    lost_s = last_seen - states[-1].t  # speed 1: simulated seconds are wall seconds
    # At most one flush interval, plus the writer's queue and scheduling on a shared machine.
    assert 0.0 <= lost_s <= FLUSH_INTERVAL_S + 0.5, lost_s
    assert [s.seq for s in states] == sorted(s.seq for s in states)
    # The mcap package's own stream reader reads every state too, then meets the cut.
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    messages = 0
    with path.open("rb") as f:
        try:
            for record in StreamReader(f).records:
                messages += isinstance(record, Message)
        except Exception:  # the cut: a record, or the footer, is missing
            pass
    assert messages >= len(items)
