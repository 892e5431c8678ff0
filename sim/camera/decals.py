"""Marks painted on the mucosa in the camera image: a pale disc with a dark digit, like the paper
numbers stuck inside a gastric model (the numbers drill's markers, :mod:`sim.training.markers`).

A decal is painted where the image's first hits land on it: within :data:`DISC_RADIUS_M` of its
centre and within :data:`PLANE_TOLERANCE_M` of the wall's plane there. So a fold in front of it
hides it like the wall, and the shading's falloff with distance dims it like the wall. The digit
is a seven-segment figure :data:`DIGIT_HEIGHT_M` tall, upright along the wall's tangent nearest
world +z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Radius of a decal's disc [m].
DISC_RADIUS_M = 0.0045
#: Height of its digit [m] (width half that), and the strokes' half-width [m].
DIGIT_HEIGHT_M = 0.005
STROKE_M = 0.0004
#: A hit this far off the decal's plane is something else (a fold in front) [m].
PLANE_TOLERANCE_M = 0.001
#: Colours (linear 0..1) of the disc and the ink.
PAPER = np.array([0.95, 0.92, 0.75])
INK = np.array([0.08, 0.08, 0.12])
#: Segments a..g of a seven-segment digit, (x0, y0, x1, y1) in units of the digit's height,
#: the origin at its centre, x right, y up.
SEGMENTS = {
    "a": (-0.25, 0.5, 0.25, 0.5), "b": (0.25, 0.5, 0.25, 0.0), "c": (0.25, 0.0, 0.25, -0.5),
    "d": (-0.25, -0.5, 0.25, -0.5), "e": (-0.25, -0.5, -0.25, 0.0), "f": (-0.25, 0.0, -0.25, 0.5),
    "g": (-0.25, 0.0, 0.25, 0.0),
}  # fmt: skip
DIGITS = {"0": "abcdef", "1": "bc", "2": "abged", "3": "abgcd", "4": "fgbc", "5": "afgcd",
          "6": "afgedc", "7": "abc", "8": "abcdefg", "9": "abcdfg"}  # fmt: skip


@dataclass(frozen=True)
class Decal:
    """A mark on the wall (world frame).

    Attributes:
        center_m: Its centre on the wall [m].
        normal: The wall's unit normal there, toward the viewer (the lumen).
        digit: The figure on it, "0".."9".
    """

    center_m: np.ndarray
    normal: np.ndarray
    digit: str


def _axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The digit's right and up directions on the wall."""
    up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    if np.linalg.norm(up) < 1e-6:
        up = np.array([0.0, 1.0, 0.0]) - normal[1] * normal
    up /= np.linalg.norm(up)
    return np.cross(up, normal), up


def _ink(x: np.ndarray, y: np.ndarray, digit: str) -> np.ndarray:
    """Which of the local points (x, y) [m] lie on the digit's strokes."""
    on = np.zeros(x.shape, dtype=bool)
    for name in DIGITS.get(digit, ""):
        x0, y0, x1, y1 = (DIGIT_HEIGHT_M * c for c in SEGMENTS[name])
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        on |= np.hypot(x - (x0 + t * dx), y - (y0 + t * dy)) <= STROKE_M
    return on


def paint(
    image: np.ndarray,
    origin_m: np.ndarray,
    directions: np.ndarray,
    depth_m: np.ndarray,
    decals: tuple[Decal, ...],
    reference_distance_m: float,
    exposure: float,
) -> None:
    """Paint ``decals`` into ``image`` ((n, 3) uint8, the pixels of the (n, 3) unit world rays
    ``directions`` from ``origin_m`` whose first hits lie ``depth_m`` away; inf: no hit), lit by
    the capsule's LEDs as the wall is (inverse-square falloff, the same tone curve)."""
    hit = np.isfinite(depth_m)
    if not decals or not hit.any():
        return
    idx = np.flatnonzero(hit)
    points = origin_m + directions[idx] * depth_m[idx, None]
    for decal in decals:
        rel = points - decal.center_m
        off_plane = np.abs(rel @ decal.normal)
        right, up = _axes(decal.normal)
        x, y = rel @ right, rel @ up
        on = (np.hypot(x, y) <= DISC_RADIUS_M) & (off_plane <= PLANE_TOLERANCE_M)
        if not on.any():
            continue
        albedo = np.where(_ink(x[on], y[on], decal.digit)[:, None], INK, PAPER)
        falloff = (reference_distance_m / np.maximum(depth_m[idx[on]], 1e-4)) ** 2
        rgb = (1.0 - np.exp(-exposure * falloff[:, None] * albedo)) ** (1.0 / 2.2)
        image[idx[on]] = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
