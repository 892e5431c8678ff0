"""Capsule body constants against their sources: Lamb's added mass, Stokes/Perrin resistances,
the Hölzer & Sommerfeld drag correlation, the paper's buoyancy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.errors import OutOfRangeError
from sim.plant.body_model import (
    capsule_body,
    prolate_added_mass_coefficients,
    prolate_stokes_resistances,
    terminal_speed_m_s,
)


def test_added_mass_coefficients_match_lamb() -> None:
    """Lamb's table (§373; Newman Table 4.1) for a/b = 2: 0.210, 0.704, 0.240; sphere: ½, ½, 0."""
    np.testing.assert_allclose(
        prolate_added_mass_coefficients(2.0, 1.0), (0.210, 0.704, 0.240), atol=1e-3
    )
    np.testing.assert_allclose(
        prolate_added_mass_coefficients(1.0, 1.0 - 1e-4), (0.5, 0.5, 0.0), atol=1e-3
    )


def test_stokes_resistances_limits_and_perrin() -> None:
    mu, a = 1e-3, 0.01
    ax, br, spin, tumble = prolate_stokes_resistances(a, a * (1 - 1e-4), mu)
    sphere = 6 * math.pi * mu * a
    for value in (ax, br):
        assert value == pytest.approx(sphere, rel=1e-3)
    for value in (spin, tumble):
        assert value == pytest.approx(8 * math.pi * mu * a**3, rel=1e-3)
    # Orientation-averaged mobility reproduces Perrin's translational friction factor.
    b = 0.0055 / 0.012 * a
    ax, br, _, _ = prolate_stokes_resistances(a, b, mu)
    p = b / a
    perrin = math.sqrt(1 - p * p) / (p ** (2 / 3) * math.log((1 + math.sqrt(1 - p * p)) / p))
    r_eq = (a * b * b) ** (1 / 3)
    assert 3 / (1 / ax + 2 / br) == pytest.approx(perrin * 6 * math.pi * mu * r_eq, rel=1e-9)


def hoelzer_sommerfeld_drag_n(params, speed: float, axial: bool) -> float:
    """Drag [N] by the Hölzer & Sommerfeld (2008) correlation for the capsule's spheroid."""
    pl = params.plant
    a, b = 0.5 * params.capsule.length_m, 0.5 * params.capsule.diameter_m
    d_eq = 2 * (a * b * b) ** (1 / 3)
    e = math.sqrt(1 - (b / a) ** 2)
    surface = 2 * math.pi * b * b * (1 + a / (b * e) * math.asin(e))
    phi = math.pi * d_eq**2 / surface
    a_eq = math.pi * d_eq**2 / 4
    phi_perp = a_eq / (math.pi * b * b if axial else math.pi * a * b)
    re = pl.water_density_kg_m3 * speed * d_eq / pl.water_viscosity_pa_s
    cd = (
        8 / (re * math.sqrt(phi_perp))
        + 16 / (re * math.sqrt(phi))
        + 3 / (math.sqrt(re) * phi**0.75)
        + 0.42 * 10 ** (0.4 * (-math.log10(phi)) ** 0.2) / phi_perp
    )
    return 0.5 * pl.water_density_kg_m3 * speed**2 * a_eq * cd


def test_body_constants(params) -> None:
    b = capsule_body(params)
    assert b.mass_kg == pytest.approx(0.0153 / 9.81)
    # The 24 × 11 mm spheroid displaces the paper's buoyancy to within 1 %.
    volume = 4 / 3 * math.pi * b.semi_axis_a_m * b.semi_axis_b_m**2
    g, rho = params.plant.gravity_m_s2, params.plant.water_density_kg_m3
    assert rho * volume * g == pytest.approx(params.capsule.buoyancy_n, rel=0.01)
    assert b.mass_transverse_kg > b.mass_axial_kg > b.mass_kg
    assert b.inertia_transverse_kg_m2 > b.inertia_axial_kg_m2 > 0
    # Linear + quadratic matches Hölzer & Sommerfeld at the terminal speed (both orientations).
    for axial, c1, c2 in (
        (True, b.drag_linear_axial, b.drag_quadratic_axial),
        (False, b.drag_linear_transverse, b.drag_quadratic_transverse),
    ):
        u = terminal_speed_m_s(c1, c2, b.apparent_weight_n)
        assert c1 * u + c2 * u * u == pytest.approx(b.apparent_weight_n, rel=1e-12)
        hs = hoelzer_sommerfeld_drag_n(params, u, axial)
        assert hs == pytest.approx(b.apparent_weight_n, rel=0.03)
        for f in (0.3, 2.0):
            law = c1 * f * u + c2 * (f * u) ** 2
            assert law == pytest.approx(hoelzer_sommerfeld_drag_n(params, f * u, axial), rel=0.2)


def test_typed_errors() -> None:
    with pytest.raises(OutOfRangeError):
        prolate_added_mass_coefficients(1.0, 2.0)
    with pytest.raises(OutOfRangeError):
        prolate_stokes_resistances(0.01, 0.005, -1e-3)
