"""The six landmarks of a gastric capsule exam, in the order an exam checklist lists them."""

from __future__ import annotations

from enum import StrEnum


class Landmark(StrEnum):
    """A labelled region of the stomach's mucosa (each face of the phantom carries one).

    The value is the wire name (``magcap/coverage`` keys); :func:`landmark_index` gives the
    integer stored in the per-face label array.
    """

    CARDIA = "cardia"
    """The gastro-oesophageal junction and the mucosa around it (with the oesophageal stub)."""
    FUNDUS = "fundus"
    """The dome above the horizontal through the cardia."""
    BODY = "body"
    """From the fundus down to the level of the angulus, greater and lesser curvature."""
    ANGULUS = "angulus"
    """The incisura angularis: the lesser curvature's bend between body and antrum."""
    ANTRUM = "antrum"
    """From the angulus to the pyloric canal."""
    PYLORUS = "pylorus"
    """The pyloric canal and its ring (with the closed duodenal stub)."""


#: Landmarks in label order: ``LANDMARKS[i]`` is the landmark of label ``i``.
LANDMARKS: tuple[Landmark, ...] = tuple(Landmark)


def landmark_index(landmark: Landmark) -> int:
    """The integer label of ``landmark`` in the per-face label arrays."""
    return LANDMARKS.index(Landmark(landmark))
