"""``python -m bench --json`` prints one JSON object with the figures the issues name."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

from bench import __main__ as bench_main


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


def test_a_failing_group_reports_null_with_its_reason_and_the_next_still_runs(
    tmp_path: Path,
) -> None:
    broken = types.ModuleType("broken")
    broken.KEYS = {"broken_ms": "a figure that cannot be measured [ms]"}

    def fail() -> dict[str, float]:
        raise RuntimeError("no change in 5 s")

    broken.run = fail
    figures = bench_main.run_group("broken", broken)
    assert figures == {"broken_ms": None, "broken_error": "RuntimeError: no change in 5 s"}
    figures.update(bench_main.run_group("physics", bench_main.GROUPS["physics"]))
    assert figures["actuation_jacobian_us_p50"] > 0
    # The table says it, and lands between the performance page's markers.
    figures.update(bench_main.machine(), date="today", load_before=0.1, load_after=0.2)
    bench_main.GROUPS["broken"] = broken
    try:
        table = bench_main.markdown(figures)
    finally:
        del bench_main.GROUPS["broken"]
    assert "| `broken_ms` | null |" in table and "no change in 5 s" in table
    assert "competed" not in table  # a load below the core count is no competition
    figures.update(load_after=figures["cores"] + 0.5)
    assert "other processes competed" in bench_main.markdown(figures)
    page = tmp_path / "performance.md"
    page.write_text(f"intro\n{bench_main.BEGIN}\nold table\n{bench_main.END}\noutro\n")
    bench_main.write_table(page, table)
    text = page.read_text()
    assert "old table" not in text and table in text
    assert text.startswith("intro\n") and text.endswith(f"{bench_main.END}\noutro\n")


def test_bench_camera_render_figures() -> None:
    from bench.camera import render_figures

    figures = render_figures()
    for key in ("camera_render_ms_p50", "camera_frame_ms_p50", "camera_visible_ms_p50"):
        assert math.isfinite(figures[key]) and figures[key] > 0
    assert figures["camera_render_ms_p50"] >= figures["camera_frame_ms_p50"]


def test_bench_gate_figures() -> None:
    """The gate group's keys, on a small soak on the UR5 and on the Panda (the bench's default
    runs 2000 and 500 sequences)."""

    run = subprocess.run(
        [sys.executable, "-m", "bench", "--json", "--only", "gate"],
        check=True,
        capture_output=True,
        text=True,
        env={
            **os.environ,
            "MAGCAP_BENCH_GATE_SEQUENCES": "6",
            "MAGCAP_BENCH_GATE_PANDA_SEQUENCES": "6",
        },
    )
    figures = json.loads(run.stdout)
    for key in ("gate_predict_us_p50", "gate_judge_us_p50", "gate_preview_ms"):
        assert math.isfinite(figures[key]) and figures[key] > 0, key
    assert figures["gate_sequences"] == 6 and figures["gate_motions"] >= 12
    assert figures["gate_accepted"] > 0
    assert figures["gate_violations"] == 0
    assert 0.0 <= figures["realized_w_below_0_9_threshold_s"] <= 0.5
    assert figures["gate_sequences_panda"] == 6 and figures["gate_accepted_panda"] > 0
    assert figures["gate_violations_panda"] == 0
    assert 0.0 <= figures["realized_w_below_0_9_threshold_s_panda"] <= 0.5


def test_the_transport_floor_is_a_round_trip_to_a_bare_answering_process() -> None:
    from bench.server import echo_round_trips

    figures = echo_round_trips("0" * 43, rounds=20)
    assert 0.0 < figures["zenoh_echo_ms_p50"] < 100.0
