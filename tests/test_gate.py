"""The command gate: refusals near the wrist singularity, workspace limits, determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.arm.ik import solve_magnet_ik
from sim.gate import (
    GateCode,
    GateLimits,
    JogFrame,
    JogKind,
    gate_jog,
    gate_target,
    predict_holding_configuration,
)
from sim.magnetics.dipole import aligned_force, aligned_heading, equilibrium_distance


@pytest.fixture(scope="module")
def hover(arm, params):
    """The levitation configuration at the tank centre, capsule pointing down."""
    centre = np.asarray(params.scene.tank_center_m)
    d = equilibrium_distance(26.2, 0.126, params.capsule.apparent_weight_n)
    q = solve_magnet_ik(arm, centre + [0, 0, d], np.array([0.0, 0.0, -1.0])).q_rad
    return q, centre


def test_prediction_balances_force_and_reaches_heading(arm, params, hover) -> None:
    q, centre = hover
    target = centre + [0.01, -0.02, 0.015]
    heading = np.array([0.3, 0.0, -1.0]) / math.hypot(0.3, 1.0)
    pred = predict_holding_configuration(arm, params, q, target, heading)
    assert pred.converged
    pose = arm.magnet_pose(pred.q_rad)
    p = target - pose.position_m
    f = aligned_force(p, pose.dipole, 26.2, 0.126) + params.capsule.apparent_weight_vector_n
    assert np.linalg.norm(f) < 1e-6
    assert aligned_heading(p, pose.dipole) @ heading > math.cos(math.radians(0.1))


def test_jog_series_toward_the_wrist_singularity_is_refused_and_away_accepted(
    arm, params, hover
) -> None:
    """Tilting the heading toward horizontal +y drives w from ~36 to ~0.5 (found by scanning)."""
    q, centre = hover
    limits = GateLimits(w_threshold=2.0)
    heading = np.array([0.0, 0.0, -1.0])
    step = np.array([math.radians(10.0), 0.0, 0.0])  # rotation about +x tilts −z toward +y
    decisions = []
    for _ in range(9):
        d = gate_jog(
            arm, params, limits, q, centre, centre, heading, JogKind.HEADING, JogFrame.WORLD, step
        )
        decisions.append(d)
        if not d.accepted:
            break
        q, heading = d.q_predicted_rad, d.target_heading
    refused = decisions[-1]
    assert not refused.accepted, [x.w_predicted for x in decisions]
    assert refused.code is GateCode.SINGULAR
    assert refused.w_predicted < limits.w_threshold <= refused.w_now
    assert "threshold" in refused.reason and f"{refused.w_predicted:.2f}" in refused.reason
    assert all(d.accepted for d in decisions[:-1]) and len(decisions) >= 5
    back = gate_jog(
        arm, params, limits, q, centre, centre, heading, JogKind.HEADING, JogFrame.WORLD, -step
    )
    assert back.accepted and back.w_predicted > back.w_now


def test_commands_that_raise_w_pass_even_below_threshold(arm, params, hover) -> None:
    q, centre = hover
    low = GateLimits(w_threshold=1000.0)  # everything is "below threshold"
    up = gate_jog(
        arm, params, low, q, centre, centre, np.array([0.0, 0, -1]), JogKind.HEADING,
        JogFrame.WORLD, np.array([0.0, math.radians(5), 0.0]),
    )  # fmt: skip
    assert up.accepted == (up.w_predicted > up.w_now)
    assert up.w_now is not None and up.w_predicted is not None


def test_decisions_are_deterministic(arm, params, hover) -> None:
    q, centre = hover
    args = (arm, params, GateLimits(), q, centre, centre, np.array([0.0, 0, -1]))
    a = gate_jog(*args, JogKind.POSITION, JogFrame.CAPSULE, np.array([0.002, 0, 0.001]))
    b = gate_jog(*args, JogKind.POSITION, JogFrame.CAPSULE, np.array([0.002, 0, 0.001]))
    assert a.accepted and b.accepted
    assert a.w_predicted == b.w_predicted
    np.testing.assert_array_equal(a.q_predicted_rad, b.q_predicted_rad)


@pytest.mark.parametrize(
    ("kind", "delta", "code"),
    [
        (JogKind.POSITION, [np.nan, 0, 0], GateCode.NON_FINITE),
        (JogKind.POSITION, [0, 0, np.inf], GateCode.NON_FINITE),
        (JogKind.POSITION, [0.05, 0, 0], GateCode.OVERSIZED),
        (JogKind.HEADING, [0, 1.0, 0], GateCode.OVERSIZED),
        (JogKind.POSITION, [0, 0], GateCode.NON_FINITE),
    ],
)
def test_bad_deltas_are_refused_with_a_reason(arm, params, hover, kind, delta, code) -> None:
    q, centre = hover
    d = gate_jog(
        arm, params, GateLimits(), q, centre, centre, np.array([0.0, 0, -1]), kind,
        JogFrame.WORLD, np.array(delta, dtype=float),
    )  # fmt: skip
    assert not d.accepted and d.code is code and d.reason
    assert d.w_now is not None and d.w_now > 10 and d.w_predicted is None  # every decision has w


def test_workspace_limits(arm, params, hover) -> None:
    q, centre = hover
    down = np.array([0.0, 0.0, -1.0])
    outside = gate_target(arm, params, GateLimits(), q, centre, centre + [0, 0, -0.07], down)
    assert outside.code is GateCode.OUT_OF_TANK and "tank" in outside.reason
    near = gate_target(arm, params, GateLimits(min_magnet_distance_m=0.3), q, centre, centre, down)
    assert near.code is GateCode.TOO_CLOSE and "mm" in near.reason
    joints = gate_target(arm, params, GateLimits(joint_margin_rad=3.0), q, centre, centre, down)
    assert joints.code is GateCode.JOINT_LIMIT
    fine = gate_target(arm, params, replace(GateLimits()), q, centre, centre, down)
    assert fine.accepted and fine.code is GateCode.OK


def test_starting_from_the_previous_prediction_gives_the_same_verdict(arm, params, hover) -> None:
    q, centre = hover
    down = np.array([0.0, 0, -1])
    first = gate_target(arm, params, GateLimits(), q, centre, centre + [0.002, 0, 0], down)
    jog = np.array([0.0, 0.001, 0.0])
    cold = gate_jog(
        arm, params, GateLimits(), q, centre, first.target_position_m, down, JogKind.POSITION,
        JogFrame.WORLD, jog,
    )  # fmt: skip
    warm = gate_jog(
        arm, params, GateLimits(), q, centre, first.target_position_m, down, JogKind.POSITION,
        JogFrame.WORLD, jog, q_start_rad=first.q_predicted_rad,
    )  # fmt: skip
    assert cold.accepted and warm.accepted
    assert warm.w_now == cold.w_now  # w now is always at the arm's joints
    assert abs(warm.w_predicted - cold.w_predicted) < 1e-2 * cold.w_predicted
    assert np.abs(warm.q_predicted_rad - cold.q_predicted_rad).max() < 1e-2
