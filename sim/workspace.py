"""Where a target may lie and where the magnet may go: the scene's workspace, for the gate.

A workspace answers two questions with a typed :class:`WorkspaceViolation` (or None):
:meth:`check_target`, is a capsule target inside the cavity with room for the capsule, and
:meth:`check_magnet`, does the actuator magnet stay outside what it must not enter (the tank's
water, or the patient's body). Reasons name the distance, and in the stomach the nearest
landmark.

The tank's workspace is its box (the targets keep ``margin_m`` from every face, the magnet
``clearance_m`` above the water). The stomach's uses its distance grid for the decision (the same
field the plant's contacts use: a target needs the capsule's radius plus ``margin_m`` of clearance)
and libigl's exact point–mesh query for the reason (the nearest face gives the landmark); the
magnet, its bounding sphere plus ``clearance_m`` outside the body envelope
(:class:`sim.anatomy.placement.BodyEnvelope`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import igl
import numpy as np

from sim.anatomy import BodyEnvelope, DistanceGrid, Landmark, StomachMesh
from sim.params import Params


class ViolationKind(StrEnum):
    """What a workspace check found."""

    TARGET_OUTSIDE = "target_outside"
    """The target lies outside the cavity (beyond the stomach's wall, or the tank's box)."""
    TARGET_AT_WALL = "target_at_wall"
    """The target is inside but too close to the wall for the capsule."""
    MAGNET_INSIDE = "magnet_inside"
    """The magnet would enter the body envelope (or come too close to the tank's water)."""


@dataclass(frozen=True)
class WorkspaceViolation:
    """A refused point, with what a person needs to understand why.

    Attributes:
        kind: What was found.
        point_m: The point judged [m] (world).
        distance_m: Its signed clearance [m]: for a target, its distance to the wall (negative
            outside the cavity); for the magnet, its distance to the surface it must not cross
            (negative inside).
        required_m: The clearance it needed [m].
        landmark: The stomach's landmark nearest the point (None in the tank).
        reason: One sentence for the operator.
    """

    kind: ViolationKind
    point_m: np.ndarray
    distance_m: float
    required_m: float
    landmark: Landmark | None
    reason: str


def _mm(p: np.ndarray) -> list[float]:
    return np.round(np.asarray(p, dtype=float) * 1e3, 1).tolist()


def _floor_mm(distance_m: float) -> str:
    """A distance in mm to 0.1 mm, rounded down (so that it never reads as the limit)."""
    return f"{math.floor(distance_m * 1e4) / 10:.1f}"


def magnet_radius_m(params: Params) -> float:
    """Radius [m] of the sphere that encloses the actuator magnet (a cylinder)."""
    a = params.actuator
    return math.hypot(0.5 * a.diameter_m, 0.5 * a.height_m)


class TankWorkspace:
    """The tank's box: targets ``margin_m`` inside every face, the magnet's centre
    ``clearance_m`` above the box's top."""

    def __init__(self, params: Params, margin_m: float, clearance_m: float) -> None:
        self.lo = np.asarray(params.scene.tank_min_m, dtype=float)
        self.hi = np.asarray(params.scene.tank_max_m, dtype=float)
        self.margin_m, self.clearance_m = float(margin_m), float(clearance_m)

    def check_target(self, p_m: np.ndarray) -> WorkspaceViolation | None:
        p = np.asarray(p_m, dtype=float)
        clearance = float(min((p - self.lo).min(), (self.hi - p).min()))
        if clearance >= self.margin_m:
            return None
        kind = ViolationKind.TARGET_OUTSIDE if clearance < 0.0 else ViolationKind.TARGET_AT_WALL
        reason = (
            f"target {_mm(p)} mm is outside the tank (keeping {self.margin_m * 1e3:.0f} mm "
            "from its walls)"
        )
        return WorkspaceViolation(kind, p, clearance, self.margin_m, None, reason)

    def project_target(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The nearest allowed target to ``p_m`` (the box shrunk by the margin: a clamp) and
        the wall's outward unit normal there; ``(p_m, None)`` when ``p_m`` is allowed."""
        p = np.asarray(p_m, dtype=float)
        inside = np.clip(p, self.lo + self.margin_m + 1e-9, self.hi - self.margin_m - 1e-9)
        out = p - inside
        n = float(np.linalg.norm(out))
        if n == 0.0:
            return p, None
        return inside, out / n

    def check_magnet(self, p_m: np.ndarray) -> WorkspaceViolation | None:
        """The magnet centre ``p_m`` [m], (3,), or the lowest of (k, 3) centres on a way."""
        pts = np.atleast_2d(np.asarray(p_m, dtype=float))
        p = pts[int(np.argmin(pts[:, 2]))]
        height = float(p[2] - self.hi[2])
        if height >= self.clearance_m:
            return None
        reason = (
            f"magnet would dip to {p[2] * 1e3:.0f} mm, into the tank (top at "
            f"{self.hi[2] * 1e3:.0f} mm)"
        )
        return WorkspaceViolation(
            ViolationKind.MAGNET_INSIDE, p, height, self.clearance_m, None, reason
        )


class StomachWorkspace:
    """The stomach's lumen for targets, the body envelope for the magnet (module docstring).

    Args:
        mesh: The phantom.
        grid: Its signed distance grid (negative in the lumen).
        envelope: The abdomen's surface.
        capsule_radius_m: The capsule's radius [m].
        margin_m: Clearance a target needs beyond the capsule's radius [m].
        magnet_radius_m: Radius of the sphere enclosing the magnet [m].
        clearance_m: Distance the magnet's sphere keeps from the skin [m].
    """

    def __init__(
        self,
        mesh: StomachMesh,
        grid: DistanceGrid,
        envelope: BodyEnvelope,
        capsule_radius_m: float,
        margin_m: float,
        magnet_radius_m: float,
        clearance_m: float,
    ) -> None:
        self.mesh, self.grid, self.envelope = mesh, grid, envelope
        self.surface = envelope.mesh()
        self.required_target_m = float(capsule_radius_m + margin_m)
        self.required_magnet_m = float(magnet_radius_m + clearance_m)
        # The envelope lies in its bounding box: a magnet that far from the box is that far
        # from the skin at least, and the exact point-surface query (ms) is skipped for it.
        self._box_lo = envelope.centre_m - envelope.semi_axes_m
        self._box_hi = envelope.centre_m + envelope.semi_axes_m

    def nearest_landmark(self, p_m: np.ndarray) -> tuple[Landmark, float]:
        """The landmark of the wall point nearest ``p_m`` and the exact signed distance [m] to
        the wall (negative in the lumen)."""
        d, face, _, _ = igl.signed_distance(
            np.asarray(p_m, dtype=float).reshape(1, 3),
            self.mesh.vertices_m,
            self.mesh.faces,
            igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL,
        )
        return self.mesh.landmark_at_faces(face)[0], float(d[0])

    def check_target(self, p_m: np.ndarray) -> WorkspaceViolation | None:
        p = np.asarray(p_m, dtype=float)
        if float(self.grid.distance_m(p)) <= -self.required_target_m:
            return None
        landmark, d = self.nearest_landmark(p)
        need = self.required_target_m * 1e3
        if d >= 0.0:
            kind = ViolationKind.TARGET_OUTSIDE
            reason = (
                f"target {_mm(p)} mm is outside the stomach, {_floor_mm(d)} mm beyond the wall "
                f"of the {landmark.value} (the capsule needs {need:.1f} mm inside it)"
            )
        else:
            kind = ViolationKind.TARGET_AT_WALL
            reason = (
                f"target {_mm(p)} mm is {_floor_mm(-d)} mm from the wall of the {landmark.value} "
                f"(the capsule needs {need:.1f} mm: its radius and a margin)"
            )
        return WorkspaceViolation(kind, p, -d, self.required_target_m, landmark, reason)

    #: Projection iterations onto the lumen (the distance field is not linear near folds).
    PROJECTION_ITERATIONS = 3

    def project_target(self, p_m: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The allowed target nearest ``p_m`` along the distance field's gradient (the lumen
        with room for the capsule) and the wall's outward unit normal at ``p_m``;
        ``(p_m, None)`` when ``p_m`` is allowed or no allowed point was found."""
        p = np.asarray(p_m, dtype=float)
        d, g = self.grid.lookup(p)
        if float(d) <= -self.required_target_m:
            return p, None
        normal = g / max(float(np.linalg.norm(g)), 1e-12)
        q = p
        for _ in range(self.PROJECTION_ITERATIONS):
            d, g = self.grid.lookup(q)
            excess = float(d) + self.required_target_m
            if excess <= 0.0:
                return q, normal
            q = q - (excess + 1e-6) * g / max(float(np.linalg.norm(g)), 1e-12)
        return (q, normal) if self.check_target(q) is None else (p, None)

    def check_magnet(self, p_m: np.ndarray) -> WorkspaceViolation | None:
        """The magnet centre ``p_m`` [m], (3,), or the one of (k, 3) centres on a way nearest
        the skin (one batched distance query)."""
        pts = np.atleast_2d(np.asarray(p_m, dtype=float))
        gap = np.maximum(np.maximum(self._box_lo - pts, pts - self._box_hi), 0.0)
        pts = pts[np.einsum("ij,ij->i", gap, gap) < self.required_magnet_m**2]
        if len(pts) == 0:
            return None
        ds = self.envelope.signed_distance_m(pts, self.surface)
        worst = int(np.argmin(ds))
        p, d = pts[worst], float(ds[worst])
        if d >= self.required_magnet_m:
            return None
        landmark, to_wall = self.nearest_landmark(p)
        where = "inside the body" if d < 0.0 else "from the skin"
        reason = (
            f"magnet would come {abs(d) * 1e3:.0f} mm {where} (it keeps "
            f"{self.required_magnet_m * 1e3:.0f} mm outside), {to_wall * 1e3:.0f} mm from the "
            f"{landmark.value}"
        )
        return WorkspaceViolation(
            ViolationKind.MAGNET_INSIDE, p, d, self.required_magnet_m, landmark, reason
        )
