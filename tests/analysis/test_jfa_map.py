"""The jfa map (Figs. 3, 4), its force poses, and its command line: regression values."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.analysis.force_poses import (
    FORCE_SET,
    field_heading_error_rad,
    force_p,
    levitation_p,
    solve_force_poses,
    total_force,
)
from sim.analysis.jfa_map import (
    CORE,
    REACHABLE,
    UNREACHABLE,
    compute_slice,
    parse_heading,
)
from sim.analysis.sigma5 import sigma5_map
from sim.errors import InvalidInputError
from sim.magnetics.dipole import actuator_heading, aligned_heading

DOWN = np.array([0.0, 0.0, -1.0])
SIDEWAYS = np.array([-1.0, 0.0, 0.0])
MIRROR_Y = np.diag([1.0, -1.0, 1.0])
MIRROR_X = np.diag([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def down_slices(arm, params):
    return {plane: compute_slice(arm, params, DOWN, plane, 25) for plane in ("yz", "xz")}


def test_sigma5_of_jf_is_never_zero() -> None:
    result = sigma5_map(n=41)
    assert np.nanmin(result.sigma5) > 0.12  # the paper: 0.123 at the minimum
    assert result.sigma6_max < 1e-12


def test_levitation_distances_match_the_paper(params) -> None:
    down = np.linalg.norm(levitation_p(params, DOWN))
    sideways = np.linalg.norm(levitation_p(params, SIDEWAYS))
    assert down == pytest.approx(0.252, abs=1.5e-3)
    assert sideways == pytest.approx(0.212, abs=1.5e-3)
    # Magnet straight above the capsule in both cases.
    for h in (DOWN, SIDEWAYS):
        p = levitation_p(params, h)
        assert np.linalg.norm(p[:2]) < 1e-9 and p[2] < 0


def test_reachable_grid_points_hold_eq19_and_the_position(arm, params, down_slices) -> None:
    for sl in down_slices.values():
        ok = np.argwhere(sl.status == REACHABLE)
        assert len(ok) > 0.5 * sl.status.size
        for i, j in ok:
            pose = arm.magnet_pose(sl.q_rad[i, j])
            p = sl.capsule_m - sl.magnet_positions_m[i, j]
            assert np.linalg.norm(pose.position_m - sl.magnet_positions_m[i, j]) < 1e-6
            assert np.linalg.norm(pose.dipole - actuator_heading(p, DOWN)) < 1e-6
            # ... and the field the arm's magnet applies at the capsule points the capsule down.
            assert aligned_heading(p, pose.dipole) @ DOWN > 1.0 - 1e-10


def test_map_is_sane(down_slices) -> None:
    for sl in down_slices.values():
        reachable = sl.sigma[sl.status == REACHABLE]
        assert np.isfinite(reachable).all() and reachable.min() >= 1.0
        assert np.isnan(sl.sigma[sl.status != REACHABLE]).all()
        assert (sl.status == CORE).sum() > 0
        assert 0.0 <= sl.near_singular_fraction < 0.2
        assert np.isfinite(sl.sigma_f[sl.status != CORE]).all()
    # The x–z plane reaches back past the arm's base: part of it lies outside the workspace.
    assert (down_slices["xz"].status == UNREACHABLE).any()


def test_magnetics_alone_is_symmetric_about_the_dipole_axis(down_slices) -> None:
    """σ of J̃_F⁺ (no arm): mirror-symmetric about the vertical through the capsule, and the
    same on both planes (rotational symmetry about z for ĥ = −z)."""
    yz, xz = down_slices["yz"].sigma_f, down_slices["xz"].sigma_f
    np.testing.assert_allclose(yz, yz[:, ::-1], rtol=1e-9, equal_nan=True)
    np.testing.assert_allclose(yz, xz, rtol=1e-9, equal_nan=True)


def test_force_poses_mirror_in_the_plane(arm, params) -> None:
    poses = {p.number: p for p in solve_force_poses(arm, params, DOWN)}
    assert max(field_heading_error_rad(p, DOWN) for p in poses.values()) < 1e-9
    # y–z plane: +y ↔ −y (3, 7), +y+z ↔ −y+z (2, 8), +y−z ↔ −y−z (4, 6).
    for a, b in ((3, 7), (2, 8), (4, 6)):
        np.testing.assert_allclose(poses[a].p_m, MIRROR_Y @ poses[b].p_m, atol=1e-9)
    # x–z plane: +x ↔ −x (10, 13), +x+z ↔ −x+z (9, 14), +x−z ↔ −x−z (11, 12).
    for a, b in ((10, 13), (9, 14), (11, 12)):
        np.testing.assert_allclose(poses[a].p_m, MIRROR_X @ poses[b].p_m, atol=1e-9)
    # ±z and pose 0 straight above the capsule.
    for n in (0, 1, 5):
        assert np.linalg.norm(poses[n].p_m[:2]) < 1e-9


@pytest.mark.parametrize("heading", [DOWN, SIDEWAYS])
def test_force_poses_apply_their_force_with_the_wanted_heading(params, heading) -> None:
    for spec in FORCE_SET:
        force = 3e-4 * spec.direction
        p, residual = force_p(params, heading, force)
        assert residual < 1e-12
        np.testing.assert_allclose(total_force(p, heading, params), force, atol=1e-12)
        h = aligned_heading(p, actuator_heading(p, heading))
        assert h @ heading > 1.0 - 1e-12
        for plane in spec.planes:  # symmetric headings keep the pose in its plane
            axis = {"yz": 0, "xz": 1}[plane]
            assert abs(p[axis]) < 1e-9


def test_force_set_is_documented_set() -> None:
    numbers = [s.number for s in FORCE_SET]
    assert numbers == list(range(15))
    dirs = {tuple(np.round(s.direction, 9)) for s in FORCE_SET[1:]}
    assert len(dirs) == 14
    for axis in np.eye(3):
        assert tuple(axis) in dirs and tuple(-axis + 0.0) in dirs
    np.testing.assert_allclose(FORCE_SET[13].direction, [-1.0, 0.0, 0.0])  # as in the paper


def test_two_processes_give_the_same_map(arm, params) -> None:
    one = compute_slice(arm, params, SIDEWAYS, "yz", 15, workers=1)
    two = compute_slice(arm, params, SIDEWAYS, "yz", 15, workers=2)
    np.testing.assert_array_equal(one.status, two.status)
    np.testing.assert_allclose(one.sigma, two.sigma, rtol=1e-12, equal_nan=True)
    positions, sigma = one  # the console's unpacking
    assert positions.shape == (15, 15, 3) and sigma.shape == (15, 15)


def test_parse_heading() -> None:
    np.testing.assert_array_equal(parse_heading("-z"), DOWN)
    np.testing.assert_array_equal(parse_heading("+x"), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(parse_heading("1, 0, 1"), np.array([1.0, 0.0, 1.0]) / 2**0.5)
    for bad in ("0,0,0", "q", "1,2", "nan,0,1"):
        with pytest.raises(InvalidInputError):
            parse_heading(bad)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim.analysis", *args], capture_output=True, text=True
    )


def test_coarse_jfa_map_cli(tmp_path: Path) -> None:
    run = _cli("jfa-map", "--out", str(tmp_path), "--points", "25", "--heading", "-x")
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    png = (tmp_path / "jfa_map.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert metrics["levitation_distance_m"] == pytest.approx(0.212, abs=1.5e-3)
    assert metrics["grid"] == [25, 25]
    assert 0.0 <= metrics["near_singular_fraction"] < 0.2
    assert 0.5 < metrics["reachable_fraction"] <= 1.0
    assert set(metrics["unreachable_forces"]) <= set(range(15))
    assert metrics["wall_seconds"] > 0
    assert len(metrics["force_poses"]) == 15
    assert all(p["residual_n"] < 1e-12 for p in metrics["force_poses"])
    for plane in ("yz", "xz"):
        by = metrics["by_plane"][plane]
        assert by["ik_max_position_error_m"] < 1e-6
        assert by["eq19_max_dipole_error_rad"] < 1e-6


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--heading", "0,0,0"], "--heading"),
        (["--heading", "up"], "--heading"),
        (["--plane", "xy"], "--plane"),
        (["--points", "5"], "--points"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_jfa_arguments_exit_with_a_message(tmp_path: Path, args, needle) -> None:
    run = _cli("jfa-map", "--out", str(tmp_path), *args)
    assert run.returncode == 2 and needle in run.stderr
