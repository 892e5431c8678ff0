"""A stand-in stomach for the planner's tests: a closed J-shaped tube with six landmark labels.

Not the phantom (:mod:`sim.anatomy` generates that): a small, quick surface with the same kind
of data (a closed mesh, one landmark label per face, a signed distance) so that the planner's
algorithm is tested on a geometry whose size and landmarks are known. The tube follows a
J-shaped centreline in the world's horizontal plane (x left, y superior, as the phantom lies),
its radius varying along it; the surface is the zero set of the distance to the centreline
minus the radius, meshed by marching cubes (watertight by construction). It fits inside the
tank of ``assets/params.toml`` around ``centre_m``.
"""

from __future__ import annotations

import numpy as np
import trimesh
from skimage.measure import marching_cubes

#: Centreline knots (local, m) and the tube's radius there [m]: fundus → body → angulus →
#: antrum → pylorus.
KNOTS_M = np.array(
    [
        [0.025, 0.042, 0.000],
        [0.025, 0.000, 0.000],
        [0.008, -0.034, 0.000],
        [-0.032, -0.040, 0.000],
        [-0.060, -0.026, 0.000],
        [-0.074, -0.020, 0.000],
    ]
)
#: Landmark names in label order (the phantom's order, :mod:`sim.anatomy`).
LANDMARK_NAMES = ("cardia", "fundus", "body", "angulus", "antrum", "pylorus")
RADII_M = np.array([0.036, 0.034, 0.031, 0.025, 0.012, 0.010])
#: Where the oesophagus would enter (local, m): the cardia is the wall within
#: :data:`CARDIA_RADIUS_M` of it.
CARDIA_M = np.array([-0.006, 0.024, 0.012])
CARDIA_RADIUS_M = 0.020


def _implicit_and_arc(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min over the centreline's segments of |x − c(t)| − r(t) (negative inside), c and r
    linear along each segment, t the projection of x; and the normalized arc length there."""
    seg = np.diff(KNOTS_M, axis=0)
    length = np.linalg.norm(seg, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(length)]) / length.sum()
    best = np.full(len(points), np.inf)
    s_best = np.zeros(len(points))
    for k in range(len(seg)):
        t = np.clip((points - KNOTS_M[k]) @ seg[k] / (length[k] ** 2), 0.0, 1.0)
        c = KNOTS_M[k] + t[:, None] * seg[k]
        d = np.linalg.norm(points - c, axis=1) - (RADII_M[k] + t * (RADII_M[k + 1] - RADII_M[k]))
        better = d < best
        best[better] = d[better]
        s_best[better] = (s0[k] + t * (s0[k + 1] - s0[k]))[better]
    return best, s_best


def standin_distance_m(points_m: np.ndarray) -> np.ndarray:
    """The stand-in's signed distance [m] at (n, 3) local points (negative inside): the
    tube's implicit function, within a fraction of a millimetre of the true distance near the
    wall (the radius changes slowly along the centreline)."""
    return _implicit_and_arc(np.asarray(points_m, dtype=float).reshape(-1, 3))[0]


def standin_stomach(
    centre_m: np.ndarray, spacing_m: float = 0.003
) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The stand-in's mesh (world frame, outward normals) and its per-face landmark labels
    (indices into :data:`LANDMARK_NAMES`)."""
    lo = KNOTS_M.min(axis=0) - RADII_M.max() - 2 * spacing_m
    hi = KNOTS_M.max(axis=0) + RADII_M.max() + 2 * spacing_m
    axes = [np.arange(lo[k], hi[k] + spacing_m, spacing_m) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    values, _ = _implicit_and_arc(grid.reshape(-1, 3))
    verts, faces, _, _ = marching_cubes(
        values.reshape(grid.shape[:3]), 0.0, spacing=(spacing_m,) * 3, allow_degenerate=False
    )
    mesh = trimesh.Trimesh(verts + lo, faces, process=True)
    trimesh.repair.fix_normals(mesh)
    labels = _labels(np.asarray(mesh.triangles_center))
    mesh.apply_translation(np.asarray(centre_m, dtype=float))
    return mesh, labels


def _labels(centroids: np.ndarray) -> np.ndarray:
    """Landmark of each face from its nearest centreline point (and the cardia's disc)."""
    _, s = _implicit_and_arc(centroids)
    names = LANDMARK_NAMES
    out = np.where(
        s < 0.22,
        names.index("fundus"),
        np.where(
            s < 0.45,
            names.index("body"),
            np.where(
                s < 0.58,
                names.index("angulus"),
                np.where(s < 0.82, names.index("antrum"), names.index("pylorus")),
            ),
        ),
    )
    near_cardia = np.linalg.norm(centroids - CARDIA_M, axis=1) < CARDIA_RADIUS_M
    out[near_cardia] = names.index("cardia")
    return out.astype(np.int32)
