"""The gate: one rule on one basis (predicted vs predicted), the prediction is the controller."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.arm.ik import solve_magnet_ik
from sim.controller.capsule_controller import CapsuleController
from sim.gate import (
    GateBasis,
    GateCode,
    GateLimits,
    HoldPlan,
    JogFrame,
    JogKind,
    NoticeKind,
    Predictor,
    Watchdog,
    check_reference,
    judge_jog,
    judge_target,
    predict_holding_configuration,
    predict_path,
    raises_w,
    w_at,
)
from sim.magnetics.dipole import aligned_force, aligned_heading, equilibrium_distance
from sim.scenario.maneuvers import ManeuverName, hold

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def controller(arm, params) -> CapsuleController:
    return CapsuleController(arm, params)


@pytest.fixture(scope="module")
def predictor(controller) -> Predictor:
    return Predictor(controller)


@pytest.fixture(scope="module")
def hover(arm, params, controller):
    """The basis at the tank centre, capsule pointing down, held by the controller."""
    centre = np.asarray(params.scene.tank_center_m)
    d = equilibrium_distance(26.2, 0.126, params.capsule.apparent_weight_n)
    q = solve_magnet_ik(arm, centre + [0, 0, d], DOWN).q_rad
    pred = predict_path(controller, q, centre, centre, DOWN)
    return GateBasis(pred.q_rad, centre, pred.w), centre


def tilt(deg: float, axis: int = 0) -> np.ndarray:
    """A heading rotation vector of ``deg`` about a world axis."""
    v = np.zeros(3)
    v[axis] = math.radians(deg)
    return v


def test_prediction_balances_force_and_reaches_heading(arm, params, hover) -> None:
    basis, centre = hover
    target = centre + [0.01, -0.02, 0.015]
    heading = np.array([0.3, 0.0, -1.0]) / math.hypot(0.3, 1.0)
    pred = predict_holding_configuration(arm, params, basis.q_rad, target, heading)
    assert pred.converged
    pose = arm.magnet_pose(pred.q_rad)
    p = target - pose.position_m
    f = aligned_force(p, pose.dipole, 26.2, 0.126) + params.capsule.apparent_weight_vector_n
    assert np.linalg.norm(f) < 1e-6
    assert aligned_heading(p, pose.dipole) @ heading > math.cos(math.radians(0.5))
    # Its w is the w of that configuration, computed independently.
    assert pred.w == pytest.approx(w_at(arm, params, pred.q_rad, target), rel=1e-9)


def test_the_prediction_is_the_controller_settings_and_all(arm, params, hover) -> None:
    """The prediction iterates the controller's own step: other settings, another way."""
    basis, centre = hover
    h = np.array([0.0, math.sin(math.radians(20)), -math.cos(math.radians(20))])
    default = predict_path(CapsuleController(arm, params), basis.q_rad, centre, centre, h)
    slow = CapsuleController(arm, params)
    slow.reconfigure(r_rad_s=math.radians(20.0))
    paced = predict_path(slow, basis.q_rad, centre, centre, h)
    # r bounds ‖δq‖ per tick: the way takes longer at 20 °/s than at 90 °/s.
    steps = np.linalg.norm(np.diff(paced.q_path_rad, axis=0), axis=1)
    bound = math.radians(20.0) / 25.0
    assert steps.max() <= bound * (1 + 1e-9)
    assert np.linalg.norm(np.diff(default.q_path_rad, axis=0), axis=1).max() > 1.5 * bound
    assert paced.ticks > default.ticks + 10
    # Joint locking: with the margin that puts a joint at its limit, the prediction keeps it.
    locked = CapsuleController(arm, params)
    lo = arm.q_lower_rad.copy()
    margin = float(basis.q_rad[0] - lo[0]) - 1e-3  # joint 0 sits just inside its limit
    locked.reconfigure(joint_margin_rad=margin)
    away = centre + [0.0, 0.01, 0.0]
    pred = predict_path(locked, basis.q_rad, centre, away, DOWN)
    assert (pred.q_path_rad[:, 0] >= lo[0] + margin - 1e-9).all()


def test_the_way_is_covered_not_only_the_end(hover, predictor) -> None:
    """A threshold between the lowest w on the way and the end's w refuses the motion."""
    basis, centre = hover
    h = np.array([0.0, math.sin(math.radians(30)), -math.cos(math.radians(30))])
    pred = predict_path(predictor.controller, basis.q_rad, centre, centre, h)
    assert pred.w_min_along < pred.w < basis.w_hold, (pred.w_min_along, pred.w)
    limits = GateLimits(w_threshold=0.5 * (pred.w_min_along + pred.w))
    d = judge_target(predictor, limits, basis, centre, h)
    assert not d.accepted and d.code is GateCode.SINGULAR and "on the way" in d.reason
    assert d.w_along == pytest.approx(pred.w_min_along) and d.w_predicted == pytest.approx(pred.w)
    assert d.w_hold == basis.w_hold


def test_jogs_toward_the_singularity_are_refused_and_back_accepted(hover, predictor) -> None:
    """Tilting the heading toward horizontal +y drives w down (found by scanning); each jog is
    judged from the previous one's prediction (predicted against predicted)."""
    basis, centre = hover
    limits = GateLimits(w_threshold=8.0)
    heading = DOWN.copy()
    decisions = []
    for _ in range(12):
        d = judge_jog(
            predictor, limits, basis, centre, heading, JogKind.HEADING, JogFrame.WORLD, tilt(10)
        )
        decisions.append(d)
        if not d.accepted:
            break
        basis = GateBasis(d.q_predicted_rad, centre, d.w_predicted)
        heading = d.target_heading
    refused = decisions[-1]
    assert not refused.accepted, [x.w_predicted for x in decisions]
    assert refused.code is GateCode.SINGULAR and len(decisions) >= 4
    assert refused.w_gate < limits.w_threshold <= refused.w_hold
    assert f"{refused.w_gate:.2f}" in refused.reason and "threshold" in refused.reason
    assert all(d.accepted and d.w_gate >= limits.w_threshold for d in decisions[:-1])
    back = judge_jog(
        predictor, limits, basis, centre, heading, JogKind.HEADING, JogFrame.WORLD, tilt(-10)
    )
    assert back.accepted and back.w_predicted > basis.w_hold


def test_below_the_threshold_only_motions_that_raise_w_pass(hover, predictor, arm, params) -> None:
    """With every w below the threshold, a jog passes exactly when its predicted end is above
    the current target's predicted w: checked on w computed independently at both ends."""
    basis, centre = hover
    tilted = np.array([0.0, math.sin(math.radians(40)), -math.cos(math.radians(40))])
    start = predict_path(predictor.controller, basis.q_rad, centre, centre, tilted)
    here = GateBasis(start.q_rad, centre, start.w)
    limits = GateLimits(w_threshold=1000.0)
    toward = judge_jog(
        predictor, limits, here, centre, tilted, JogKind.HEADING, JogFrame.WORLD, tilt(5)
    )
    away = judge_jog(
        predictor, limits, here, centre, tilted, JogKind.HEADING, JogFrame.WORLD, tilt(-5)
    )
    w_start = w_at(arm, params, start.q_rad, centre)
    w_toward = w_at(arm, params, toward.q_predicted_rad, centre)
    w_away = w_at(arm, params, away.q_predicted_rad, centre)
    assert w_away > w_start > w_toward  # the geometry: back toward down raises w
    assert away.accepted and away.code is GateCode.OK
    assert not toward.accepted and toward.code is GateCode.SINGULAR
    # In a violation, the same: only the raising one.
    hot = judge_jog(
        predictor, GateLimits(), here, centre, tilted, JogKind.HEADING, JogFrame.WORLD, tilt(5),
        violation=True,
    )  # fmt: skip
    assert not hot.accepted and hot.code is GateCode.VIOLATION


def test_decisions_are_deterministic(hover, predictor) -> None:
    basis, centre = hover
    args = (predictor, GateLimits(), basis, centre, DOWN)
    a = judge_jog(*args, JogKind.POSITION, JogFrame.CAPSULE, np.array([0.002, 0, 0.001]))
    b = judge_jog(*args, JogKind.POSITION, JogFrame.CAPSULE, np.array([0.002, 0, 0.001]))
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
def test_bad_deltas_are_refused_with_a_reason(hover, predictor, kind, delta, code) -> None:
    basis, centre = hover
    d = judge_jog(
        predictor, GateLimits(), basis, centre, DOWN, kind, JogFrame.WORLD,
        np.array(delta, dtype=float), w_now=12.0,
    )  # fmt: skip
    assert not d.accepted and d.code is code and d.reason
    assert d.w_now == 12.0 and d.w_hold == basis.w_hold and d.w_predicted is None


def test_workspace_limits(hover, predictor) -> None:
    basis, centre = hover
    outside = judge_target(predictor, GateLimits(), basis, centre + [0, 0, -0.07], DOWN)
    assert outside.code is GateCode.OUT_OF_TANK and "tank" in outside.reason
    near = judge_target(predictor, GateLimits(min_magnet_distance_m=0.3), basis, centre, DOWN)
    assert near.code is GateCode.TOO_CLOSE and "mm" in near.reason
    joints = judge_target(predictor, GateLimits(joint_margin_rad=3.0), basis, centre, DOWN)
    assert joints.code is GateCode.JOINT_LIMIT
    fine = judge_target(predictor, replace(GateLimits()), basis, centre, DOWN)
    assert fine.accepted and fine.code is GateCode.OK


def test_a_reference_is_refused_at_its_first_bad_point(hover, predictor) -> None:
    """A heading turn to horizontal −y: refused with the time, position and w where it first
    crosses the threshold, none of it before."""
    basis, centre = hover
    turn = hold(ManeuverName.HEADING, centre, DOWN, 20.0, heading_end=np.array([0.0, -1, 0]))
    ok, first = check_reference(predictor, GateLimits(), basis, turn.reference, 20.0)
    assert ok.accepted and first is not None and first.accepted
    w_low = ok.w_along
    assert w_low < 0.5 * basis.w_hold
    limits = GateLimits(w_threshold=0.5 * (w_low + basis.w_hold))
    bad, _ = check_reference(predictor, limits, basis, turn.reference, 20.0)
    assert not bad.accepted and bad.code is GateCode.SINGULAR
    t_bad = float(bad.reason.split("t = ")[1].split(" s")[0])
    assert 0.0 < t_bad < 20.0 and "position [" in bad.reason
    # Every sample before it passes: judged alone, the reference just before is accepted.
    early, _ = check_reference(predictor, limits, basis, turn.reference, max(t_bad - 0.4, 0.2))
    assert early.accepted


def test_hold_plan_dates_the_prediction(hover, predictor) -> None:
    basis, centre = hover
    pred = predict_path(predictor.controller, basis.q_rad, centre, centre + [0, 0.01, 0], DOWN)
    plan = HoldPlan(pred, t0_s=10.0, period_s=0.04)
    np.testing.assert_array_equal(plan.basis(10.0).q_rad, pred.q_path_rad[0])
    np.testing.assert_array_equal(plan.basis(10.2).q_rad, pred.q_path_rad[5])
    np.testing.assert_array_equal(plan.basis(10.2).capsule_m, pred.p_path_m[5])
    np.testing.assert_array_equal(plan.basis(1e6).q_rad, pred.q_rad)
    assert not plan.settled(10.2) and plan.settled(10.0 + 0.04 * pred.ticks)
    assert plan.w_hold == pred.w


def test_watchdog_fires_after_its_delay_and_clears() -> None:
    dog = Watchdog(0.2)
    assert dog.update(0.0, 5.0, 4.0) is None
    assert dog.update(0.04, 3.0, 4.0) is None  # below, for 0 s
    assert dog.update(0.2, 3.0, 4.0) is None and not dog.active  # 0.16 s
    notice = dog.update(0.28, 3.9, 4.0)  # 0.24 s
    assert notice is not None and notice.kind is NoticeKind.GATE_VIOLATION and dog.active
    assert dog.update(0.32, 3.0, 4.0) is None and dog.active
    cleared = dog.update(0.36, 4.1, 4.0)
    assert cleared is not None and cleared.kind is NoticeKind.GATE_CLEARED and not dog.active
    assert dog.update(0.4, 3.0, 4.0) is None and dog.update(0.56, 3.0, 4.0) is None


def test_a_way_that_dips_no_lower_than_holding_still_raises_w(hover, predictor) -> None:
    """The rule's exception from a rebased basis: a way that dips below where it starts still
    raises w when holding the current target from there would dip as low (its end above
    ``w_hold``); lower than both, it does not."""
    basis, centre = hover
    way = predict_path(predictor.controller, basis.q_rad, centre, centre, DOWN)

    def dipping(w_end: float, w_min: float):
        return replace(way, w=w_end, w_start=10.0, w_min_along=w_min)

    w_hold = 11.0
    assert raises_w(dipping(12.0, 9.9), w_hold)  # within the 2 % tolerance of its start
    assert not raises_w(dipping(12.0, 8.0), w_hold)  # dips 20 % below its start ...
    assert raises_w(dipping(12.0, 8.0), w_hold, w_still_min=8.0)  # ... as holding still would
    assert not raises_w(dipping(12.0, 7.0), w_hold, w_still_min=8.0)  # lower than that
    assert not raises_w(dipping(10.5, 9.9), w_hold, w_still_min=8.0)  # its end is not higher


def test_the_basis_is_the_real_arm_once_it_has_left_the_prediction() -> None:
    """Near the hover the arm follows its prediction (basis = prediction); once it has left
    it by more than ``rebase_rad`` (here set to 0: any noise), the next motion is predicted
    from the real joints and the capsule's estimate, with the same ``w_hold``, and so is the
    way of holding the current target (``w_still_min``: a motion is compared with it)."""
    from dataclasses import replace

    from sim.simulation import Simulation

    sim = Simulation()
    for _ in range(25 * 8):
        sim.step_control()
    predicted = sim._hold.basis(sim.t_s)  # the prediction alone
    basis = sim.gate_basis()
    deviation = float(np.abs(sim.servo.q_rad - predicted.q_rad).max())
    assert 0.0 < deviation <= sim.config.gate.rebase_rad
    np.testing.assert_array_equal(basis.q_rad, predicted.q_rad)
    sim.reconfigure(gate=replace(sim.config.gate, rebase_rad=0.0))  # re-predicted from here
    sim.step_control()  # ... and left by a tick's noise
    real = sim.gate_basis()
    np.testing.assert_array_equal(real.q_rad, sim.servo.q_rad)
    np.testing.assert_array_equal(real.capsule_m, sim.ekf.position_m)
    # Holding still from there: the current target's way from the real arm, predicted anew.
    still = sim.predictor.predict(
        sim.config.gate, sim.servo.q_rad, sim.ekf.position_m, sim.target_position_m,
        sim.target_heading,
    )  # fmt: skip
    assert real.w_hold == sim.gate_basis().w_hold == sim.w_hold
    assert real.w_still_min == still.w_min_along
    assert math.isinf(predicted.w_still_min)  # on the prediction's own way: no new prediction


def test_the_way_sampling_is_numpys_linspace() -> None:
    from sim.gate import MAGNET_WAY_SAMPLES, way_ticks

    rng = np.random.default_rng(3)
    for n in [0, 1, 2, 10, 11, 12, 13, 37, 250, *rng.integers(0, 400, 40).tolist()]:
        lowest = int(rng.integers(0, n + 1))
        k = min(n + 1, MAGNET_WAY_SAMPLES)
        ref = np.unique(np.append(np.linspace(0, n, k).round().astype(int), lowest))
        assert way_ticks(n, lowest) == ref.tolist(), n
