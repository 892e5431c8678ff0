"""Gating of operator commands by the singularity metric w and the workspace limits.

A command (a jog of the target, or a new target pose) is judged *before* it reaches the
controller: the arm configuration that would hold the new target is predicted by iterating the
controller's own linearized step from the current configuration (so the prediction follows the
branch the controller would follow), w = sqrt(det(B Bᵀ)) is computed there, and the command is
refused when w would fall below the threshold, unless it raises w (moving away from a
singularity must stay possible). Targets outside the scene's workspace (the tank's box, or the
stomach's lumen with room for the capsule: :mod:`sim.workspace`), magnets inside the tank or the
patient's body, configurations beyond the joint limits, magnets closer than a minimum
distance, and non-finite or oversized deltas are refused too. Every decision says why, with w
now and w predicted.

Pure functions: the same inputs give the same decision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.system import system_jacobians
from sim.controller.capsule_controller import constrained_joint_step, heading_step
from sim.controller.lsq import singularity_metric
from sim.frames import capsule_frame, rotation_from_vector
from sim.params import Params
from sim.workspace import StomachWorkspace, TankWorkspace


class JogKind(StrEnum):
    """What a jog moves: the capsule's position or its heading."""

    POSITION = "position"
    HEADING = "heading"


class JogFrame(StrEnum):
    """The axes a jog's delta is expressed in."""

    WORLD = "world"
    """The world frame (the arm's base frame, z up)."""
    CAPSULE = "capsule"
    """The capsule's frame (:mod:`sim.frames`): z along its heading, x horizontal."""


class GateCode(StrEnum):
    """Why a command was accepted or refused."""

    OK = "ok"
    NON_FINITE = "non_finite"
    OVERSIZED = "oversized"
    OUT_OF_TANK = "out_of_tank"
    TOO_CLOSE = "too_close"
    JOINT_LIMIT = "joint_limit"
    NO_SOLUTION = "no_solution"
    SINGULAR = "gate"


@dataclass(frozen=True)
class GateLimits:
    """Thresholds of the gate.

    Attributes:
        w_threshold: Refuse commands predicted to end below this w (nondimensional B, eq. 34).
        max_position_step_m: Largest position jog accepted [m].
        max_heading_step_rad: Largest heading jog accepted [rad].
        min_magnet_distance_m: Smallest ‖p‖ allowed at the predicted configuration [m].
        tank_margin_m: Targets keep this far from the tank's walls, floor and surface [m].
        magnet_clearance_m: The magnet's centre stays this far above the tank's top [m].
        joint_margin_rad: Predicted joints stay this far inside their limits [rad].
        workspace: The scene's workspace checks (:mod:`sim.workspace`, e.g. from
            :func:`sim.scene.scene_setup`); None = the tank of the parameters, with the margins
            above.
    """

    w_threshold: float = 2.0
    max_position_step_m: float = 0.02
    max_heading_step_rad: float = math.radians(30.0)
    min_magnet_distance_m: float = 0.15
    tank_margin_m: float = 0.012
    magnet_clearance_m: float = 0.02
    joint_margin_rad: float = 0.05
    workspace: TankWorkspace | StomachWorkspace | None = None


@dataclass(frozen=True)
class HoldingPrediction:
    """The arm configuration predicted to hold a target.

    Attributes:
        q_rad: Predicted joint angles [rad].
        converged: Force balance and heading (or its best reachable value) were reached.
        w: w at ``q_rad``.
        w_min_along: Smallest w met on the way there.
        force_error_n: Remaining ‖f‖ [N] at ``q_rad``.
        heading_error_rad: Remaining heading error [rad].
        p_norm_m: ‖p‖ at ``q_rad`` [m].
    """

    q_rad: np.ndarray
    converged: bool
    w: float
    w_min_along: float
    force_error_n: float
    heading_error_rad: float
    p_norm_m: float


@dataclass(frozen=True)
class GateDecision:
    """A gate verdict, with what a person needs to understand it."""

    accepted: bool
    code: GateCode
    reason: str | None
    w_now: float | None
    w_predicted: float | None
    target_position_m: np.ndarray | None
    target_heading: np.ndarray | None
    q_predicted_rad: np.ndarray | None = None


def w_at(arm: ArmMagnet, params: Params, q_rad: np.ndarray, capsule_m: np.ndarray) -> float:
    """w = sqrt(det(B Bᵀ)) on the nondimensional force rows at (q, p_c)."""
    return singularity_metric(system_jacobians(arm, params, q_rad, capsule_m).j_fa_nondim[:3])


def predict_holding_configuration(
    arm: ArmMagnet,
    params: Params,
    q_rad: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    iterations: int = 60,
    r_step_rad: float = 0.08,
    heading_step_rad: float = math.radians(3.0),
) -> HoldingPrediction:
    """Iterate the linearized inverse (the controller's step, zero total force wanted)."""
    f_w = params.capsule.apparent_weight_vector_n
    w_inv = np.ones(6) if weights is None else 1.0 / np.asarray(weights, dtype=float)
    tol_f = 1e-3 * params.capsule.apparent_weight_n
    target_m = np.asarray(target_m, dtype=float)
    heading = np.asarray(heading, dtype=float)

    def evaluate(q: np.ndarray):
        jac = system_jacobians(arm, params, q, target_m)
        force = jac.f_m_n + f_w  # the aligned force of eq. (8), already in the linearization
        f_err = math.sqrt(float(force @ force))
        h_err = math.acos(min(1.0, max(-1.0, float(jac.h_hat @ heading))))
        return jac, singularity_metric(jac.j_fa_nondim[:3]), force, f_err, h_err

    q = np.asarray(q_rad, dtype=float).copy()
    w_min = math.inf
    stalled = 0
    for _ in range(iterations):
        jac, w, force, f_err, h_err = evaluate(q)
        w_min = min(w_min, w)
        if f_err < tol_f and h_err < 1e-3:
            return HoldingPrediction(q, True, w, w_min, f_err, h_err, _length(jac.p_m))
        dq, _ = constrained_joint_step(
            jac, -force, heading_step(jac.h_hat, heading, heading_step_rad), w_inv, r_step_rad
        )
        q = q + dq
        stalled = stalled + 1 if _length(dq) < 1e-7 else 0
        if stalled >= 3:
            break
    jac, w, _, f_err, h_err = evaluate(q)
    # Heading may be given up near a singularity (the paper's point); force may not.
    converged = f_err < 10 * tol_f
    return HoldingPrediction(q, converged, w, min(w_min, w), f_err, h_err, _length(jac.p_m))


def _length(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def jogged_target(
    kind: JogKind,
    frame: JogFrame,
    delta: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The target after a jog: a position delta [m] or a heading rotation vector [rad]."""
    axes = capsule_frame(heading) if frame is JogFrame.CAPSULE else np.eye(3)
    world_delta = axes @ np.asarray(delta, dtype=float)
    if kind is JogKind.POSITION:
        return target_m + world_delta, heading
    new_heading = rotation_from_vector(world_delta) @ heading
    return target_m, new_heading / np.linalg.norm(new_heading)


def _refuse(code: GateCode, reason: str, w_now: float | None, w_pred: float | None) -> GateDecision:
    return GateDecision(False, code, reason, w_now, w_pred, None, None)


def gate_target(
    arm: ArmMagnet,
    params: Params,
    limits: GateLimits,
    q_rad: np.ndarray,
    capsule_estimate_m: np.ndarray,
    new_target_m: np.ndarray,
    new_heading: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    q_start_rad: np.ndarray | None = None,
) -> GateDecision:
    """Judge a new target pose; see the module docstring.

    ``q_start_rad``: where the prediction's iteration starts (default ``q_rad``), e.g. the
    configuration predicted for the current target, which a small jog's holding
    configuration is close to; ``w_now`` is always taken at ``q_rad``.
    """
    w_now = w_at(arm, params, q_rad, capsule_estimate_m)
    q0 = q_rad if q_start_rad is None else q_start_rad
    return _judge_target(arm, params, limits, q0, new_target_m, new_heading, w_now, weights)


def _judge_target(arm, params, limits, q_rad, new_target_m, new_heading, w_now, weights):
    new_target_m = np.asarray(new_target_m, dtype=float)
    new_heading = np.asarray(new_heading, dtype=float)
    if new_target_m.shape != (3,) or new_heading.shape != (3,):
        return _refuse(
            GateCode.NON_FINITE, "target position and heading must be 3-vectors", w_now, None
        )
    if not (np.isfinite(new_target_m).all() and np.isfinite(new_heading).all()):
        return _refuse(GateCode.NON_FINITE, "target contains NaN or infinity", w_now, None)
    h_norm = float(np.linalg.norm(new_heading))
    if h_norm < 1e-6:
        return _refuse(GateCode.NON_FINITE, "target heading has zero length", w_now, None)
    new_heading = new_heading / h_norm
    space = limits.workspace or TankWorkspace(
        params, limits.tank_margin_m, limits.magnet_clearance_m
    )
    if (outside := space.check_target(new_target_m)) is not None:
        return _refuse(GateCode.OUT_OF_TANK, outside.reason, w_now, None)
    pred = predict_holding_configuration(
        arm, params, q_rad, new_target_m, new_heading, weights=weights
    )
    w_pred = pred.w
    if not pred.converged:
        return _refuse(
            GateCode.NO_SOLUTION,
            f"no arm configuration found that holds the target (force error "
            f"{pred.force_error_n * 1e3:.2f} mN)",
            w_now,
            w_pred,
        )
    if not arm.within_limits(pred.q_rad, limits.joint_margin_rad):
        bad = [
            i
            for i, x in enumerate(pred.q_rad)
            if x < arm.q_lower_rad[i] + limits.joint_margin_rad
            or x > arm.q_upper_rad[i] - limits.joint_margin_rad
        ]
        return _refuse(
            GateCode.JOINT_LIMIT,
            f"holding the target needs joints {bad} beyond their limits",
            w_now,
            w_pred,
        )
    magnet = arm.magnet_pose(pred.q_rad).position_m
    if pred.p_norm_m < limits.min_magnet_distance_m:
        return _refuse(
            GateCode.TOO_CLOSE,
            f"magnet would be {pred.p_norm_m * 1e3:.0f} mm from the capsule "
            f"(minimum {limits.min_magnet_distance_m * 1e3:.0f} mm)",
            w_now,
            w_pred,
        )
    if (inside := space.check_magnet(magnet)) is not None:
        return _refuse(GateCode.TOO_CLOSE, inside.reason, w_now, w_pred)
    w_gate = min(w_pred, pred.w_min_along)
    if w_gate < limits.w_threshold and w_pred <= w_now:
        return _refuse(
            GateCode.SINGULAR,
            f"would drive w to {w_gate:.2f}, below the threshold {limits.w_threshold:.2f} "
            f"(now {w_now:.2f}): force control would be lost near an arm singularity",
            w_now,
            w_pred,
        )
    return GateDecision(
        True, GateCode.OK, None, w_now, w_pred, new_target_m, new_heading, pred.q_rad
    )


def gate_jog(
    arm: ArmMagnet,
    params: Params,
    limits: GateLimits,
    q_rad: np.ndarray,
    capsule_estimate_m: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
    kind: JogKind,
    frame: JogFrame,
    delta: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    q_start_rad: np.ndarray | None = None,
) -> GateDecision:
    """Judge a jog of the current target; see :func:`gate_target`."""
    w_now = w_at(arm, params, q_rad, capsule_estimate_m)
    delta = np.asarray(delta, dtype=float)
    if delta.shape != (3,):
        return _refuse(GateCode.NON_FINITE, "delta must be a 3-vector", w_now, None)
    if not np.isfinite(delta).all():
        return _refuse(GateCode.NON_FINITE, "delta contains NaN or infinity", w_now, None)
    size = float(np.linalg.norm(delta))
    if kind is JogKind.POSITION and size > limits.max_position_step_m:
        return _refuse(
            GateCode.OVERSIZED,
            f"position jog of {size * 1e3:.1f} mm exceeds "
            f"{limits.max_position_step_m * 1e3:.0f} mm",
            w_now,
            None,
        )
    if kind is JogKind.HEADING and size > limits.max_heading_step_rad:
        return _refuse(
            GateCode.OVERSIZED,
            f"heading jog of {math.degrees(size):.1f}° exceeds "
            f"{math.degrees(limits.max_heading_step_rad):.0f}°",
            w_now,
            None,
        )
    new_p, new_h = jogged_target(
        kind, frame, delta, np.asarray(target_m, float), np.asarray(heading, float)
    )
    q0 = q_rad if q_start_rad is None else q_start_rad
    return _judge_target(arm, params, limits, q0, new_p, new_h, w_now, weights)
