"""Field lines: they follow the dipole field, start around the capsule and stay cheap."""

from __future__ import annotations

import numpy as np

from sim.magnetics.dipole import dipole_field
from sim.magnetics.field_lines import FieldLineSettings, seed_points, trace, trace_segments

P_A = np.array([0.45, 0.0, 0.05])
M_A = np.array([0.0, 0.0, -26.2])
P_C = np.array([0.45, 0.0, -0.2])


def test_at_least_24_lines_seeded_around_the_capsule() -> None:
    settings = FieldLineSettings()
    assert settings.n_lines >= 24
    seeds = seed_points(P_C, np.array([0.0, 0.0, 1.0]), settings)
    assert seeds.shape == (settings.n_lines, 3)
    distance = np.linalg.norm(seeds - P_C, axis=1)
    assert distance.max() <= max(settings.ring_radii_m) + 1e-12
    np.testing.assert_allclose(seeds[:, 2], P_C[2])  # the plane perpendicular to the axis


def test_lines_are_tangent_to_the_field() -> None:
    settings = FieldLineSettings(n_steps=10)
    seeds = seed_points(P_C, dipole_field(P_C - P_A, M_A), settings)
    lines = trace(seeds, P_A, M_A, settings)
    steps = np.diff(lines, axis=1)
    mid = 0.5 * (lines[:, 1:] + lines[:, :-1])
    field = dipole_field(mid - P_A, M_A)
    cos = np.sum(steps * field, axis=-1) / (
        np.linalg.norm(steps, axis=-1) * np.linalg.norm(field, axis=-1)
    )
    n = len(seeds)
    assert np.all(cos[:n] > 0.999)  # along the field
    assert np.all(cos[n:] < -0.999)  # against it
    np.testing.assert_allclose(np.linalg.norm(steps, axis=-1), settings.step_m, rtol=1e-3)


def test_lines_stop_at_the_magnet() -> None:
    settings = FieldLineSettings(n_steps=80, step_m=0.006)
    lines = trace(seed_points(P_C, [0, 0, 1], settings), P_A, M_A, settings)
    r = np.linalg.norm(lines - P_A, axis=-1)
    assert r.min() > settings.stop_radius_m - settings.step_m
    assert np.isfinite(lines).all()


def test_segments_have_a_fixed_shape() -> None:
    """One update's cost is the bench's ``field_lines_update_ms_p50``."""
    settings = FieldLineSettings()
    points, colors = trace_segments(P_C, P_A, M_A, settings)
    assert points.shape == (settings.n_segments, 2, 3) and points.dtype == np.float32
    assert colors.shape == (settings.n_segments, 2, 3) and colors.dtype == np.uint8
    moved, _ = trace_segments(P_C + [0.001, 0, 0], P_A, M_A, settings)
    assert moved.shape == points.shape and not np.array_equal(moved, points)
