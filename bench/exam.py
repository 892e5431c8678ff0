"""Figures of the autonomous exam: one run on the shipped stomach, as
``python -m sim.experiments exam --seed 0`` runs it (distorted truth field, σ 0.5 mm at 90 Hz,
the default threshold). The sweep over variants reports its own table (``summary.md``)."""

from __future__ import annotations

from typing import Any

from sim.experiments.exam import ExamSpec, run_exam

KEYS = {
    "exam_coverage_fraction": "shipped stomach, seed 0: mucosa seen at the end (0..1)",
    "exam_landmark_coverage_min": "the least-covered landmark's fraction (0..1)",
    "exam_time_to_95_s": "simulated time to 95 % coverage [s] (issue 13: ≤ 300)",
    "exam_seconds": "simulated length of the exam [s]",
    "exam_w_min": "realized w, minimum over the exam (threshold 2)",
    "exam_w_below_threshold_s": "simulated time the realized w spent below the threshold [s]",
    "exam_gate_refusals": "tour samples or steps the gate refused (re-planned)",
    "exam_wall_contacts": "times the capsule touched the wall",
    "exam_realtime_factor": "simulated s per wall s in the loop (planning excluded)",
    "exam_planning_wall_s": "wall time spent planning [s]",
}


def run() -> dict[str, Any]:
    m = run_exam(ExamSpec(variant=0, seed=0))
    return {
        "exam_coverage_fraction": m["coverage_fraction"],
        "exam_landmark_coverage_min": min(m["landmark_coverage"].values()),
        "exam_time_to_95_s": m["time_to_95_s"],
        "exam_seconds": m["exam_seconds"],
        "exam_w_min": m["w_min"],
        "exam_w_below_threshold_s": m["w_below_threshold_s"],
        "exam_gate_refusals": m["gate_refusals"],
        "exam_wall_contacts": m["wall_contacts"],
        "exam_realtime_factor": m["realtime_factor"],
        "exam_planning_wall_s": m["planning_wall_s"],
    }
