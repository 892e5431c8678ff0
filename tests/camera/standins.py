"""Stand-in geometry for the camera tests: a flat wall, and a closed box with a fold inside."""

from __future__ import annotations

import numpy as np
import trimesh


def flat_wall(distance_m: float, half_size_m: float, cells: int = 120) -> trimesh.Trimesh:
    """A square wall in the plane z = ``distance_m``, centred on the z axis, normal −z."""
    s = np.linspace(-half_size_m, half_size_m, cells + 1)
    x, y = np.meshgrid(s, s)
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, distance_m)])
    i = np.arange(cells)
    a = (i[:, None] * (cells + 1) + i[None, :]).ravel()
    b, c, d = a + 1, a + cells + 1, a + cells + 2
    faces = np.vstack([np.column_stack([a, c, b]), np.column_stack([b, c, d])])
    return trimesh.Trimesh(vertices, faces, process=False)


def box_with_fold(edge_m: float = 0.008) -> tuple[trimesh.Trimesh, np.ndarray, int]:
    """A closed box (200 × 120 × 120 mm, centred at the origin) and, inside it, a fold: a thin
    plate 40 × 40 × 4 mm at x = +40 mm. Returns the mesh, per-face labels (0 = the box's −x half,
    1 = its +x half, 2 = the fold) and the number of the box's faces (they come first)."""
    box = trimesh.creation.box(extents=(0.2, 0.12, 0.12)).subdivide_to_size(edge_m)
    fold = trimesh.creation.box(extents=(0.004, 0.04, 0.04))
    fold.apply_translation([0.04, 0.0, 0.0])
    fold = fold.subdivide_to_size(edge_m / 2)
    mesh = trimesh.util.concatenate([box, fold])
    labels = np.where(box.triangles_center[:, 0] < 0.0, 0, 1)
    labels = np.concatenate([labels, np.full(len(fold.faces), 2)])
    return mesh, labels, len(box.faces)
