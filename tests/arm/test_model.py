"""Arm–magnet kinematics: Jacobians against central differences on seeded random configurations."""

from __future__ import annotations

import numpy as np
import pytest

from sim.arm.model import ArmMagnet
from sim.arm.system import system_jacobians
from sim.errors import NonFiniteError, ShapeError
from sim.magnetics.dipole import actuation_map
from sim.params import Params

N_CONFIGS = 200
STEP_RAD = 1e-6


def random_q(arm: ArmMagnet, rng: np.random.Generator) -> np.ndarray:
    lo = np.maximum(arm.q_lower_rad, -np.pi)
    hi = np.minimum(arm.q_upper_rad, np.pi)
    return rng.uniform(lo, hi)


def fd_columns(fun, q: np.ndarray) -> np.ndarray:
    cols = []
    for i in range(q.size):
        d = np.zeros(q.size)
        d[i] = STEP_RAD
        cols.append((fun(q + d) - fun(q - d)) / (2 * STEP_RAD))
    return np.stack(cols, axis=1)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_magnet_sits_on_the_last_joint_axis(arm: ArmMagnet, params: Params) -> None:
    rng = np.random.default_rng(0)
    flange = arm.model.getFrameId(params.arm.flange_frame)
    import pinocchio as pin

    for _ in range(20):
        q = random_q(arm, rng)
        pose = arm.magnet_pose(q)
        pin.framesForwardKinematics(arm.model, arm.data, q)
        f = arm.data.oMf[flange]
        joint = arm.data.oMi[arm.model.frames[flange].parentJoint]
        axis = joint.rotation[:, 1]  # UR5 wrist_3 turns about its y axis
        np.testing.assert_allclose(pose.dipole, axis, atol=1e-12)
        offset = pose.position_m - f.translation
        np.testing.assert_allclose(offset, params.actuator.flange_to_center_m * axis, atol=1e-12)


def test_robot_jacobian_matches_finite_differences(arm: ArmMagnet) -> None:
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = random_q(arm, rng)
        jac = arm.robot_jacobian(q)
        fd_p = fd_columns(lambda x: arm.magnet_pose(x).position_m, q)
        worst = max(worst, rel(jac[:3], fd_p))
        # Angular rows: ω from the rotation's derivative, Ṙ Rᵀ = S(ω).
        rot = arm.magnet_pose(q).rotation
        fd_r = fd_columns(lambda x: arm.magnet_pose(x).rotation.ravel(), q)
        omega = []
        for i in range(arm.n_joints):
            s = fd_r[:, i].reshape(3, 3) @ rot.T
            omega.append([s[2, 1], s[0, 2], s[1, 0]])
        worst = max(worst, rel(jac[3:], np.array(omega).T))
    assert worst <= 1e-6


def test_actuator_jacobian_matches_finite_differences(arm: ArmMagnet) -> None:
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = random_q(arm, rng)
        jac = arm.actuator_jacobian(q)

        def pose_vec(x: np.ndarray) -> np.ndarray:
            pose = arm.magnet_pose(x)
            return np.concatenate([pose.position_m, pose.dipole])

        worst = max(worst, rel(jac, fd_columns(pose_vec, q)))
        m = arm.magnet_pose(q).dipole
        assert np.abs(m @ jac[3:]).max() < 1e-12  # δm̂_a stays tangent to the sphere
    assert worst <= 1e-6


def test_system_jacobian_matches_finite_differences(arm: ArmMagnet, params: Params) -> None:
    rng = np.random.default_rng(3)
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    fw = params.capsule.apparent_weight_vector_n
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = random_q(arm, rng)
        pose = arm.magnet_pose(q)
        # Capsule 0.15–0.35 m from the magnet in a random direction.
        d = rng.normal(size=3)
        p_c = pose.position_m + d / np.linalg.norm(d) * rng.uniform(0.15, 0.35)
        sj = system_jacobians(arm, params, q, p_c)

        def fh(x: np.ndarray, p_c: np.ndarray = p_c) -> np.ndarray:
            pz = arm.magnet_pose(x)
            f, h = actuation_map(p_c - pz.position_m, pz.dipole, ma, mc, fw)
            return np.concatenate([f, h])

        fd = fd_columns(fh, q)
        worst = max(worst, rel(sj.j_fa[:3], fd[:3]), rel(sj.j_fa[3:], fd[3:]))
        # Eqs. (17)–(18): J̃_FA = J̃_F blkdiag(−I, I) J̃_A.
        r = np.linalg.norm(sj.p_m)
        jf_nd = np.diag([1 / sj.f_m_norm_n] * 3 + [1] * 3) @ sj.j_f @ np.diag([r] * 3 + [1] * 3)
        ja_nd = np.diag([1 / r] * 3 + [1] * 3) @ sj.j_a
        expected = jf_nd @ np.diag([-1.0] * 3 + [1.0] * 3) @ ja_nd
        np.testing.assert_allclose(sj.j_fa_nondim, expected, rtol=1e-10, atol=1e-12)
    assert worst <= 1e-6


def test_limits_come_from_the_urdf(arm: ArmMagnet) -> None:
    assert arm.q_lower_rad.shape == (6,)
    np.testing.assert_allclose(arm.q_upper_rad[2], np.pi)  # elbow ±π in the URDF
    np.testing.assert_allclose(arm.qd_max_rad_s, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert arm.within_limits(arm.q_home_rad)
    assert not arm.within_limits(np.array([0, 0, 3.5, 0, 0, 0]))


@pytest.mark.parametrize(
    ("q", "error"),
    [([0, 0, 0], ShapeError), ([0, 0, 0, 0, 0, np.nan], NonFiniteError), ("q", ShapeError)],
)
def test_bad_joint_vectors_raise_typed_errors(arm: ArmMagnet, q, error) -> None:
    with pytest.raises(error) as info:
        arm.magnet_pose(q)
    assert info.value.argument == "q"
