"""The command-line options that choose the arm (``--arm NAME`` or ``--arm-urdf FILE --arm-tip
FRAME``), shared by ``python -m server``, ``sim.experiments`` and ``sim.analysis``."""

from __future__ import annotations

import argparse

from sim.arm.registry import DEFAULT_ARM, ArmName
from sim.params import Params, load_params


def add_arm_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arm's options to ``parser`` (in a group of their own)."""
    group = parser.add_argument_group("arm")
    group.add_argument(
        "--arm",
        choices=[a.value for a in ArmName],
        help=f"an arm of example-robot-data ({DEFAULT_ARM.value})",
    )
    group.add_argument("--arm-urdf", metavar="FILE", help="any other arm: its URDF file")
    group.add_argument(
        "--arm-tip", metavar="FRAME", help="with --arm-urdf: the frame the magnet is mounted on"
    )


def check_arm_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse contradictory or incomplete arm options through ``parser.error`` (exit 2)."""
    if args.arm and (args.arm_urdf or args.arm_tip):
        parser.error("--arm excludes --arm-urdf and --arm-tip")
    if bool(args.arm_urdf) != bool(args.arm_tip):
        parser.error("--arm-urdf and --arm-tip go together")


def params_from_args(args: argparse.Namespace) -> Params:
    """The parameters with the arm the options chose (the file's, the UR5, when none)."""
    return load_params(arm=args.arm, arm_urdf=args.arm_urdf, arm_tip=args.arm_tip)
