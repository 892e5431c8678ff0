"""The mucosa as a ray-casting scene: a triangle mesh in Embree (via embreex, trimesh's backend).

:class:`MucosaScene` holds the mesh the camera sees (the stomach wall, or a test geometry), its
per-face data (centroids, normals, areas, landmark labels) and an Embree scene for first-hit
queries. It calls embreex's scene directly (``trimesh.ray.has_embree`` is what trimesh reports
for the same package): one call returns the first hit's face, distance and barycentric
coordinates, which trimesh's wrapper would split into several. Embree works in float32, so the
scene is built relative to the mesh's own centre (world coordinates of ≈ 0.5 m would leave
≈ 0.03 µm of float32 resolution anyway; local ones keep it finer). Hits agree with trimesh's
pure-numpy ray test (``tests/camera/test_scene.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from sim.errors import InvalidInputError, MagcapError, ShapeError

NO_LANDMARK = -1
"""Label of a face that belongs to no landmark."""


class RayBackendUnavailableError(MagcapError, RuntimeError):
    """Embree (the ``embreex`` package) is not installed: the camera cannot cast rays."""


def _embree():
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError as exc:  # pragma: no cover - embreex is a dependency
        raise RayBackendUnavailableError(
            "embreex is not installed (pip install embreex): the camera needs Embree"
        ) from exc
    return rtcore_scene, TriangleMesh


@dataclass(frozen=True)
class Hits:
    """First hits of a batch of rays.

    Attributes:
        face: (n,) index of the face hit, -1 for a miss.
        distance_m: (n,) distance along the (unit) ray [m], inf for a miss.
        barycentric: (n, 2) Embree's (u, v): the hit is (1−u−v)·v0 + u·v1 + v·v2.
    """

    face: np.ndarray
    distance_m: np.ndarray
    barycentric: np.ndarray


class MucosaScene:
    """A mesh ready for first-hit ray queries, with its faces' landmark labels.

    Args:
        mesh: The surface (any orientation of its normals; the camera uses |cos|).
        face_landmarks: (n_faces,) int, index into ``landmarks`` or :data:`NO_LANDMARK`;
            None = no landmarks.
        landmarks: The landmark names, in label order.

    Raises:
        InvalidInputError / ShapeError: an empty mesh, or labels that do not fit it.
    """

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        face_landmarks: np.ndarray | None = None,
        landmarks: Sequence[str] = (),
    ) -> None:
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InvalidInputError("mesh", mesh, "a trimesh.Trimesh with faces")
        self.mesh = mesh
        self.landmarks = tuple(str(name) for name in landmarks)
        n = len(mesh.faces)
        if face_landmarks is None:
            labels = np.full(n, NO_LANDMARK, dtype=np.int32)
        else:
            labels = np.asarray(face_landmarks)
            if labels.shape != (n,) or not np.issubdtype(labels.dtype, np.integer):
                raise ShapeError("face_landmarks", face_landmarks, f"({n},) integer labels")
            if labels.size and (labels.min() < NO_LANDMARK or labels.max() >= len(self.landmarks)):
                raise InvalidInputError(
                    "face_landmarks", face_landmarks, f"labels in [-1, {len(self.landmarks)})"
                )
            labels = labels.astype(np.int32)
        self.face_landmarks = labels
        self.face_centroids_m = np.asarray(mesh.triangles_center, dtype=float)
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)
        self.face_areas_m2 = np.asarray(mesh.area_faces, dtype=float)
        self.vertex_normals = np.asarray(mesh.vertex_normals, dtype=float)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self._corner_normals = self.vertex_normals[self.faces]
        self._offset = np.asarray(mesh.bounds.mean(axis=0), dtype=float)
        rtcore_scene, triangle_mesh = _embree()
        self._scene = rtcore_scene.EmbreeScene()
        triangle_mesh(
            scene=self._scene,
            vertices=(np.asarray(mesh.vertices) - self._offset).astype(np.float32),
            indices=self.faces.astype(np.int32),
        )

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def cast(self, origin_m: np.ndarray, directions: np.ndarray) -> Hits:
        """First hits of rays from ``origin_m`` [m] (one point, or (n, 3): one per ray) along
        unit ``directions`` (n, 3)."""
        d = np.ascontiguousarray(directions, dtype=np.float32)
        o = np.empty_like(d)
        o[:] = (np.asarray(origin_m, dtype=float) - self._offset).astype(np.float32)
        out = self._scene.run(o, d, output=1)
        face = np.asarray(out["primID"], dtype=np.int64)
        hit = face >= 0
        dist = np.where(hit, np.asarray(out["tfar"], dtype=float), np.inf)
        bary = np.column_stack([out["u"], out["v"]]).astype(float)
        return Hits(np.where(hit, face, -1), dist, bary)

    def smooth_normals(self, hits: Hits, index: np.ndarray) -> np.ndarray:
        """Interpolated vertex normals (unit) at the hits ``index`` (which must be hits)."""
        face = hits.face[index]
        corners = self._corner_normals[face]  # (n, 3 corners, 3)
        uv = hits.barycentric[index]
        w = np.column_stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]])
        n = np.einsum("ij,ijk->ik", w, corners)
        norm = np.sqrt(np.einsum("ij,ij->i", n, n))
        bad = norm < 1e-9
        if bad.any():
            n[bad], norm[bad] = self.face_normals[face[bad]], 1.0
        return n / norm[:, None]
