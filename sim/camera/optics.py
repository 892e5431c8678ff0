"""The capsule camera's optics: a fisheye lens with the equidistant projection, and its pose.

Lens. Field of view 156° across the image circle (PillCam SB2, the paper's sec. 1). The
projection is equidistant (the "f-theta" fisheye): a ray at angle θ from the optical axis lands
at radius r = f·θ from the image centre, so the image circle (r = half the image's smaller side)
is θ = 78°. Equidistant is the usual model of wide-angle endoscope optics; unlike a pinhole
(r = f·tan θ, infinite at 90°) it covers 156° without stretching the rim. Pixels outside the
image circle are black (no ray).

Frames. The capsule's body +z is its heading; the camera looks along it. The image follows the
OpenCV convention: column index u grows along body +x, row index v along body +y, the optical
axis is body +z. So the capsule's roll (a rotation about body z) turns the image. The lens sits at
the dome's apex, ``lens_offset_m`` ahead of the capsule's centre along the heading (the capsule's
half-length by default): working distances are measured from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.errors import InvalidInputError, OutOfRangeError
from sim.frames import rotation_from_wxyz
from sim.validation import vector3

#: Field of view of the capsule camera [deg] (PillCam SB2).
FOV_DEG = 156.0
#: Default image size [px] (square: the image circle fills its width).
DEFAULT_SIZE_PX = 160


@dataclass(frozen=True)
class CameraPose:
    """Where the lens is and how it is turned (world frame).

    Attributes:
        origin_m: The lens centre [m].
        rotation: 3×3, world from camera; its columns are the image's u axis (body x), v axis
            (body y) and the optical axis (body z, the heading).
    """

    origin_m: np.ndarray
    rotation: np.ndarray

    @property
    def axis(self) -> np.ndarray:
        """The optical axis (unit vector, world)."""
        return self.rotation[:, 2]


def camera_pose(
    position_m: np.ndarray, orientation_wxyz: np.ndarray, lens_offset_m: float
) -> CameraPose:
    """The lens pose of a capsule whose centre is ``position_m`` turned by ``orientation_wxyz``.

    Raises:
        InvalidInputError: a bad position or quaternion; OutOfRangeError: a negative offset.
    """
    p = vector3("position_m", position_m)
    if p.shape != (3,):
        raise InvalidInputError("position_m", position_m, "a 3-vector [m]")
    if not (math.isfinite(lens_offset_m) and lens_offset_m >= 0.0):
        raise OutOfRangeError("lens_offset_m", lens_offset_m, "a finite offset >= 0 [m]")
    rot = rotation_from_wxyz(orientation_wxyz)
    return CameraPose(p + lens_offset_m * rot[:, 2], rot)


@dataclass(frozen=True)
class FisheyeCamera:
    """An equidistant fisheye (module docstring) of ``width_px`` × ``height_px`` pixels.

    Attributes:
        fov_deg: Full field of view across the image circle [deg], in (0, 360).
        width_px, height_px: Image size [px], each at least 8.
    """

    fov_deg: float = FOV_DEG
    width_px: int = DEFAULT_SIZE_PX
    height_px: int = DEFAULT_SIZE_PX
    _rays: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.fov_deg, int | float) and 0.0 < self.fov_deg < 360.0):
            raise OutOfRangeError("fov_deg", self.fov_deg, "a field of view in (0, 360) deg")
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 8 <= value <= 4096:
                raise OutOfRangeError(name, value, "an integer number of pixels in [8, 4096]")
        v, u = np.mgrid[0 : self.height_px, 0 : self.width_px]
        x = (u.ravel() + 0.5 - 0.5 * self.width_px) / self.radius_px
        y = (v.ravel() + 0.5 - 0.5 * self.height_px) / self.radius_px
        r = np.hypot(x, y)
        inside = np.flatnonzero(r <= 1.0)
        theta = r[inside] * self.half_fov_rad
        phi = np.arctan2(y[inside], x[inside])
        s = np.sin(theta)
        dirs = np.column_stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)])
        object.__setattr__(self, "_rays", (inside, dirs))

    @property
    def half_fov_rad(self) -> float:
        """θ at the image circle [rad]."""
        return math.radians(0.5 * self.fov_deg)

    @property
    def radius_px(self) -> float:
        """Radius of the image circle [px]: half the smaller side."""
        return 0.5 * min(self.width_px, self.height_px)

    @property
    def pixel_index(self) -> np.ndarray:
        """Flat indices (row-major) of the pixels inside the image circle, the rays' order."""
        return self._rays[0]

    @property
    def ray_directions(self) -> np.ndarray:
        """(n, 3) unit ray directions in the camera frame, one per pixel of :attr:`pixel_index`."""
        return self._rays[1]

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (u, v) [px, continuous] of camera-frame points, and whether each
        lies inside the field of view. The inverse of the rays: pixel centre (i + 0.5)."""
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        rho = np.hypot(p[:, 0], p[:, 1])
        theta = np.arctan2(rho, p[:, 2])
        r_px = theta / self.half_fov_rad * self.radius_px
        with np.errstate(invalid="ignore", divide="ignore"):
            cx = np.where(rho > 0, p[:, 0] / rho, 0.0)
            cy = np.where(rho > 0, p[:, 1] / rho, 0.0)
        uv = np.column_stack([0.5 * self.width_px + r_px * cx, 0.5 * self.height_px + r_px * cy])
        return uv, theta <= self.half_fov_rad
