"""Inverse kinematics and the scene layout: the tank centre is reachable in any capsule heading."""

from __future__ import annotations

import numpy as np

from sim.arm.ik import descend, solve_magnet_ik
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
        assert result.converged  # every pose the arm came from, from one seed or another
        got = arm.magnet_pose(result.q_rad)
        assert np.linalg.norm(got.position_m - pose.position_m) < 1e-6
        assert got.dipole @ pose.dipole > np.cos(1e-6)
        assert arm.within_limits(result.q_rad)


class CountingArm:
    """The real arm, counting the forward kinematics the descent asks for."""

    def __init__(self, arm: ArmMagnet) -> None:
        self._arm, self.calls = arm, 0
        self.q_lower_rad, self.q_upper_rad = arm.q_lower_rad, arm.q_upper_rad

    def pose_and_actuator_jacobian(self, q: np.ndarray):
        self.calls += 1
        return self._arm.pose_and_actuator_jacobian(q)


def test_the_descent_converges_quadratically_from_a_neighbours_solution(arm: ArmMagnet) -> None:
    """The map sweep's use: a seed 1 cm / a few degrees away, light damping."""
    q = arm.q_home_rad + np.array([0.1, -0.2, 0.3, -0.1, 0.2, 0.0])
    near = arm.magnet_pose(q + np.array([0.02, -0.01, 0.015, 0.02, -0.02, 0.0]))
    counting = CountingArm(arm)
    result = descend(
        counting, near.position_m, near.dipole, q, position_tol_m=1e-9, heading_tol_rad=1e-9,
        max_iterations=50, damping=1e-6,
    )  # fmt: skip
    assert result.converged and result.position_error_m < 1e-9
    assert counting.calls <= 6, counting.calls  # Gauss–Newton near a solution


def test_the_descent_gives_up_when_it_stalls_and_stays_within_limits(arm: ArmMagnet) -> None:
    far = np.array([3.0, 0.0, 0.5])  # 3 m from the base: out of reach
    counting = CountingArm(arm)
    result = descend(
        counting, far, np.array([0.0, 0.0, -1.0]), arm.q_home_rad, position_tol_m=1e-6,
        heading_tol_rad=1e-6, max_iterations=200, stall_iterations=4,
    )  # fmt: skip
    assert not result.converged and result.position_error_m > 1.0
    assert counting.calls < 50, counting.calls
    assert arm.within_limits(result.q_rad)
    unlimited = CountingArm(arm)
    descend(
        unlimited, far, np.array([0.0, 0.0, -1.0]), arm.q_home_rad, position_tol_m=1e-6,
        heading_tol_rad=1e-6, max_iterations=200,
    )  # fmt: skip
    assert unlimited.calls == 200


def test_the_descent_turns_an_opposite_dipole_around(arm: ArmMagnet) -> None:
    """Target dipole antipodal to the seed's: the great-circle residual is undefined there."""
    q = arm.q_home_rad + np.array([0.1, -0.2, 0.3, -0.1, 0.2, 0.0])
    pose = arm.magnet_pose(q)
    result = solve_magnet_ik(arm, pose.position_m, -pose.dipole, q, extra_seeds=0)
    assert result.converged, result
    assert arm.magnet_pose(result.q_rad).dipole @ -pose.dipole > np.cos(1e-6)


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
