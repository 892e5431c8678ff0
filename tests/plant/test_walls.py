"""Contacts through the walls' distance field: containment in the stomach, Coulomb friction."""

from __future__ import annotations

import math

import igl
import numpy as np
import pytest

from sim.anatomy import DistanceGrid, default_stomach
from sim.plant.capsule import CapsulePlant
from sim.plant.walls import Walls
from sim.scene import Scene, scene_setup


@pytest.fixture(scope="module")
def stomach_plant(params) -> CapsulePlant:
    return CapsulePlant(params, walls=scene_setup(Scene.STOMACH, params).walls)


def _axis_points(positions: np.ndarray, headings: np.ndarray, half_length: float) -> np.ndarray:
    z = np.linspace(-half_length, half_length, 21)
    return (positions[:, None, :] + z[None, :, None] * headings[:, None, :]).reshape(-1, 3)


def _contact_events(in_contact: np.ndarray) -> int:
    """How many times the capsule came into contact (a run of contact steps is one event)."""
    return int(in_contact[0]) + int(np.sum(in_contact[1:] & ~in_contact[:-1]))


@pytest.mark.parametrize("seed", range(4))
def test_large_random_pushes_never_take_the_capsule_out_of_the_stomach(
    stomach_plant: CapsulePlant, seed: int
) -> None:
    """2500 steps (4 seeds: 10⁴ in all) under random forces of up to 50 mN (100 × its apparent
    weight), changed every 20 ms, from rest below home: every point of the capsule's axis stays
    inside the mesh by its radius (exact point–mesh distance, libigl), to within the grid's and
    the sampling's error; and it really went places, touching the wall again and again.

    The trajectory is chaotic (another CPU's floating point gives another one), so the claims
    are on what every trajectory shows. Measured on seeds 0–23 (AMD EPYC): the deepest dip
    −0.23 mm (bound −0.8 mm), at least 22 contacts (bound 10), a range of at least 77 mm
    (bound 38 mm)."""
    plant = stomach_plant
    plant.reset()
    rng = np.random.default_rng(seed)
    positions, headings, in_contact = [], [], []
    for _ in range(125):
        push = rng.normal(size=3)
        push *= rng.uniform(0.0, 0.05) / np.linalg.norm(push)
        for _ in range(20):
            plant.step(None, 1, external_force_n=push)
            s = plant.state
            positions.append(s.position_m)
            headings.append(s.heading)
            in_contact.append(bool(np.any(plant.last_force_n.contact != 0.0)))
    positions, headings = np.array(positions), np.array(headings)
    assert len(positions) == 2500
    mesh = default_stomach()
    pts = _axis_points(positions, headings, plant.body.segment_half_length_m)
    d = igl.signed_distance(
        pts, mesh.vertices_m, mesh.faces, igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    )[0]
    clearance = -d - plant.body.radius_m
    assert clearance.min() > -0.8e-3  # grid ≤ 0.36 mm + dip between axis samples ≤ 0.25 mm
    # It really went places: came into contact with the wall many times, and travelled.
    assert _contact_events(np.array(in_contact)) >= 10
    assert np.ptp(positions, axis=0).max() > 0.038


def test_rolls_down_the_wall_below_home_without_gaining_energy(
    stomach_plant: CapsulePlant,
) -> None:
    """Put down on the posterior wall below home, the capsule rolls into a trough of the
    mucosa (friction stops sliding, not rolling): its energy (kinetic with the fluid's, and the
    apparent weight's potential) only falls, the wall carries its weight, it ends lower."""
    plant = stomach_plant
    start = plant.reset()
    home = default_stomach().home_m
    assert start.position_m[:2] == pytest.approx(home[:2])
    assert start.position_m[2] < home[2] - 0.02
    energy = [plant.energy_j(None)]
    for _ in range(120):
        plant.step(None, 100)
        energy.append(plant.energy_j(None))
    energy = np.array(energy)
    drop = energy[0] - energy.min()
    assert drop > 0.0
    assert np.diff(energy).max() <= 0.01 * drop
    assert plant.state.position_m[2] < start.position_m[2] - 0.002  # the trough is lower
    assert np.linalg.norm(plant.state.velocity_m_s) < 0.01
    assert plant.last_force_n.contact[2] > 0.5 * plant.body.apparent_weight_n


def _slope_walls(params, slope_deg: float, friction: float) -> Walls:
    """A floor tilted by ``slope_deg`` about world y (its distance field is linear: the
    trilinear lookup is exact), the capsule resting on it mid-slope."""
    a = math.radians(slope_deg)
    n = np.array([-math.sin(a), 0.0, math.cos(a)])  # the floor's upward normal
    origin = np.array([0.35, -0.1, -0.35])
    h, shape = 0.005, (41, 41, 41)
    axes = [origin[k] + h * np.arange(shape[k]) for k in range(3)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    floor_point = np.array([0.45, 0.0, -0.25])
    values = -((x - floor_point) @ n)  # negative above the floor (the free space)
    grid = DistanceGrid(np.ascontiguousarray(values), origin, h)
    return Walls(grid, friction, floor_point + 0.03 * n)


@pytest.mark.parametrize(
    ("slope_deg", "friction", "slides"),
    [(8.0, 0.2, False), (8.0, 0.0, True), (20.0, 0.2, True)],
)
def test_coulomb_friction_holds_below_its_angle_and_slips_above(
    params, slope_deg: float, friction: float, slides: bool
) -> None:
    """Static friction holds the capsule on a slope with tan θ < μ (tan 8° = 0.14 < 0.2) and
    lets it slide above (tan 20° = 0.36); without friction it slides on any slope.

    The walls' ``rest_above_m`` is above the slope: :meth:`CapsulePlant.reset` drops the capsule
    straight down onto it."""
    walls = _slope_walls(params, slope_deg, friction)
    plant = CapsulePlant(params, walls=walls)
    a = math.radians(slope_deg)
    # Lying along the slope, so that it cannot roll (across it, it would roll down).
    start = plant.reset(heading=np.array([math.cos(a), 0.0, math.sin(a)]))
    plant.step(None, 1500)
    moved = np.linalg.norm(plant.state.position_m - start.position_m)
    if slides:
        assert moved > 0.01
        assert plant.state.velocity_m_s[0] < 0.0  # the floor rises towards +x
    else:
        assert moved < 1e-4
        # The friction force carries the weight's component along the slope, within μ N.
        f = plant.last_force_n.contact
        n = np.array([-math.sin(a), 0.0, math.cos(a)])
        normal = float(f @ n)
        tangential = float(np.linalg.norm(f - normal * n))
        w = plant.body.apparent_weight_n
        assert normal == pytest.approx(w * math.cos(a), rel=0.02)
        assert tangential == pytest.approx(w * math.sin(a), rel=0.02)
        assert tangential <= friction * normal + 1e-12
