"""A coarser copy of a phantom, for drawing it (the console's 3D view renders it in software).

Manifold's simplification (which keeps the surface closed) brings the mesh under a face count;
each coarse face takes the landmark of the fine face nearest its centroid.
"""

from __future__ import annotations

import dataclasses

import manifold3d
import numpy as np
from scipy.spatial import cKDTree

from sim.anatomy.mesh import StomachMesh


def coarse_copy(mesh: StomachMesh, max_faces: int, tolerance_m: float = 2e-4) -> StomachMesh:
    """``mesh`` with at most ``max_faces`` faces (the tolerance grows ×1.5 until it fits)."""
    solid = manifold3d.Manifold(
        manifold3d.Mesh(mesh.vertices_m.astype(np.float32), mesh.faces.astype(np.uint32))
    )
    out = solid.simplify(tolerance_m)
    while out.num_tri() > max_faces:
        tolerance_m *= 1.5
        out = solid.simplify(tolerance_m)
    result = out.to_mesh()
    vertices = np.asarray(result.vert_properties[:, :3], dtype=float)
    faces = np.asarray(result.tri_verts, dtype=np.int64)
    fine = cKDTree(mesh.vertices_m[mesh.faces].mean(axis=1))
    _, nearest = fine.query(vertices[faces].mean(axis=1))
    labels = mesh.face_landmarks[nearest]
    return dataclasses.replace(mesh, vertices_m=vertices, faces=faces, face_landmarks=labels)
