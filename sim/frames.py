"""Frames and small rotation helpers.

The capsule frame: z_c is the capsule's heading (its principal axis, the camera's view axis);
x_c is horizontal, x_c = normalize(ẑ_world × z_c) (or x̂_world when the capsule points straight up
or down); y_c = z_c × x_c. Jogs "in the capsule frame" are expressed in these axes.
"""

from __future__ import annotations

import math

import numpy as np

from sim.errors import InvalidInputError


def rotation_from_vector(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector [rad] (Rodrigues)."""
    theta = float(np.linalg.norm(rotvec))
    if theta < 1e-12:
        return np.eye(3)
    k = rotvec / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * kx + (1.0 - math.cos(theta)) * (kx @ kx)


def capsule_frame(heading: np.ndarray) -> np.ndarray:
    """3×3 matrix whose columns are the capsule frame axes (x_c, y_c, z_c) in world coordinates."""
    z = np.asarray(heading, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    n = float(np.linalg.norm(x))
    x = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else x / n
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def quaternion_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.array(q)
    return out / np.linalg.norm(out)


def quaternion_z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation taking +z to ``direction`` (shortest arc)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    w = 1.0 + d[2]
    if w < 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([w, -d[1], d[0], 0.0])
    return q / np.linalg.norm(q)


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors [rad], robust near 0 and π."""
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(np.dot(a, b)))


def rotation_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (world from body) of a unit quaternion (w, x, y, z); normalises it.

    Raises:
        InvalidInputError: not 4 finite numbers with a nonzero norm.
    """
    arr = np.asarray(q, dtype=float)
    if arr.shape != (4,) or not np.isfinite(arr).all():
        raise InvalidInputError("orientation_wxyz", q, "4 finite numbers (w, x, y, z)")
    n = float(np.linalg.norm(arr))
    if n < 1e-9:
        raise InvalidInputError("orientation_wxyz", q, "a nonzero quaternion")
    w, x, y, z = arr / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
