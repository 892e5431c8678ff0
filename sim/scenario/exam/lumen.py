"""The water volume the capsule examines: the mucosa's mesh, its distance field, the capsule.

:class:`Lumen` bundles what the planner asks of a scene:

- the mucosa as a :class:`sim.camera.MucosaScene` (faces, landmark labels, Embree), the very
  object the console's coverage counts on;
- a signed distance [m] (negative inside the lumen), e.g. the phantom's distance grid;
- the capsule's shape, a hemisphere-capped cylinder: a pose (centre, heading) is **clear** when
  every point of its axis segment (between the caps' centres) lies at least ``radius + margin``
  inside the wall (:meth:`Lumen.capsule_clearance_m`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.camera import MucosaScene
from sim.errors import OutOfRangeError

#: Points sampled along the capsule's axis segment for its clearance.
AXIS_SAMPLES = 3


@dataclass(frozen=True)
class CapsuleShape:
    """The capsule as a hemisphere-capped cylinder (SI units).

    Attributes:
        length_m: Overall length, cap to cap [m].
        radius_m: Radius of the cylinder and caps [m].
        lens_offset_m: The lens' distance ahead of the centre along the heading [m].
    """

    length_m: float
    radius_m: float
    lens_offset_m: float

    def __post_init__(self) -> None:
        if not (self.radius_m > 0.0 and 2.0 * self.radius_m <= self.length_m < 1.0):
            raise OutOfRangeError(
                "length_m", self.length_m, f"a length in [2·radius, 1) m (radius {self.radius_m})"
            )
        if not 0.0 <= self.lens_offset_m <= 0.5 * self.length_m:
            raise OutOfRangeError("lens_offset_m", self.lens_offset_m, "in [0, length/2] m")

    @classmethod
    def from_params(cls, params) -> CapsuleShape:
        """The capsule of ``params`` (24 × 11 mm), lens at the dome's apex."""
        c = params.capsule
        return cls(c.length_m, 0.5 * c.diameter_m, 0.5 * c.length_m)

    @property
    def half_axis_m(self) -> float:
        """Half the distance between the caps' centres [m]."""
        return 0.5 * self.length_m - self.radius_m


class Lumen:
    """The mucosa, its signed distance and the capsule (module docstring).

    Args:
        scene: The mucosa (with landmark labels).
        signed_distance_m: Maps (n, 3) points [m] to (n,) signed distances [m], negative inside.
        capsule: The capsule's shape.
    """

    def __init__(
        self,
        scene: MucosaScene,
        signed_distance_m: Callable[[np.ndarray], np.ndarray],
        capsule: CapsuleShape,
    ) -> None:
        self.scene = scene
        self._sdf = signed_distance_m
        self.capsule = capsule

    def signed_distance_m(self, points_m: np.ndarray) -> np.ndarray:
        """Signed distance [m] of (..., 3) points (negative inside the lumen)."""
        pts = np.asarray(points_m, dtype=float)
        flat = pts.reshape(-1, 3)
        return np.asarray(self._sdf(flat), dtype=float).reshape(pts.shape[:-1])

    def capsule_clearance_m(self, positions_m: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """Gap [m] between the capsule's surface and the wall, for (n, 3) centres and headings:
        min over the axis segment of (−signed distance) − radius. Negative = touching/through."""
        p = np.atleast_2d(np.asarray(positions_m, dtype=float))
        h = np.atleast_2d(np.asarray(headings, dtype=float))
        s = np.linspace(-1.0, 1.0, AXIS_SAMPLES) * self.capsule.half_axis_m
        pts = p[:, None, :] + s[None, :, None] * h[:, None, :]
        return (-self.signed_distance_m(pts)).min(axis=1) - self.capsule.radius_m

    def bounds_m(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds of the mucosa [m]."""
        return np.asarray(self.scene.mesh.bounds, dtype=float)
