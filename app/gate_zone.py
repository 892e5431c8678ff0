"""Where w stands against the gate's threshold, as the console shows it.

Shared by the panel (:mod:`app.panel`, the *Gate* readout) and the camera view
(:mod:`app.camera_view`, the colour of w over the image): both import it from here, below them.
"""

from __future__ import annotations

from enum import StrEnum

NEAR_GATE_RATIO = 2.0
"""w below this multiple of the threshold shows as "near the gate"."""
AT_GATE_RATIO = 1.2
"""w below this multiple of the threshold shows as "at the gate"."""


class GateZone(StrEnum):
    """Where w stands against the gate's threshold."""

    COMFORTABLE = "comfortable"
    NEAR = "near the gate"
    AT_GATE = "at the gate"


ZONE_COLORS = {
    GateZone.COMFORTABLE: "#2f9e44",
    GateZone.NEAR: "#f08c00",
    GateZone.AT_GATE: "#e03131",
}
"""The badge colour of each zone."""


def gate_zone(w: float, threshold: float) -> GateZone:
    """The zone of ``w`` for ``threshold`` (a threshold of 0 disables the gate)."""
    if threshold <= 0.0 or w >= NEAR_GATE_RATIO * threshold:
        return GateZone.COMFORTABLE
    if w >= AT_GATE_RATIO * threshold:
        return GateZone.NEAR
    return GateZone.AT_GATE


__all__ = ["AT_GATE_RATIO", "NEAR_GATE_RATIO", "ZONE_COLORS", "GateZone", "gate_zone"]
