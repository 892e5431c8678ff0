"""The arms magcap knows by name: the serial arms example-robot-data ships, each a URDF and the
frame the magnet is mounted on (its tip: the tool flange).

Only the file and the tip are written per arm; everything else an arm needs (its joints and
their limits, the magnet's axis, the base's placement over the patient, the home and hover
poses) is derived from the URDF by :class:`sim.arm.model.ArmMagnet` and
:mod:`sim.arm.placement`. Any other arm comes in as ``--arm-urdf FILE --arm-tip FRAME``.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from sim.errors import UnknownArmError


class ArmName(StrEnum):
    """The registry's arms (``--arm NAME``)."""

    UR3 = "ur3"
    UR5 = "ur5"
    UR10 = "ur10"
    PANDA = "panda"
    XARM7 = "xarm7"
    KINOVA = "kinova"


DEFAULT_ARM = ArmName.UR5
"""The paper's stand-in (the UR5 for the Yaskawa MH5): the arm of ``assets/params.toml``."""


@dataclass(frozen=True)
class ArmSpec:
    """Where an arm's model is.

    Attributes:
        urdf: The URDF, relative to example-robot-data's share directory.
        tip_frame: The frame of the URDF the magnet is mounted on (the tool flange).
    """

    urdf: str
    tip_frame: str


ARMS: dict[ArmName, ArmSpec] = {
    ArmName.UR3: ArmSpec("robots/ur_description/urdf/ur3_robot.urdf", "tool0"),
    ArmName.UR5: ArmSpec("robots/ur_description/urdf/ur5_robot.urdf", "tool0"),
    ArmName.UR10: ArmSpec("robots/ur_description/urdf/ur10_robot.urdf", "tool0"),
    # Franka's flange (its DH table's "F"), 107 mm beyond joint 7; the hand is not mounted.
    ArmName.PANDA: ArmSpec("robots/panda_description/urdf/panda.urdf", "panda_link8"),
    ArmName.XARM7: ArmSpec("robots/xarm_description/urdf/xarm7.urdf", "link_eef"),
    # Kinova's Jaco² 6-DOF spherical wrist with a 2-finger hand (j2s6s200); the fingers are
    # held still (they are not on the chain to the tip).
    ArmName.KINOVA: ArmSpec(
        "robots/kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"
    ),
}


def arm_name(name: object) -> ArmName:
    """``name`` as an :class:`ArmName`, else :class:`sim.errors.UnknownArmError`."""
    try:
        return ArmName(str(name).lower()) if isinstance(name, str) else ArmName(name)
    except ValueError:
        raise UnknownArmError(name, [a.value for a in ArmName]) from None


def robot_data_dir() -> Path:
    """The share directory of example-robot-data (it ships data only, no Python module)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
