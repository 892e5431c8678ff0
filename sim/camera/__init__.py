"""The capsule's camera: fisheye optics, a ray-cast renderer of the mucosa, and coverage.

- :mod:`sim.camera.optics`: the 156° equidistant fisheye, the lens pose from the capsule pose.
- :mod:`sim.camera.scene`: the mesh in Embree (first-hit rays), faces and landmark labels.
- :mod:`sim.camera.render`: the image, lit by the capsule's LEDs, procedural texture.
- :mod:`sim.camera.visibility`: which faces a pose sees (exact occlusion), the exam planner's
  per-pose function.
- :mod:`sim.camera.coverage`: seen area over an exam, total and per landmark.
- :mod:`sim.camera.jpeg`: frames to and from JPEG.

No sockets, no threads: the backend's camera node (``server/camera_node.py``) and the
experiments run the same code.
"""

from sim.camera.coverage import LANDMARK_COMPLETE_FRACTION, Coverage
from sim.camera.jpeg import decode_jpeg, encode_jpeg
from sim.camera.optics import FOV_DEG, CameraPose, FisheyeCamera, camera_pose, rotation_from_wxyz
from sim.camera.render import CapsuleCameraRenderer, Frame, Lighting
from sim.camera.scene import NO_LANDMARK, Hits, MucosaScene, RayBackendUnavailableError
from sim.camera.visibility import (
    MAX_INCIDENCE_DEG,
    WORKING_DISTANCE_M,
    ViewingLimits,
    candidate_faces,
    visible_faces,
)

__all__ = [
    "FOV_DEG",
    "LANDMARK_COMPLETE_FRACTION",
    "MAX_INCIDENCE_DEG",
    "NO_LANDMARK",
    "WORKING_DISTANCE_M",
    "CameraPose",
    "CapsuleCameraRenderer",
    "Coverage",
    "FisheyeCamera",
    "Frame",
    "Hits",
    "Lighting",
    "MucosaScene",
    "RayBackendUnavailableError",
    "ViewingLimits",
    "camera_pose",
    "candidate_faces",
    "decode_jpeg",
    "encode_jpeg",
    "rotation_from_wxyz",
    "visible_faces",
]
