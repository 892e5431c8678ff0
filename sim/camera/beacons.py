"""Targets floating in the fluid, in the camera image: a glowing sphere where a drill's target
is (the compass drill's points in the tank), so that the trainee sees it through the capsule's
camera as well as in the 3D view.

A beacon is a sphere hit analytically by each pixel's ray (no mesh: it moves with the drill). It
is drawn where the ray meets it before the wall (the wall's depth from the image's first hits),
so the wall hides it when it is behind. Its shade is the LEDs' light (inverse-square falloff,
Lambert on the sphere's normal, the wall's tone curve) plus a glow of its own, so that a target
75 mm away in the dark tank still shows. Depth and face of the frame stay the wall's: a beacon is
not mucosa, and coverage never counts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Linear 0..1 colour of a beacon and its own glow (radiance added to the lit shade).
BEACON_RGB = np.array([0.15, 0.95, 0.35])
GLOW = 0.35


@dataclass(frozen=True)
class Beacon:
    """A sphere in the world frame.

    Attributes:
        center_m: Its centre [m].
        radius_m: Its radius [m] (the drill's reach tolerance, so its size is the goal's).
    """

    center_m: np.ndarray
    radius_m: float


def ray_sphere_distance_m(
    origin_m: np.ndarray, directions: np.ndarray, center_m: np.ndarray, radius_m: float
) -> np.ndarray:
    """Distance along each unit ray ((n, 3) ``directions`` from ``origin_m``) to its first hit of
    the sphere [m]; inf where it misses or the sphere is behind. From inside the sphere: the
    exit (the wall of a target the capsule sits in)."""
    oc = np.asarray(origin_m, dtype=float) - np.asarray(center_m, dtype=float)
    b = directions @ oc
    c = float(oc @ oc) - radius_m * radius_m
    disc = b * b - c
    out = np.full(len(directions), np.inf)
    hit = disc >= 0.0
    root = np.sqrt(disc[hit])
    near, far = -b[hit] - root, -b[hit] + root
    t = np.where(near > 0.0, near, far)
    out[hit] = np.where(t > 0.0, t, np.inf)
    return out


def paint_beacons(
    image: np.ndarray,
    origin_m: np.ndarray,
    directions: np.ndarray,
    depth_m: np.ndarray,
    beacons: tuple[Beacon, ...],
    reference_distance_m: float,
    exposure: float,
) -> None:
    """Paint ``beacons`` into ``image`` ((n, 3) uint8, the pixels of the unit world rays
    ``directions`` from ``origin_m``, whose first wall hits lie ``depth_m`` away; inf: none)
    where a ray meets a beacon before the wall."""
    for beacon in beacons:
        t = ray_sphere_distance_m(origin_m, directions, beacon.center_m, beacon.radius_m)
        front = np.flatnonzero(t < depth_m)
        if front.size == 0:
            continue
        d = directions[front]
        points = origin_m + d * t[front, None]
        normals = (points - beacon.center_m) / beacon.radius_m
        cos_inc = np.abs(np.einsum("ij,ij->i", normals, d))
        falloff = (reference_distance_m / np.maximum(t[front], 1e-4)) ** 2
        radiance = (exposure * falloff * cos_inc + GLOW)[:, None] * BEACON_RGB
        rgb = (1.0 - np.exp(-radiance)) ** (1.0 / 2.2)
        image[front] = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
        depth_m = np.where(t < depth_m, t, depth_m)  # a nearer beacon hides a farther one


__all__ = ["BEACON_RGB", "GLOW", "Beacon", "paint_beacons", "ray_sphere_distance_m"]
