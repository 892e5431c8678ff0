"""The exam's lumen and planner for a stomach variant, built once per process and variant.

Building a planner (candidate views, heading atlas, travel graph) takes seconds; every run on the
same variant in a process reuses it (the planner keeps no state between plans but a counter).
"""

from __future__ import annotations

import functools

import numpy as np

from sim.camera import MucosaScene
from sim.params import Params
from sim.scenario.exam.lumen import CapsuleShape, Lumen
from sim.scenario.exam.planner import ExamPlanner, PlannerSettings
from sim.scenario.exam.standin import LANDMARK_NAMES, _implicit, standin_stomach


def stomach_lumen(variant: int, params: Params) -> Lumen:
    """The lumen of stomach ``variant`` (the stand-in until the phantom is in)."""
    centre = np.asarray(params.scene.tank_center_m, dtype=float)
    mesh, labels = standin_stomach(centre)
    scene = MucosaScene(mesh, labels, LANDMARK_NAMES)
    return Lumen(scene, lambda p: _implicit(p - centre)[0], CapsuleShape.from_params(params))


@functools.lru_cache(maxsize=2)
def _planner(variant: int, params: Params, gate, settings: PlannerSettings, q_key: tuple):
    from sim.arm.model import ArmMagnet

    arm = ArmMagnet(params)
    return ExamPlanner(stomach_lumen(variant, params), arm, params, gate, np.array(q_key), settings)


def exam_planner(variant: int, sim, settings: PlannerSettings | None = None) -> ExamPlanner:
    """The planner of ``variant`` for the simulation ``sim`` (its params, gate and hover)."""
    settings = settings or PlannerSettings()
    q_home = tuple(float(x) for x in sim.q_rad)
    return _planner(int(variant), sim.params, sim.config.gate, settings, q_home)
