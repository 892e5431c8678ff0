"""Foxglove's well-known messages from poses and joint angles (``foxglove-sdk``'s types):
what the backend's recordings and the experiments' MCAP files share.

Quaternions: magcap's order is (w, x, y, z), Foxglove's (x, y, z, w): :func:`xyzw` converts.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from foxglove.messages import (
    FrameTransform,
    JointState,
    JointStates,
    Quaternion,
    Timestamp,
    Vector3,
)

from sim.arm.frame_tree import ArmFrames
from sim.frames import quaternion_z_to

IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)


def timestamp(ns: int) -> Timestamp:
    """Foxglove's timestamp of ``ns`` nanoseconds (since the epoch, or since a run's start)."""
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def xyzw(wxyz) -> tuple[float, float, float, float]:
    """A quaternion from magcap's order (w, x, y, z) to Foxglove's (x, y, z, w)."""
    w, x, y, z = (float(v) for v in wxyz)
    return (x, y, z, w)


def heading_rotation_xyzw(heading) -> tuple[float, float, float, float]:
    """A frame whose z axis is the unit vector ``heading`` (x, y, z, w): for poses that carry
    only a heading (an estimate, a target)."""
    return xyzw(quaternion_z_to(np.asarray(heading, dtype=float)))


def transform(
    stamp: Timestamp, parent: str, child: str, translation_m, rotation_xyzw
) -> FrameTransform:
    """``child``'s pose in ``parent``: its origin [m] and orientation (x, y, z, w)."""
    x, y, z = (float(v) for v in translation_m)
    qx, qy, qz, qw = (float(v) for v in rotation_xyzw)
    return FrameTransform(
        timestamp=stamp,
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=x, y=y, z=z),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


def arm_transforms(arm: ArmFrames, q_rad, stamp: Timestamp) -> list[FrameTransform]:
    """The arm's tree at joint angles ``q_rad``: world → base → each link → flange → magnet."""
    return [
        transform(stamp, f.parent, f.child, f.translation_m, f.rotation_xyzw)
        for f in arm.poses(np.asarray(q_rad, dtype=float))
    ]


def joint_states(names: Sequence[str], q_rad, ns: int) -> JointStates:
    """The arm's joint angles [rad], named as the URDF names its joints."""
    joints = [JointState(name=n, position=float(q)) for n, q in zip(names, q_rad, strict=True)]
    return JointStates(timestamp=timestamp(ns), joints=joints)
