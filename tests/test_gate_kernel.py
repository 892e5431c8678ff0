"""The compiled prediction is the Python one: kinematics vs pinocchio, the LAPACK-free solver
vs the controller's kernel, whole predicted ways vs :func:`sim.gate.predict_path`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.arm.registry import ArmName
from sim.controller.capsule_controller import CapsuleController
from sim.controller.lsq_kernel import solve_core
from sim.gate import predict_path
from sim.gate_kernel import CompiledPredictor, arm_pose_jacobian, solve_small, sym_eig3
from sim.scenario.presets import hover_configuration
from tests.arms import arm_of, random_q

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def compiled(arm, params) -> CompiledPredictor:
    return CompiledPredictor(arm, params)


def test_kinematics_match_pinocchio(arm, compiled) -> None:
    rng = np.random.default_rng(0)
    for q in rng.uniform(arm.q_lower_rad, arm.q_upper_rad, size=(200, 6)):
        p_a, rot, jac = arm_pose_jacobian(*compiled.geometry, q)
        pose = arm.magnet_pose(q)
        np.testing.assert_allclose(p_a, pose.position_m, atol=1e-14)
        np.testing.assert_allclose(rot, pose.rotation, atol=1e-14)
        np.testing.assert_allclose(jac, arm.robot_jacobian(q), atol=1e-14)


def test_symmetric_eigen_decomposition() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        m = rng.normal(size=(3, 3)) * rng.uniform(1e-3, 1e3)
        g = m @ m.T
        vals, vecs = sym_eig3(g)
        np.testing.assert_allclose(vals, np.linalg.eigvalsh(g)[::-1], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(vecs @ np.diag(vals) @ vecs.T, g, atol=1e-12 * abs(g).max())
        np.testing.assert_allclose(vecs.T @ vecs, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("damping", [0.0, 0.3, 5.0])
def test_the_small_solver_is_the_controller_kernel(damping) -> None:
    """Every branch: free, on the sphere, ball too small, B rank deficient."""
    rng = np.random.default_rng(2)
    seen = set()
    for i in range(400):
        a = rng.normal(size=(3, 6))
        b = rng.normal(size=(3, 6)) * rng.uniform(0.1, 10.0)
        if i % 10 == 0:
            b[2] = b[0] * 2.0  # rank 2
        if i % 7 == 0:  # a joint that moves neither force nor heading (wrist 3 on the axis)
            a[:, 5] = 0.0
            b[:, 5] = 0.0
        h = rng.normal(size=3) * rng.uniform(1e-3, 1.0)
        c = rng.normal(size=3) * rng.uniform(1e-3, 1.0)
        r = rng.uniform(1e-3, 2.0)
        v1, code1, _, s1 = solve_core(a, b, h, c, r, 1e-10, 0.0, damping)
        v2, code2, s2, _, _ = solve_small(a, b, h, c, r, 1e-10, damping)
        assert code1 == code2
        seen.add(code1)
        np.testing.assert_allclose(s2, s1, rtol=1e-9, atol=1e-12 * s1[0])
        np.testing.assert_allclose(v2, v1, rtol=1e-7, atol=1e-9 * r)
    assert seen == {0, 1, 2, 3}


def _cases(arm, params):
    centre = np.asarray(params.scene.tank_center_m)
    q0 = hover_configuration(arm, params)
    tilt = math.radians(35.0)
    side = np.array([0.0, math.sin(tilt), -math.cos(tilt)])
    return q0, centre, [
        ({}, centre + [0.001, 0, 0], DOWN),
        ({}, centre + [0.0, -0.015, 0.01], DOWN),
        ({}, centre, side),
        ({"weights": (1.0, 1.0, 1.0, 20.0, 1.0, 1.0)}, centre + [0.0, 0.01, 0.0], side),
        ({"heading_damping": 0.0, "r_rad_s": math.radians(30.0)}, centre, side),
        ({"joint_margin_rad": float(q0[0] - arm.q_lower_rad[0]) - 1e-3}, centre + [0, 0.01, 0],
         DOWN),
    ]  # fmt: skip


def test_the_compiled_way_is_the_python_way(arm, params, compiled) -> None:
    q0, centre, cases = _cases(arm, params)
    for settings, target, heading in cases:
        ctl = CapsuleController(arm, params)
        ctl.reconfigure(**settings)
        py = predict_path(ctl, q0, centre, target, heading)
        nb = compiled.predict_path(
            ctl, q0, centre, target, heading, capsule_speed_m_s=0.006, max_ticks=250
        )
        assert nb.ticks == py.ticks, settings
        np.testing.assert_allclose(nb.q_path_rad, py.q_path_rad, atol=1e-9)
        np.testing.assert_allclose(nb.p_path_m, py.p_path_m, atol=1e-12)
        np.testing.assert_allclose(nb.magnet_path_m, py.magnet_path_m, atol=1e-9)
        assert nb.magnet_path_m.shape == nb.p_path_m.shape
        for name in ("w", "w_min_along", "w_start", "p_norm_min_m", "magnet_z_min_m"):
            assert getattr(nb, name) == pytest.approx(getattr(py, name), rel=1e-9), name
        assert nb.converged == py.converged


@pytest.mark.parametrize("name", [a for a in ArmName if a is not ArmName.UR5])
def test_kinematics_match_pinocchio_on_every_arm(name) -> None:
    arm, params = arm_of(name)
    geometry = CompiledPredictor(arm, params).geometry
    rng = np.random.default_rng(3)
    for _ in range(100):
        q = random_q(arm, rng)
        p_a, rot, jac = arm_pose_jacobian(*geometry, q)
        pose = arm.magnet_pose(q)
        np.testing.assert_allclose(p_a, pose.position_m, atol=1e-13)
        np.testing.assert_allclose(rot, pose.rotation, atol=1e-13)
        np.testing.assert_allclose(jac, arm.robot_jacobian(q), atol=1e-13)


@pytest.mark.parametrize("n", [4, 7, 8])
def test_the_small_solver_is_the_controller_kernel_for_n_joints(n) -> None:
    """B of 3 rows and n columns: a 7-DOF arm leaves a 4-dimensional null space of the force
    rows (the controller's and the compiled solver must agree there too)."""
    rng = np.random.default_rng(4)
    for i in range(200):
        a = rng.normal(size=(3, n))
        b = rng.normal(size=(3, n)) * rng.uniform(0.1, 10.0)
        h = rng.normal(size=3) * rng.uniform(1e-3, 1.0)
        c = rng.normal(size=3) * rng.uniform(1e-3, 1.0)
        r = rng.uniform(1e-3, 2.0)
        damping = (0.0, 0.3)[i % 2]
        v1, code1, _, s1 = solve_core(a, b, h, c, r, 1e-10, 0.0, damping)
        v2, code2, s2, _, _ = solve_small(a, b, h, c, r, 1e-10, damping)
        assert code1 == code2
        np.testing.assert_allclose(v2, v1, rtol=1e-7, atol=1e-9 * r)


@pytest.mark.parametrize("name", [a for a in ArmName if a is not ArmName.UR5])
def test_the_compiled_way_is_the_python_way_on_every_arm(name) -> None:
    arm, params = arm_of(name)
    compiled = CompiledPredictor(arm, params)
    q0, centre, cases = _cases(arm, params)
    for settings, target, heading in (cases[0], cases[1], cases[2], cases[4]):
        ctl = CapsuleController(arm, params)
        ctl.reconfigure(**settings)
        py = predict_path(ctl, q0, centre, target, heading)
        nb = compiled.predict_path(
            ctl, q0, centre, target, heading, capsule_speed_m_s=0.006, max_ticks=250
        )
        assert nb.q_path_rad.shape[1] == arm.n_joints
        assert nb.ticks == py.ticks, settings
        np.testing.assert_allclose(nb.q_path_rad, py.q_path_rad, atol=1e-9)
        np.testing.assert_allclose(nb.magnet_path_m, py.magnet_path_m, atol=1e-9)
        assert nb.w == pytest.approx(py.w, rel=1e-9)
        assert nb.converged == py.converged


def test_each_number_of_joints_keeps_its_own_cache_files() -> None:
    """Two processes compiling the 6- and the 7-joint kernels at once (the warm-up does) must
    not share numba's cache files: under one name both numbered their data file 1 and a 7-joint
    arm loaded the 6-joint loop. The index files of every kernel and n are distinct."""
    from sim.gate_kernel import kernels

    paths = [
        getattr(k, part)._cache._cache_file._index_path
        for k in (kernels(6), kernels(7))
        for part in ("pose_jacobian", "joint_step", "predict")
    ]
    assert len(set(paths)) == 6, paths
