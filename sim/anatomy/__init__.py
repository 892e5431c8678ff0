"""The stomach phantom: generator, landmark labels, placement, body envelope, distance field.

``python -m sim.anatomy stomach --out DIR --seed N`` writes a phantom; :func:`default_stomach`
is the shipped one (``assets/stomach/``) and :func:`default_stomach_sdf` its distance grid.

Names are imported on first use, so that importing one submodule (the plant needs only
:mod:`sim.anatomy.sdf`) does not load the mesh libraries.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_EXPORTS = {
    "LANDMARKS": "landmarks",
    "Landmark": "landmarks",
    "landmark_index": "landmarks",
    "BodyEnvelope": "placement",
    "stomach_anchor_m": "placement",
    "DistanceGrid": "sdf",
    "box_grid": "sdf",
    "grid_lookup": "sdf",
    "mesh_grid": "sdf",
    "StomachMesh": "mesh",
    "StomachShape": "shape",
    "generate_stomach": "generate",
    "default_stomach": "assets",
    "default_stomach_sdf": "assets",
    "stomach_sdf": "assets",
}

__all__ = [
    "LANDMARKS",
    "BodyEnvelope",
    "DistanceGrid",
    "Landmark",
    "StomachMesh",
    "StomachShape",
    "box_grid",
    "default_stomach",
    "default_stomach_sdf",
    "generate_stomach",
    "grid_lookup",
    "landmark_index",
    "mesh_grid",
    "stomach_anchor_m",
    "stomach_sdf",
]

if TYPE_CHECKING:
    from sim.anatomy.assets import default_stomach, default_stomach_sdf, stomach_sdf
    from sim.anatomy.generate import generate_stomach
    from sim.anatomy.landmarks import LANDMARKS, Landmark, landmark_index
    from sim.anatomy.mesh import StomachMesh
    from sim.anatomy.placement import BodyEnvelope, stomach_anchor_m
    from sim.anatomy.sdf import DistanceGrid, box_grid, grid_lookup, mesh_grid
    from sim.anatomy.shape import StomachShape


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'sim.anatomy' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"sim.anatomy.{module}"), name)
    globals()[name] = value
    return value
