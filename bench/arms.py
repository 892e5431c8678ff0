"""Figures of the arms (:mod:`sim.experiments.arms`, without its RCM runs): for each arm of the
registry, the share of :data:`HEADINGS` headings over the sphere at the hover where the
predicted w stays at or above the default threshold (2), on the controller's way from the home
configuration and at the holding one; and that share at w ≥ 10, where the arms differ. The
7-joint arms with the redundancy objective (``arms_heading_share_panda_redundant``) are not
measured: the objective is not built yet."""

from __future__ import annotations

from typing import Any

from sim.arm.registry import ArmName
from sim.experiments.arms import measure_arm

HEADINGS = 200

KEYS = {
    **{
        f"arms_heading_share_{a.value}": f"{a.value}: share of {HEADINGS} headings at the hover "
        "with w ≥ 2 on the way and there"
        for a in ArmName
    },
    **{
        f"arms_heading_share_w10_{a.value}": f"{a.value}: the same share at w ≥ 10" for a in ArmName
    },
}


def run() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for arm in ArmName:
        row = measure_arm(arm, HEADINGS, lumen=None, rcm=False)
        out[f"arms_heading_share_{arm.value}"] = row["heading_share"]
        out[f"arms_heading_share_w10_{arm.value}"] = row["heading_share_at"]["10"]
    return out
