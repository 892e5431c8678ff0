"""Decals in the camera image: a marker in view is painted (paper and ink), one behind a fold
is hidden by it like the wall, and nothing else in the image changes."""

from __future__ import annotations

import numpy as np

from sim.camera import CapsuleCameraRenderer, camera_pose
from sim.camera.decals import Decal
from sim.frames import quaternion_z_to


def frame(renderer: CapsuleCameraRenderer, lens, decals) -> np.ndarray:
    renderer.decals = tuple(decals)
    pose = camera_pose(np.array(lens), quaternion_z_to(np.array([1.0, 0.0, 0.0])), 0.0)
    try:
        return renderer.render(pose).image.astype(int)
    finally:
        renderer.decals = ()


def test_a_marker_in_view_is_painted_with_its_digit(renderer: CapsuleCameraRenderer) -> None:
    decal = Decal(np.array([0.1, 0.04, 0.0]), np.array([-1.0, 0.0, 0.0]), "8")
    plain = frame(renderer, [0.07, 0.04, 0.0], [])
    marked = frame(renderer, [0.07, 0.04, 0.0], [decal])
    changed = np.any(marked != plain, axis=-1)
    v, u = np.nonzero(changed)
    assert abs(u.mean() - 80) < 3 and abs(v.mean() - 80) < 3, "at the image's centre"
    assert 30 < changed.sum() < 600, "a small disc, not the whole wall"
    paper = marked[changed]
    bright = paper.sum(axis=1) > plain[changed].sum(axis=1)
    dark = paper.sum(axis=1) < plain[changed].sum(axis=1)
    assert bright.sum() > dark.sum() > 5, "a pale disc with dark strokes"
    assert (paper[bright][:, 2] > 100).all(), "paper, not mucosa's red"


def test_a_marker_behind_a_fold_is_hidden(renderer: CapsuleCameraRenderer) -> None:
    behind = Decal(np.array([0.1, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), "3")
    plain = frame(renderer, [0.07, 0.0, 0.0], [])
    assert np.array_equal(frame(renderer, [0.07, 0.0, 0.0], [behind]), plain)
    # From beyond the fold (between it and the wall) the same marker shows.
    assert not np.array_equal(frame(renderer, [0.092, 0.0, 0.0], [behind]),
                              frame(renderer, [0.092, 0.0, 0.0], []))  # fmt: skip
