"""The console's camera view: overlay, checklist, exam clock, and the seen-face tint."""

from __future__ import annotations

import re

import numpy as np
import viser

from app.camera_view import CoverageTint, camera_html, checklist_html, exam_clock
from server import protocol as proto
from sim.camera import encode_jpeg
from sim.camera.scenes import tank_mesh
from sim.params import Params
from sim.scene import Scene
from tests.server.test_zenoh_config import free_port


def _frame(sacrificed: bool, w: float = 3.0) -> proto.CameraFrame:
    return proto.CameraFrame(
        t=1.0, position=(0.0, 0.0, 0.0), orientation=(1.0, 0.0, 0.0, 0.0), fov_deg=156.0,
        width=16, height=16, seq=7, heading_sacrificed=sacrificed, w=w, w_threshold=2.0,
    )  # fmt: skip


def test_overlay_shows_w_and_the_flag_only_when_heading_is_sacrificed() -> None:
    jpeg = encode_jpeg(np.zeros((16, 16, 3), dtype=np.uint8))
    on = camera_html(jpeg, _frame(True))
    off = camera_html(jpeg, _frame(False))
    assert "HEADING SACRIFICED" in on and "HEADING SACRIFICED" not in off
    assert "w 3" in off and 'data-seq="7"' in off
    assert re.search(r'src="data:image/jpeg;base64,[A-Za-z0-9+/=]+"', off)


def test_checklist_ticks_complete_landmarks_and_times_the_exam() -> None:
    report = proto.CoverageReport(
        t=130.0, total=0.42, exam_started_t=5.0,
        landmarks={"pylorus": 0.95, "cardia": 0.2, "fundus": 0.0, "body": 0.5,
                   "angulus": 0.91, "antrum": 0.1},
        complete={"pylorus": True, "cardia": False, "fundus": False, "body": False,
                  "angulus": True, "antrum": False},
    )  # fmt: skip
    text = checklist_html(report)
    order = re.findall(r'data-landmark="(\w+)"', text)
    assert order == ["cardia", "fundus", "body", "angulus", "antrum", "pylorus"]
    complete = dict(re.findall(r'data-landmark="(\w+)" data-fraction="[\d.]+" '
                               r'data-complete="(\w+)"', text))  # fmt: skip
    assert complete == {
        "cardia": "false", "fundus": "false", "body": "false", "angulus": "true",
        "antrum": "false", "pylorus": "true",
    }  # fmt: skip
    assert "exam 2:05" in text and "landmarks 2/6" in text
    assert exam_clock(59.9) == "0:59" and exam_clock(-1.0) == "0:00"


def test_tint_draws_the_seen_faces(params: Params) -> None:
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        tint = CoverageTint(server, params)
        n = len(tank_mesh(params).mesh.faces)
        seen = np.zeros(n, dtype=bool)
        seen[:100] = True
        report = proto.CoverageReport(
            t=1.0, total=0.01, landmarks={}, scene=Scene.TANK, faces=n,
            seen=proto.pack_face_mask(seen),
        )  # fmt: skip
        tint.update(report)
        assert tint.seen_faces == 100
        other = proto.CoverageReport(
            t=2.0, total=0.0, landmarks={}, scene=Scene.TANK, faces=n + 1,
            seen=proto.pack_face_mask(np.ones(n + 1, dtype=bool)),
        )  # fmt: skip
        tint._last_build = -1e9  # past the 1 Hz limit
        tint.update(other)  # another mesh: ignored
        assert tint.seen_faces == 100
    finally:
        server.stop()
