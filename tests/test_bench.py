"""``python -m bench --json`` prints one JSON object with the figures the issues name."""

from __future__ import annotations

import json
import math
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


def test_bench_camera_render_figures() -> None:
    from bench.camera import render_figures

    figures = render_figures()
    for key in ("camera_render_ms_p50", "camera_frame_ms_p50", "camera_visible_ms_p50"):
        assert math.isfinite(figures[key]) and figures[key] > 0
    assert figures["camera_render_ms_p50"] >= figures["camera_frame_ms_p50"]
