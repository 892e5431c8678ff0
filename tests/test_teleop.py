"""Rate control and the fixture (sim/teleop.py) on the real gate, in process."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.errors import OutOfRangeError
from sim.frames import rotation_from_vector
from sim.gate import JogFrame
from sim.simulation import Simulation
from sim.teleop import LimitedBy, SpeedLimits, driver_axes, twist_to_world
from sim.teleop_metrics import at_45_degrees, slide, stomach_wall_run, w_boundary_run
from tests.conftest import random_unit


@pytest.fixture(scope="module")
def hover() -> Simulation:
    sim = Simulation()
    for _ in range(30):
        sim.step_control()
    return sim


def test_driver_axes_are_forward_right_up_on_random_headings() -> None:
    rng = np.random.default_rng(3)
    for h in random_unit(rng, 50):
        axes = driver_axes(h)
        assert axes.T @ axes == pytest.approx(np.eye(3), abs=1e-12)
        assert axes[:, 0] == pytest.approx(h)
        assert abs(axes[2, 1]) < 1e-12  # right is horizontal
        assert axes[2, 2] >= -1e-12  # up never points down
        # forward, right, up is left-handed: forward × right = −up.
        assert np.cross(axes[:, 0], axes[:, 1]) == pytest.approx(-axes[:, 2], abs=1e-12)


def test_capsule_frame_pitch_tips_up_and_yaw_turns_right() -> None:
    h = np.array([1.0, 0.0, 0.0])  # horizontal along +x: right is −y, up is +z
    _, pitch = twist_to_world(JogFrame.CAPSULE, np.zeros(3), np.array([0.0, 0.1, 0.0]), h)
    assert (rotation_from_vector(pitch) @ h)[2] > 0.09
    _, yaw = twist_to_world(JogFrame.CAPSULE, np.zeros(3), np.array([0.0, 0.0, 0.1]), h)
    assert (rotation_from_vector(yaw) @ h)[1] < -0.09
    _, roll = twist_to_world(JogFrame.CAPSULE, np.zeros(3), np.array([0.3, 0.0, 0.0]), h)
    assert roll == pytest.approx(np.zeros(3))
    v, _ = twist_to_world(JogFrame.CAPSULE, np.array([0.01, 0.02, 0.03]), np.zeros(3), h)
    assert v == pytest.approx([0.01, -0.02, 0.03])


def test_speed_limits_are_checked() -> None:
    with pytest.raises(OutOfRangeError):
        SpeedLimits(linear_m_s=0.5)
    with pytest.raises(OutOfRangeError):
        SpeedLimits(angular_rad_s=0.0)


def test_into_the_tank_wall_at_45_degrees_the_target_slides() -> None:
    """The tank's +x wall: the tangential half of the command is applied whole, nothing of
    the normal half, and the target stays inside."""
    sim = Simulation()
    for _ in range(10):
        sim.step_control()
    ws = sim.config.gate.workspace
    wall_x = ws.hi[0] - ws.margin_m
    sim.gate_target(np.array([wall_x - 0.002, 0.0, -0.2]), sim.target_heading)
    for _ in range(20):
        sim.step_control()
    v = at_45_degrees([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], sim.config.teleop.linear_m_s)
    result = slide(sim, v, 40, LimitedBy.WORKSPACE)
    assert result.limited_periods >= 30
    assert result.tangential_ratio == pytest.approx(1.0, abs=1e-6)
    assert result.normal_fraction <= 0.01
    assert sim.target_position_m[0] <= wall_x + 1e-9
    assert sim.teleop.normal == pytest.approx([1.0, 0.0, 0.0])


def test_into_the_stomach_wall_at_45_degrees_the_target_slides() -> None:
    result = stomach_wall_run(periods=60)
    assert result.limited_periods >= 40
    assert result.tangential_ratio >= 0.6
    assert result.travelled_m > 0.5 * 60 * 0.04 * 0.01 / math.sqrt(2)


def test_into_the_w_boundary_at_45_degrees_the_target_slides_and_nothing_crosses() -> None:
    """The iso-w boundary (the tank, threshold 0.9 × the hover's w), commanded at 45° into it:
    at most 1 % of the commanded normal speed gets through, at least 60 % of the tangential.
    (Projected on the whole 5-D gradient, whose heading part dominates, ≈ 35 % got through.)"""
    result = w_boundary_run(periods=150)
    assert result.normal_fraction <= 0.01
    # Seeds 0–19 (AMD EPYC): limited 96–108 periods, travelled 35–39 mm, tangential 0.93–1.0
    # (0.51–0.78 before a motion was compared with holding still from the real arm: the
    # periods the fixture held were those where even holding still dipped on its way); the
    # other bounds are 2× the worst, the tangential one the claim itself (1.5× under the worst).
    assert result.limited_periods >= 47
    assert result.tangential_ratio >= 0.6
    assert result.travelled_m > 0.017


def test_straight_into_the_w_boundary_the_target_holds_and_the_heading_does_not_turn() -> None:
    """A pure translation into the iso-w boundary: once the gate limits it the target no longer
    moves along the normal, and the fixture turns no heading the operator did not command."""
    sim = Simulation()
    for _ in range(30):
        sim.step_control()
    sim.reconfigure(gate=replace(sim.config.gate, w_threshold=0.9 * sim.w_hold))
    heading0 = sim.target_heading.copy()
    v = np.array([-sim.config.teleop.linear_m_s, 0.0, 0.0])
    normals = []
    for _ in range(120):
        step = sim.gate_twist(JogFrame.WORLD, v, np.zeros(3))
        sim.step_control()
        if step.limited_by is LimitedBy.GATE and step.normal is not None:
            normals.append(max(0.0, float(step.applied_linear_m_s @ step.normal)))
    assert len(normals) >= 20
    assert max(normals) <= 0.01 * sim.config.teleop.linear_m_s
    assert sim.target_heading == pytest.approx(heading0, abs=1e-12)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    ratio=st.floats(0.7, 0.9),
    twists=st.lists(
        st.tuples(
            st.lists(st.floats(-0.012, 0.012), min_size=3, max_size=3),
            st.lists(st.floats(-0.6, 0.6), min_size=3, max_size=3),
            st.sampled_from(list(JogFrame)),
            st.integers(1, 6),
        ),
        min_size=1,
        max_size=5,
    ),
)
def test_random_twists_never_commit_a_target_below_the_threshold(
    hover: Simulation, ratio: float, twists
) -> None:
    """Random twist streams (both frames, up to and past the speed limits) at thresholds of
    0.7–0.9 × the hover's w on the distorted field: every target the fixture commits is
    predicted to hold at or above the threshold, or raised w; the target stays in the tank."""
    sim = hover
    sim.reset()
    for _ in range(25):
        sim.step_control()
    w_home = sim.w_hold
    sim.reconfigure(gate=replace(sim.config.gate, w_threshold=ratio * w_home))
    ws = sim.config.gate.workspace
    try:
        for linear, angular, frame, periods in twists:
            for _ in range(periods):
                w_before = sim.w_hold
                step = sim.gate_twist(frame, np.array(linear), np.array(angular))
                if step.moved:
                    assert sim.w_hold >= sim.config.gate.w_threshold or sim.w_hold > w_before
                else:
                    assert sim.w_hold == w_before
                assert ws.check_target(sim.target_position_m) is None
                assert np.linalg.norm(step.applied_linear_m_s) <= 0.01 * (1 + 1e-9)
                sim.step_control()
    finally:
        sim.reconfigure(gate=replace(sim.config.gate, w_threshold=2.0))
