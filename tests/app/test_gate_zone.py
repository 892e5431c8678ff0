"""The gate's colour zones, shared by the panel and the camera view."""

from __future__ import annotations

import pytest

from app.gate_zone import GateZone, gate_zone


@pytest.mark.parametrize(
    ("w", "threshold", "zone"),
    [
        (10.0, 2.0, GateZone.COMFORTABLE),
        (3.0, 2.0, GateZone.NEAR),
        (2.1, 2.0, GateZone.AT_GATE),
        (1.0, 2.0, GateZone.AT_GATE),
        (0.01, 0.0, GateZone.COMFORTABLE),  # threshold 0: no gate
    ],
)
def test_gate_zones(w: float, threshold: float, zone: GateZone) -> None:
    assert gate_zone(w, threshold) is zone
