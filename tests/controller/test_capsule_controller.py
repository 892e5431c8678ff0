"""One control tick: the constrained step's guarantees, on the real arm and dipole model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.arm.ik import solve_magnet_ik
from sim.controller.capsule_controller import CapsuleController, ControllerConfig, heading_step
from sim.errors import OutOfRangeError, ShapeError
from sim.magnetics.dipole import equilibrium_distance


@pytest.fixture(scope="module")
def hover(arm, params):
    centre = np.asarray(params.scene.tank_center_m)
    d = equilibrium_distance(26.2, 0.126, params.capsule.apparent_weight_n)
    return solve_magnet_ik(arm, centre + [0, 0, d], np.array([0.0, 0, -1])).q_rad, centre


def test_hovering_at_target_asks_for_nothing(arm, params, hover) -> None:
    q, centre = hover
    ctl = CapsuleController(arm, params)
    step = ctl.step(q, centre, np.zeros(3), centre, np.array([0.0, 0, -1]))
    # The IK leaves ~1e-6 of force imbalance: the answer is a step 1e5 times below the bound.
    assert np.linalg.norm(step.dq_rad) < 1e-5
    assert step.w > 10 and not step.heading_sacrificed


def test_step_meets_the_force_change_within_the_bound(arm, params, hover) -> None:
    q, centre = hover
    cfg = ControllerConfig()
    ctl = CapsuleController(arm, params, cfg)
    rng = np.random.default_rng(0)
    unconstrained = 0
    for _ in range(50):
        err = rng.normal(size=3) * 0.002
        step = ctl.step(
            q, centre - err, np.zeros(3), centre, np.array([0.0, 0, -1]), integrate=False
        )
        assert np.linalg.norm(step.dq_rad) <= cfg.r_step_rad * (1 + 1e-9)
        if step.status.name == "UNCONSTRAINED":
            unconstrained += 1
            assert step.force_residual_n < 1e-9
        assert (np.abs(step.dq_rad) <= arm.qd_max_rad_s / cfg.control_rate_hz + 1e-12).all()
    # Seeds 0–19 (AMD EPYC): 15–27 of the 50 steps unconstrained; the bound is 2× the worst.
    assert unconstrained >= 7  # the force equality was checked, not skipped every time


def test_weighted_joint_is_held_back(arm, params, hover) -> None:
    q, centre = hover
    h = np.array([0.0, math.sin(0.3), -math.cos(0.3)])
    free = CapsuleController(arm, params).step(q, centre, np.zeros(3), centre, h)
    heavy = CapsuleController(arm, params, ControllerConfig(weights=(1, 1, 1, 20, 1, 1)))
    held = heavy.step(q, centre, np.zeros(3), centre, h)
    assert abs(held.dq_rad[3]) * 20 <= ControllerConfig().r_step_rad * (1 + 1e-9)
    assert abs(held.dq_rad[3]) < abs(free.dq_rad[3]) or abs(free.dq_rad[3]) < 1e-6


def test_heading_step_caps_the_angle() -> None:
    a, b = np.array([0.0, 0, -1]), np.array([1.0, 0, 0])
    d = heading_step(a, b, math.radians(2))
    assert np.linalg.norm(d) == pytest.approx(math.radians(2))
    assert abs(d @ a) < 1e-12
    assert np.linalg.norm(heading_step(a, a, 0.1)) == 0
    assert np.linalg.norm(heading_step(a, -a, 0.1)) == pytest.approx(0.1)


def test_bad_configuration_and_inputs() -> None:
    with pytest.raises(OutOfRangeError):
        ControllerConfig(weights=(1, 1, 1, 0, 1, 1))
    with pytest.raises(OutOfRangeError):
        ControllerConfig(control_rate_hz=float("nan"))


def test_bad_vectors_raise(arm, params, hover) -> None:
    q, centre = hover
    with pytest.raises(ShapeError):
        CapsuleController(arm, params).step(q, centre[:2], np.zeros(3), centre, centre)
