"""``python -m sim.experiments``: the command line writes the metrics and plots it promises."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

KEYS = (
    "position_error_mm_mean",
    "position_error_mm_std",
    "position_error_mm_max",
    "heading_error_deg_mean",
    "w_min",
    "joint_speed_max_rad_s",
    "sim_seconds",
    "wall_seconds",
)


def test_heading_experiment_writes_metrics_and_plots(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "heading", "--out", str(tmp_path),
         "--localization-hz", "60", "--field", "dipole", "--seed", "2", "--settle-s", "8"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in KEYS:
        assert key in metrics
    assert len(metrics["joint_speed_max_rad_s"]) == 6
    rms, peak = metrics["joint_speed_rms_rad_s"], metrics["joint_speed_max_rad_s"]
    assert len(rms) == 6 and all(0.0 <= a <= b for a, b in zip(rms, peak, strict=True))
    assert metrics["settings"]["heading_damping"] == 0.3  # the controller's default
    assert metrics["settings"]["localization_hz"] == 60.0
    assert metrics["settings"]["field_model"] == "dipole"
    assert metrics["sim_seconds"] >= 20.0  # the 20 s turn and its tail
    # Seeds 0–19 (AMD EPYC): 0.83–0.94 mm; the bound is 3× the worst.
    assert metrics["position_error_mm_mean"] < 3.0  # holds position while turning
    for png in ("paths.png", "timeseries.png"):
        data = (tmp_path / png).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 20_000


def test_bad_arguments_are_refused_with_a_message(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "rcm", "--out", str(tmp_path),
         "--localization-hz", "0"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 2 and "--localization-hz" in run.stderr
    run = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "nope", "--out", str(tmp_path)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 2 and "invalid choice" in run.stderr


def test_closed_loop_heading_run_reports_its_estimate(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "heading", "--out", str(tmp_path),
         "--field", "distorted", "--seed", "3", "--settle-s", "8", "--heading-sensing",
         "--heading-noise-deg", "1"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["settings"]["heading_sensing"] is True
    assert metrics["settings"]["heading_noise_deg"] == 1.0
    # The filter's estimate against the true heading, beside the heading error to the target.
    # Seeds 0–19 (AMD EPYC): the estimate 0.57–0.65° off, position 1.59–1.66 mm; the bounds
    # are 2× the worst.
    assert 0.0 < metrics["heading_estimate_error_deg_mean"] < 1.35
    assert metrics["heading_estimate_error_deg_max"] >= metrics["heading_estimate_error_deg_mean"]
    assert metrics["position_error_mm_mean"] < 3.4
    bad = subprocess.run(
        [sys.executable, "-m", "sim.experiments", "heading", "--out", str(tmp_path),
         "--heading-sensing", "--heading-noise-deg", "45"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "--heading-noise-deg" in bad.stderr


def test_a_bad_arm_is_refused_in_one_line(tmp_path: Path) -> None:
    for args, words in (
        (["--arm", "kuka"], ["invalid choice"]),
        (["--arm-urdf", str(tmp_path / "none.urdf"), "--arm-tip", "x"], ["not readable"]),
        (["--arm", "ur5", "--arm-urdf", "x.urdf", "--arm-tip", "x"], ["--arm excludes"]),
    ):
        run = subprocess.run(
            [sys.executable, "-m", "sim.experiments", "rcm", "--out", str(tmp_path), *args],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
        assert all(word in run.stderr for word in words), run.stderr


def test_run_settings_carry_the_arm() -> None:
    from sim.experiments.runner import RunSettings

    params = RunSettings(arm="panda").params()
    assert params.arm.name == "panda" and params.arm.flange_frame == "panda_link8"
    assert RunSettings().params().arm.name == "ur5"
