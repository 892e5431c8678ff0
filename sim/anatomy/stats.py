"""Measured figures of a phantom: volume, surface, greater-curvature length, landmark areas."""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.ndimage import gaussian_filter1d

from sim.anatomy.landmarks import LANDMARKS


def greater_curvature_points(local_mesh: trimesh.Trimesh, line) -> np.ndarray:
    """Points [m] of the greater curvature on ``local_mesh`` (stomach-local, unstretched).

    The convex margin, traced by rays to the wall: from the fundus' centre, sweeping from the
    cardia over the dome's pole to the greater-curvature side; then, along the centreline, from
    each sample towards its ``outward`` normal, to the pylorus. First hits, in order.
    """
    c0, t0, n0 = line.points_m[0], line.tangents[0], line.outward[0]
    to_cardia = line.cardia_m - c0
    to_cardia /= np.linalg.norm(to_cardia)
    pole = -t0
    dome = [_slerp(to_cardia, pole, f) for f in np.linspace(0.0, 1.0, 40, endpoint=False)]
    dome += [_slerp(pole, n0, f) for f in np.linspace(0.0, 1.0, 40, endpoint=False)]
    upto = np.flatnonzero(line.u <= line.u_pylorus)
    origins = np.vstack([np.tile(c0, (len(dome), 1)), line.points_m[upto]])
    directions = np.vstack([np.array(dome), line.outward[upto]])
    hits, rays, _ = local_mesh.ray.intersects_location(origins, directions, multiple_hits=False)
    ordered = np.full((len(origins), 3), np.nan)
    ordered[rays] = hits
    return ordered[np.isfinite(ordered).all(axis=1)]


def polyline_length_m(points_m: np.ndarray, smoothing_m: float = 0.004) -> float:
    """Length [m] of a polyline after a Gaussian smoothing of ``smoothing_m`` along it (the
    folds' ripple is not the curvature's length, as a tape laid along the wall would show)."""
    seg = np.linalg.norm(np.diff(points_m, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.arange(0.0, s[-1], 0.5e-3)
    resampled = np.column_stack([np.interp(t, s, points_m[:, k]) for k in range(3)])
    smooth = gaussian_filter1d(resampled, smoothing_m / 0.5e-3, axis=0, mode="nearest")
    return float(np.linalg.norm(np.diff(smooth, axis=0), axis=1).sum())


def _slerp(a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    angle = math.acos(max(-1.0, min(1.0, float(a @ b))))
    if angle < 1e-9:
        return a
    return (math.sin((1.0 - f) * angle) * a + math.sin(f * angle) * b) / math.sin(angle)


def measure(mesh, greater_curvature_m: np.ndarray) -> dict[str, float]:
    """Figures of a :class:`sim.anatomy.mesh.StomachMesh` (names carry the units), with its
    greater curvature's points (world frame, :func:`greater_curvature_points`)."""
    tm: trimesh.Trimesh = mesh.trimesh()
    areas = tm.area_faces
    total = float(areas.sum())
    stats: dict[str, float] = {
        "faces": float(len(tm.faces)),
        "vertices": float(len(tm.vertices)),
        "volume_l": float(tm.volume) * 1e3,
        "area_cm2": total * 1e4,
        "greater_curvature_mm": polyline_length_m(greater_curvature_m) * 1e3,
        "watertight": float(tm.is_watertight and tm.is_winding_consistent),
    }
    for i, lm in enumerate(LANDMARKS):
        stats[f"area_fraction_{lm}"] = float(areas[mesh.face_landmarks == i].sum()) / total
    lo, hi = tm.bounds
    for k, axis in enumerate("xyz"):
        stats[f"extent_{axis}_mm"] = float(hi[k] - lo[k]) * 1e3
    return stats
