"""The arm's frame tree: world → base → each link → flange → magnet, each frame in its parent,
from q (what a viewer such as Foxglove draws as the arm's transforms)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from sim.arm.model import ArmMagnet

FRAME_WORLD = "world"
"""The tree's root: the world frame (= the arm's base frame)."""
FRAME_MAGNET = "magnet"
"""The actuator magnet's frame (its z axis is the dipole)."""


@dataclass(frozen=True)
class FramePose:
    """A child frame's pose in its parent frame.

    Attributes:
        parent, child: Frame names.
        translation_m: The child's origin in the parent frame [m].
        rotation_xyzw: The child's orientation in the parent frame (Foxglove's order).
    """

    parent: str
    child: str
    translation_m: np.ndarray
    rotation_xyzw: np.ndarray


class ArmFrames:
    """Every link frame of ``arm`` (pinocchio BODY frames), its flange and the magnet, each
    relative to the nearest such frame above it, so that Foxglove draws the arm's own tree.

    Works on its own ``pinocchio.Data``: safe beside the simulation's thread.
    """

    def __init__(self, arm: ArmMagnet, flange_frame: str) -> None:
        model = arm.model
        self._model = model
        self._data = model.createData()
        wanted = {
            i
            for i, f in enumerate(model.frames)
            if (f.type == pin.FrameType.BODY or f.name == flange_frame)
            and i != 0
            and f.name != FRAME_WORLD  # the URDF's own world link is our world
        }
        wanted.add(arm.magnet_frame_id)
        self._chain: list[tuple[int, int, str, str]] = []
        for i in sorted(wanted):
            parent = model.frames[i].parentFrame
            while parent != 0 and parent not in wanted:
                parent = model.frames[parent].parentFrame
            name = FRAME_MAGNET if i == arm.magnet_frame_id else model.frames[i].name
            parent_name = FRAME_WORLD if parent == 0 else model.frames[parent].name
            self._chain.append((parent, i, parent_name, name))

    @property
    def names(self) -> list[str]:
        """The child frames, in tree order (parents first)."""
        return [child for *_, child in self._chain]

    def poses(self, q_rad: np.ndarray) -> list[FramePose]:
        """Each frame in its parent at joint angles ``q_rad`` (one forward kinematics)."""
        pin.framesForwardKinematics(self._model, self._data, np.asarray(q_rad, dtype=float))
        oMf = self._data.oMf
        out = []
        for parent, child, parent_name, child_name in self._chain:
            rel = oMf[child] if parent == 0 else oMf[parent].actInv(oMf[child])
            quat = pin.Quaternion(rel.rotation).coeffs()  # x, y, z, w
            out.append(FramePose(parent_name, child_name, rel.translation.copy(), quat.copy()))
        return out
