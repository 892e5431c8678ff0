"""The fisheye's rays and projection, and the lens pose from the capsule pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.camera import FisheyeCamera, camera_pose, rotation_from_wxyz
from sim.errors import InvalidInputError, OutOfRangeError
from sim.frames import quaternion_from_matrix, rotation_from_vector


def test_rays_follow_the_equidistant_projection():
    cam = FisheyeCamera(fov_deg=156.0, width_px=160, height_px=160)
    d = cam.ray_directions
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    v, u = np.divmod(cam.pixel_index, cam.width_px)
    r_px = np.hypot(u + 0.5 - 80.0, v + 0.5 - 80.0)
    theta = np.arccos(np.clip(d[:, 2], -1, 1))
    np.testing.assert_allclose(theta, r_px / 80.0 * math.radians(78.0), atol=1e-9)
    # the rim of the circle is at 78 deg; the circle holds ~ pi/4 of the square's pixels
    assert math.degrees(theta.max()) == pytest.approx(78.0, abs=0.8)
    assert len(d) / 160**2 == pytest.approx(math.pi / 4, rel=0.02)
    # image u grows with camera x, v with camera y (OpenCV convention)
    right = d[(v == 80) & (u > 120)]
    down = d[(u == 80) & (v > 120)]
    assert (right[:, 0] > 0.5).all() and (np.abs(right[:, 1]) < 0.02).all()
    assert (down[:, 1] > 0.5).all() and (np.abs(down[:, 0]) < 0.02).all()


def test_project_inverts_the_rays():
    cam = FisheyeCamera(width_px=64, height_px=48)
    uv, inside = cam.project(3.0 * cam.ray_directions)
    v, u = np.divmod(cam.pixel_index, cam.width_px)
    np.testing.assert_allclose(uv, np.column_stack([u + 0.5, v + 0.5]), atol=1e-9)
    assert inside.all()
    _, behind = cam.project(np.array([[0.0, 0.3, -1.0], [1.0, 0.0, 0.1]]))
    assert not behind.any()  # 163 deg and 84 deg from the axis: outside 78 deg


def test_lens_pose_follows_heading_and_roll():
    rot = rotation_from_vector(np.array([0.3, -0.5, 0.2]))
    q = quaternion_from_matrix(rot)
    pose = camera_pose(np.array([0.1, 0.2, 0.3]), q, 0.012)
    np.testing.assert_allclose(pose.rotation, rot, atol=1e-12)
    np.testing.assert_allclose(pose.origin_m, [0.1, 0.2, 0.3] + 0.012 * rot[:, 2], atol=1e-12)
    # a roll about the heading keeps the axis and the lens, and turns the image axes
    rolled = rot @ rotation_from_vector(np.array([0.0, 0.0, math.pi / 2]))
    pose2 = camera_pose(np.array([0.1, 0.2, 0.3]), quaternion_from_matrix(rolled), 0.012)
    np.testing.assert_allclose(pose2.axis, pose.axis, atol=1e-12)
    np.testing.assert_allclose(pose2.rotation[:, 0], pose.rotation[:, 1], atol=1e-12)


def test_bad_inputs_are_refused():
    with pytest.raises(OutOfRangeError):
        FisheyeCamera(fov_deg=0.0)
    with pytest.raises(OutOfRangeError):
        FisheyeCamera(width_px=4)
    with pytest.raises(InvalidInputError):
        rotation_from_wxyz(np.zeros(4))
    with pytest.raises(InvalidInputError):
        camera_pose(np.zeros(3), np.array([1.0, 0.0, float("nan"), 0.0]), 0.01)
    with pytest.raises(OutOfRangeError):
        camera_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), -0.01)
