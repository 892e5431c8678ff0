"""The phantom's implicit field, compiled: distance-like, negative inside the lumen [m].

f(x) = smooth-union( min_k (‖x − c_k‖ − r_k) + folds(u, θ),  oesophageal stub,  duodenal stub ),
with c_k, r_k the swept spheres of :func:`sim.anatomy.shape.centreline`, (u, θ) the nearest
sphere's normalized arc length and the angle about the centreline (θ = 0 on the greater
curvature), and the folds a ridge pattern added to the distance (a positive bump moves the wall
inwards: a fold). Everything is scalar arithmetic over grid points, hence numba.

Arrays (float64): ``spheres`` (n, 14): centre (3), radius, u, tangent (3), outward (3),
binormal (3) (:func:`sphere_table`); ``stubs`` (2, 7): segment ends (6), radius
(:func:`stub_table`); ``folds`` (12,): the fold constants (:func:`fold_vector`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: Columns of the sphere table.
SPHERE_COLUMNS = 14

PART_TUBE, PART_OESOPHAGUS, PART_DUODENUM = 0, 1, 2


@njit(cache=True)
def _smin(a, b, k):
    """Polynomial smooth minimum (blend width k [m])."""
    h = max(k - abs(a - b), 0.0) / k
    return min(a, b) - h * h * k * 0.25


@njit(cache=True)
def _smoothstep(e0, e1, x):
    t = min(max((x - e0) / (e1 - e0), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True)
def _segment_distance(px, py, pz, s):
    ax, ay, az = s[0], s[1], s[2]
    bx, by, bz = s[3] - ax, s[4] - ay, s[5] - az
    wx, wy, wz = px - ax, py - ay, pz - az
    t = (wx * bx + wy * by + wz * bz) / (bx * bx + by * by + bz * bz)
    t = min(max(t, 0.0), 1.0)
    dx, dy, dz = wx - t * bx, wy - t * by, wz - t * bz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - s[6]


@njit(cache=True)
def _fold_height(u, theta, pole, folds):
    """Fold height [m] at (u, θ); ``pole`` ∈ [0, 1] fades the folds at the fundus' pole."""
    depth, count, u_ang = folds[0], folds[1], folds[2]
    p1, p2, p3, p4 = folds[3], folds[4], folds[5], folds[6]
    # Longitudinal folds of the body, meandering; reticular (tortuous) folds in the fundus.
    phi_body = (
        count * theta
        + 1.3 * math.sin(2.0 * math.pi * 5.0 * u + p1)
        + 0.7 * math.sin(2.0 * math.pi * 11.0 * u + p2)
    )
    phi_fundus = count * theta + 2.6 * math.sin(2.0 * math.pi * 9.0 * u + 3.0 * theta + p3)
    mix = _smoothstep(0.16, 0.30, u)
    phi = mix * phi_body + (1.0 - mix) * phi_fundus
    c = 0.5 + 0.5 * math.cos(phi)
    ridge = c * c * c
    # Folds break and merge along their length.
    ridge *= 0.65 + 0.35 * math.sin(2.0 * math.pi * 7.0 * u + 2.0 * theta + p4)
    # Prominent along the greater curvature, low along the lesser (the smooth "Magenstraße").
    around = 0.25 + 0.75 * (0.5 + 0.5 * math.cos(theta))
    # From the fundus through the body; fading across the angulus into the antrum.
    along = _smoothstep(0.0, 0.06, u) * (1.0 - 0.85 * _smoothstep(u_ang - 0.06, u_ang + 0.08, u))
    along *= 1.0 - _smoothstep(0.88, 0.94, u)
    return depth * ridge * around * along * pole


@njit(cache=True)
def evaluate(px, py, pz, spheres, stubs, folds):
    """(f [m], u, θ [rad], part) at one point: the field and the nearest part's coordinates."""
    best = 1e30
    kbest = 0
    for k in range(spheres.shape[0]):
        dx, dy, dz = px - spheres[k, 0], py - spheres[k, 1], pz - spheres[k, 2]
        d2 = dx * dx + dy * dy + dz * dz
        bound = best + spheres[k, 3]
        if bound > 0.0 and d2 > bound * bound:
            continue
        d = math.sqrt(d2) - spheres[k, 3]
        if d < best:
            best = d
            kbest = k
    s = spheres[kbest]
    vx, vy, vz = px - s[0], py - s[1], pz - s[2]
    a = vx * s[8] + vy * s[9] + vz * s[10]
    b = vx * s[11] + vy * s[12] + vz * s[13]
    axial = vx * s[5] + vy * s[6] + vz * s[7]
    theta = math.atan2(b, a)
    u = s[4]
    radial = math.sqrt(a * a + b * b)
    norm = math.sqrt(radial * radial + axial * axial) + 1e-12
    pole = _smoothstep(0.25, 0.6, radial / norm) if axial < 0.0 else 1.0
    d_oes = _segment_distance(px, py, pz, stubs[0])
    d_duo = _segment_distance(px, py, pz, stubs[1])
    # Folds stop short of the junctions.
    pole *= _smoothstep(0.004, 0.016, d_oes) * _smoothstep(0.004, 0.012, d_duo)
    f = best + _fold_height(u, theta, pole, folds)
    part = PART_TUBE
    if d_oes < f:
        part = PART_OESOPHAGUS
    elif d_duo < f:
        part = PART_DUODENUM
    f = _smin(f, d_oes, folds[8])
    f = _smin(f, d_duo, folds[9])
    return f, u, theta, part


@njit(cache=True, parallel=True)
def field_on_grid(origin, spacing, shape, spheres, stubs, folds):
    """f [m] on the grid ``origin + spacing · (i, j, k)``, ``shape`` = (nx, ny, nz)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    out = np.empty((nx, ny, nz))
    for i in prange(nx):
        x = origin[0] + spacing * i
        for j in range(ny):
            y = origin[1] + spacing * j
            for k in range(nz):
                out[i, j, k] = evaluate(x, y, origin[2] + spacing * k, spheres, stubs, folds)[0]
    return out


@njit(cache=True, parallel=True)
def coordinates(points, spheres, stubs, folds):
    """(u, θ [rad], part) at each of the (n, 3) points."""
    n = points.shape[0]
    u = np.empty(n)
    theta = np.empty(n)
    part = np.empty(n, dtype=np.int64)
    for i in prange(n):
        _, u[i], theta[i], part[i] = evaluate(
            points[i, 0], points[i, 1], points[i, 2], spheres, stubs, folds
        )
    return u, theta, part


def sphere_table(line) -> np.ndarray:
    """The (n, :data:`SPHERE_COLUMNS`) table of a :class:`sim.anatomy.shape.Centreline`."""
    return np.ascontiguousarray(
        np.column_stack(
            [line.points_m, line.radii_m, line.u, line.tangents, line.outward, line.binormal]
        )
    )


def stub_table(line) -> np.ndarray:
    """The (2, 7) table of the oesophageal and duodenal stubs."""
    r = line.stub_radius_m
    return np.array(
        [
            [*line.oesophagus_m[0], *line.oesophagus_m[1], r],
            [*line.duodenum_m[0], *line.duodenum_m[1], r],
        ]
    )


def fold_vector(shape, line, rng: np.random.Generator) -> np.ndarray:
    """The fold constants: depth [m], count, u of the angulus, four phases, r_max, blends [m]."""
    phases = rng.uniform(0.0, 2.0 * math.pi, 4)
    return np.array(
        [
            shape.rugae_depth_m * shape.scale,
            float(shape.rugae_count),
            line.u_angulus,
            *phases,
            float(line.radii_m.max()),
            0.008 * shape.scale,
            0.006 * shape.scale,
            0.0,
            0.0,
        ]
    )
