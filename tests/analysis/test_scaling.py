"""Magnet scaling (sec. 2.3, Figs. 6, 7): eqs. (35)–(36) and the scaled force poses."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.analysis.force_poses import FORCE_SET, force_p
from sim.analysis.scaling import fig6_grids, log_log_exponents
from sim.magnetics.dipole import MU0, aligned_force, equilibrium_distance, force_slope

DOWN = np.array([0.0, 0.0, -1.0])


def test_paper_point_values(params) -> None:
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    fw = params.capsule.apparent_weight_n
    assert ma * mc == pytest.approx(3.30, abs=0.01)
    assert equilibrium_distance(ma, mc, fw) == pytest.approx(0.251, abs=1e-3)
    assert force_slope(ma, mc, fw) == pytest.approx(-8e-3, abs=0.1e-3)


@pytest.mark.parametrize("s", [2.0, 4.0, 8.0])
def test_distance_scales_as_the_fourth_root_of_the_moment_product(s: float) -> None:
    d1 = equilibrium_distance(26.2, 0.126, 5e-4)
    assert equilibrium_distance(s * 26.2, 0.126, 5e-4) / d1 == pytest.approx(s**0.25, rel=1e-12)
    assert equilibrium_distance(26.2, s * 0.126, 5e-4) / d1 == pytest.approx(s**0.25, rel=1e-12)


def test_fig6_grid_exponents() -> None:
    e = log_log_exponents(*fig6_grids(n=21))
    assert e["distance_vs_product"] == pytest.approx(0.25, abs=1e-9)
    assert e["distance_vs_weight"] == pytest.approx(-0.25, abs=1e-9)
    assert e["slope_vs_product"] == pytest.approx(-0.25, abs=1e-9)
    assert e["slope_vs_weight"] == pytest.approx(1.25, abs=1e-9)


@pytest.mark.parametrize(("ma", "fw"), [(26.2, 5e-4), (52.4, 5e-4), (26.2, 2e-3)])
def test_slope_is_eq36_and_the_on_axis_derivative(ma: float, fw: float) -> None:
    mc = 0.126
    d = equilibrium_distance(ma, mc, fw)
    slope = force_slope(ma, mc, fw)
    assert slope == pytest.approx(-4.0 * fw / d, rel=1e-12)
    second_form = -4.0 * (2.0 * math.pi * fw**5 / (3.0 * MU0 * ma * mc)) ** 0.25
    assert slope == pytest.approx(second_form, rel=1e-12)

    def on_axis(r: float) -> float:  # magnet straight above, both dipoles down (Fig. 6c)
        return float(np.linalg.norm(aligned_force(np.array([0.0, 0.0, -r]), DOWN, ma, mc)))

    assert on_axis(d) == pytest.approx(fw, rel=1e-12)
    h = 1e-6
    assert (on_axis(d + h) - on_axis(d - h)) / (2 * h) == pytest.approx(slope, rel=1e-6)


@pytest.mark.parametrize("number", [1, 3, 5, 10, 13])
def test_scaled_poses_move_outward_by_the_fourth_root(params, number: int) -> None:
    force = 3e-4 * FORCE_SET[number].direction
    base, _ = force_p(params, DOWN, force)
    for s in (2.0, 4.0, 8.0):
        scaled, residual = force_p(params, DOWN, force, scale=s)
        assert residual < 1e-12
        np.testing.assert_allclose(scaled, base * s**0.25, rtol=1e-7, atol=1e-9)


def test_scaling_cli(tmp_path: Path) -> None:
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.analysis",
            "scaling",
            "--out",
            str(tmp_path),
            "--points",
            "15",
            "--plane",
            "yz",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    for name in ("fig6_scaling.png", "fig7_scaled_poses.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert m["equilibrium_distance_m"] == pytest.approx(0.251, abs=1e-3)
    assert m["force_slope_n_per_m"] == pytest.approx(-8e-3, abs=0.1e-3)
    for s in (2, 4, 8):
        row = m["scaled"][f"x{s}"]
        assert row["levitation_distance_m"] == pytest.approx(
            m["equilibrium_distance_m"] * s**0.25, rel=1e-9
        )
        assert row["max_ratio_error"] < 1e-7
        assert len(row["poses"]) == 15
