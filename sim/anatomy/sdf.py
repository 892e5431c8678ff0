"""Signed distance fields on a regular grid, with a compiled trilinear lookup (value + gradient).

Sign convention: negative inside the closed surface (the stomach's lumen, the tank's water),
positive outside, in metres. A :class:`DistanceGrid` stores the field at the nodes
``origin + spacing · (i, j, k)``; between nodes it is the trilinear interpolant and its gradient
the interpolant's exact gradient (:func:`grid_lookup`, compiled for the plant). Outside the grid
the value at the nearest boundary point is continued by the distance to it (the outside of the
grid is outside the surface: grids are built with a margin).

Built from a mesh by libigl's ``signed_distance`` (exact point-to-triangle distance, sign by the
angle-weighted pseudonormal, which is exact for a closed, consistently wound mesh) within a band
around the surface (:func:`mesh_grid`), or analytically for a box (:func:`box_grid`).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import igl
import numpy as np
from numba import njit
from scipy import ndimage

from sim.errors import InvalidInputError, ParameterFileError

#: Format version of the cache file.
CACHE_VERSION = 1


@dataclass(frozen=True)
class DistanceGrid:
    """A signed distance field sampled on a regular grid.

    Attributes:
        values_m: (nx, ny, nz) float64 signed distances [m] at the nodes (C order).
        origin_m: World position of node (0, 0, 0) [m].
        spacing_m: Node spacing [m], the same on every axis.
    """

    values_m: np.ndarray
    origin_m: np.ndarray
    spacing_m: float

    @property
    def meta(self) -> np.ndarray:
        """The (7,) array :func:`grid_lookup` takes: origin (3), 1/spacing, node counts (3)."""
        n = self.values_m.shape
        return np.array([*self.origin_m, 1.0 / self.spacing_m, *(float(k) for k in n)])

    @property
    def upper_m(self) -> np.ndarray:
        """World position of the last node [m]."""
        return self.origin_m + self.spacing_m * (np.asarray(self.values_m.shape) - 1)

    def distance_m(self, points_m: np.ndarray) -> np.ndarray:
        """Interpolated signed distance [m] at (..., 3) points."""
        return self.lookup(points_m)[0]

    def lookup(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance [m] (...), gradient (..., 3)) at (..., 3) points."""
        pts = np.asarray(points_m, dtype=float)
        if pts.shape[-1:] != (3,) or not np.isfinite(pts).all():
            raise InvalidInputError("points_m", points_m, "finite points of shape (..., 3) [m]")
        flat = np.ascontiguousarray(pts.reshape(-1, 3))
        d, g = grid_lookup_many(self.values_m, self.meta, flat)
        return d.reshape(pts.shape[:-1]), g.reshape(pts.shape)

    # -- cache ---------------------------------------------------------------------------------

    def save(self, path: str | Path, key: str) -> None:
        """Write to ``path`` (an ``.npz``), tagged with ``key`` (what it was built from)."""
        path = Path(path)
        tmp = path.with_name(path.name + f".{np.random.default_rng().integers(1 << 30)}.tmp.npz")
        np.savez(
            tmp,
            values_m=self.values_m.astype(np.float32),
            origin_m=self.origin_m,
            spacing_m=np.array(self.spacing_m),
            key=np.array(key),
            version=np.array(CACHE_VERSION),
        )
        tmp.replace(path)  # atomic: concurrent readers see the old file or the new one

    @classmethod
    def load(cls, path: str | Path, key: str) -> DistanceGrid | None:
        """The grid cached at ``path`` if it was built from ``key``, else None."""
        try:
            with np.load(path) as data:
                if int(data["version"]) != CACHE_VERSION or str(data["key"]) != key:
                    return None
                return cls(
                    np.ascontiguousarray(data["values_m"], dtype=np.float64),
                    np.asarray(data["origin_m"], dtype=float),
                    float(data["spacing_m"]),
                )
        except (OSError, KeyError, ValueError):
            return None


def mesh_grid(
    vertices_m: np.ndarray,
    faces: np.ndarray,
    spacing_m: float,
    margin_m: float,
    band_m: float = 0.015,
) -> DistanceGrid:
    """The exact signed distance of a closed mesh at the nodes of a grid around it.

    Exact within ``band_m`` of the surface; farther nodes hold ±``band_m`` (libigl's bounded
    search skips them, which makes the build an order of magnitude faster): the nodes outside
    the band that connect to the grid's boundary are outside (+), the enclosed ones inside (−).
    """
    if not (math.isfinite(spacing_m) and spacing_m > 0.0 and margin_m >= 2.0 * spacing_m):
        raise InvalidInputError("spacing_m", spacing_m, "> 0 with a margin of ≥ 2 nodes")
    if not band_m > 2.0 * spacing_m:
        raise InvalidInputError("band_m", band_m, f"> 2 nodes ({2.0 * spacing_m} m)")
    v = np.ascontiguousarray(vertices_m, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    lo = v.min(axis=0) - margin_m
    n = np.ceil((v.max(axis=0) + margin_m - lo) / spacing_m - 1e-9).astype(np.int64) + 1
    axes = [lo[k] + spacing_m * np.arange(n[k]) for k in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d, _, _, _ = igl.signed_distance(
        nodes, v, f, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL, -band_m, band_m
    )
    d = d.reshape(tuple(n))
    far = ~np.isfinite(d)
    regions, count = ndimage.label(far)
    border = np.zeros_like(far)
    border[[0, -1], :, :] = border[:, [0, -1], :] = border[:, :, [0, -1]] = True
    outside = np.unique(regions[border & far])
    d[far] = -band_m
    d[np.isin(regions, outside[outside > 0])] = band_m
    _ = count
    return DistanceGrid(np.ascontiguousarray(d), lo, float(spacing_m))


def box_grid(lo_m: np.ndarray, hi_m: np.ndarray, spacing_m: float, margin_m: float) -> DistanceGrid:
    """The exact signed distance of the box [lo, hi] (negative inside) at grid nodes."""
    lo_m, hi_m = np.asarray(lo_m, dtype=float), np.asarray(hi_m, dtype=float)
    lo = lo_m - margin_m
    n = np.ceil((hi_m + margin_m - lo) / spacing_m - 1e-9).astype(np.int64) + 1
    axes = [lo[k] + spacing_m * np.arange(n[k]) for k in range(3)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    centre, half = 0.5 * (lo_m + hi_m), 0.5 * (hi_m - lo_m)
    q = np.abs(x - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return DistanceGrid(np.ascontiguousarray(outside + inside), lo, float(spacing_m))


def mesh_key(vertices_m: np.ndarray, faces: np.ndarray, spacing_m: float, margin_m: float) -> str:
    """A digest of what a mesh grid is built from (its cache key)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices_m, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(np.array([spacing_m, margin_m]).tobytes())
    return h.hexdigest()


def cached_mesh_grid(
    path: str | Path, vertices_m: np.ndarray, faces: np.ndarray, spacing_m: float, margin_m: float
) -> DistanceGrid:
    """:func:`mesh_grid`, read from the cache at ``path`` when it matches, else built and cached.

    An unwritable cache location is not an error (the grid is then rebuilt next time).
    """
    key = mesh_key(vertices_m, faces, spacing_m, margin_m)
    grid = DistanceGrid.load(path, key)
    if grid is None:
        grid = mesh_grid(vertices_m, faces, spacing_m, margin_m)
        with contextlib.suppress(OSError):  # an unwritable cache: rebuilt next time
            grid.save(path, key)
    if not grid.values_m.ndim == 3:
        raise ParameterFileError(str(path), "not a 3D distance grid")
    return grid


@njit(cache=True)
def grid_lookup(values, meta, px, py, pz):
    """(d [m], ∂d/∂x, ∂d/∂y, ∂d/∂z) of the trilinear interpolant at (px, py, pz).

    ``meta`` = origin (3), 1/spacing, node counts (3) (:attr:`DistanceGrid.meta`). Outside the
    grid: the value at the nearest grid point plus the distance to it, the gradient pointing
    away from the grid.
    """
    inv_h = meta[3]
    nx, ny, nz = int(meta[4]), int(meta[5]), int(meta[6])
    fx = (px - meta[0]) * inv_h
    fy = (py - meta[1]) * inv_h
    fz = (pz - meta[2]) * inv_h
    cx = min(max(fx, 0.0), nx - 1.0)
    cy = min(max(fy, 0.0), ny - 1.0)
    cz = min(max(fz, 0.0), nz - 1.0)
    i = min(int(cx), nx - 2)
    j = min(int(cy), ny - 2)
    k = min(int(cz), nz - 2)
    tx, ty, tz = cx - i, cy - j, cz - k
    c000, c100 = values[i, j, k], values[i + 1, j, k]
    c010, c110 = values[i, j + 1, k], values[i + 1, j + 1, k]
    c001, c101 = values[i, j, k + 1], values[i + 1, j, k + 1]
    c011, c111 = values[i, j + 1, k + 1], values[i + 1, j + 1, k + 1]
    c00 = c000 + (c100 - c000) * tx
    c10 = c010 + (c110 - c010) * tx
    c01 = c001 + (c101 - c001) * tx
    c11 = c011 + (c111 - c011) * tx
    c0 = c00 + (c10 - c00) * ty
    c1 = c01 + (c11 - c01) * ty
    d = c0 + (c1 - c0) * tz
    # Exact gradient of the trilinear interpolant (per unit length: × 1/spacing).
    gx = (
        (1 - ty) * (1 - tz) * (c100 - c000)
        + ty * (1 - tz) * (c110 - c010)
        + (1 - ty) * tz * (c101 - c001)
        + ty * tz * (c111 - c011)
    ) * inv_h
    gy = ((1 - tz) * (c10 - c00) + tz * (c11 - c01)) * inv_h
    gz = (c1 - c0) * inv_h
    ox, oy, oz = (fx - cx) / inv_h, (fy - cy) / inv_h, (fz - cz) / inv_h
    out = math.sqrt(ox * ox + oy * oy + oz * oz)
    if out > 0.0:  # beyond the grid: outside the surface, moving away from it
        return d + out, ox / out, oy / out, oz / out
    return d, gx, gy, gz


@njit(cache=True)
def grid_lookup_many(values, meta, points):
    """:func:`grid_lookup` at each of the (n, 3) points: (d (n,), gradient (n, 3))."""
    n = points.shape[0]
    d = np.empty(n)
    g = np.empty((n, 3))
    for i in range(n):
        d[i], g[i, 0], g[i, 1], g[i, 2] = grid_lookup(
            values, meta, points[i, 0], points[i, 1], points[i, 2]
        )
    return d, g
