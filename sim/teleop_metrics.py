"""How well the fixture slides: a twist commanded at an angle into a boundary, driven through a
simulation, measured against each period's own boundary normal (:class:`sim.teleop.TeleopStep`).

The tangential ratio of a period is ``|P a| / |P c|`` with ``P = I − n nᵀ`` the projection on
the boundary's tangent plane (n its normal), ``a`` the applied linear velocity and ``c`` the
commanded one (after the speed limit); the normal fraction is ``max(0, a·n) / (c·n)``: how much
of the motion into the boundary got through. Both are averaged over the periods the boundary
limited (a period held still counts as a ratio of 0; the normal fraction over those whose
command pointed into the boundary).

The normal is the one the fixture slid along that period (the wall's, or the position part of
the w gradient at the current target), not a fixed direction: the iso-w surface curves over a
run of centimetres, and only the period's own normal says what crossed it then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.gate import JogFrame
from sim.simulation import Simulation
from sim.teleop import LimitedBy


@dataclass(frozen=True)
class SlideResult:
    """What sliding along one boundary measured.

    Attributes:
        limited_periods: Control periods the boundary limited.
        tangential_ratio: Mean applied over commanded tangential speed in them.
        normal_fraction: Mean fraction of the commanded normal speed that was applied.
        travelled_m: Distance the target travelled while limited [m].
    """

    limited_periods: int
    tangential_ratio: float
    normal_fraction: float
    travelled_m: float


def slide(
    sim: Simulation, linear_m_s: np.ndarray, periods: int, boundary: LimitedBy
) -> SlideResult:
    """Drive ``sim`` with the world twist ``linear_m_s`` for ``periods`` control periods and
    measure the periods ``boundary`` limited (see the module docstring)."""
    ratios, normals = [], []
    start = None
    for _ in range(periods):
        step = sim.gate_twist(JogFrame.WORLD, np.asarray(linear_m_s, float), np.zeros(3))
        sim.step_control()
        if step.limited_by is not boundary or step.normal is None:
            continue
        if start is None:
            start = sim.target_position_m.copy()
        n = step.normal
        cap = sim.config.teleop.linear_m_s
        c = step.commanded_linear_m_s
        c = c * min(1.0, cap / max(float(np.linalg.norm(c)), 1e-12))
        a = step.applied_linear_m_s
        tangent_c = c - (c @ n) * n
        tangent_a = a - (a @ n) * n
        ratios.append(float(np.linalg.norm(tangent_a) / max(np.linalg.norm(tangent_c), 1e-12)))
        if c @ n > 0.0:
            normals.append(max(0.0, float(a @ n)) / float(c @ n))
    if start is None:
        return SlideResult(0, math.nan, math.nan, 0.0)
    return SlideResult(
        len(ratios),
        float(np.mean(ratios)),
        float(np.mean(normals)) if normals else 0.0,
        float(np.linalg.norm(sim.target_position_m - start)),
    )


def at_45_degrees(into: np.ndarray, along: np.ndarray, speed_m_s: float) -> np.ndarray:
    """A velocity of ``speed_m_s`` at 45° between ``into`` a boundary and ``along`` it."""
    into = np.asarray(into, float) / np.linalg.norm(into)
    along = np.asarray(along, float)
    along = along - (along @ into) * into
    along /= np.linalg.norm(along)
    return speed_m_s * (into + along) / math.sqrt(2.0)


def w_boundary_run(periods: int = 150, threshold_ratio: float = 0.9) -> SlideResult:
    """The tank at the hover, the threshold at ``threshold_ratio`` × the hover's predicted w:
    commanded at 45° between −x (where w falls) and +y, at the default speed limit."""
    sim = Simulation()
    for _ in range(30):
        sim.step_control()
    sim.reconfigure(gate=replace(sim.config.gate, w_threshold=threshold_ratio * sim.w_hold))
    v = at_45_degrees([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], sim.config.teleop.linear_m_s)
    return slide(sim, v, periods, LimitedBy.GATE)


def stomach_wall_run(periods: int = 150) -> SlideResult:
    """The stomach from home: down until the lumen stops the target, then at 45° between down
    and +x along the wall."""
    from sim.scene import Scene
    from sim.simulation import SimulationConfig

    sim = Simulation(config=SimulationConfig(scene=Scene.STOMACH))
    for _ in range(30):
        sim.step_control()
    speed = sim.config.teleop.linear_m_s
    for _ in range(400):  # down to the wall
        step = sim.gate_twist(JogFrame.WORLD, np.array([0.0, 0.0, -speed]), np.zeros(3))
        sim.step_control()
        if step.limited_by is LimitedBy.WORKSPACE:
            break
    v = at_45_degrees([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], speed)
    return slide(sim, v, periods, LimitedBy.WORKSPACE)
