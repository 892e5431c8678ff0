"""The arm carrying the actuator magnet: forward kinematics and Jacobians (sec. 2, eqs. 2–4).

Any serial arm of revolute joints from a URDF (the registry's, :mod:`sim.arm.registry`, or a
user's): the joints on the chain from the URDF's root to the tip frame are the arm's, in order;
any other joint (a gripper's fingers) is held at its neutral position. A continuous joint gets
the position limits ``[arm] continuous_limit_rad`` and a joint without a speed limit
``[arm] default_speed_rad_s``. The magnet is mounted on the tip with its dipole along the last
joint's axis, pointing away from the arm (the paper's mounting), then turned and offset by
``[arm] mount_rpy_rad`` / ``mount_xyz_m``; its centre is ``flange_to_center_m`` further along
the dipole. World frame = the arm's base frame moved to ``[arm] base_xyz_m`` (the origin for
the UR5, derived for the others by :mod:`sim.arm.placement`), z up.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from sim.arm.placement import place_over_patient
from sim.arm.registry import robot_data_dir
from sim.errors import ArmModelError, NonFiniteError, ShapeError
from sim.params import ArmParams, Params

__all__ = ["ArmMagnet", "MagnetPose", "robot_data_dir"]


@dataclass(frozen=True)
class MagnetPose:
    """Pose of the actuator magnet in the world frame.

    Attributes:
        position_m: Centre of the magnet p_a [m].
        dipole: Unit dipole direction m̂_a (south to north).
        rotation: 3×3 rotation of the magnet frame; its z column is ``dipole``.
    """

    position_m: np.ndarray
    dipole: np.ndarray
    rotation: np.ndarray


def urdf_path(arm: ArmParams) -> Path:
    """The URDF file of ``arm``: an absolute path as given, else inside example-robot-data."""
    path = Path(arm.urdf)
    return path if path.is_absolute() else robot_data_dir() / path


def _urdf_text(arm: ArmParams) -> str:
    """The URDF with the overrides of :class:`ArmParams` applied: continuous joints become
    revolute with ± ``continuous_limit_rad``, a joint without a speed limit gets
    ``default_speed_rad_s``."""
    path = urdf_path(arm)
    try:
        root = ET.fromstring(path.read_text())
    except OSError as exc:
        raise ArmModelError(str(path), f"URDF not readable ({exc.strerror or exc})") from None
    except ET.ParseError as exc:
        raise ArmModelError(str(path), f"URDF does not parse: {exc}") from None
    if root.tag != "robot":
        raise ArmModelError(str(path), f"not a URDF (root element <{root.tag}>, not <robot>)")
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if kind not in ("revolute", "continuous"):
            continue
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0")
        if kind == "continuous":
            joint.set("type", "revolute")
            limit.set("lower", repr(-arm.continuous_limit_rad))
            limit.set("upper", repr(arm.continuous_limit_rad))
        if float(limit.get("velocity", "0") or 0.0) <= 0.0:
            limit.set("velocity", repr(arm.default_speed_rad_s))
    return ET.tostring(root, encoding="unicode")


def build_chain(arm: ArmParams) -> tuple[pin.Model, int]:
    """The pinocchio model of the joints from the root to ``arm.flange_frame`` (others held at
    neutral) and the tip frame's id in it; :class:`ArmModelError` naming what is wrong."""
    label = str(urdf_path(arm))
    try:
        full = pin.buildModelFromXML(_urdf_text(arm))
    except (RuntimeError, ValueError) as exc:
        raise ArmModelError(label, f"URDF not usable by pinocchio: {exc}") from None
    tip = arm.flange_frame
    if not full.existFrame(tip):
        names = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
        raise ArmModelError(label, f"no frame {tip!r} in the URDF (its links: {names})")
    chain, j = [], full.frames[full.getFrameId(tip)].parentJoint
    while j != 0:
        chain.append(j)
        j = full.parents[j]
    if not chain:
        raise ArmModelError(label, f"frame {tip!r} is not moved by any joint")
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    for i, frame in enumerate(model.frames):
        # A locked joint's frame comes out of the reduction as its own parent: give it back
        # the parent it had (a frame tree walking up from it would never end).
        if i and frame.parentFrame == i:
            parent = full.frames[full.frames[full.getFrameId(frame.name)].parentFrame].name
            frame.parentFrame = model.getFrameId(parent)
            model.frames[i] = frame
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1 or joint.nv != 1 or "JointModelR" not in joint.shortname():
            raise ArmModelError(
                label, f"joint {model.names[j]!r} is {joint.shortname()}: only revolute joints"
            )
    return model, model.getFrameId(tip)


def _axial_mount(model: pin.Model, tip_id: int) -> pin.SE3:
    """The rotation (in the tip frame) that turns the tip's z onto the last joint's axis,
    pointing away from the arm: the axial mount. Identity when the tip's z is that axis."""
    tip = model.frames[tip_id]
    joint = model.joints[tip.parentJoint]
    axis = np.array(_JOINT_AXES.get(joint.shortname()[-1], (0.0, 0.0, 0.0)))
    if joint.shortname() == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float)
    # The axis in the tip frame, signed outward: along the tip's offset from the joint, or
    # (tip on the joint) the tip's own z.
    inv = tip.placement.inverse()
    along = float(axis @ tip.placement.translation)
    if abs(along) < 1e-3:
        along = float(axis @ tip.placement.rotation[:, 2]) or 1.0
    z = inv.rotation @ (axis * math.copysign(1.0, along))
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
    return pin.SE3(rot, np.zeros(3))


_JOINT_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


class ArmMagnet:
    """Kinematics of the arm with the magnet on its flange.

    Attributes:
        model, data: The pinocchio model (with an added ``magnet`` frame) and its workspace.
        n_joints: The arm's joints (the length of every q).
        joint_names: Their URDF names, base first.
        q_lower_rad, q_upper_rad: Joint position limits from the URDF [rad].
        qd_max_rad_s: Joint speed limits from the URDF [rad/s].
        q_home_rad: The home configuration (given or derived, see :mod:`sim.arm.placement`).
        base_m: The base's origin in the world [m].
    """

    def __init__(self, params: Params) -> None:
        arm = params.arm
        self.name = arm.name
        self.urdf_path = urdf_path(arm)
        self.package_dirs = [str(robot_data_dir().parent), str(self.urdf_path.parent.parent)]
        self.model, tip_id = build_chain(arm)
        self.n_joints = int(self.model.nq)
        self.joint_names = [str(n) for n in self.model.names[1:]]
        if len(arm.mount_xyz_m) != 3 or len(arm.mount_rpy_rad) != 3:
            raise ArmModelError(self.name, "mount_xyz_m and mount_rpy_rad need 3 numbers each")
        mount = pin.SE3(
            pin.rpy.rpyToMatrix(np.asarray(arm.mount_rpy_rad)), np.asarray(arm.mount_xyz_m)
        )
        offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, params.actuator.flange_to_center_m]))
        tip = self.model.frames[tip_id]
        frame = pin.Frame(
            "magnet",
            tip.parentJoint,
            tip_id,
            tip.placement * _axial_mount(self.model, tip_id) * mount * offset,
            pin.FrameType.OP_FRAME,
        )
        self.magnet_frame_id = self.model.addFrame(frame)
        if tip.parentJoint != self.n_joints:
            raise ArmModelError(self.name, f"frame {arm.flange_frame!r} is not on the last joint")
        self._base_placements = (
            [self.model.jointPlacements[j].copy() for j in range(1, self.model.njoints)],
            [f.placement.copy() for f in self.model.frames],
        )
        self.base_m = np.zeros(3)
        self.data = self.model.createData()
        self.q_lower_rad = self.model.lowerPositionLimit.copy()
        self.q_upper_rad = self.model.upperPositionLimit.copy()
        self.qd_max_rad_s = self.model.velocityLimit.copy()
        if arm.base_xyz_m and arm.q_home_rad:
            self.set_base(np.asarray(arm.base_xyz_m, dtype=float))
            self.q_home_rad = self.check_q(arm.q_home_rad, "q_home_rad")
        else:
            base, q_home = place_over_patient(self, params)
            self.set_base(base)
            self.q_home_rad = q_home

    def set_base(self, base_m: np.ndarray) -> None:
        """Put the base's origin at ``base_m`` [m] in the world (no rotation): every joint and
        frame hanging from the URDF's root is moved with it."""
        shift = pin.SE3(np.eye(3), np.asarray(base_m, dtype=float))
        joints, frames = self._base_placements
        for j in range(1, self.model.njoints):
            if self.model.parents[j] == 0:
                self.model.jointPlacements[j] = shift * joints[j - 1]
        for i, f in enumerate(self.model.frames):
            if f.parentJoint == 0 and i < len(frames):
                f.placement = shift * frames[i]
                self.model.frames[i] = f
        self.base_m = np.array(base_m, dtype=float)
        self.data = self.model.createData()

    def check_q(self, q: object, argument: str = "q") -> np.ndarray:
        """Return ``q`` as a finite float array of shape (n_joints,), else raise a typed error."""
        # Fast accept of the control loop's common case; anything else takes the full check.
        n = self.n_joints
        if (
            type(q) is np.ndarray
            and q.shape == (n,)
            and q.dtype == np.float64
            and math.isfinite(q.dot(q))  # finite entries (an overflow takes the full check)
        ):
            return q
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(argument, q, f"{n} joint angles [rad]") from exc
        if arr.shape != (n,):
            raise ShapeError(argument, q, f"{n} joint angles [rad]")
        if not np.isfinite(arr).all():
            raise NonFiniteError(argument, q, "finite joint angles [rad]")
        return arr

    def within_limits(self, q: np.ndarray, margin_rad: float = 0.0) -> bool:
        """Whether ``q`` lies within the joint position limits shrunk by ``margin_rad``."""
        return bool(
            np.all(q >= self.q_lower_rad + margin_rad)
            and np.all(q <= self.q_upper_rad - margin_rad)
        )

    def magnet_pose(self, q: np.ndarray) -> MagnetPose:
        """Forward kinematics to the magnet's centre and dipole direction."""
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.magnet_frame_id]
        rot = oMf.rotation.copy()
        return MagnetPose(oMf.translation.copy(), rot[:, 2].copy(), rot)

    def robot_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_R (eq. 2), 6×n, world frame: rows (ṗ_a [m/s], ω_a [rad/s]) of the magnet centre."""
        q = self.check_q(q)
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.magnet_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def pose_and_actuator_jacobian(self, q: np.ndarray) -> tuple[MagnetPose, np.ndarray]:
        """Magnet pose and J_A (eq. 3): rows (δp_a [m], δm̂_a) per joint step [rad].

        J_A = blkdiag(I, S(m̂_a)ᵀ) J_R; the angular rows become ω × m̂_a, dropping spin about m̂_a.
        """
        q = self.check_q(q)
        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.magnet_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        # A fresh 4×4 array: its views do not alias pinocchio's workspace.
        pose = self.data.oMf[self.magnet_frame_id].homogeneous
        m0, m1, m2 = pose[:3, 2].tolist()
        # blkdiag(I, S(m̂)ᵀ) as one 6×6 product: ω × m̂ = S(m̂)ᵀ ω (np.cross costs ~20 µs here).
        lift = np.array(
            [
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0, m2, -m1],
                [0.0, 0.0, 0.0, -m2, 0.0, m0],
                [0.0, 0.0, 0.0, m1, -m0, 0.0],
            ]
        )
        return MagnetPose(pose[:3, 3], pose[:3, 2], pose[:3, :3]), lift @ jac

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_A (eq. 3) alone; see :meth:`pose_and_actuator_jacobian`."""
        return self.pose_and_actuator_jacobian(q)[1]
