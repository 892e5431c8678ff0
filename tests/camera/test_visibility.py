"""Seen faces against a brute-force visibility check, and occlusion by a fold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.camera import CameraPose, MucosaScene, ViewingLimits, visible_faces
from sim.errors import OutOfRangeError
from sim.frames import capsule_frame
from tests.camera.standins import box_with_fold, flat_wall


def _segment_blocked(origin: np.ndarray, target: np.ndarray, tris: np.ndarray) -> bool:
    """Whether the open segment origin→target crosses any triangle (Möller–Trumbore, float64)."""
    d = target - origin
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tris[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < 1.0 - 1e-7)
    return bool(hit.any())


def brute_force_visible(mesh, pose: CameraPose, limits: ViewingLimits) -> set[int]:
    """Every face tested one by one: angles by arccos, occlusion against every other face."""
    seen = set()
    tris = mesh.triangles
    for f, (c, n) in enumerate(zip(mesh.triangles_center, mesh.face_normals, strict=True)):
        v = c - pose.origin_m
        dist = np.linalg.norm(v)
        if dist > limits.working_distance_m:
            continue
        off_axis = math.degrees(math.acos(np.clip(v @ pose.axis / dist, -1, 1)))
        incidence = math.degrees(math.acos(np.clip(abs(v @ n) / dist, 0, 1)))
        if off_axis > limits.fov_deg / 2 or incidence > limits.max_incidence_deg:
            continue
        others = np.delete(tris, f, axis=0)
        if not _segment_blocked(pose.origin_m, c, others):
            seen.add(f)
    return seen


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_visible_faces_equal_the_brute_force_check(seed):
    mesh, _, _ = box_with_fold()
    scene = MucosaScene(mesh)
    rng = np.random.default_rng(seed)
    origin = rng.uniform([-0.08, -0.04, -0.04], [0.02, 0.04, 0.04])
    heading = rng.normal(size=3)
    pose = CameraPose(origin, capsule_frame(heading / np.linalg.norm(heading)))
    limits = ViewingLimits(working_distance_m=0.07)
    got = set(visible_faces(scene, pose, limits).tolist())
    expected = brute_force_visible(mesh, pose, limits)
    assert len(expected) > 20  # a view that sees something
    assert got == expected


def test_a_fold_hides_what_lies_behind_it():
    mesh, labels, n_box = box_with_fold()
    scene = MucosaScene(mesh)
    # camera on the x axis looking at +x: the fold (x = 38..42 mm) stands between it and the
    # box's +x end wall (x = 100 mm)
    pose = CameraPose(np.array([0.0, 0.0, 0.0]), capsule_frame(np.array([1.0, 0.0, 0.0])))
    limits = ViewingLimits(working_distance_m=0.2)
    seen = visible_faces(scene, pose, limits)
    centres = mesh.triangles_center
    end_wall = np.flatnonzero((np.arange(len(labels)) < n_box) & (centres[:, 0] > 0.099))
    # the fold's shadow on the end wall: |y|, |z| < 20 mm · 100 / 42 (minus a margin)
    shadow = end_wall[np.abs(centres[end_wall, 1:]).max(axis=1) < 0.040]
    lit = end_wall[np.abs(centres[end_wall, 1:]).max(axis=1) > 0.052]
    assert len(shadow) > 10 and len(lit) > 10
    assert not np.isin(shadow, seen).any()
    assert np.isin(lit, seen).all()
    assert np.isin(np.flatnonzero(labels == 2), seen).any()  # the fold's front is seen
    # without the fold the shadowed faces are seen
    box_only = MucosaScene(mesh.submesh([np.arange(n_box)], append=True))
    assert np.isin(shadow, visible_faces(box_only, pose, limits)).all()


def test_working_distance_and_incidence_limits():
    wall = flat_wall(0.03, 0.3, cells=150)
    scene = MucosaScene(wall)
    pose = CameraPose(np.zeros(3), np.eye(3))
    seen = visible_faces(scene, pose, ViewingLimits(working_distance_m=0.05))
    c = wall.triangles_center[seen]
    dist = np.linalg.norm(c, axis=1)
    assert dist.max() <= 0.05 and dist.max() > 0.049
    # 75° incidence on a wall 30 mm away is 112 mm off-centre: the 50 mm limit binds first
    wide = visible_faces(scene, pose, ViewingLimits(working_distance_m=1.0))
    cos_inc = 0.03 / np.linalg.norm(wall.triangles_center[wide], axis=1)
    assert np.degrees(np.arccos(cos_inc)).max() <= 75.0
    assert np.degrees(np.arccos(cos_inc)).max() > 74.0
    with pytest.raises(OutOfRangeError):
        ViewingLimits(max_incidence_deg=95.0)
