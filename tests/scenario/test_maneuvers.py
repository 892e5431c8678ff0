"""The paper's maneuvers as reference trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.errors import OutOfRangeError
from sim.scenario import maneuvers as mv

START = np.array([0.45, 0.0, -0.20])


def test_raster_is_a_square_wave_at_constant_speed() -> None:
    m = mv.raster(START, speed_m_s=0.004)
    ts = np.linspace(0, m.duration_s, 2001)
    pts = np.array([m.reference(t).position_m for t in ts])
    assert np.ptp(pts[:, 2]) == pytest.approx(0.025)  # amplitude 25 mm
    assert np.ptp(pts[:, 1]) == pytest.approx(0.120)  # three 40 mm periods
    assert np.allclose(pts[:, 0], START[0])
    speeds = np.linalg.norm(np.diff(pts, axis=0), axis=1) / np.diff(ts)
    assert np.median(speeds) == pytest.approx(0.004, rel=1e-6)
    assert (np.diff(pts[:, 1]) <= 1e-12).all()  # right to left, never back
    np.testing.assert_allclose(m.reference(3.0).heading, [1, 0, 0])


def test_rcm_keeps_distance_to_and_points_at_its_fixed_point() -> None:
    m = mv.rcm(START)
    assert m.duration_s == pytest.approx(2 * math.pi * 0.02 / 0.002)  # ≈ 63 s, the paper: 62 s
    for t in np.linspace(0, m.duration_s, 50):
        ref = m.reference(t)
        d = m.aim_point_m - ref.position_m
        assert np.linalg.norm(d) == pytest.approx(0.04)
        np.testing.assert_allclose(ref.heading, d / np.linalg.norm(d))


def test_heading_change_holds_position_and_turns() -> None:
    m = mv.heading_change(START)
    np.testing.assert_allclose(m.reference(0).heading, [0, 0, -1])
    np.testing.assert_allclose(m.reference(m.duration_s).heading, [0, -1, 0], atol=1e-12)
    mid = m.reference(m.duration_s / 2)
    np.testing.assert_allclose(mid.position_m, START)
    assert np.linalg.norm(mid.heading) == pytest.approx(1.0)


def test_ushape_constant_heading() -> None:
    m = mv.ushape(START)
    assert m.path_length_m == pytest.approx(0.12)
    assert m.duration_s == pytest.approx(60.0)
    assert np.allclose(m.reference(10).heading, [0, 0, -1])
    np.testing.assert_allclose(m.reference(1e9).position_m, START + [0, -0.03, 0])


def test_bad_speed_is_refused() -> None:
    with pytest.raises(OutOfRangeError):
        mv.raster(START, speed_m_s=-1.0)
