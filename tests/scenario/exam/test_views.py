"""Candidate views: the planner's batched visibility is the camera's rule, face for face."""

from __future__ import annotations

import numpy as np

from sim.camera import camera_pose, visible_faces
from sim.scenario.exam.views import (
    ViewComputer,
    free_positions,
    lens_pose,
    sphere_directions,
)


def test_sphere_directions_are_unit_and_spread() -> None:
    d = sphere_directions(32)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    # every direction of the sphere is within 40° of one of them
    probe = np.random.default_rng(0).normal(size=(500, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    assert np.degrees(np.arccos((probe @ d.T).max(axis=1))).max() < 40.0


def test_free_positions_keep_the_margin(lumen) -> None:
    p = free_positions(lumen, 0.012, 0.004)
    assert len(p) > 50
    gap = -lumen.signed_distance_m(p) - lumen.capsule.radius_m
    assert gap.min() >= 0.004


def test_batched_visibility_equals_the_cameras_rule(lumen) -> None:
    views = ViewComputer(lumen)
    rng = np.random.default_rng(3)
    pos = free_positions(lumen, 0.010, 0.004)
    heads = sphere_directions(20)
    seen_any = 0
    for _ in range(40):
        p, h = pos[rng.integers(len(pos))], heads[rng.integers(len(heads))]
        pose = lens_pose(lumen, p, h)
        mine = views.seen_from(pose, views.near_faces(p))
        assert np.array_equal(mine, np.sort(visible_faces(lumen.scene, pose, views.limits)))
        seen_any += len(mine) > 0
    assert seen_any > 30


def test_capsule_pose_visibility_uses_the_lens_at_the_dome(lumen) -> None:
    views = ViewComputer(lumen)
    centre = free_positions(lumen, 0.010, 0.008)[0]
    q = np.array([1.0, 0.0, 0.0, 0.0])  # body z = world z
    ref = visible_faces(lumen.scene, camera_pose(centre, q, lumen.capsule.lens_offset_m))
    assert np.array_equal(views.seen_by_capsule(centre, q), np.sort(ref))


def test_view_set_rows_match_single_poses_and_round_trip(lumen, tmp_path) -> None:
    views = ViewComputer(lumen)
    pos = free_positions(lumen, 0.02, 0.004)[:6]
    vs = views.view_set(pos, sphere_directions(8), 0.004)
    assert len(vs) > 10
    for i in range(0, len(vs), 7):
        pose = lens_pose(lumen, vs.positions_m[i], vs.headings[i])
        assert np.array_equal(vs.faces(i), views.seen_from(pose))
        assert lumen.capsule_clearance_m(vs.positions_m[i], vs.headings[i])[0] >= 0.004
    views.save(vs, tmp_path / "v.npz")
    back = ViewComputer.load(tmp_path / "v.npz")
    assert (back.seen != vs.seen).nnz == 0 and np.array_equal(back.headings, vs.headings)
