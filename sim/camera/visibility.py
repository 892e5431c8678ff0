"""Which faces of the mucosa a camera pose sees: the per-pose computation behind coverage.

A face counts as **seen** from a pose when the camera ray through the face's centroid

1. lies inside the field of view (θ ≤ FOV/2 from the optical axis),
2. reaches the centroid within the working distance (:attr:`ViewingLimits.working_distance_m`),
3. meets the face at an incidence ≤ :attr:`ViewingLimits.max_incidence_deg` (the angle between
   the ray and the face's normal, either side), and
4. has this face as its **first hit** (Embree): anything in between (a fold) hides it. Occlusion
   is exact for the centroid; a face whose centroid is hidden does not count even if a sliver of
   it shows (conservative, and independent of the image's resolution).

Limits, and why:

- Working distance 50 mm. A capsule's fixed-focus optics resolve the mucosa only over a short
  depth: small-bowel capsules such as PillCam SB are specified for ≈ 0–30 mm, the magnetically
  steered gastric capsules for a few centimetres more, and their LEDs light little further
  (the inverse square). 50 mm is the issue's figure, between the two.
- Incidence 75°. Beyond it a patch appears foreshortened by cos 75° ≈ 0.26 (four-fold) and its
  surface pattern is no longer readable; grazing views are what endoscopists call "tangential"
  and repeat.

:func:`visible_faces` is the function the exam planner reuses; it needs no image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.camera.optics import FOV_DEG, CameraPose
from sim.camera.scene import MucosaScene
from sim.errors import OutOfRangeError

#: Default working distance [m] (module docstring).
WORKING_DISTANCE_M = 0.050
#: Default largest incidence angle [deg] (module docstring).
MAX_INCIDENCE_DEG = 75.0


@dataclass(frozen=True)
class ViewingLimits:
    """When a face in view counts as seen (module docstring).

    Attributes:
        working_distance_m: Largest lens-to-centroid distance [m] (> 0).
        max_incidence_deg: Largest angle between the ray and the face normal [deg], (0, 90].
        fov_deg: Field of view [deg] (the camera's), (0, 360).
    """

    working_distance_m: float = WORKING_DISTANCE_M
    max_incidence_deg: float = MAX_INCIDENCE_DEG
    fov_deg: float = FOV_DEG

    def __post_init__(self) -> None:
        if not (math.isfinite(self.working_distance_m) and self.working_distance_m > 0.0):
            raise OutOfRangeError("working_distance_m", self.working_distance_m, "> 0 [m]")
        if not 0.0 < self.max_incidence_deg <= 90.0:
            raise OutOfRangeError("max_incidence_deg", self.max_incidence_deg, "(0, 90] deg")
        if not 0.0 < self.fov_deg < 360.0:
            raise OutOfRangeError("fov_deg", self.fov_deg, "(0, 360) deg")


def candidate_faces(
    scene: MucosaScene, pose: CameraPose, limits: ViewingLimits = ViewingLimits()
) -> tuple[np.ndarray, np.ndarray]:
    """Faces that pass tests 1–3 (no occlusion yet), and the unit rays to their centroids."""
    v = scene.face_centroids_m - pose.origin_m
    dist = np.sqrt(np.einsum("ij,ij->i", v, v))
    near = np.flatnonzero((dist <= limits.working_distance_m) & (dist > 1e-9))
    u = v[near] / dist[near, None]
    in_fov = u @ pose.axis >= math.cos(math.radians(0.5 * limits.fov_deg))
    cos_inc = np.abs(np.einsum("ij,ij->i", u, scene.face_normals[near]))
    keep = in_fov & (cos_inc >= math.cos(math.radians(limits.max_incidence_deg)) - 1e-12)
    return near[keep], u[keep]


def visible_faces(
    scene: MucosaScene, pose: CameraPose, limits: ViewingLimits = ViewingLimits()
) -> np.ndarray:
    """Sorted indices of the faces seen from ``pose`` (module docstring, tests 1–4)."""
    faces, rays = candidate_faces(scene, pose, limits)
    if len(faces) == 0:
        return faces
    hits = scene.cast(pose.origin_m, rays)
    return faces[hits.face == faces]
