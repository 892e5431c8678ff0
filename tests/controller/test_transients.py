"""The reference's transients: a velocity step raises Kd for a while, a turning heading target
lowers λ; a still or steadily moving reference changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.arm.system import system_jacobians
from sim.controller.capsule_controller import CapsuleController, ControllerConfig
from sim.controller.transients import (
    HEADING_MOVING_HOLD_S,
    VELOCITY_TRANSIENT_S,
    ReferenceTransients,
)
from sim.magnetics.dipole import aligned_heading

T = 0.04


def _ticks(seconds: float) -> int:
    return math.ceil(seconds / T - 1e-9)


def test_a_velocity_step_holds_for_its_window_and_a_steady_one_never_triggers() -> None:
    tr = ReferenceTransients()
    assert [tr.velocity_step(None, T) for _ in range(10)] == [False] * 10
    v = np.array([0.008, 0.0, 0.0])
    active = [tr.velocity_step(v, T) for _ in range(40)]
    assert active == [True] * _ticks(VELOCITY_TRANSIENT_S) + [False] * (
        40 - _ticks(VELOCITY_TRANSIENT_S)
    )
    corner = np.array([0.0, 0.008, 0.0])
    assert tr.velocity_step(corner, T) and tr.velocity_step(corner, T)
    tr.reset()
    assert not tr.velocity_step(corner, T)  # no previous reference: no step


def test_a_heading_jog_counts_as_moving_a_slow_drift_does_not() -> None:
    tr = ReferenceTransients()
    down = np.array([0.0, 0.0, -1.0])
    assert not tr.heading_moving(down, T) and not tr.heading_moving(down, T)
    jog = np.array([math.sin(math.radians(6.0)), 0.0, -math.cos(math.radians(6.0))])
    active = [tr.heading_moving(jog, T) for _ in range(30)]
    n = _ticks(HEADING_MOVING_HOLD_S)
    assert active == [True] * n + [False] * (30 - n)
    tr.reset()
    slow = [  # 0.25°/s, half the threshold
        np.array([math.sin(a), 0.0, -math.cos(a)]) for a in np.radians(0.25 * T * np.arange(50))
    ]
    assert not any(tr.heading_moving(h, T) for h in slow)


def test_the_d_term_uses_the_transient_gain_after_a_step_only(params, arm) -> None:
    cfg = ControllerConfig(kd_n_s_m=0.005, kd_transient_n_s_m=0.01, derivative_filter_s=0.0)
    ctl = CapsuleController(arm, params, cfg)
    p = np.array([0.0, 0.0, 0.1])
    zero = np.zeros(3)
    assert np.allclose(ctl.wanted_force(p, zero, p, False, zero), 0.0)
    v = np.array([0.008, 0.0, 0.0])
    # On the target, at rest, no integral: f = Kd · v_target, Kd the transient's at the step...
    assert ctl.wanted_force(p, zero, p, False, v) == pytest.approx(0.01 * v)
    for _ in range(_ticks(VELOCITY_TRANSIENT_S) - 1):
        assert ctl.wanted_force(p, zero, p, False, v) == pytest.approx(0.01 * v)
    # ... and the steady one once the window has passed.
    assert ctl.wanted_force(p, zero, p, False, v) == pytest.approx(0.005 * v)
    paper = CapsuleController(arm, params, ControllerConfig(derivative_filter_s=0.0))
    paper.wanted_force(p, zero, p, False, zero)
    assert paper.wanted_force(p, zero, p, False, v) == pytest.approx(0.01 * v)  # Kd = 0.01


def test_closed_loop_steps_with_the_moving_damping_only_while_the_target_turns(params, arm) -> None:
    q = arm.q_home_rad
    p = arm.magnet_pose(q).position_m + np.array([0.0, 0.0, -0.2])
    jac = system_jacobians(arm, params, q, p)
    h0 = jac.h_hat
    f = jac.f_m_n + params.capsule.apparent_weight_vector_n
    turned = aligned_heading(np.array([0.05, 0.0, -1.0]), np.array([0.0, 0.0, -1.0]))

    def controller(damping: float, moving: float | None = None) -> CapsuleController:
        cfg = ControllerConfig(heading_damping=damping, heading_damping_moving=moving)
        return CapsuleController(arm, params, cfg)

    scheduled, still, low = controller(0.25, 0.14), controller(0.25), controller(0.14)
    ticks = [h0, h0] + [turned] * (_ticks(HEADING_MOVING_HOLD_S) + 1)
    moving_flags = [False, False] + [True] * _ticks(HEADING_MOVING_HOLD_S) + [False]
    for target, moving in zip(ticks, moving_flags, strict=True):
        dq = [
            c.joint_step(q, jac, f, target, heading_estimate=h0).dq_rad
            for c in (scheduled, still, low)
        ]
        assert np.array_equal(dq[0], dq[2] if moving else dq[1])
        if moving:
            assert np.abs(dq[2] - dq[1]).max() > 1e-6  # the two dampings differ here
