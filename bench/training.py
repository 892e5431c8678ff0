"""Figures of the training drills: the expert's reference on seed 0
(``python -m sim.experiments drills --seeds 1``, :mod:`sim.experiments.drills`): simulated time
to complete each drill, in the closed loop with the backend's defaults (σ 0.5 mm at 90 Hz, the
distorted truth field); null when the reference did not pass."""

from __future__ import annotations

from typing import Any

from sim.experiments.drills import run_reference
from sim.training.drills import DrillName

KEYS = {
    "drill_reference_compass_s": "compass, seed 0: the expert's time [s] (limit 60)",
    "drill_reference_numbers_s": "numbers, seed 0: the expert's time [s] (limit 240)",
    "drill_reference_landmarks_s": "landmarks, seed 0: the exam planner's time [s] (limit 600)",
    "drill_reference_compass_score": "compass, seed 0: the expert's overall score (0–100)",
    "drill_reference_numbers_score": "numbers, seed 0: the expert's overall score (0–100)",
    "drill_reference_landmarks_score": "landmarks, seed 0: the overall score (0–100)",
}


def run() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in DrillName:
        s = run_reference(name, 0)
        out[f"drill_reference_{name}_s"] = s.time_s if s.passed else None
        out[f"drill_reference_{name}_score"] = s.score
    return out
