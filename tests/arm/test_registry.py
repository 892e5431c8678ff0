"""Every registry arm from its URDF: joints and limits, the axial mount, the derived base and
home, J_FA against central differences, and the typed errors of bad input."""

from __future__ import annotations

import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sim.arm.model import ArmMagnet, urdf_path
from sim.arm.placement import REFERENCE_REACH_M, hover_point_m, reach_m
from sim.arm.registry import ARMS, ArmName
from sim.arm.system import system_jacobians
from sim.errors import ArmModelError, ArmUnreachableError, ShapeError, UnknownArmError
from sim.magnetics.dipole import actuation_map
from sim.params import load_params
from tests.arms import arm_of, random_q

STEP_RAD = 1e-6
JOINTS = {
    ArmName.UR3: 6,
    ArmName.UR5: 6,
    ArmName.UR10: 6,
    ArmName.PANDA: 7,
    ArmName.XARM7: 7,
    ArmName.KINOVA: 6,
}


def test_the_registry_has_the_six_arms_of_the_issue() -> None:
    assert {a.value for a in ArmName} == {"ur3", "ur5", "ur10", "panda", "xarm7", "kinova"}
    assert set(ARMS) == set(ArmName)


@pytest.mark.parametrize("name", list(ArmName))
def test_joints_and_limits_come_from_the_urdf(name: ArmName) -> None:
    arm, _ = arm_of(name)
    n = JOINTS[name]
    assert arm.n_joints == n == len(arm.joint_names) == arm.q_home_rad.shape[0]
    assert arm.q_lower_rad.shape == arm.q_upper_rad.shape == arm.qd_max_rad_s.shape == (n,)
    assert (arm.qd_max_rad_s > 0).all() and (arm.q_upper_rad > arm.q_lower_rad).all()
    with pytest.raises(ShapeError):  # q of the wrong length
        arm.magnet_pose(np.zeros(n + 1))


def test_the_pandas_limits_are_frankas_and_its_fingers_are_not_joints() -> None:
    arm, _ = arm_of(ArmName.PANDA)
    assert arm.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    np.testing.assert_allclose(arm.q_lower_rad[3], -3.0718)
    np.testing.assert_allclose(arm.q_upper_rad[5], 3.7525)
    np.testing.assert_allclose(arm.qd_max_rad_s, [2.175] * 4 + [2.61] * 3)


def test_continuous_joints_take_the_documented_override() -> None:
    """The Kinova's joints 1, 4 and 6 are continuous in its URDF: ± continuous_limit_rad."""
    arm, params = arm_of(ArmName.KINOVA)
    for i in (0, 3, 5):
        assert arm.q_upper_rad[i] == params.arm.continuous_limit_rad == -arm.q_lower_rad[i]
    np.testing.assert_allclose(arm.q_lower_rad[1], 0.820304748437)


@pytest.mark.parametrize("name", list(ArmName))
def test_the_magnet_points_along_the_last_joint_axis_away_from_the_arm(name: ArmName) -> None:
    arm, params = arm_of(name)
    rng = np.random.default_rng(5)
    last = arm.model.joints[arm.n_joints].shortname()[-1]
    for _ in range(10):
        q = random_q(arm, rng)
        pose = arm.magnet_pose(q)
        pin.forwardKinematics(arm.model, arm.data, q)
        joint = arm.data.oMi[arm.n_joints]
        axis = joint.rotation[:, "XYZ".index(last)]
        assert abs(abs(float(pose.dipole @ axis)) - 1.0) < 1e-12
        # Outward: the magnet's centre lies ahead of the last joint along the dipole.
        assert float((pose.position_m - joint.translation) @ pose.dipole) > 0.0
        # The flange-to-centre distance along the dipole (the paper's mount, no offset).
        tip = arm.model.getFrameId(params.arm.flange_frame)
        pin.updateFramePlacements(arm.model, arm.data)
        gap = float((pose.position_m - arm.data.oMf[tip].translation) @ pose.dipole)
        np.testing.assert_allclose(gap, params.actuator.flange_to_center_m, atol=1e-12)


def test_the_mount_offset_and_orientation_are_parameters() -> None:
    base = load_params(arm=ArmName.UR5)
    arm0 = ArmMagnet(base)
    mount = replace(base.arm, mount_rpy_rad=(0.0, 0.3, 0.0), mount_xyz_m=(0.01, 0.0, 0.0))
    turned = ArmMagnet(replace(base, arm=mount))
    q = arm0.q_home_rad
    a, b = arm0.magnet_pose(q), turned.magnet_pose(q)
    np.testing.assert_allclose(math.acos(float(a.dipole @ b.dipole)), 0.3, atol=1e-12)
    assert np.linalg.norm(a.position_m - b.position_m) > 0.005


def test_the_reference_reach_is_the_ur5s() -> None:
    arm, _ = arm_of(ArmName.UR5)
    np.testing.assert_allclose(reach_m(arm), REFERENCE_REACH_M, atol=1e-4)
    np.testing.assert_allclose(arm.base_m, 0.0)  # the scene is laid out around the UR5


@pytest.mark.parametrize("name", [a for a in ArmName if a is not ArmName.UR5])
def test_each_arm_is_placed_to_hold_the_hover_within_its_limits(name: ArmName) -> None:
    arm, params = arm_of(name)
    pose = arm.magnet_pose(arm.q_home_rad)
    np.testing.assert_allclose(pose.position_m, hover_point_m(params), atol=1e-6)
    np.testing.assert_allclose(pose.dipole, [0.0, 0.0, -1.0], atol=1e-6)
    assert arm.within_limits(arm.q_home_rad, 0.1)
    # The base stands over the patient: as high as the hover scaled by the reach, not inside
    # the tank.
    assert arm.base_m[2] > params.scene.tank_center_m[2] + 0.5 * params.scene.tank_size_m[2]


@pytest.mark.parametrize("name", list(ArmName))
def test_j_fa_matches_central_differences_on_every_arm(name: ArmName) -> None:
    arm, params = arm_of(name)
    rng = np.random.default_rng(7)
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    fw = params.capsule.apparent_weight_vector_n
    worst = 0.0
    for _ in range(40):
        q = random_q(arm, rng)
        pose = arm.magnet_pose(q)
        d = rng.normal(size=3)
        p_c = pose.position_m + d / np.linalg.norm(d) * rng.uniform(0.15, 0.35)
        sj = system_jacobians(arm, params, q, p_c)
        assert sj.j_fa.shape == (6, arm.n_joints)
        cols = []
        for i in range(arm.n_joints):
            dq = np.zeros(arm.n_joints)
            dq[i] = STEP_RAD
            plus, minus = arm.magnet_pose(q + dq), arm.magnet_pose(q - dq)
            fp, hp = actuation_map(p_c - plus.position_m, plus.dipole, ma, mc, fw)
            fm, hm = actuation_map(p_c - minus.position_m, minus.dipole, ma, mc, fw)
            cols.append(np.concatenate([fp - fm, hp - hm]) / (2 * STEP_RAD))
        fd = np.stack(cols, axis=1)
        for rows in (slice(0, 3), slice(3, 6)):
            worst = max(worst, float(np.linalg.norm(sj.j_fa[rows] - fd[rows])
                                     / np.linalg.norm(fd[rows])))  # fmt: skip
    assert worst <= 1e-6


def test_an_unknown_arm_name_is_a_typed_error() -> None:
    with pytest.raises(UnknownArmError) as info:
        load_params(arm="kuka")
    assert "kuka" in str(info.value) and "panda" in str(info.value)


def test_a_urdf_that_does_not_parse_is_a_typed_error(tmp_path: Path) -> None:
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ArmModelError, match="does not parse"):
        ArmMagnet(load_params(arm_urdf=bad, arm_tip="a"))
    with pytest.raises(ArmModelError, match="not readable"):
        ArmMagnet(load_params(arm_urdf=tmp_path / "missing.urdf", arm_tip="a"))


def test_a_tip_frame_not_in_the_urdf_is_a_typed_error() -> None:
    with pytest.raises(ArmModelError, match="no frame 'flange'") as info:
        ArmMagnet(load_params(arm_urdf=urdf_path(load_params().arm), arm_tip="flange"))
    assert "wrist_3_link" in str(info.value)  # the message lists the URDF's links


def test_a_name_and_a_urdf_together_are_refused() -> None:
    with pytest.raises(ArmModelError, match="either"):
        load_params(arm="ur5", arm_urdf="x.urdf", arm_tip="tool0")
    with pytest.raises(ArmModelError, match="tip"):
        load_params(arm_urdf="x.urdf")


def test_any_urdf_by_path_builds_the_same_arm(tmp_path: Path) -> None:
    """--arm-urdf with a copy of the UR3's URDF: the same kinematics as --arm ur3."""
    src = urdf_path(load_params(arm="ur3").arm)
    copy = tmp_path / "my_arm.urdf"
    shutil.copy(src, copy)
    mine = ArmMagnet(load_params(arm_urdf=copy, arm_tip="tool0"))
    ur3, _ = arm_of(ArmName.UR3)
    assert mine.name == "my_arm"
    q = ur3.q_home_rad + 0.1
    np.testing.assert_allclose(mine.magnet_pose(q).position_m, ur3.magnet_pose(q).position_m)


def test_an_arm_that_cannot_reach_the_hover_is_a_typed_error(tmp_path: Path) -> None:
    """A two-link toy arm 10 cm long: no base placement lets it hold the hover dipole down."""
    toy = tmp_path / "toy.urdf"
    toy.write_text(
        """<robot name="toy"><link name="base"/><link name="l1"/><link name="l2"/>
        <link name="l3"/><link name="l4"/><link name="tip"/>
        <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
          <axis xyz="0 0 1"/><limit lower="-0.1" upper="0.1" velocity="1" effort="1"/></joint>
        <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
          <origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
          <limit lower="-0.1" upper="0.1" velocity="1" effort="1"/></joint>
        <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
          <origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
          <limit lower="-0.1" upper="0.1" velocity="1" effort="1"/></joint>
        <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
          <origin xyz="0 0 0.01"/><axis xyz="1 0 0"/>
          <limit lower="-0.1" upper="0.1" velocity="1" effort="1"/></joint>
        <joint name="t" type="fixed"><parent link="l4"/><child link="tip"/>
          <origin xyz="0 0 0.01"/></joint></robot>"""
    )
    with pytest.raises(ArmUnreachableError, match="hover"):
        ArmMagnet(load_params(arm_urdf=toy, arm_tip="tip"))


@pytest.mark.parametrize("name", list(ArmName))
def test_the_frame_tree_of_every_arm_reaches_the_magnet(name: ArmName) -> None:
    """Each frame's parent comes before it (the Panda's locked fingers included), and the
    chain of relative poses up from the magnet gives its world pose."""
    from sim.arm.frame_tree import FRAME_WORLD, ArmFrames

    arm, params = arm_of(name)
    tree = ArmFrames(arm, params.arm.flange_frame)
    q = arm.q_home_rad + 0.05
    poses = {p.child: p for p in tree.poses(q)}
    seen = {FRAME_WORLD}
    for pose in tree.poses(q):
        assert pose.parent in seen, (pose.parent, pose.child)
        seen.add(pose.child)
    world = np.eye(4)
    frame = "magnet"
    while frame != FRAME_WORLD:
        p = poses[frame]
        x, y, z, w = p.rotation_xyzw
        rel = pin.SE3(pin.Quaternion(w, x, y, z).matrix(), p.translation_m).homogeneous
        world = rel @ world
        frame = p.parent
    pose = arm.magnet_pose(q)
    np.testing.assert_allclose(world[:3, 3], pose.position_m, atol=1e-12)
    np.testing.assert_allclose(world[:3, 2], pose.dipole, atol=1e-12)
