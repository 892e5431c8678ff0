"""Inverse kinematics of the arm–magnet system: joints for a wanted magnet position and dipole.

Five task coordinates (position, dipole direction; spin about the dipole is free), solved by
damped least squares on J_A with joint limits enforced by clamping, from several seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.arm.model import ArmMagnet
from sim.validation import unit_vector3, vector3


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
    arm: ArmMagnet,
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
        result = _descend(
            arm, target_p, target_m, q0, position_tol_m, heading_tol_rad, max_iterations
        )
        if result.converged:
            return result
        if best is None or _score(result) < _score(best):
            best = result
    assert best is not None  # at least one seed always runs
    return best


def _score(r: IKResult) -> float:
    return r.position_error_m / 0.01 + r.heading_error_rad


def _descend(
    arm: ArmMagnet,
    target_p: np.ndarray,
    target_m: np.ndarray,
    q0: np.ndarray,
    p_tol: float,
    h_tol: float,
    iterations: int,
) -> IKResult:
    q = np.clip(np.asarray(q0, dtype=float), arm.q_lower_rad, arm.q_upper_rad)
    damping = 1e-4
    p_err = h_err = np.inf
    for _ in range(iterations):
        pose, jac = arm.pose_and_actuator_jacobian(q)
        dp = target_p - pose.position_m
        # Heading residual along the great circle, expressed as a tangent vector at m̂_a.
        cos = float(np.clip(pose.dipole @ target_m, -1.0, 1.0))
        h_err = float(np.arccos(cos))
        tangent = target_m - cos * pose.dipole
        t_norm = np.linalg.norm(tangent)
        dm = tangent * (h_err / t_norm) if t_norm > 1e-12 else np.zeros(3)
        if h_err > np.pi - 1e-6:  # antipodal: any tangent direction works
            dm = np.cross(pose.dipole, [1.0, 0.0, 0.0])
            if np.linalg.norm(dm) < 0.5:
                dm = np.cross(pose.dipole, [0.0, 1.0, 0.0])
        p_err = float(np.linalg.norm(dp))
        if p_err < p_tol and h_err < h_tol:
            return IKResult(q, True, p_err, h_err)
        # Scale position rows by 1/0.1 m so metres and radians weigh alike.
        err = np.concatenate([dp / 0.1, dm])
        j = jac.copy()
        j[:3] /= 0.1
        step = j.T @ np.linalg.solve(j @ j.T + damping * np.eye(6), err)
        norm = np.linalg.norm(step)
        if norm > 0.5:
            step *= 0.5 / norm
        q = np.clip(q + step, arm.q_lower_rad, arm.q_upper_rad)
    return IKResult(q, p_err < p_tol and h_err < h_tol, p_err, h_err)


def solve_magnet_pose_ik(
    arm: ArmMagnet,
    position_m: np.ndarray,
    rotation: np.ndarray,
    q_seed_rad: np.ndarray | None = None,
    *,
    tol: float = 1e-8,
    max_iterations: int = 300,
) -> IKResult:
    """Joint angles for a full magnet pose (position and rotation, spin about the dipole too).

    The five-DOF task leaves the spin about the dipole free; fixing it picks a point on the
    arm's self-motion, which decides the arm's posture at a wrist singularity.
    """
    import pinocchio as pin

    target = pin.SE3(np.asarray(rotation, dtype=float), vector3("position_m", position_m))
    q = arm.q_home_rad.copy() if q_seed_rad is None else arm.check_q(q_seed_rad).copy()
    err = np.full(6, np.inf)
    for _ in range(max_iterations):
        pin.framesForwardKinematics(arm.model, arm.data, q)
        current = arm.data.oMf[arm.magnet_frame_id]
        err = pin.log6(current.actInv(target)).vector
        if np.linalg.norm(err) < tol:
            break
        jac = pin.computeFrameJacobian(arm.model, arm.data, q, arm.magnet_frame_id, pin.LOCAL)
        step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), err)
        norm = np.linalg.norm(step)
        if norm > 0.3:
            step *= 0.3 / norm
        q = np.clip(q + step, arm.q_lower_rad, arm.q_upper_rad)
    pose = arm.magnet_pose(q)
    p_err = float(np.linalg.norm(pose.position_m - target.translation))
    h_err = float(np.arccos(np.clip(pose.dipole @ target.rotation[:, 2], -1.0, 1.0)))
    return IKResult(q, bool(np.linalg.norm(err) < 1e-6), p_err, h_err)
