"""Procedural mucosal colour: solid (3D) noise evaluated at the hit point, nothing downloaded.

The colour is a function of the world point alone, so the texture sticks to the wall and moves
across the image as the capsule moves. Three layers, in millimetres of wall:

- the base: a pink-orange gastric mucosa, mottled by value noise at ≈ 6 mm and ≈ 2 mm
  (the areae gastricae, a few millimetres across);
- vessels: ridged noise (1 − |2n − 1|, thin bright crests along the zero set of a smooth field)
  at ≈ 12 mm and ≈ 5 mm, drawn darker red where the crest is sharp;
- nothing else: lighting comes from :mod:`sim.camera.render`.

Value noise: an integer lattice with a hashed value in [0, 1) per lattice point (a 32-bit
integer hash), trilinear interpolation with the smoothstep fade. It is vectorized numpy
(≈ 0.3 ms per layer for 20 k points).
"""

from __future__ import annotations

import numpy as np

#: Base mucosal colour (linear RGB, 0..1), and the darker tone of the mottling.
MUCOSA_RGB = np.array([0.78, 0.22, 0.14])
MUCOSA_DARK_RGB = np.array([0.56, 0.12, 0.08])
#: Vessel colour (linear RGB).
VESSEL_RGB = np.array([0.30, 0.025, 0.03])


def _hash(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """A value in [0, 1) per integer lattice point (32-bit mixing hash)."""
    h = (
        ix.astype(np.uint32) * np.uint32(0x8DA6B343)
        ^ iy.astype(np.uint32) * np.uint32(0xD8163841)
        ^ iz.astype(np.uint32) * np.uint32(0xCB1AB31F)
        ^ np.uint32(seed * 0x9E3779B9 & 0xFFFFFFFF)
    )
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    h *= np.uint32(0x297A2D39)
    h ^= h >> np.uint32(15)
    return h.astype(np.float64) * (1.0 / 4294967296.0)


def value_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth value noise in [0, 1) at (n, 3) points (lattice spacing 1)."""
    p = np.asarray(points, dtype=float)
    base = np.floor(p)
    f = p - base
    f = f * f * (3.0 - 2.0 * f)
    i = base.astype(np.int64)
    ix, iy, iz = i[:, 0], i[:, 1], i[:, 2]
    fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
    out = np.zeros(len(p))
    for dx in (0, 1):
        wx = fx if dx else 1.0 - fx
        for dy in (0, 1):
            wy = fy if dy else 1.0 - fy
            for dz in (0, 1):
                wz = fz if dz else 1.0 - fz
                out += wx * wy * wz * _hash(ix + dx, iy + dy, iz + dz, seed)
    return out


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def mucosa_albedo(points_m: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n, 3) linear RGB albedo of the mucosa at world points [m] (module docstring)."""
    mm = np.asarray(points_m, dtype=float) * 1e3
    mottle = 0.65 * value_noise(mm / 6.0, seed) + 0.35 * value_noise(mm / 2.0, seed + 1)
    colour = MUCOSA_DARK_RGB + (MUCOSA_RGB - MUCOSA_DARK_RGB) * mottle[:, None]
    vessel = np.zeros(len(mm))
    for scale_mm, width, s in ((12.0, 0.05, seed + 2), (5.0, 0.035, seed + 3)):
        n = value_noise(mm / scale_mm + 17.0, s)
        crest = 1.0 - np.abs(2.0 * n - 1.0)  # 1 on the field's mid level set
        vessel = np.maximum(vessel, _smoothstep(1.0 - 2.0 * width, 1.0 - 0.5 * width, crest))
    return colour + (VESSEL_RGB - colour) * (0.85 * vessel)[:, None]
