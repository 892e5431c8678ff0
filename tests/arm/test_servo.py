"""The joint servo respects speed and position limits between control updates."""

from __future__ import annotations

import numpy as np

from sim.arm.servo import JointServo


def test_reaches_a_near_command_within_one_period(arm) -> None:
    servo = JointServo(arm, arm.q_home_rad, control_period_s=0.04)
    goal = arm.q_home_rad + 0.01
    servo.command(goal)
    for _ in range(40):
        servo.advance(0.001)
    np.testing.assert_allclose(servo.q_rad, goal)
    assert not servo.moving


def test_never_exceeds_speed_limits(arm) -> None:
    servo = JointServo(arm, arm.q_home_rad, control_period_s=0.04)
    servo.command(arm.q_home_rad + 1.0)
    q_prev = servo.q_rad.copy()
    for _ in range(40):
        servo.advance(0.001)
        q = servo.q_rad
        assert (np.abs(q - q_prev) <= arm.qd_max_rad_s * 0.001 + 1e-12).all()
        q_prev = q


def test_clamps_commands_to_position_limits(arm) -> None:
    servo = JointServo(arm, arm.q_home_rad, control_period_s=0.04)
    servo.command(np.full(6, 100.0))
    for _ in range(10_000):
        servo.advance(0.001)
    np.testing.assert_allclose(servo.q_rad, arm.q_upper_rad)


def test_hold_stops_at_once(arm) -> None:
    servo = JointServo(arm, arm.q_home_rad, control_period_s=0.04)
    servo.command(arm.q_home_rad + 0.5)
    servo.advance(0.005)
    servo.hold()
    q = servo.q_rad.copy()
    servo.advance(0.01)
    np.testing.assert_allclose(servo.q_rad, q)
