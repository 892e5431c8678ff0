"""The rendered image of known geometry: hit pattern, depth, LED falloff, texture motion."""

from __future__ import annotations

import math

import numpy as np

from sim.camera import CameraPose, CapsuleCameraRenderer, FisheyeCamera, MucosaScene
from sim.frames import capsule_frame
from tests.camera.standins import box_with_fold, flat_wall

CAM = FisheyeCamera(width_px=160, height_px=160)


def _pose(origin=(0.0, 0.0, 0.0)) -> CameraPose:
    return CameraPose(np.array(origin, dtype=float), np.eye(3))  # looking along world +z


def _pixel_theta() -> np.ndarray:
    """θ [rad] of every pixel from its position alone (the equidistant mapping), nan outside."""
    v, u = np.mgrid[0:160, 0:160]
    r = np.hypot(u + 0.5 - 80.0, v + 0.5 - 80.0) / 80.0
    return np.where(r <= 1.0, r * math.radians(78.0), np.nan)


def test_flat_wall_depth_and_hit_pattern():
    d = 0.03
    renderer = CapsuleCameraRenderer(MucosaScene(flat_wall(d, 6.0 * d)), CAM)
    frame = renderer.render(_pose())
    theta = _pixel_theta()
    inside = np.isfinite(theta)
    # every pixel of the image circle hits the wall (tan 78° · d < 6 d), none outside it
    assert (frame.face[inside] >= 0).all() and (frame.face[~inside] == -1).all()
    assert np.isinf(frame.depth_m[~inside]).all()
    np.testing.assert_allclose(frame.depth_m[inside], d / np.cos(theta[inside]), rtol=1e-5)
    # outside the circle the image is black
    assert frame.image[~inside].max() == 0


def test_a_small_wall_is_seen_as_its_projected_square():
    d = 0.03
    renderer = CapsuleCameraRenderer(MucosaScene(flat_wall(d, d)), CAM)  # the square |x|,|y| ≤ d
    frame = renderer.render(_pose())
    theta = _pixel_theta()
    v, u = np.mgrid[0:160, 0:160]
    phi = np.arctan2(v + 0.5 - 80.0, u + 0.5 - 80.0)
    with np.errstate(invalid="ignore"):
        reach = np.tan(theta) * np.maximum(np.abs(np.cos(phi)), np.abs(np.sin(phi)))  # in d
    assert (frame.face[reach < 0.97] >= 0).all()
    assert (frame.face[(reach > 1.03) | ~np.isfinite(theta)] == -1).all()
    assert (reach < 0.97).sum() > 3000 and (reach > 1.03).sum() > 3000


def test_leds_fall_off_with_distance_and_incidence():
    near = CapsuleCameraRenderer(MucosaScene(flat_wall(0.02, 0.2)), CAM).render(_pose())
    far = CapsuleCameraRenderer(MucosaScene(flat_wall(0.06, 0.6)), CAM).render(_pose())
    centre = np.s_[70:90, 70:90]
    assert near.image[centre].mean() > 1.5 * far.image[centre].mean()
    theta = _pixel_theta()
    rim = (theta > math.radians(70)) & (theta < math.radians(77))
    assert near.image[rim].mean() < 0.5 * near.image[centre].mean()


def test_texture_is_visible_and_moves_with_the_camera():
    renderer = CapsuleCameraRenderer(MucosaScene(flat_wall(0.025, 0.3)), CAM)
    a = renderer.render(_pose()).image.astype(float)
    b = renderer.render(_pose((0.003, 0.0, 0.0))).image.astype(float)
    centre = np.s_[60:100, 60:100]
    assert a[centre].std() > 5.0  # not a flat colour
    assert np.abs(a[centre] - b[centre]).mean() > 3.0  # 3 mm sideways changes the view
    # the mucosa is reddish
    mean = a[centre].reshape(-1, 3).mean(axis=0)
    assert mean[0] > mean[1] and mean[0] > mean[2]


def test_compiled_shading_matches_the_numpy_reference():
    mesh, _, _ = box_with_fold()
    renderer = CapsuleCameraRenderer(MucosaScene(mesh), CAM)
    pose = CameraPose(np.array([0.0, 0.01, -0.005]), capsule_frame(np.array([1.0, 0.3, 0.2])))
    fast, ref = renderer.render(pose), renderer.render_reference(pose)
    np.testing.assert_array_equal(fast.face, ref.face)
    np.testing.assert_allclose(fast.depth_m, ref.depth_m, rtol=1e-12)
    diff = np.abs(fast.image.astype(int) - ref.image.astype(int))
    assert diff.max() <= 1 and (diff > 0).mean() < 0.01  # rounding only
    assert ref.image.mean() > 10.0
