"""The stomach phantom: generator, landmark labels, placement, body envelope, distance field.

``python -m sim.anatomy stomach --out DIR --seed N`` writes a phantom; :func:`default_stomach`
is the shipped one (``assets/stomach/``) and :func:`default_stomach_sdf` its distance grid.
"""

from sim.anatomy.assets import default_stomach, default_stomach_sdf, stomach_sdf
from sim.anatomy.generate import generate_stomach
from sim.anatomy.landmarks import LANDMARKS, Landmark, landmark_index
from sim.anatomy.mesh import StomachMesh
from sim.anatomy.placement import BodyEnvelope, stomach_anchor_m
from sim.anatomy.sdf import DistanceGrid, box_grid, grid_lookup, mesh_grid
from sim.anatomy.shape import StomachShape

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
