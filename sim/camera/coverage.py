"""Mucosal coverage accumulated over an exam: total and per landmark, area-weighted.

:class:`Coverage` keeps one "seen" flag per face of a :class:`MucosaScene`; each pose's
:func:`sim.camera.visibility.visible_faces` are added to it. Fractions are **area-weighted**:
the seen faces' area over the area of all faces (``total``) or of the landmark's faces (each
landmark). A landmark is complete when its fraction reaches :data:`LANDMARK_COMPLETE_FRACTION`.
"""

from __future__ import annotations

import numpy as np

from sim.camera.scene import MucosaScene
from sim.errors import InvalidInputError

#: A landmark is complete at this area fraction seen (the issue's checklist rule).
LANDMARK_COMPLETE_FRACTION = 0.90


class Coverage:
    """The seen faces of ``scene`` since the last :meth:`reset`."""

    def __init__(self, scene: MucosaScene) -> None:
        self.scene = scene
        self._seen = np.zeros(scene.n_faces, dtype=bool)
        self._area_total = float(scene.face_areas_m2.sum())
        self._landmark_faces = [
            np.flatnonzero(scene.face_landmarks == k) for k in range(len(scene.landmarks))
        ]
        self._landmark_area = [float(scene.face_areas_m2[f].sum()) for f in self._landmark_faces]

    def reset(self) -> None:
        """Forget every seen face (a new exam)."""
        self._seen[:] = False

    def add(self, faces: np.ndarray) -> int:
        """Mark ``faces`` (indices) seen; returns how many were new.

        Raises:
            InvalidInputError: an index outside the mesh.
        """
        idx = np.asarray(faces, dtype=np.int64).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= len(self._seen)):
            raise InvalidInputError("faces", faces, f"face indices in [0, {len(self._seen)})")
        new = int(np.count_nonzero(~self._seen[idx]))
        self._seen[idx] = True
        return new

    @property
    def seen(self) -> np.ndarray:
        """(n_faces,) bool, a copy."""
        return self._seen.copy()

    @property
    def total(self) -> float:
        """Seen area over the mesh's area, 0..1."""
        return float(self.scene.face_areas_m2[self._seen].sum()) / self._area_total

    def landmarks(self) -> dict[str, float]:
        """Seen area fraction of each landmark, 0..1 (0 for a landmark without faces)."""
        areas = self.scene.face_areas_m2
        out = {}
        for name, faces, area in zip(
            self.scene.landmarks, self._landmark_faces, self._landmark_area, strict=True
        ):
            out[name] = float(areas[faces][self._seen[faces]].sum()) / area if area > 0 else 0.0
        return out

    def complete(self) -> dict[str, bool]:
        """Whether each landmark has reached :data:`LANDMARK_COMPLETE_FRACTION`."""
        return {k: v >= LANDMARK_COMPLETE_FRACTION for k, v in self.landmarks().items()}
