"""The camera tests' shared scene: a box with a fold before one wall."""

from __future__ import annotations

import pytest
import trimesh

from sim.camera import CapsuleCameraRenderer, MucosaScene


@pytest.fixture(scope="module")
def renderer() -> CapsuleCameraRenderer:
    """A box 200 × 120 × 120 mm; a fold (a plate 4 × 30 × 30 mm) 15 mm before its +x wall."""
    box = trimesh.creation.box(extents=(0.2, 0.12, 0.12)).subdivide_to_size(0.008)
    fold = trimesh.creation.box(extents=(0.004, 0.03, 0.03))
    fold.apply_translation([0.085, 0.0, 0.0])
    return CapsuleCameraRenderer(MucosaScene(trimesh.util.concatenate([box, fold])))
