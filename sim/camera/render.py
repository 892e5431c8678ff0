"""The capsule camera's image: one Embree ray per pixel, lit by the capsule's own LEDs.

Lighting. The LEDs ring the lens, so the light comes from the camera: a point source at the lens.
Irradiance falls with the inverse square of the distance and with the cosine of the incidence
(Lambert); wet mucosa adds a specular highlight where the wall faces the lens (Blinn–Phong with
light and eye together, so the half-vector is the ray). Then exposure, a soft shoulder
(1 − e^(−x)) instead of clipping, and the sRGB-like gamma 1/2.2. The stomach is otherwise dark:
what the LEDs do not reach is black. Colour from :mod:`sim.camera.texture` (its compiled twin);
normals are the mesh's vertex normals interpolated at the hit (smooth shading).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.camera.beacons import Beacon, paint_beacons
from sim.camera.decals import Decal, paint
from sim.camera.optics import CameraPose, FisheyeCamera
from sim.camera.scene import MucosaScene
from sim.camera.shade_kernel import shade
from sim.camera.texture import mucosa_albedo
from sim.camera.texture_kernel import PALETTE


@dataclass(frozen=True)
class Lighting:
    """The LEDs and the exposure.

    Attributes:
        reference_distance_m: Distance at which a face-on wall is exposed to ``exposure`` [m].
        exposure: Linear brightness of a face-on wall of albedo 1 at the reference distance.
        specular: Strength of the wet highlight.
        shininess: Blinn–Phong exponent of the highlight.
    """

    reference_distance_m: float = 0.025
    exposure: float = 1.6
    specular: float = 0.35
    shininess: float = 40.0


@dataclass(frozen=True)
class Frame:
    """One rendered image.

    Attributes:
        image: (height, width, 3) uint8 RGB.
        depth_m: (height, width) distance from the lens along the ray [m], inf for no hit.
        face: (height, width) face index of the first hit, -1 for none (and outside the circle).
    """

    image: np.ndarray
    depth_m: np.ndarray
    face: np.ndarray


class CapsuleCameraRenderer:
    """Renders ``scene`` through ``camera`` (a fisheye) with ``lighting``."""

    def __init__(
        self,
        scene: MucosaScene,
        camera: FisheyeCamera | None = None,
        lighting: Lighting | None = None,
        texture_seed: int = 0,
    ) -> None:
        self.scene = scene
        self.camera = FisheyeCamera() if camera is None else camera
        self.lighting = Lighting() if lighting is None else lighting
        self.texture_seed = int(texture_seed)
        self.decals: tuple[Decal, ...] = ()
        """Marks painted on the wall (:mod:`sim.camera.decals`), e.g. the numbers drill's."""
        self.beacons: tuple[Beacon, ...] = ()
        """Targets in the fluid (:mod:`sim.camera.beacons`), e.g. the compass drill's point."""

    def render(self, pose: CameraPose) -> Frame:
        """The image seen from ``pose`` (compiled shading, :mod:`sim.camera.shade_kernel`)."""
        cam, light = self.camera, self.lighting
        n_px = cam.width_px * cam.height_px
        dirs = cam.ray_directions @ pose.rotation.T
        hits = self.scene.cast(pose.origin_m, dirs)
        image = np.zeros((n_px, 3), dtype=np.uint8)
        depth = np.full(n_px, np.inf)
        face = np.full(n_px, -1, dtype=np.int64)
        lighting = np.array(
            [light.reference_distance_m, light.exposure, light.specular, light.shininess]
        )
        shade(
            hits.face, hits.barycentric, hits.distance_m, dirs, pose.origin_m,
            self.scene.faces, self.scene.vertex_normals, self.scene.face_normals,
            cam.pixel_index, self.texture_seed, PALETTE, lighting, image, depth, face,
        )  # fmt: skip
        if self.decals or self.beacons:
            px = cam.pixel_index
            inside = image[px]
            paint(inside, pose.origin_m, dirs, depth[px], self.decals,
                  light.reference_distance_m, light.exposure)  # fmt: skip
            paint_beacons(inside, pose.origin_m, dirs, depth[px], self.beacons,
                          light.reference_distance_m, light.exposure)  # fmt: skip
            image[px] = inside
        shape = (cam.height_px, cam.width_px)
        return Frame(image.reshape(*shape, 3), depth.reshape(shape), face.reshape(shape))

    def render_reference(self, pose: CameraPose) -> Frame:
        """:meth:`render` in numpy (the compiled shading's reference)."""
        cam, light = self.camera, self.lighting
        n_px = cam.width_px * cam.height_px
        dirs = cam.ray_directions @ pose.rotation.T
        hits = self.scene.cast(pose.origin_m, dirs)
        hit = np.flatnonzero(hits.face >= 0)
        t = hits.distance_m[hit]
        d = dirs[hit]
        normals = self.scene.smooth_normals(hits, hit)
        cos_inc = np.abs(np.einsum("ij,ij->i", normals, d))
        points = pose.origin_m + d * t[:, None]
        albedo = mucosa_albedo(points, self.texture_seed)
        falloff = (light.reference_distance_m / np.maximum(t, 1e-4)) ** 2
        radiance = (
            light.exposure
            * falloff[:, None]
            * (albedo * cos_inc[:, None] + light.specular * cos_inc[:, None] ** light.shininess)
        )
        rgb = (1.0 - np.exp(-radiance)) ** (1.0 / 2.2)
        image = np.zeros((n_px, 3), dtype=np.uint8)
        depth = np.full(n_px, np.inf)
        face = np.full(n_px, -1, dtype=np.int64)
        px = cam.pixel_index[hit]
        image[px] = np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
        depth[px] = t
        face[px] = hits.face[hit]
        shape = (cam.height_px, cam.width_px)
        return Frame(image.reshape(*shape, 3), depth.reshape(shape), face.reshape(shape))
