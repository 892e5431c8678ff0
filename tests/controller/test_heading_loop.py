"""The closed-loop heading law: the paper's step when there is no error, an integral that learns a
mismatch, does not wind up while heading is given up, and keeps off the capsule's roll."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.controller.capsule_controller import CapsuleController, ControllerConfig
from sim.controller.heading_loop import HeadingLoop, HeadingLoopGains, rotate, rotation_vector
from sim.errors import OutOfRangeError, ShapeError
from sim.scenario.presets import hover_configuration
from tests.conftest import random_unit

T = 0.04
DOWN = np.array([0.0, 0.0, -1.0])


def test_rotation_vector_and_rotate_are_inverse() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = random_unit(rng), random_unit(rng)
        rho = rotation_vector(a, b)
        assert abs(float(rho @ a)) < 1e-12 and abs(float(rho @ b)) < 1e-12
        assert np.linalg.norm(rho) == pytest.approx(math.acos(np.clip(a @ b, -1, 1)), abs=1e-12)
        np.testing.assert_allclose(rotate(a, rho), b, atol=1e-12)


def tilted(angle_rad: float) -> np.ndarray:
    return np.array([math.sin(angle_rad), 0.0, -math.cos(angle_rad)])


def test_without_error_the_reference_is_the_target() -> None:
    loop = HeadingLoop()
    for _ in range(100):
        ref, err = loop.reference(DOWN, DOWN, T, integrate=True)
        assert err == 0.0
        np.testing.assert_array_equal(ref, DOWN)


def test_integral_aims_the_field_past_the_target_until_the_error_is_gone() -> None:
    """A plant that points 3° short of every field heading: the loop learns to aim 3° beyond."""
    loop = HeadingLoop(HeadingLoopGains(ki_per_s=1.0))
    target = tilted(math.radians(20.0))
    field = target.copy()
    errors = []
    for _ in range(25 * 10):
        capsule = rotate(field, np.array([0.0, math.radians(-3.0), 0.0]))  # the mismatch
        field, err = loop.reference(capsule, target, T, integrate=True)
        errors.append(math.degrees(err))
    assert errors[0] == pytest.approx(3.0, abs=1e-9)
    assert errors[-1] < 0.05
    assert math.degrees(np.linalg.norm(loop.integral_rad)) == pytest.approx(3.0, abs=0.05)
    assert np.mean(np.diff(errors) <= 1e-12) == 1.0  # no overshoot: it shrinks monotonically


def test_integral_does_not_wind_up_while_heading_is_given_up_and_is_bounded() -> None:
    loop = HeadingLoop(HeadingLoopGains(ki_per_s=1.0))
    off = tilted(math.radians(10.0))
    for _ in range(50):
        loop.reference(off, DOWN, T, integrate=False)  # heading given up
    assert np.linalg.norm(loop.integral_rad) == 0.0
    loop.reference(off, DOWN, T, integrate=True)
    # The error it sees is clipped, and the integral is bounded.
    gains = loop.gains
    grown = np.linalg.norm(loop.integral_rad)
    assert grown == pytest.approx(gains.ki_per_s * T * gains.error_clip_rad)
    for _ in range(5000):
        loop.reference(off, DOWN, T, integrate=True)
    assert np.linalg.norm(loop.integral_rad) == pytest.approx(gains.integral_limit_rad)
    loop.reset()
    assert np.linalg.norm(loop.integral_rad) == 0.0


def test_integral_has_no_roll_component() -> None:
    loop = HeadingLoop(HeadingLoopGains(ki_per_s=5.0))
    rng = np.random.default_rng(1)
    target = random_unit(rng)
    for _ in range(100):
        est = rotate(target, rng.normal(0.0, 0.02, 3))
        loop.reference(est, target, T, integrate=True)
        assert abs(float(loop.integral_rad @ target)) < 1e-12


def test_bad_gains_are_refused() -> None:
    with pytest.raises(OutOfRangeError) as info:
        HeadingLoopGains(ki_per_s=-1.0)
    assert info.value.argument == "ki_per_s"
    with pytest.raises(OutOfRangeError):
        ControllerConfig(heading_loop="fast")


def test_controller_step_uses_the_estimate_only_when_given(arm, params) -> None:
    q = hover_configuration(arm, params)
    p = np.asarray(params.scene.tank_center_m, dtype=float)
    ctrl = CapsuleController(arm, params, ControllerConfig())
    open_loop = ctrl.step(q, p, np.zeros(3), p, DOWN)
    assert open_loop.heading_error_estimate_rad is None
    np.testing.assert_array_equal(open_loop.heading_reference, DOWN)
    ctrl.reset()
    est = tilted(math.radians(2.0))
    closed = ctrl.step(q, p, np.zeros(3), p, DOWN, heading_estimate=est)
    assert closed.heading_error_estimate_rad == pytest.approx(math.radians(2.0))
    # The aim moved past the target, away from the estimate.
    assert float(closed.heading_reference @ est) < float(DOWN @ est)
    with pytest.raises(ShapeError):
        ctrl.step(q, p, np.zeros(3), p, DOWN, heading_estimate=np.zeros(2))
