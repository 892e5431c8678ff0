"""An arm's base placement over the patient and its home configuration, derived, not written
per arm.

The scene (the tank, the stomach) was laid out around the UR5's base at the world origin: the
hover (the magnet at the equilibrium distance above the tank's centre, dipole down) sits at
``p_h`` in that base frame. Another arm's base goes where the same hover sits at
``s · p_h`` in its own base frame, ``s`` the ratio of its reach to the UR5's, so a small arm
comes closer and a large one stands back; if the arm cannot hold the hover there (its joint
limits, its wrist), scales around ``s`` are tried in turn. The home is the hover's
configuration by IK from many seeds: among those within the joint limits (with a margin), the
one whose joints are farthest from their limits (the least distance, as a fraction of each
joint's range).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pinocchio as pin

from sim.arm.ik import Kinematics, descend
from sim.errors import ArmUnreachableError
from sim.magnetics.dipole import equilibrium_distance
from sim.params import Params

REFERENCE_REACH_M = 1.26546
"""The UR5's reach (:func:`reach_m` of the registry's UR5 with the paper's magnet mount) [m]:
the arm the scene was laid out for (``tests/arm/test_placement.py`` checks it)."""
SCALES = (1.0, 0.9, 1.1, 0.8, 1.2, 0.7, 1.3, 0.6)
"""Multiples of the reach ratio tried in turn for the base's placement."""
LIMIT_MARGIN_RAD = 0.1
"""A home must lie this far inside every joint's limits [rad]."""
SEEDS = 24
"""Random IK seeds per placement (besides the middle of the joint ranges)."""
DOWN = np.array([0.0, 0.0, -1.0])


class PlaceableArm(Kinematics, Protocol):
    """What placing needs of an arm (:class:`sim.arm.model.ArmMagnet`, which calls this
    module while it is built)."""

    name: str
    model: pin.Model
    magnet_frame_id: int

    def set_base(self, base_m: np.ndarray) -> None: ...

    def within_limits(self, q: np.ndarray, margin_rad: float = 0.0) -> bool: ...


def hover_point_m(params: Params) -> np.ndarray:
    """The magnet's centre at the hover: the equilibrium distance above the tank's centre [m]."""
    d = equilibrium_distance(
        params.actuator.dipole_moment_a_m2,
        params.capsule.dipole_moment_a_m2,
        params.capsule.apparent_weight_n,
    )
    return np.asarray(params.scene.tank_center_m, dtype=float) + np.array([0.0, 0.0, d])


def reach_m(arm: PlaceableArm) -> float:
    """The arm's reach from its second joint to the magnet's centre: the sum of the links'
    lengths (the distances between successive joint origins, then to the magnet) [m]."""
    model = arm.model
    links = [float(np.linalg.norm(model.jointPlacements[j].translation))
             for j in range(2, model.njoints)]  # fmt: skip
    links.append(float(np.linalg.norm(model.frames[arm.magnet_frame_id].placement.translation)))
    return sum(links)


def place_over_patient(arm: PlaceableArm, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(base origin in the world [m], home configuration [rad]) for ``arm``; raises
    :class:`ArmUnreachableError` when no placement lets it hold the hover."""
    key = (params.arm, params.actuator, params.capsule, params.scene)
    if key not in _PLACED:  # the search runs IK from many seeds: once per arm and scene
        _PLACED[key] = _search(arm, params)
    base, q = _PLACED[key]
    return base.copy(), q.copy()


_PLACED: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _search(arm: PlaceableArm, params: Params) -> tuple[np.ndarray, np.ndarray]:
    hover = hover_point_m(params)
    ratio = reach_m(arm) / REFERENCE_REACH_M
    rng = np.random.default_rng(0)
    lo = np.maximum(arm.q_lower_rad, -math.pi)
    hi = np.minimum(arm.q_upper_rad, math.pi)
    seeds = [0.5 * (lo + hi)] + [rng.uniform(lo, hi) for _ in range(SEEDS)]
    tried = []
    for scale in SCALES:
        base = hover * (1.0 - ratio * scale)  # the hover at ratio·scale·p_h from the base
        arm.set_base(base)
        q = _best_home(arm, hover, seeds)
        if q is not None:
            return base, q
        tried.append(f"{ratio * scale:.2f}")
    raise ArmUnreachableError(
        arm.name,
        f"cannot hold the magnet at the hover {np.round(hover, 3).tolist()} m (dipole down) "
        f"within its joint limits from any base placement tried (reach ratios {tried})",
    )


def _limit_clearance(arm: PlaceableArm, q: np.ndarray) -> float:
    """The smallest distance of a joint to its nearer limit, as a fraction of its range (a
    range over 2π counts as 2π: such a joint is never cornered)."""
    lo, hi = arm.q_lower_rad, arm.q_upper_rad
    span = np.minimum(hi - lo, 2.0 * math.pi)
    return float(np.min(np.minimum(q - lo, hi - q) / span))


def _best_home(arm: PlaceableArm, hover: np.ndarray, seeds: list[np.ndarray]) -> np.ndarray | None:
    best, best_score = None, -math.inf
    for q0 in seeds:
        result = descend(
            arm, hover, DOWN, q0, position_tol_m=1e-7, heading_tol_rad=1e-7, max_iterations=150
        )
        if not (result.converged and arm.within_limits(result.q_rad, LIMIT_MARGIN_RAD)):
            continue
        score = _limit_clearance(arm, result.q_rad)
        if score > best_score:
            best, best_score = result.q_rad, score
    return best
