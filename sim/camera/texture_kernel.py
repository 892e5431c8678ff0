"""The mucosal texture of :mod:`sim.camera.texture`, compiled (numba, ``cache=True``).

The numpy version costs ≈ 10 ms for a 160 × 160 frame (eight hashed lattice lookups per layer
and point, four layers); this loop costs well under a millisecond. It is the same arithmetic,
point by point: ``tests/camera/test_texture.py`` holds it to the numpy reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim.camera.texture import MUCOSA_DARK_RGB, MUCOSA_RGB, VESSEL_RGB

_M32 = 0xFFFFFFFF
#: The colours, passed to the kernel as an argument (a global would be frozen into numba's
#: cache, which only sees this file change).
PALETTE = np.ascontiguousarray(np.vstack([MUCOSA_RGB, MUCOSA_DARK_RGB, VESSEL_RGB]))


@njit(cache=True)
def _hash(ix, iy, iz, seed):
    h = (
        ((ix & _M32) * 0x8DA6B343 & _M32)
        ^ ((iy & _M32) * 0xD8163841 & _M32)
        ^ ((iz & _M32) * 0xCB1AB31F & _M32)
        ^ ((seed * 0x9E3779B9) & _M32)
    )
    h ^= h >> 15
    h = (h * 0x2C1B3C6D) & _M32
    h ^= h >> 12
    h = (h * 0x297A2D39) & _M32
    h ^= h >> 15
    return h * (1.0 / 4294967296.0)


@njit(cache=True)
def _noise(x, y, z, seed):
    bx, by, bz = np.floor(x), np.floor(y), np.floor(z)
    fx, fy, fz = x - bx, y - by, z - bz
    fx = fx * fx * (3.0 - 2.0 * fx)
    fy = fy * fy * (3.0 - 2.0 * fy)
    fz = fz * fz * (3.0 - 2.0 * fz)
    ix, iy, iz = np.int64(bx), np.int64(by), np.int64(bz)
    out = 0.0
    for dx in range(2):
        wx = fx if dx else 1.0 - fx
        for dy in range(2):
            wy = fy if dy else 1.0 - fy
            for dz in range(2):
                wz = fz if dz else 1.0 - fz
                out += wx * wy * wz * _hash(ix + dx, iy + dy, iz + dz, seed)
    return out


@njit(cache=True)
def _smoothstep(lo, hi, x):
    t = (x - lo) / (hi - lo)
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True)
def albedo_at(x_m, y_m, z_m, seed, palette):
    """The albedo (r, g, b) at one world point [m]; ``palette`` is :data:`PALETTE`."""
    x, y, z = x_m * 1e3, y_m * 1e3, z_m * 1e3
    mottle = 0.65 * _noise(x / 6.0, y / 6.0, z / 6.0, seed) + 0.35 * _noise(
        x / 2.0, y / 2.0, z / 2.0, seed + 1
    )
    vessel = 0.0
    for layer in range(2):
        scale, width = (12.0, 0.05) if layer == 0 else (5.0, 0.035)
        n = _noise(x / scale + 17.0, y / scale + 17.0, z / scale + 17.0, seed + 2 + layer)
        crest = 1.0 - abs(2.0 * n - 1.0)
        v = _smoothstep(1.0 - 2.0 * width, 1.0 - 0.5 * width, crest)
        vessel = v if v > vessel else vessel
    k = 0.85 * vessel
    r = palette[1, 0] + (palette[0, 0] - palette[1, 0]) * mottle
    g = palette[1, 1] + (palette[0, 1] - palette[1, 1]) * mottle
    b = palette[1, 2] + (palette[0, 2] - palette[1, 2]) * mottle
    return r + (palette[2, 0] - r) * k, g + (palette[2, 1] - g) * k, b + (palette[2, 2] - b) * k


@njit(cache=True)
def mucosa_albedo_kernel(points_m, seed, palette, out):
    """Writes the (n, 3) albedo of ``points_m`` (n, 3) [m] into ``out``; ``palette`` is
    :data:`PALETTE` (base, dark, vessel rows)."""
    for i in range(points_m.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = albedo_at(
            points_m[i, 0], points_m[i, 1], points_m[i, 2], seed, palette
        )
