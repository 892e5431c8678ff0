"""The scenes the capsule can be in, and what each gives the plant and the gate.

:class:`Scene` is the one definition (the wire's ``scene`` field carries its values). A
:class:`SceneSetup` bundles a scene's walls (what the plant's contacts touch), its workspace
(what the gate checks) and its home point (where the capsule hovers at home, the arm's hover
pose above it): the tank is the paper's box; the stomach the shipped phantom
(:mod:`sim.anatomy`), placed with its home point at the tank's centre, inside the body envelope.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the enum is imported by the wire's module: it loads no geometry
    from sim.anatomy import BodyEnvelope, DistanceGrid, StomachMesh
    from sim.params import Params
    from sim.plant.walls import Walls
    from sim.workspace import StomachWorkspace, TankWorkspace

#: The patient's midline lies this far to the patient's left (+x) of the pylorus [m]: the
#: pylorus sits just right of the midline, the stomach mostly to its left.
MIDLINE_LEFT_OF_PYLORUS_M = 0.015


class Scene(StrEnum):
    """Where the capsule swims."""

    STOMACH = "stomach"
    """The water-distended stomach phantom inside a patient's abdomen (rehearsal)."""
    TANK = "tank"
    """The paper's water tank (its experiments)."""


@dataclass(frozen=True)
class SceneSetup:
    """What a scene gives the simulation.

    Attributes:
        scene: Which scene.
        walls: The plant's contact walls.
        workspace: The gate's checks (``check_target``, ``check_magnet``).
        home_m: Where the capsule hovers at home [m] (world).
        stomach: The phantom (None in the tank).
        envelope: The body envelope (None in the tank).
    """

    scene: Scene
    walls: Walls
    workspace: TankWorkspace | StomachWorkspace
    home_m: np.ndarray
    stomach: StomachMesh | None = None
    envelope: BodyEnvelope | None = None


def body_envelope(mesh: StomachMesh) -> BodyEnvelope:
    """The abdomen around the phantom (:meth:`BodyEnvelope.around`)."""
    from sim.anatomy import BodyEnvelope

    return BodyEnvelope.around(
        mesh.vertices_m, float(mesh.pylorus_m[0]) + MIDLINE_LEFT_OF_PYLORUS_M
    )


def scene_setup(
    scene: Scene | str,
    params: Params,
    *,
    tank_margin_m: float = 0.012,
    stomach_margin_m: float = 0.003,
    magnet_clearance_m: float = 0.02,
) -> SceneSetup:
    """The setup of ``scene``; margins as the gate's limits give them (:class:`GateLimits`)."""
    from sim.anatomy import default_stomach, default_stomach_sdf
    from sim.plant.walls import tank_walls
    from sim.workspace import TankWorkspace

    scene = Scene(scene)
    if scene is Scene.TANK:
        return SceneSetup(
            scene,
            tank_walls(params),
            TankWorkspace(params, tank_margin_m, magnet_clearance_m),
            np.asarray(params.scene.tank_center_m, dtype=float),
        )
    return stomach_setup(
        default_stomach(),
        default_stomach_sdf(),
        params,
        stomach_margin_m=stomach_margin_m,
        magnet_clearance_m=magnet_clearance_m,
        envelope=_envelope(),
    )


def stomach_setup(
    mesh: StomachMesh,
    grid: DistanceGrid,
    params: Params,
    *,
    stomach_margin_m: float = 0.003,
    magnet_clearance_m: float = 0.02,
    envelope: BodyEnvelope | None = None,
) -> SceneSetup:
    """The stomach scene of any phantom ``mesh`` with its distance ``grid`` (e.g. a generated
    variant); ``envelope`` defaults to :func:`body_envelope` of the mesh."""
    from sim.plant.walls import stomach_walls
    from sim.workspace import StomachWorkspace, magnet_radius_m

    envelope = envelope or body_envelope(mesh)
    workspace = StomachWorkspace(
        mesh,
        grid,
        envelope,
        params.capsule.diameter_m / 2.0,
        stomach_margin_m,
        magnet_radius_m(params),
        magnet_clearance_m,
    )
    return SceneSetup(
        Scene.STOMACH,
        stomach_walls(params, grid, mesh.home_m),
        workspace,
        mesh.home_m.copy(),
        mesh,
        envelope,
    )


@functools.cache
def _envelope() -> BodyEnvelope:
    from sim.anatomy import default_stomach

    return body_envelope(default_stomach())
