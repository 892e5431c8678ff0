"""The camera layout's overlay: the lens projection of the crosshair, and the key map."""

from __future__ import annotations

import math

import numpy as np

from app import drive_view, hotkeys
from sim.frames import capsule_frame

FOV = 156.0


def quat_of(heading: np.ndarray) -> tuple[float, float, float, float]:
    """wxyz of the capsule frame of ``heading`` (body z = heading)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(capsule_frame(heading)).as_quat()
    return (w, x, y, z)


def test_the_heading_itself_is_the_image_centre() -> None:
    h = np.array([0.3, -0.2, -0.9]) / np.linalg.norm([0.3, -0.2, -0.9])
    u, v = drive_view.project(h, quat_of(h), FOV)
    assert math.isclose(u, 0.5, abs_tol=1e-9) and math.isclose(v, 0.5, abs_tol=1e-9)


def test_a_target_heading_lands_at_its_angle_along_body_x() -> None:
    """Equidistant lens: 39° off the axis toward body +x is half way to the rim on +u."""
    h = np.array([0.0, 0.0, -1.0])
    frame = capsule_frame(h)
    a = math.radians(39.0)
    d = math.cos(a) * frame[:, 2] + math.sin(a) * frame[:, 0]
    u, v = drive_view.project(d, quat_of(h), FOV)
    assert math.isclose(u, 0.75, abs_tol=1e-9) and math.isclose(v, 0.5, abs_tol=1e-9)
    # Behind the camera: on the rim, not off the image.
    u, v = drive_view.project(-frame[:, 2] + 0.1 * frame[:, 1], quat_of(h), FOV)
    assert math.isclose(math.hypot(u - 0.5, v - 0.5), 0.5, abs_tol=1e-9)


def test_the_key_map_leaves_the_3d_cameras_keys_alone() -> None:
    assert not set(hotkeys.KEY_MAP) & hotkeys.VIEWER_KEYS
    html = hotkeys.script_html()
    assert "onerror=" in html and "KeyI" in html
