"""The recording's own records: commands without their token; metrics and conversions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from server.foxglove_io.convert import camera_calibration
from server.foxglove_io.records import received_command
from sim.camera.optics import FisheyeCamera
from sim.foxglove_messages import heading_rotation_xyzw
from tests.server.mcap_reading import decode_foxglove


def test_a_command_is_recorded_without_any_token() -> None:
    body = {"client": "c", "seq": 3, "token": "SECRET", "delta": [0, 0, 1],
            "nested": {"token": "SECRET2", "keep": 1}}  # fmt: skip
    rec = received_command("magcap/cmd/jog", json.dumps(body).encode())
    assert rec.had_token and rec.body == {
        "client": "c", "seq": 3, "delta": [0, 0, 1], "nested": {"keep": 1}
    }  # fmt: skip
    assert "SECRET" not in json.dumps(rec.body)


@pytest.mark.parametrize(
    ("payload", "problem"), [(b'{"token": "SECRET"', "not JSON"), (b'["SECRET"]', "not a JSON")]
)
def test_a_payload_that_is_not_an_object_is_not_written(payload: bytes, problem: str) -> None:
    rec = received_command("magcap/cmd/jog", payload)
    assert rec.body is None and rec.problem.startswith(problem)
    assert rec.size_bytes == len(payload)


def test_the_calibration_is_the_equidistant_fisheye() -> None:
    cam = FisheyeCamera(fov_deg=156.0, width_px=160, height_px=120)
    cal = decode_foxglove(camera_calibration(cam, 0))
    f, cx, cy = cal.K[0], cal.K[2], cal.K[5]
    # Kannala–Brandt with k = 0 is r = f θ: the image circle's edge at half the field of view.
    assert f * math.radians(78.0) == pytest.approx(60.0)
    assert (cx, cy) == (80.0, 60.0) and cal.distortion_model == "kannala_brandt"


@pytest.mark.parametrize("heading", [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0.3, -0.4, 0.866)])
def test_a_heading_frame_points_its_z_axis_along_the_heading(heading) -> None:
    x, y, z, w = heading_rotation_xyzw(heading)
    # z axis of the rotation matrix of (w, x, y, z)
    axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    np.testing.assert_allclose(axis, np.asarray(heading) / np.linalg.norm(heading), atol=1e-12)
