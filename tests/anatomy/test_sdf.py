"""The distance grid: agrees with libigl's exact point-to-mesh distance where contacts happen."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from sim.anatomy import DistanceGrid, box_grid, default_stomach, default_stomach_sdf, mesh_grid
from sim.anatomy.sdf import cached_mesh_grid, mesh_key
from sim.errors import InvalidInputError

#: The band that matters for contacts: the capsule's axis points within its radius (5.5 mm) plus
#: the speculative reach of a step of the wall, and just beyond it (penetration).
BAND_INSIDE_M, BAND_OUTSIDE_M = 0.009, 0.002


@pytest.fixture(scope="module")
def grid() -> DistanceGrid:
    return default_stomach_sdf()


def _exact(points: np.ndarray) -> np.ndarray:
    mesh = default_stomach()
    return igl.signed_distance(
        points, mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )[0]


def test_grid_matches_exact_distance_in_the_contact_band(grid: DistanceGrid) -> None:
    mesh = default_stomach()
    rng = np.random.default_rng(7)
    pts = rng.uniform(mesh.vertices_m.min(0), mesh.vertices_m.max(0), (300_000, 3))
    exact = _exact(pts)
    band = (exact > -BAND_INSIDE_M) & (exact < BAND_OUTSIDE_M)
    assert band.sum() > 20_000
    err = np.abs(grid.distance_m(pts[band]) - exact[band])
    assert err.max() <= 0.5e-3
    # Far inside, the grid is only a bound, but keeps its sign.
    deep = exact < -0.02
    assert (grid.distance_m(pts[deep]) < -0.01).all()
    assert (grid.distance_m(pts[exact > 0.005]) > 0.0).all()


def test_gradient_is_the_wall_normal_in_the_band(grid: DistanceGrid) -> None:
    mesh = default_stomach()
    rng = np.random.default_rng(8)
    pts = rng.uniform(mesh.vertices_m.min(0), mesh.vertices_m.max(0), (100_000, 3))
    d, _, closest, _ = igl.signed_distance(
        pts, mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )
    band = np.flatnonzero((d < -0.003) & (d > -0.008))
    away = (pts[band] - closest[band]) / d[band, None]  # unit, pointing out of the lumen
    # Leave out points within 1 mm of the medial axis (the narrow stubs' axes, fold crests),
    # where the wall's nearest point, hence the normal, is not unique: 1 mm further in, the
    # depth there grows by less than 1 mm.
    d_in = igl.signed_distance(
        pts[band] - 1e-3 * away, mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )[0]
    unique = d_in < d[band] - 0.9e-3
    assert unique.mean() > 0.95
    band, away = band[unique], away[unique]
    _, g = grid.lookup(pts[band])
    cos = (g * away).sum(axis=1) / np.linalg.norm(g, axis=1)
    assert np.quantile(cos, 0.05) > 0.95  # within ≈ 18° for 95 % (folds' crests bend it)
    assert cos.min() > 0.3


def test_gradient_is_the_interpolants_derivative(grid: DistanceGrid) -> None:
    rng = np.random.default_rng(9)
    pts = default_stomach().home_m + rng.uniform(-0.05, 0.05, (200, 3))
    _, g = grid.lookup(pts)
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (grid.distance_m(pts + e) - grid.distance_m(pts - e)) / (2 * h)
        # Exact except where a step crosses a cell face (the interpolant's kink).
        close = np.abs(fd - g[:, k]) < 1e-6
        assert close.mean() > 0.97


def test_box_grid_is_exact_near_the_faces() -> None:
    lo, hi = np.array([0.35, -0.1, -0.275]), np.array([0.55, 0.1, -0.125])
    grid = box_grid(lo, hi, 0.002, 0.01)
    rng = np.random.default_rng(3)
    # Points within 8 mm of the floor, away from the walls: d = −(z − z_floor).
    pts = np.column_stack(
        [
            rng.uniform(lo[0] + 0.02, hi[0] - 0.02, 500),
            rng.uniform(lo[1] + 0.02, hi[1] - 0.02, 500),
            rng.uniform(lo[2] - 0.002, lo[2] + 0.008, 500),
        ]
    )
    d, g = grid.lookup(pts)
    assert d == pytest.approx(lo[2] - pts[:, 2], abs=1e-12)
    assert g == pytest.approx(np.tile([0.0, 0.0, -1.0], (500, 1)), abs=1e-9)


def test_outside_the_grid_distance_grows_and_points_away() -> None:
    grid = box_grid(np.zeros(3), np.ones(3) * 0.1, 0.01, 0.02)
    d1, g1 = grid.lookup(np.array([0.05, 0.05, 0.5]))
    d2, _ = grid.lookup(np.array([0.05, 0.05, 0.6]))
    assert d2 - d1 == pytest.approx(0.1)
    assert g1 == pytest.approx([0.0, 0.0, 1.0])


def test_lookup_refuses_bad_points(grid: DistanceGrid) -> None:
    with pytest.raises(InvalidInputError):
        grid.lookup(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(InvalidInputError):
        grid.lookup(np.zeros(2))


def test_cache_round_trip_and_invalidation(tmp_path) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float) * 0.05
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    path = tmp_path / "sdf.npz"
    built = cached_mesh_grid(path, v, f, 0.005, 0.01)
    assert path.exists()
    t0 = path.stat().st_mtime_ns
    again = cached_mesh_grid(path, v, f, 0.005, 0.01)
    assert path.stat().st_mtime_ns == t0  # read, not rebuilt
    assert np.allclose(again.values_m, built.values_m, atol=1e-7)  # stored as float32
    assert DistanceGrid.load(path, mesh_key(v * 2, f, 0.005, 0.01)) is None
    # The tetrahedron's inside is negative, its outside positive.
    inside, outside = np.array([0.01, 0.01, 0.01]), np.ones(3) * 0.05
    assert built.distance_m(inside) < 0.0 < built.distance_m(outside)


def test_mesh_grid_checks_its_spacing() -> None:
    v = np.eye(3)
    with pytest.raises(InvalidInputError):
        mesh_grid(v, np.array([[0, 1, 2]]), 0.0, 0.01)


def test_shipped_grid_loads_from_its_cache() -> None:
    """The cache is written and read back to the same grid (its load time is the bench's
    ``stomach_sdf_cache_load_s``)."""
    from sim.anatomy.assets import SDF_CACHE, STOMACH_DIR, stomach_sdf

    default_stomach_sdf()  # built (or read) once
    assert (STOMACH_DIR / SDF_CACHE).exists()
    loaded = stomach_sdf(default_stomach(), STOMACH_DIR / SDF_CACHE)
    built = default_stomach_sdf()
    probe = np.array([[0.0, 0.0, 0.0], [0.01, -0.02, 0.03]]) + default_stomach().home_m
    assert np.array_equal(loaded.distance_m(probe), built.distance_m(probe))
