"""The mesh the camera sees in each scene: the tank's inner walls, or the stomach phantom.

- ``tank``: the box of ``params.scene`` (its inner faces), subdivided to ≈ 5 mm triangles so
  that coverage has something to count; no landmarks.
- ``stomach``: the phantom of :mod:`sim.anatomy` with its per-face landmark labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from sim.anatomy import LANDMARKS, StomachMesh, default_stomach
from sim.camera.scene import MucosaScene
from sim.errors import InvalidInputError
from sim.params import Params
from sim.scene import Scene

#: Largest edge of the tank's triangles [m].
TANK_EDGE_M = 0.005


@dataclass(frozen=True)
class SceneMesh:
    """The geometry of a scene, without the ray-casting structures (the console draws it).

    Attributes:
        mesh: The surface (world frame, m).
        face_landmarks: (n_faces,) landmark label per face, -1 for none.
        landmarks: Landmark names in label order.
    """

    mesh: trimesh.Trimesh
    face_landmarks: np.ndarray
    landmarks: tuple[str, ...]


def tank_mesh(params: Params) -> SceneMesh:
    """The tank's walls as a closed box mesh (no landmarks)."""
    lo, hi = np.asarray(params.scene.tank_min_m), np.asarray(params.scene.tank_max_m)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation(0.5 * (lo + hi))
    box = box.subdivide_to_size(TANK_EDGE_M)
    return SceneMesh(box, np.full(len(box.faces), -1, dtype=np.int32), ())


def stomach_mesh(stomach: StomachMesh | None = None) -> SceneMesh:
    """A phantom of :mod:`sim.anatomy` (the shipped one by default) with its landmark labels."""
    stomach = default_stomach() if stomach is None else stomach
    return SceneMesh(
        stomach.trimesh(),
        np.asarray(stomach.face_landmarks, dtype=np.int32),
        tuple(str(landmark) for landmark in LANDMARKS),
    )


def scene_mesh(name: Scene | str, params: Params) -> SceneMesh:
    """The geometry of the scene ``name`` (:class:`sim.scene.Scene`).

    Raises:
        InvalidInputError: an unknown scene name.
    """
    try:
        scene = Scene(name)
    except ValueError:
        raise InvalidInputError("scene", name, f"one of {[s.value for s in Scene]}") from None
    return tank_mesh(params) if scene is Scene.TANK else stomach_mesh()


def camera_scene(name: Scene | str, params: Params) -> MucosaScene:
    """The ray-casting scene of ``name`` (see :func:`scene_mesh`)."""
    geometry = scene_mesh(name, params)
    return MucosaScene(geometry.mesh, geometry.face_landmarks, geometry.landmarks)
