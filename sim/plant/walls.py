"""What the capsule can touch: the walls of its scene as a signed distance grid.

One contact path serves every scene (:mod:`sim.plant.capsule_kernel`): the tank is the exact
distance field of its box (:func:`tank_walls`), the stomach the distance field of its mesh
(:func:`stomach_walls`). The field is negative in the free space (the water the capsule swims
in), as :mod:`sim.anatomy.sdf` defines it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from sim.anatomy.sdf import DistanceGrid, box_grid
from sim.params import Params

#: Node spacing of the tank's grid [m]: the box's field is linear near a face, so the trilinear
#: lookup is exact there at any spacing; near edges and corners it overestimates the distance
#: (the field is convex), which only keeps the capsule slightly farther in.
TANK_GRID_SPACING_M = 0.0025
#: Grid margin around the box [m].
TANK_GRID_MARGIN_M = 0.01


@dataclass(frozen=True)
class Walls:
    """The walls of a scene.

    Attributes:
        grid: Signed distance [m] to the walls, negative in the free space.
        friction: Coulomb friction coefficient of the capsule on them.
        rest_above_m: The default resting place is straight below this point [m] (world),
            on the first wall the capsule meets.
    """

    grid: DistanceGrid
    friction: float
    rest_above_m: np.ndarray


def tank_walls(params: Params) -> Walls:
    """The tank's box (floor, walls, and the water surface as a lid)."""
    scene = params.scene
    grid = _box(tuple(scene.tank_min_m.tolist()), tuple(scene.tank_max_m.tolist()))
    return Walls(grid, float(params.plant.friction_tank), np.asarray(scene.tank_center_m, float))


def stomach_walls(params: Params, grid: DistanceGrid, home_m: np.ndarray) -> Walls:
    """The stomach's wall from its distance ``grid``; the capsule rests below ``home_m``."""
    return Walls(grid, float(params.plant.friction_stomach), np.asarray(home_m, dtype=float))


@functools.cache
def _box(lo: tuple[float, ...], hi: tuple[float, ...]) -> DistanceGrid:
    return box_grid(np.array(lo), np.array(hi), TANK_GRID_SPACING_M, TANK_GRID_MARGIN_M)
