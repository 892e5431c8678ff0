"""Field lines of the actuator magnet's field through the capsule's region, for the 3D view.

Lines start from seeds on rings around the capsule, in the plane perpendicular to the local
field (so the bundle is a tube the capsule sits in), and are integrated both ways along the
unit field direction with classical RK4, all lines at once: one batched
:func:`sim.magnetics.dipole.dipole_field` call per RK stage. The point-dipole model is the
controller's
own; the truth field the backend may simulate (cylinder, distorted) differs slightly, which the
console cannot see anyway (it only receives messages).

A line stops when it reaches the magnet (inside ``stop_radius_m`` of its centre); its remaining
points repeat its end, which gives zero-length (invisible) segments, so the number of segments
is fixed and the viser node can be updated in place.

The defaults (25 lines, 20 mm steps, 350 segments) are sized for browsers without a GPU: the
browser's cost of fat lines grows with their number of segments, and in software rendering
(SwiftShader) 2000 segments halve the page's frame rate; going from 500 to 350 raised the
page's state rate from ≈ 20 to ≈ 22–25 per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.magnetics.dipole import dipole_field


@dataclass(frozen=True)
class FieldLineSettings:
    """How many lines, where they start and how far they go.

    Attributes:
        ring_radii_m: Radii of the seed rings around the capsule [m].
        ring_counts: Seeds on each ring (plus one seed at the capsule itself).
        step_m: Integration step along the line [m].
        n_steps: Steps in each direction from a seed.
        stop_radius_m: Lines stop this close to the magnet's centre [m] (about its size).
    """

    ring_radii_m: tuple[float, ...] = (0.01, 0.024)
    ring_counts: tuple[int, ...] = (8, 16)
    step_m: float = 0.02
    n_steps: int = 7
    stop_radius_m: float = 0.03

    @property
    def n_lines(self) -> int:
        """Number of field lines (each traced both ways from its seed)."""
        return 1 + sum(self.ring_counts)

    @property
    def n_segments(self) -> int:
        """Number of line segments :func:`trace_segments` returns."""
        return 2 * self.n_lines * self.n_steps


def _perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def seed_points(center_m: np.ndarray, axis: np.ndarray, settings: FieldLineSettings) -> np.ndarray:
    """Seeds [m], shape ``(n_lines, 3)``: the centre and rings perpendicular to ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    u, v = _perpendicular_basis(axis)
    seeds = [np.asarray(center_m, dtype=float)]
    for k, (radius, count) in enumerate(
        zip(settings.ring_radii_m, settings.ring_counts, strict=True)
    ):
        # Stagger the rings so that lines of neighbouring rings do not line up radially.
        angles = 2.0 * math.pi * (np.arange(count) + 0.5 * (k % 2)) / count
        ring = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
        seeds.extend(center_m + radius * ring)
    return np.vstack(seeds)


def trace(
    seeds_m: np.ndarray,
    magnet_position_m: np.ndarray,
    dipole_moment: np.ndarray,
    settings: FieldLineSettings,
) -> np.ndarray:
    """Integrate field lines from ``seeds_m`` both ways.

    Args:
        seeds_m: Start points [m], shape ``(n, 3)``.
        magnet_position_m: Centre of the actuator magnet p_a [m].
        dipole_moment: Actuator dipole m_a [A·m²] (only its direction matters here).
        settings: Step size and count, stop radius.

    Returns:
        Polylines [m], shape ``(2 n, n_steps + 1, 3)``: rows ``0..n-1`` follow the field,
        rows ``n..2n-1`` go against it; column 0 is the seed.
    """
    seeds = np.asarray(seeds_m, dtype=float)
    p_a = np.asarray(magnet_position_m, dtype=float)
    m_a = np.asarray(dipole_moment, dtype=float)
    n = len(seeds)
    sign = np.concatenate([np.ones(n), -np.ones(n)])[:, None]
    h = settings.step_m
    out = np.empty((2 * n, settings.n_steps + 1, 3))
    x = np.concatenate([seeds, seeds])
    out[:, 0] = x
    active = np.linalg.norm(x - p_a, axis=1) > settings.stop_radius_m

    def direction(points: np.ndarray, s: np.ndarray) -> np.ndarray:
        field = dipole_field(points - p_a, m_a)
        return s * field / np.linalg.norm(field, axis=1, keepdims=True)

    for k in range(1, settings.n_steps + 1):
        idx = np.flatnonzero(active)
        if idx.size:
            xi, si = x[idx], sign[idx]
            # Intermediate stages stay within one step of a point outside stop_radius_m, so
            # they never reach the dipole's singular centre.
            k1 = direction(xi, si)
            k2 = direction(xi + 0.5 * h * k1, si)
            k3 = direction(xi + 0.5 * h * k2, si)
            k4 = direction(xi + h * k3, si)
            x[idx] = xi + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            active[idx] = np.linalg.norm(x[idx] - p_a, axis=1) > settings.stop_radius_m
        out[:, k] = x
    return out


def field_strength_colors(
    points_m: np.ndarray,
    magnet_position_m: np.ndarray,
    dipole_moment: np.ndarray,
    weak_rgb: tuple[int, int, int] = (60, 90, 200),
    strong_rgb: tuple[int, int, int] = (120, 240, 255),
    decades: float = 2.0,
) -> np.ndarray:
    """Colours (uint8, ``(..., 3)``) from ``weak_rgb`` to ``strong_rgb`` with log10 ‖H‖.

    The scale spans ``decades`` decades below the strongest field among the points.
    """
    p = np.asarray(points_m, dtype=float) - np.asarray(magnet_position_m, dtype=float)
    # Guard the singular centre (a frozen end point could sit at stop_radius_m, never at 0).
    norm = np.linalg.norm(p, axis=-1, keepdims=True)
    p = np.where(norm < 1e-6, 1e-6, p)
    strength = np.log10(np.linalg.norm(dipole_field(p, np.asarray(dipole_moment)), axis=-1))
    s = np.clip((strength - (strength.max() - decades)) / decades, 0.0, 1.0)[..., None]
    weak, strong = np.asarray(weak_rgb, float), np.asarray(strong_rgb, float)
    return (weak + s * (strong - weak)).astype(np.uint8)


def trace_segments(
    capsule_position_m: np.ndarray,
    magnet_position_m: np.ndarray,
    dipole_moment: np.ndarray,
    settings: FieldLineSettings | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Field lines through the capsule's region as viser line segments.

    Returns:
        ``(points, colors)``: float32 ``(n_segments, 2, 3)`` [m] and uint8
        ``(n_segments, 2, 3)``, as :meth:`viser.SceneApi.add_line_segments` takes them.
    """
    settings = settings or FieldLineSettings()
    p_c = np.asarray(capsule_position_m, dtype=float)
    p_a = np.asarray(magnet_position_m, dtype=float)
    m_a = np.asarray(dipole_moment, dtype=float)
    axis = dipole_field(p_c - p_a, m_a)
    seeds = seed_points(p_c, axis, settings)
    lines = trace(seeds, p_a, m_a, settings)
    segments = np.stack([lines[:, :-1], lines[:, 1:]], axis=2).reshape(-1, 2, 3)
    colors = field_strength_colors(segments, p_a, m_a)
    return segments.astype(np.float32), colors


__all__ = [
    "FieldLineSettings",
    "field_strength_colors",
    "seed_points",
    "trace",
    "trace_segments",
]
