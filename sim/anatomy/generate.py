"""Build the phantom: implicit field → marching cubes → decimation → landmark labels → placement.

The field (:mod:`sim.anatomy.field_kernel`) is sampled on a grid of :data:`GRID_SPACING_M` with a
margin of empty space around it, so that its zero level set is a closed surface; scikit-image's
marching cubes (Lewiner) extracts it, Manifold's simplification brings it
under :data:`MAX_FACES` faces, and the result is checked to be a closed, consistently wound
2-manifold (``trimesh``'s ``is_volume``). Labels come from each face centroid's coordinates on the
centreline (:func:`label_faces`). The same inputs give the same mesh, bit for bit.
"""

from __future__ import annotations

import math

import manifold3d
import numpy as np
import trimesh
from skimage.measure import marching_cubes

from sim.anatomy import field_kernel as fk
from sim.anatomy.landmarks import Landmark, landmark_index
from sim.anatomy.mesh import StomachMesh
from sim.anatomy.shape import Centreline, StomachShape, centreline
from sim.anatomy.stats import greater_curvature_points, measure
from sim.errors import InvalidInputError

#: The construction's version: bumped when a change of this module or of :mod:`sim.anatomy.shape`
#: changes the mesh that a shape gives (caches of generated variants are keyed by it).
GENERATOR_VERSION = 2
#: Marching-cubes grid spacing [m]: resolves the folds (a few mm wide) and the 9 mm stubs.
GRID_SPACING_M = 1.25e-3
#: Largest geometric deviation [m] the decimation may introduce (grown if too many faces remain).
DECIMATION_TOLERANCE_M = 1.0e-4
#: At most this many faces after decimation.
MAX_FACES = 36_000
#: Where the capsule hovers at home, as the centreline's normalized arc length (mid-body).
U_HOME = 0.40
#: Radius of the cardia's ring of mucosa around the gastro-oesophageal junction [m] (× scale).
CARDIA_RADIUS_M = 0.024
#: Half-width of the angulus' window along the centreline (normalized arc length).
ANGULUS_HALF_WIDTH_U = 0.055
#: The pyloric canal's label begins this far (in u) before the canal's narrowest part.
PYLORUS_U = 0.035
#: The angulus is the lesser-curvature side: |θ| beyond this [rad] (θ = 0 greater curvature).
ANGULUS_MIN_THETA_RAD = math.radians(105.0)


def generate_stomach(shape: StomachShape, anchor_m: np.ndarray | None = None) -> StomachMesh:
    """The phantom of ``shape``, translated so that its home point lies at ``anchor_m`` (world).

    ``anchor_m`` defaults to the origin. The stomach's local axes (patient left, superior,
    anterior) are the world's x, y, z: a patient lying supine, head towards +y, under the arm.
    """
    shape = shape.checked()
    anchor = np.zeros(3) if anchor_m is None else np.asarray(anchor_m, dtype=float)
    if anchor.shape != (3,) or not np.isfinite(anchor).all():
        raise InvalidInputError("anchor_m", anchor_m, "a finite 3-vector [m]")
    line = centreline(shape)
    spheres, stubs = fk.sphere_table(line), fk.stub_table(line)
    folds = fk.fold_vector(shape, line, np.random.default_rng(shape.seed))
    vertices, faces = _extract(spheres, stubs, folds)
    labels = label_faces(line, vertices[faces].mean(axis=1), spheres, stubs, folds)
    i_home = int(np.argmin(np.abs(line.u - U_HOME)))
    i_pyl = int(np.argmin(np.abs(line.u - line.u_pylorus)))
    home = line.points_m[i_home]
    # Anteroposterior stretch (local z) about the home point (depth_ratio), then place.
    stretch = np.diag([1.0, 1.0, shape.depth_ratio])

    def place(x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - home) @ stretch.T + anchor

    mesh = StomachMesh(
        vertices_m=place(vertices),
        faces=faces,
        face_landmarks=labels,
        shape=shape,
        home_m=place(home),
        cardia_m=place(line.cardia_m),
        pylorus_m=place(line.points_m[i_pyl]),
        plane_normal=_plane_normal(place(line.points_m)),
    )
    local = trimesh.Trimesh(vertices, faces, process=False)
    curvature = place(greater_curvature_points(local, line))
    return StomachMesh(**{**mesh.__dict__, "stats": measure(mesh, curvature)})


def _extract(spheres, stubs, folds) -> tuple[np.ndarray, np.ndarray]:
    """Closed, decimated surface of the field's zero level set (vertices [m], faces)."""
    h = GRID_SPACING_M
    ends = stubs[:, :6].reshape(-1, 3)
    margin = 4 * h + float(folds[0])
    lo = np.minimum((spheres[:, :3] - spheres[:, 3:4]).min(0), ends.min(0) - stubs[0, 6]) - margin
    hi = np.maximum((spheres[:, :3] + spheres[:, 3:4]).max(0), ends.max(0) + stubs[0, 6]) + margin
    lo = np.floor(lo / h) * h  # grid nodes on multiples of h: shifts do not move the nodes
    n = np.ceil((hi - lo) / h).astype(np.int64) + 1
    grid = fk.field_on_grid(lo, h, n, spheres, stubs, folds)
    verts, faces, _, _ = marching_cubes(grid, 0.0, spacing=(h, h, h))
    # marching_cubes winds faces with normals towards increasing values (outwards here).
    mesh = trimesh.Trimesh(verts + lo, faces)
    parts = mesh.split(only_watertight=False)
    mesh = max(parts, key=lambda m: len(m.faces)) if len(parts) > 1 else mesh
    # Decimation by Manifold's simplification, which keeps a closed 2-manifold by construction:
    # the tolerance (the largest geometric deviation allowed) grows until few enough faces remain.
    solid = manifold3d.Manifold(
        manifold3d.Mesh(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32))
    )
    tolerance = DECIMATION_TOLERANCE_M
    out = solid.simplify(tolerance)
    while out.num_tri() > MAX_FACES:
        tolerance *= 1.5
        out = solid.simplify(tolerance)
    result = out.to_mesh()
    closed = trimesh.Trimesh(
        result.vert_properties[:, :3].astype(float), result.tri_verts, process=False
    )
    if not closed.is_volume:
        raise InvalidInputError("shape", folds, "a shape whose surface is a closed manifold")
    if closed.volume < 0.0:
        closed.invert()
    return np.asarray(closed.vertices, dtype=float), np.asarray(closed.faces, dtype=np.int64)


def label_faces(line: Centreline, centroids_m: np.ndarray, spheres, stubs, folds) -> np.ndarray:
    """The landmark of each face, from its centroid (stomach-local frame [m]).

    Cardia: within :data:`CARDIA_RADIUS_M` of the junction, or on the oesophageal stub.
    Pylorus: the canal (u ≥ u_pylorus − :data:`PYLORUS_U`) and the duodenal stub. Fundus: above
    the horizontal through the cardia (superior, y) on the upper part. Angulus: the
    lesser-curvature side within :data:`ANGULUS_HALF_WIDTH_U` of the incisura. Body above the
    angulus' level, antrum below.
    """
    pts = np.ascontiguousarray(centroids_m, dtype=float)
    u, theta, part = fk.coordinates(pts, spheres, stubs, folds)
    scale = line.length_m / 0.24
    labels = np.full(len(pts), landmark_index(Landmark.BODY), dtype=np.int8)
    antrum = u > line.u_angulus
    labels[antrum] = landmark_index(Landmark.ANTRUM)
    fundus = (u < 0.35) & (pts[:, 1] > line.cardia_m[1])
    labels[fundus] = landmark_index(Landmark.FUNDUS)
    angulus = (np.abs(u - line.u_angulus) < ANGULUS_HALF_WIDTH_U) & (
        np.abs(theta) > ANGULUS_MIN_THETA_RAD
    )
    labels[angulus] = landmark_index(Landmark.ANGULUS)
    pylorus = (u >= line.u_pylorus - PYLORUS_U) | (part == fk.PART_DUODENUM)
    labels[pylorus] = landmark_index(Landmark.PYLORUS)
    near_cardia = np.linalg.norm(pts - line.cardia_m, axis=1) < CARDIA_RADIUS_M * scale
    cardia = near_cardia | (part == fk.PART_OESOPHAGUS)
    labels[cardia] = landmark_index(Landmark.CARDIA)
    return labels


def _plane_normal(points_m: np.ndarray) -> np.ndarray:
    """Unit normal (anterior side) of the best-fit plane through the centreline's samples."""
    normal = np.linalg.svd(points_m - points_m.mean(axis=0), full_matrices=False)[2][2]
    return normal if normal[2] >= 0.0 else -normal
