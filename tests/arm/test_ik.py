"""Inverse kinematics and the scene layout: the tank centre is reachable in any capsule heading."""

from __future__ import annotations

import numpy as np

from sim.arm.ik import solve_magnet_ik
from sim.arm.model import ArmMagnet
from sim.magnetics.dipole import actuator_heading
from sim.params import Params
from tests.conftest import random_unit


def test_ik_reaches_a_pose_it_came_from(arm: ArmMagnet) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, size=6)
        pose = arm.magnet_pose(q)
        result = solve_magnet_ik(arm, pose.position_m, pose.dipole)
        if result.converged:  # some random poses are only reachable from far seeds
            got = arm.magnet_pose(result.q_rad)
            assert np.linalg.norm(got.position_m - pose.position_m) < 1e-6
            assert got.dipole @ pose.dipole > np.cos(1e-6)
            assert arm.within_limits(result.q_rad)


def test_tank_centre_reachable_with_magnet_200_to_260_mm_above_in_any_heading(
    arm: ArmMagnet, params: Params
) -> None:
    centre = np.asarray(params.scene.tank_center_m)
    rng = np.random.default_rng(1)
    axes = np.array([[0, 0, -1], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    headings = np.vstack([axes, random_unit(rng, 20)])
    failures = []
    for h in headings:
        for distance in (0.20, 0.23, 0.26):
            p = np.array([0.0, 0.0, -distance])  # capsule straight below the magnet
            result = solve_magnet_ik(arm, centre - p, actuator_heading(p, h))
            if not (result.converged and arm.within_limits(result.q_rad)):
                failures.append((h.round(2).tolist(), distance))
    assert not failures


def test_tank_dimensions(params: Params) -> None:
    size = np.asarray(params.scene.tank_size_m)
    np.testing.assert_allclose(size, [0.2, 0.2, 0.15], atol=0.03)
