"""The visualization experiment's parts: the commanded orientation and the coverage it scores."""

from __future__ import annotations

import math

import numpy as np

from sim.anatomy import default_stomach
from sim.camera import MucosaScene, rotation_from_wxyz
from sim.camera.scenes import stomach_mesh
from sim.experiments.visualization import PoseLog, commanded_orientation, evaluate
from sim.frames import quaternion_from_matrix, rotation_from_vector


def test_commanded_orientation_takes_the_heading_by_the_shortest_turn():
    rot = rotation_from_vector(np.array([0.4, -0.2, 0.9]))
    q = quaternion_from_matrix(rot)
    target = np.array([0.2, 0.9, -0.3]) / np.linalg.norm([0.2, 0.9, -0.3])
    out = rotation_from_wxyz(commanded_orientation(q, target))
    np.testing.assert_allclose(out[:, 2], target, atol=1e-12)
    # shortest turn: the axis h × c is left where it was (no extra roll about the heading)
    axis = np.cross(rot[:, 2], target)
    axis /= np.linalg.norm(axis)
    np.testing.assert_allclose(out @ (rot.T @ axis), axis, atol=1e-12)
    same = rotation_from_wxyz(commanded_orientation(q, rot[:, 2]))
    np.testing.assert_allclose(same, rot, atol=1e-12)


def _log(position, quaternions, commanded, sacrificed) -> PoseLog:
    log = PoseLog()
    for k, (q, h, s) in enumerate(zip(quaternions, commanded, sacrificed, strict=True)):
        log.t_s.append(0.2 * k)
        log.position_m.append(np.asarray(position, dtype=float))
        log.orientation_wxyz.append(np.asarray(q, dtype=float))
        log.heading_cmd.append(np.asarray(h, dtype=float))
        log.sacrificed.append(s)
    return log


def test_coverage_lost_is_what_the_commanded_views_saw_and_the_actual_ones_did_not():
    stomach = default_stomach()
    g = stomach_mesh(stomach)
    scene = MucosaScene(g.mesh, g.face_landmarks, g.landmarks)
    down = quaternion_from_matrix(rotation_from_vector(np.array([math.pi, 0.0, 0.0])))
    up, side = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    # heading kept: nothing lost, every sacrificed view fully kept
    kept = evaluate(scene, _log(stomach.home_m, [down] * 3, [-up] * 3, [True] * 3), 0.012)
    assert kept["coverage_lost"] == 0.0 and kept["view_kept_p50_sacrificed"] == 1.0
    assert kept["coverage_total_actual"] == kept["coverage_total_commanded"] > 0.0
    assert kept["heading_error_deg_p50"] < 1e-6
    # the camera looks down while up was commanded: what is above is lost
    away = evaluate(scene, _log(stomach.home_m, [down] * 3, [up] * 3, [True] * 3), 0.012)
    assert away["coverage_lost"] > 0.05 and away["view_kept_p50_sacrificed"] < 0.2
    assert abs(away["heading_error_deg_p50"] - 180.0) < 1e-6
    # 90° off: the wide lens still overlaps the commanded view, a 90° lens much less
    tilt = evaluate(scene, _log(stomach.home_m, [down] * 3, [side] * 3, [True] * 3), 0.012)
    assert tilt["view_kept_p50_sacrificed"] > tilt["view_kept_p50_sacrificed_fov90"]
