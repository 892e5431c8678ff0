"""Embree's first hits against trimesh's pure-numpy ray test."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from sim.camera import MucosaScene
from sim.errors import InvalidInputError, ShapeError


def _bumpy_sphere() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.06)
    rng = np.random.default_rng(3)
    mesh.vertices *= 1.0 + 0.1 * rng.uniform(-1, 1, (len(mesh.vertices), 1))
    mesh.apply_translation([0.4, -0.1, 0.3])  # world coordinates like the stomach's
    return mesh


def test_first_hits_match_the_numpy_reference():
    mesh = _bumpy_sphere()
    scene = MucosaScene(mesh)
    rng = np.random.default_rng(0)
    origin = np.array([0.41, -0.095, 0.305])
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = scene.cast(origin, d)
    ref = RayMeshIntersector(mesh)
    loc, ray, tri = ref.intersects_location(np.tile(origin, (len(d), 1)), d, multiple_hits=False)
    assert len(ray) == len(d) and (hits.face >= 0).all()  # inside a closed surface: all hit
    ref_face = np.full(len(d), -1)
    ref_face[ray] = tri
    ref_dist = np.full(len(d), np.nan)
    ref_dist[ray] = np.linalg.norm(loc - origin, axis=1)
    same = hits.face == ref_face
    assert same.mean() > 0.998  # rays through an edge may pick either neighbour
    np.testing.assert_allclose(hits.distance_m, ref_dist, atol=2e-6)
    # barycentric coordinates rebuild the hit point
    tri_v = mesh.triangles[hits.face]
    u, v = hits.barycentric[:, :1], hits.barycentric[:, 1:]
    rebuilt = (1 - u - v) * tri_v[:, 0] + u * tri_v[:, 1] + v * tri_v[:, 2]
    np.testing.assert_allclose(rebuilt, origin + d * hits.distance_m[:, None], atol=2e-6)


def test_misses_are_marked():
    scene = MucosaScene(_bumpy_sphere())
    hits = scene.cast(np.array([0.0, 0.0, 0.0]), np.array([[-1.0, 0.0, 0.0], [0.8, -0.2, 0.6]]))
    assert hits.face[0] == -1 and np.isinf(hits.distance_m[0])


def test_labels_must_fit_the_mesh():
    mesh = _bumpy_sphere()
    with pytest.raises(ShapeError):
        MucosaScene(mesh, np.zeros(3, dtype=int), ("a",))
    with pytest.raises(InvalidInputError):
        MucosaScene(mesh, np.full(len(mesh.faces), 2), ("a", "b"))
    with pytest.raises(InvalidInputError):
        MucosaScene(trimesh.Trimesh())
