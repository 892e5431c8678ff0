"""Beacons in the camera image: the analytic ray–sphere distance against Embree on a fine
icosphere (seeded random rays), a beacon in view drawn green at the image's centre at its
angular size, one behind a fold hidden by it, and the frame's depth and faces left the wall's."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from sim.camera import CapsuleCameraRenderer, MucosaScene, camera_pose
from sim.camera.beacons import Beacon, ray_sphere_distance_m
from sim.frames import quaternion_z_to


def test_the_ray_sphere_distance_is_embrees_on_a_fine_icosphere() -> None:
    rng = np.random.default_rng(0)
    center, radius = np.array([0.01, -0.02, 0.03]), 0.005
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=radius)
    sphere.apply_translation(center)
    scene = MucosaScene(sphere)
    for _ in range(20):
        origin = center + rng.uniform(-0.03, 0.03, 3)
        if np.linalg.norm(origin - center) < 1.5 * radius:
            continue  # inside or grazing: the mesh's facets differ from the sphere there
        dirs = (center + rng.uniform(-1.5 * radius, 1.5 * radius, (200, 3))) - origin
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        ours = ray_sphere_distance_m(origin, dirs, center, radius)
        hits = scene.cast(origin, dirs)
        embree = np.where(hits.face >= 0, hits.distance_m, np.inf)
        # Rays that graze the rim may hit one and miss the other (the facets lie inside the
        # sphere by up to 5 µm); elsewhere the two agree to the facets' depth.
        both = np.isfinite(ours) & np.isfinite(embree)
        assert both.sum() > 50
        np.testing.assert_allclose(ours[both], embree[both], atol=2e-5)
        assert (np.isfinite(ours) != np.isfinite(embree)).mean() < 0.05


def test_a_sphere_behind_the_ray_or_beside_it_is_missed_and_from_inside_the_exit_is_hit() -> None:
    dirs = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    t = ray_sphere_distance_m(np.zeros(3), dirs, np.array([0.05, 0.0, 0.0]), 0.01)
    assert t[0] == pytest.approx(0.04) and math.isinf(t[1]) and math.isinf(t[2])
    inside = ray_sphere_distance_m(np.zeros(3), dirs[:1], np.array([0.002, 0.0, 0.0]), 0.01)
    assert inside[0] == pytest.approx(0.012)


def render(renderer: CapsuleCameraRenderer, lens, beacons):
    renderer.beacons = tuple(beacons)
    pose = camera_pose(np.array(lens), quaternion_z_to(np.array([1.0, 0.0, 0.0])), 0.0)
    try:
        return renderer.render(pose)
    finally:
        renderer.beacons = ()


def test_a_beacon_in_view_is_drawn_green_at_its_size(renderer: CapsuleCameraRenderer) -> None:
    lens = [-0.02, 0.0, 0.0]
    beacon = Beacon(np.array([0.055, 0.0, 0.0]), 0.005)  # 75 mm ahead, the compass's reach
    plain, shown = render(renderer, lens, []), render(renderer, lens, [beacon])
    changed = np.any(shown.image != plain.image, axis=-1)
    v, u = np.nonzero(changed)
    assert abs(u.mean() - 80) < 2 and abs(v.mean() - 80) < 2, "at the image's centre"
    rgb = shown.image[changed].astype(int)
    assert (rgb[:, 1] > rgb[:, 0] + 40).all() and (rgb[:, 1] > rgb[:, 2] + 40).all(), "green"
    # Its area is the sphere's solid angle in the fisheye's pixels: the angular radius is
    # asin(5/75), and an equidistant fisheye maps angle to radius linearly near the axis.
    cam = renderer.camera
    px_per_rad = (cam.width_px / 2) / math.radians(cam.fov_deg / 2)
    expected = math.pi * (math.asin(0.005 / 0.075) * px_per_rad) ** 2
    assert 0.6 * expected < changed.sum() < 1.4 * expected, (changed.sum(), expected)
    # Depth and faces stay the wall's: a beacon is not mucosa.
    np.testing.assert_array_equal(shown.depth_m, plain.depth_m)
    np.testing.assert_array_equal(shown.face, plain.face)


def test_a_beacon_behind_a_fold_is_hidden(renderer: CapsuleCameraRenderer) -> None:
    lens = [0.05, 0.0, 0.0]
    behind = Beacon(np.array([0.095, 0.0, 0.0]), 0.003)  # between the fold and the wall
    assert np.array_equal(render(renderer, lens, [behind]).image, render(renderer, lens, []).image)
    beyond = [0.089, 0.0, 0.0]  # past the fold: in view
    assert not np.array_equal(
        render(renderer, beyond, [behind]).image, render(renderer, beyond, []).image
    )
