"""The whole system's Jacobian J_FA: joint steps to changes of total force and field heading.

Eq. (13): J_FA = J_F · blkdiag(−I, I) · J_A, with J_F evaluated at p = p_c − p_a(q) and the
arm's m̂_a(q). Eqs. (17)–(18) give its nondimensional form J̃_FA, whose force rows are the B of
the singularity metric w = sqrt(det(B Bᵀ)) (eq. 34).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.arm.model import ArmMagnet, MagnetPose
from sim.magnetics.dipole import gamma, linearization_single
from sim.params import Params
from sim.validation import vector3

#: blkdiag(−I, I) of eq. (13) as column signs of J_A's rows: moving the magnet by δp_a moves
#: p = p_c − p_a by −δp_a.
_SIGNS = np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0])[:, None]


@dataclass(frozen=True, slots=True)
class SystemJacobians:
    """Everything one linearization at (q, p_c) yields.

    Attributes:
        pose: Magnet pose at q.
        p_m: Relative position p = p_c − p_a [m].
        j_f: J_F (6×6), eq. (10).
        j_a: J_A (6×6), eq. (3).
        j_fa: J_FA (6×6), eq. (13): rows (f [N], ĥ), columns joints [rad].
        f_m_norm_n: ‖f_m‖ [N], the scale of the nondimensional force rows.
        f_m_n: The aligned magnetic force f_m (eq. 8) [N].
        h_hat: The aligned field heading ĥ (eq. 7).
    """

    pose: MagnetPose
    p_m: np.ndarray
    j_f: np.ndarray
    j_a: np.ndarray
    j_fa: np.ndarray
    f_m_norm_n: float
    f_m_n: np.ndarray
    h_hat: np.ndarray

    @property
    def j_fa_nondim(self) -> np.ndarray:
        """J̃_FA (6×6), eq. (18): force rows divided by ‖f_m‖, position rows of J_A divided by
        ‖p‖ (so the same J_F columns multiplied by ‖p‖ cancel). Its force rows are the B of
        w = sqrt(det(B Bᵀ)), eq. (34)."""
        inv = 1.0 / self.f_m_norm_n
        return self.j_fa * np.array([inv, inv, inv, 1.0, 1.0, 1.0])[:, None]


def system_jacobians(
    arm: ArmMagnet, params: Params, q_rad: np.ndarray, capsule_position_m: np.ndarray
) -> SystemJacobians:
    """Linearize the arm–magnet–capsule system at joint angles ``q_rad`` and capsule ``p_c``."""
    p_c = vector3("capsule_position_m", capsule_position_m)
    pose, j_a = arm.pose_and_actuator_jacobian(q_rad)
    p = p_c - pose.position_m
    g0 = gamma(params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2)
    j_f, f_m, h_hat = linearization_single(p, pose.dipole, g0)
    j_fa = j_f @ (_SIGNS * j_a)
    f_norm = math.sqrt(f_m.dot(f_m))
    return SystemJacobians(pose, p, j_f, j_a, j_fa, f_norm, f_m, h_hat)
