"""The numbers drill's markers: eight numbered spots on the mucosa, and when one counts as seen.

Placement (:func:`place_markers`, seeded). Numbers 1–8 go to landmarks: each of the six once
(so the fundus and the cardia, the hard ones, always have one) and two more drawn without
repetition, in a seeded order. In its landmark a marker sits on the centroid of a face that the
capsule can look at squarely: the point :data:`VIEW_STANDOFF_M` inside the wall along the face's
inward normal keeps the capsule clear of the wall (signed distance), and the ray from there to
the centroid meets that face first (nothing in between). Markers keep
:data:`MIN_SEPARATION_M` from each other.

Sighting (:func:`sighted`, the issue's rule): the marker lies within :data:`SIGHT_ANGLE_DEG`
of the optical axis, within :data:`SIGHT_DISTANCE_M` of the lens, and unoccluded: the first hit
of the ray from the lens toward it (Embree, :meth:`sim.camera.MucosaScene.cast`, the camera's
own ray machinery) is no nearer than the marker less :data:`OCCLUSION_TOLERANCE_M`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.anatomy.landmarks import LANDMARKS, Landmark
from sim.camera.optics import CameraPose
from sim.camera.scene import MucosaScene
from sim.errors import InvalidInputError

#: Markers in the numbers drill.
N_MARKERS = 8
#: A marker counts as seen within this angle of the optical axis [deg].
SIGHT_ANGLE_DEG = 20.0
#: ... and within this distance of the lens [m].
SIGHT_DISTANCE_M = 0.040
#: A first hit this much nearer than the marker is something in front of it [m].
OCCLUSION_TOLERANCE_M = 0.001
#: The lens distance from the wall at which a marker's square view is checked [m].
VIEW_STANDOFF_M = 0.025
#: The capsule's centre must keep this much of the wall at that view (its radius and room) [m].
VIEW_CLEARANCE_M = 0.010
#: Smallest distance between two markers [m].
MIN_SEPARATION_M = 0.015


@dataclass(frozen=True)
class Marker:
    """One numbered marker on the wall (world frame).

    Attributes:
        number: 1..8, the order in which the drill asks for it.
        position_m: Where it is on the mucosa [m] (a face's centroid).
        normal: Unit normal of the wall there, pointing into the lumen (toward a viewer).
        landmark: The landmark it is placed in.
        face: The face it lies on.
    """

    number: int
    position_m: np.ndarray
    normal: np.ndarray
    landmark: Landmark
    face: int


def marker_decals(markers: tuple[Marker, ...]) -> tuple:
    """The markers as the camera paints them (:mod:`sim.camera.decals`): a disc, its number."""
    from sim.camera.decals import Decal

    return tuple(Decal(m.position_m, m.normal, str(m.number % 10)) for m in markers)


def sighted(scene: MucosaScene, marker: Marker, pose: CameraPose) -> bool:
    """Whether ``marker`` is seen from the lens ``pose`` (module docstring's rule)."""
    v = marker.position_m - pose.origin_m
    dist = float(np.linalg.norm(v))
    if dist > SIGHT_DISTANCE_M or dist < 1e-9:
        return False
    u = v / dist
    if float(u @ pose.axis) < math.cos(math.radians(SIGHT_ANGLE_DEG)):
        return False
    hit = scene.cast(pose.origin_m, u[None, :])
    return bool(hit.distance_m[0] >= dist - OCCLUSION_TOLERANCE_M)


def viewable_faces(
    scene: MucosaScene, signed_distance_m: Callable[[np.ndarray], np.ndarray], lens_offset_m: float
) -> np.ndarray:
    """Faces a capsule can look at squarely from :data:`VIEW_STANDOFF_M` (module docstring)."""
    inward = _inward_normals(scene, signed_distance_m)
    lens = scene.face_centroids_m + VIEW_STANDOFF_M * inward
    centre = lens + lens_offset_m * inward
    clear = (signed_distance_m(centre) <= -VIEW_CLEARANCE_M) & (
        signed_distance_m(lens) <= -0.5 * VIEW_CLEARANCE_M
    )
    faces = np.flatnonzero(clear)
    hits = scene.cast(lens[faces], -inward[faces])
    return faces[hits.face == faces]


def place_markers(
    scene: MucosaScene,
    signed_distance_m: Callable[[np.ndarray], np.ndarray],
    lens_offset_m: float,
    seed: int,
) -> tuple[Marker, ...]:
    """The eight markers of ``seed`` on a labelled stomach ``scene`` (module docstring).

    Raises:
        InvalidInputError: the scene has no landmarks, or a landmark has no viewable face.
    """
    if tuple(scene.landmarks) != tuple(str(lm) for lm in LANDMARKS):
        raise InvalidInputError("scene", scene.landmarks, f"the landmarks {list(LANDMARKS)}")
    rng = np.random.default_rng(seed)
    extra = rng.choice(len(LANDMARKS), N_MARKERS - len(LANDMARKS), replace=False)
    labels = rng.permutation(np.concatenate([np.arange(len(LANDMARKS)), extra]))
    inward = _inward_normals(scene, signed_distance_m)
    candidates = viewable_faces(scene, signed_distance_m, lens_offset_m)
    markers: list[Marker] = []
    for number, label in enumerate(labels, start=1):
        pool = candidates[scene.face_landmarks[candidates] == label]
        for m in markers:
            far = np.linalg.norm(scene.face_centroids_m[pool] - m.position_m, axis=1)
            pool = pool[far >= MIN_SEPARATION_M]
        if len(pool) == 0:
            raise InvalidInputError("scene", LANDMARKS[label], "a landmark with a viewable face")
        face = int(rng.choice(pool))
        markers.append(
            Marker(number, scene.face_centroids_m[face].copy(), inward[face].copy(),
                   LANDMARKS[label], face)
        )  # fmt: skip
    return tuple(markers)


def _inward_normals(
    scene: MucosaScene, signed_distance_m: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """Face normals turned toward the lumen (where the signed distance is lower)."""
    n = scene.face_normals
    probe = 0.002
    ahead = signed_distance_m(scene.face_centroids_m + probe * n)
    behind = signed_distance_m(scene.face_centroids_m - probe * n)
    return np.where((ahead <= behind)[:, None], n, -n)
