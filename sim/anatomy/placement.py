"""Where the phantom lies in the world, and the body around it.

The patient lies supine on a table under the arm, head towards world +y: the stomach's local
axes (patient left, superior, anterior) are the world's x, y, z. The stomach's home point (a
point of the body's lumen on its centreline, :data:`sim.anatomy.generate.U_HOME`) lies where the
tank's centre is (``[scene] tank_center_m``), so that the arm's hover pose, ≈ 250 mm above it,
serves both scenes.

The body envelope is the abdomen's surface as a superellipsoid around the stomach: the magnet
must never enter it (the gate checks it with :meth:`BodyEnvelope.signed_distance_m`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from skimage.measure import marching_cubes

from sim.params import Params, load_params


def stomach_anchor_m(params: Params | None = None) -> np.ndarray:
    """The world point [m] where the phantom's home point is placed (the tank's centre)."""
    params = params or load_params()
    return np.asarray(params.scene.tank_center_m, dtype=float)


@dataclass(frozen=True)
class BodyEnvelope:
    """The abdomen as the superellipsoid |x/a|^n + |y/b|^m + |z/c|^n ≤ 1 about ``centre_m``.

    The cross-section (x–z, left–right by front–back) has exponent ``n`` (2 = an ellipse, larger
    = a flatter back and flanks); along the body axis (y) the exponent ``m`` makes a long, nearly
    cylindrical trunk.

    Attributes:
        centre_m: Centre [m] (world).
        semi_axes_m: (a, b, c) [m]: half-width (x), half-length (y), half-depth (z).
        exponent_section: n.
        exponent_length: m.
    """

    centre_m: np.ndarray
    semi_axes_m: np.ndarray
    exponent_section: float = 2.6
    exponent_length: float = 6.0

    @classmethod
    def around(
        cls,
        vertices_m: np.ndarray,
        midline_x_m: float,
        skin_above_m: float = 0.045,
        half_width_m: float = 0.165,
        half_length_m: float = 0.28,
        depth_m: float = 0.25,
    ) -> BodyEnvelope:
        """An adult abdomen around a stomach's vertices: the anterior skin ``skin_above_m``
        above the stomach's highest point (abdominal wall and fat), the trunk ``depth_m`` deep
        front to back, centred on the patient's midline ``midline_x_m`` and on the stomach's
        craniocaudal middle."""
        v = np.asarray(vertices_m, dtype=float)
        top = float(v[:, 2].max()) + skin_above_m
        centre = np.array([midline_x_m, 0.5 * (v[:, 1].min() + v[:, 1].max()), top - 0.5 * depth_m])
        return cls(centre, np.array([half_width_m, half_length_m, 0.5 * depth_m]))

    def implicit(self, points_m: np.ndarray) -> np.ndarray:
        """F(x) − 1 (negative inside), for (..., 3) points."""
        q = np.abs((np.asarray(points_m, dtype=float) - self.centre_m) / self.semi_axes_m)
        n, m = self.exponent_section, self.exponent_length
        return q[..., 0] ** n + q[..., 1] ** m + q[..., 2] ** n - 1.0

    def mesh(self, spacing_m: float = 0.006) -> trimesh.Trimesh:
        """A closed triangle mesh of the surface (marching cubes of :meth:`implicit`)."""
        lo = self.centre_m - self.semi_axes_m - 2 * spacing_m
        n = np.ceil(2 * (self.semi_axes_m + 2 * spacing_m) / spacing_m).astype(int) + 1
        axes = [lo[k] + spacing_m * np.arange(n[k]) for k in range(3)]
        grid = self.implicit(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1))
        verts, faces, _, _ = marching_cubes(grid, 0.0, spacing=(spacing_m,) * 3)
        return trimesh.Trimesh(verts + lo, faces)

    def signed_distance_m(self, points_m: np.ndarray, surface: trimesh.Trimesh) -> np.ndarray:
        """Signed distance [m] of (n, 3) points to the envelope's ``surface`` (:meth:`mesh`),
        negative inside the body."""
        pts = np.atleast_2d(np.asarray(points_m, dtype=float))
        unsigned = trimesh.proximity.closest_point(surface, pts)[1]
        return np.where(self.implicit(pts) < 0.0, -unsigned, unsigned)
