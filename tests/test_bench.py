"""``python -m bench --json`` prints one JSON object with the figures the issues name."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys


def test_bench_physics_figures() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "bench", "--json", "--only", "physics"],
        check=True,
        capture_output=True,
        text=True,
    )
    figures = json.loads(run.stdout)
    for key in ("dipole_force_us_p50", "actuation_jacobian_us_p50"):
        assert math.isfinite(figures[key]) and figures[key] > 0


def test_bench_gate_figures() -> None:
    """The gate group's keys, on a small soak (the bench's default runs 2000 sequences)."""

    run = subprocess.run(
        [sys.executable, "-m", "bench", "--json", "--only", "gate"],
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "MAGCAP_BENCH_GATE_SEQUENCES": "6"},
    )
    figures = json.loads(run.stdout)
    for key in ("gate_predict_us_p50", "gate_judge_us_p50", "gate_preview_ms"):
        assert math.isfinite(figures[key]) and figures[key] > 0, key
    assert figures["gate_sequences"] == 6 and figures["gate_motions"] >= 12
    assert figures["gate_accepted"] > 0
    assert figures["gate_violations"] == 0
    assert 0.0 <= figures["realized_w_below_0_9_threshold_s"] <= 0.5
