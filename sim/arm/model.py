"""The UR5 arm carrying the actuator magnet: forward kinematics and Jacobians (sec. 2, eqs. 2–4).

The magnet is mounted on the tool flange with its dipole along the last joint's axis (the
flange frame's z axis), its centre ``flange_to_center_m`` beyond the flange. World frame = the
arm's base frame, z up.
"""

from __future__ import annotations

import importlib.metadata
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from sim.errors import NonFiniteError, ParameterFileError, ShapeError
from sim.params import Params

N_JOINTS = 6


def robot_data_dir() -> Path:
    """The share directory of example-robot-data (it ships data only, no Python module)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))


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


class ArmMagnet:
    """Kinematics of the arm with the magnet on its flange.

    Attributes:
        model, data: The pinocchio model (with an added ``magnet`` frame) and its workspace.
        q_lower_rad, q_upper_rad: Joint position limits from the URDF [rad].
        qd_max_rad_s: Joint speed limits from the URDF [rad/s].
    """

    def __init__(self, params: Params) -> None:
        share = robot_data_dir()
        urdf = share / params.arm.urdf
        if not urdf.exists():
            raise ParameterFileError(str(urdf), "URDF not found in example-robot-data")
        self.urdf_path = urdf
        self.package_dirs = [str(share.parent)]
        self.model = pin.buildModelFromUrdf(str(urdf))
        if self.model.nq != N_JOINTS:
            raise ParameterFileError(str(urdf), f"expected {N_JOINTS} joints, got {self.model.nq}")
        flange_id = self.model.getFrameId(params.arm.flange_frame)
        if flange_id >= self.model.nframes:
            raise ParameterFileError(str(urdf), f"no frame {params.arm.flange_frame!r}")
        flange = self.model.frames[flange_id]
        offset = pin.SE3(np.eye(3), np.array([0.0, 0.0, params.actuator.flange_to_center_m]))
        frame = pin.Frame(
            "magnet",
            flange.parentJoint,
            flange_id,
            flange.placement * offset,
            pin.FrameType.OP_FRAME,
        )
        self.magnet_frame_id = self.model.addFrame(frame)
        self.data = self.model.createData()
        self.q_lower_rad = self.model.lowerPositionLimit.copy()
        self.q_upper_rad = self.model.upperPositionLimit.copy()
        self.qd_max_rad_s = self.model.velocityLimit.copy()
        self.q_home_rad = np.asarray(params.arm.q_home_rad, dtype=float)

    def check_q(self, q: object) -> np.ndarray:
        """Return ``q`` as a finite float array of shape (6,), else raise a typed error."""
        # Fast accept of the control loop's common case; anything else takes the full check.
        if (
            type(q) is np.ndarray
            and q.shape == (N_JOINTS,)
            and q.dtype == np.float64
            and math.isfinite(q.dot(q))  # finite entries (an overflow takes the full check)
        ):
            return q
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError("q", q, "6 joint angles [rad]") from exc
        if arr.shape != (N_JOINTS,):
            raise ShapeError("q", q, "6 joint angles [rad]")
        if not np.isfinite(arr).all():
            raise NonFiniteError("q", q, "finite joint angles [rad]")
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
        """J_R (eq. 2), 6×6, world frame: rows (ṗ_a [m/s], ω_a [rad/s]) of the magnet centre."""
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
