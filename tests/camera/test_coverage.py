"""Area-weighted coverage, per landmark, the 90 % rule and reset."""

from __future__ import annotations

import numpy as np
import pytest

from sim.camera import (
    LANDMARK_COMPLETE_FRACTION,
    CameraPose,
    Coverage,
    MucosaScene,
    ViewingLimits,
    visible_faces,
)
from sim.errors import InvalidInputError
from sim.frames import capsule_frame
from tests.camera.standins import box_with_fold


def _scene() -> tuple[MucosaScene, np.ndarray]:
    mesh, labels, _ = box_with_fold()
    return MucosaScene(mesh, labels, ("minus_x", "plus_x", "fold")), labels


def test_fractions_are_area_weighted():
    scene, labels = _scene()
    cov = Coverage(scene)
    area = scene.face_areas_m2
    fold = np.flatnonzero(labels == 2)
    big = fold[np.argsort(area[fold])[::-1][: len(fold) // 3]]
    assert cov.add(big) == len(big)
    assert cov.add(big[:5]) == 0  # already seen
    got = cov.landmarks()
    assert got["fold"] == pytest.approx(area[big].sum() / area[fold].sum(), rel=1e-12)
    assert got["fold"] > len(big) / len(fold)  # the largest faces: more than their count share
    assert got["minus_x"] == 0.0
    assert cov.total == pytest.approx(area[big].sum() / area.sum(), rel=1e-12)


def test_complete_at_ninety_percent_and_reset():
    scene, labels = _scene()
    cov = Coverage(scene)
    area = scene.face_areas_m2
    faces = np.flatnonzero(labels == 0)
    order = faces[np.argsort(area[faces])]
    cum = np.cumsum(area[order]) / area[faces].sum()
    k = int(np.searchsorted(cum, LANDMARK_COMPLETE_FRACTION))  # first index reaching 90 %
    cov.add(order[:k])
    assert not cov.complete()["minus_x"]
    cov.add(order[k : k + 1])
    assert cov.complete()["minus_x"] and not cov.complete()["plus_x"]
    cov.reset()
    assert cov.total == 0.0 and not cov.seen.any()


def test_views_accumulate():
    scene, _ = _scene()
    cov = Coverage(scene)
    totals = [0.0]
    limits = ViewingLimits(working_distance_m=0.1)
    for heading in ([1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 0, -1]):
        pose = CameraPose(np.zeros(3), capsule_frame(np.array(heading, dtype=float)))
        cov.add(visible_faces(scene, pose, limits))
        totals.append(cov.total)
    assert all(b > a for a, b in zip(totals, totals[1:], strict=False))


def test_bad_face_ids_are_refused():
    scene, _ = _scene()
    with pytest.raises(InvalidInputError):
        Coverage(scene).add(np.array([scene.n_faces]))
