"""Inverse kinematics of the arm–magnet system: joints for a wanted magnet position and dipole.

Five task coordinates (position, dipole direction; spin about the dipole is free), solved by
damped least squares on J_A with joint limits enforced by clamping. :func:`descend` is the one
descent (residual, row scale, step clip, clamping); :func:`solve_magnet_ik` runs it from
several seeds, and the jfa map's sweep (:mod:`sim.analysis.ik_sweep`) runs it from solved
neighbours, giving up when it stalls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.validation import unit_vector3, vector3


class Kinematics(Protocol):
    """What IK needs of an arm (:class:`sim.arm.model.ArmMagnet` has it; the model builds its
    home with this module, so the module does not import it)."""

    q_lower_rad: np.ndarray
    q_upper_rad: np.ndarray
    q_home_rad: np.ndarray

    def check_q(self, q: object) -> np.ndarray: ...

    def pose_and_actuator_jacobian(self, q: np.ndarray) -> tuple: ...


ROW_SCALE_M = 0.1
"""The position rows of the residual and of J_A are divided by this [m], so that metres and
radians weigh alike."""
MAX_STEP_RAD = 0.5
"""A descent step longer than this (joint-space norm) [rad] is shortened to it."""
DAMPING = 1e-4
"""Default damping of the least-squares step (robust from far seeds)."""


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_magnet_ik`.

    Attributes:
        q_rad: Best joint angles found [rad] (within limits).
        converged: Whether both tolerances were met.
        position_error_m: Remaining ‖p_a − p_wanted‖ [m].
        heading_error_rad: Remaining angle between m̂_a and the wanted dipole [rad].
    """

    q_rad: np.ndarray
    converged: bool
    position_error_m: float
    heading_error_rad: float


def solve_magnet_ik(
    arm: Kinematics,
    position_m: np.ndarray,
    dipole: np.ndarray,
    q_seed_rad: np.ndarray | None = None,
    *,
    position_tol_m: float = 1e-6,
    heading_tol_rad: float = 1e-6,
    max_iterations: int = 200,
    extra_seeds: int = 8,
    seed: int = 0,
) -> IKResult:
    """Joint angles placing the magnet centre at ``position_m`` with its dipole along ``dipole``.

    Tries ``q_seed_rad`` (default: the home configuration) first, then ``extra_seeds`` random
    configurations drawn with ``seed``; returns the first converged result, else the best one.
    """
    target_p = vector3("position_m", position_m)
    target_m = unit_vector3("dipole", dipole)
    seeds = [arm.q_home_rad if q_seed_rad is None else arm.check_q(q_seed_rad)]
    rng = np.random.default_rng(seed)
    lo = np.maximum(arm.q_lower_rad, -np.pi)
    hi = np.minimum(arm.q_upper_rad, np.pi)
    seeds += [rng.uniform(lo, hi) for _ in range(extra_seeds)]
    best: IKResult | None = None
    for q0 in seeds:
        result = descend(
            arm,
            target_p,
            target_m,
            q0,
            position_tol_m=position_tol_m,
            heading_tol_rad=heading_tol_rad,
            max_iterations=max_iterations,
        )
        if result.converged:
            return result
        if best is None or _score(result) < _score(best):
            best = result
    assert best is not None  # at least one seed always runs
    return best


def _score(r: IKResult) -> float:
    return r.position_error_m / 0.01 + r.heading_error_rad


def descend(
    arm: Kinematics,
    target_p: np.ndarray,
    target_m: np.ndarray,
    q0: np.ndarray,
    *,
    position_tol_m: float,
    heading_tol_rad: float,
    max_iterations: int,
    damping: float = DAMPING,
    stall_iterations: int | None = None,
) -> IKResult:
    """Damped Gauss–Newton from ``q0`` toward a magnet position [m] and unit dipole.

    The residual is the position error (divided by :data:`ROW_SCALE_M`) and the heading error
    along the great circle, as a tangent vector at m̂_a; each step
    Jᵀ (J Jᵀ + damping·I)⁻¹ e is shortened to :data:`MAX_STEP_RAD` and the joints are clamped
    to their limits. No input checks (hot path): callers pass a 3-vector and a unit vector.

    Args:
        damping: Of the step; smaller converges faster near a solution (the map's sweep
            starts at a neighbour's solution), larger is steadier from far seeds.
        stall_iterations: Give up after this many steps without a 0.1 % gain in the score
            ‖Δp‖/ROW_SCALE_M + heading error (None: run ``max_iterations``).
    """
    lo, hi = arm.q_lower_rad, arm.q_upper_rad
    q = np.clip(np.asarray(q0, dtype=float), lo, hi)
    eye = damping * np.eye(6)
    p_err = h_err = math.inf
    best, stall = math.inf, 0
    for _ in range(max_iterations):
        pose, jac = arm.pose_and_actuator_jacobian(q)
        dp = target_p - pose.position_m
        m = pose.dipole
        cos = min(1.0, max(-1.0, float(m @ target_m)))
        h_err = math.acos(cos)
        p_err = math.sqrt(float(dp @ dp))
        if p_err < position_tol_m and h_err < heading_tol_rad:
            return IKResult(q, True, p_err, h_err)
        if stall_iterations is not None:
            score = p_err / ROW_SCALE_M + h_err
            if score < 0.999 * best:
                best, stall = score, 0
            else:
                stall += 1
                if stall >= stall_iterations:
                    break
        err = np.concatenate([dp / ROW_SCALE_M, _heading_residual(m, target_m, cos, h_err)])
        jac[:3] /= ROW_SCALE_M  # a fresh array per call
        step = jac.T @ np.linalg.solve(jac @ jac.T + eye, err)
        norm = math.sqrt(float(step @ step))
        if norm > MAX_STEP_RAD:
            step *= MAX_STEP_RAD / norm
        q = np.clip(q + step, lo, hi)
    return IKResult(q, p_err < position_tol_m and h_err < heading_tol_rad, p_err, h_err)


def _heading_residual(m: np.ndarray, target_m: np.ndarray, cos: float, angle: float) -> np.ndarray:
    """The rotation taking m̂_a to the target along the great circle, as a tangent vector at
    m̂_a of length ``angle`` [rad]; any tangent direction when they are (nearly) opposite."""
    if angle < math.pi - 1e-6:
        tangent = target_m - cos * m
        t_norm = math.sqrt(float(tangent @ tangent))
        return tangent * (angle / t_norm) if t_norm > 1e-12 else np.zeros(3)
    side = np.cross(m, [1.0, 0.0, 0.0])
    if float(side @ side) < 0.25:
        side = np.cross(m, [0.0, 1.0, 0.0])
    return side
