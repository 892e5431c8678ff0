"""The camera's scenes: the shipped stomach with its landmark labels, and the tank."""

from __future__ import annotations

import numpy as np

from sim.anatomy import LANDMARKS, default_stomach
from sim.camera import Coverage, camera_pose, visible_faces
from sim.camera.scenes import camera_scene
from sim.frames import quaternion_z_to
from sim.params import load_params


def test_stomach_scene_carries_the_phantom_and_its_landmarks():
    stomach = default_stomach()
    scene = camera_scene("stomach", load_params())
    assert scene.landmarks == tuple(str(lm) for lm in LANDMARKS)
    assert scene.landmarks == ("cardia", "fundus", "body", "angulus", "antrum", "pylorus")
    np.testing.assert_array_equal(scene.face_landmarks, stomach.face_landmarks)
    np.testing.assert_allclose(scene.face_centroids_m, stomach.trimesh().triangles_center)
    # from the home point, looking down, sideways and up, the body's mucosa is seen and the
    # fundus (the dome above the cardia) is not
    cov = Coverage(scene)
    for d in ([0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 0, 1]):
        pose = camera_pose(stomach.home_m, quaternion_z_to(np.array(d, dtype=float)), 0.012)
        cov.add(visible_faces(scene, pose))
    fractions = cov.landmarks()
    assert set(fractions) == set(scene.landmarks)
    assert fractions["body"] > 0.1 and fractions["fundus"] < 0.05
    assert 0.0 < cov.total < 0.6


def test_tank_scene_is_the_closed_box():
    params = load_params()
    scene = camera_scene("tank", params)
    assert scene.mesh.is_watertight and scene.landmarks == ()
    np.testing.assert_allclose(scene.mesh.bounds[0], params.scene.tank_min_m, atol=1e-12)
    np.testing.assert_allclose(scene.mesh.bounds[1], params.scene.tank_max_m, atol=1e-12)
