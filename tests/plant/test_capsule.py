"""The capsule plant: rest, levitation, alignment, energy, containment under random pushes,
terminal velocity, contact torque, speed, typed errors (coefficients: test_plant_model.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import magnetics as mg
from sim.errors import InvalidInputError, NonFiniteError, NotUnitVectorError, OutOfRangeError
from sim.plant.body_model import terminal_speed_m_s
from sim.plant.capsule import CONTAINMENT_TOL_M, CapsulePlant, heading_quaternion
from sim.plant.fields import FieldModel, MagnetState, make_field

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture
def plant(params) -> CapsulePlant:
    return CapsulePlant(params)


def above(point: np.ndarray, r: float) -> MagnetState:
    """The magnet ``r`` straight above ``point``, dipole down."""
    return MagnetState(np.asarray(point) + np.array([0.0, 0.0, r]), DOWN)


def angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def assert_inside(plant: CapsulePlant, params) -> None:
    s = plant.state
    b = plant.body
    lo, hi = params.scene.tank_min_m, params.scene.tank_max_m
    for end in (1.0, -1.0):
        e = s.position_m + end * b.segment_half_length_m * s.heading
        assert np.all(e - b.radius_m >= lo - CONTAINMENT_TOL_M), (e, lo)
        assert np.all(e + b.radius_m <= hi + CONTAINMENT_TOL_M), (e, hi)


# -- rest, levitation, alignment ---------------------------------------------------------------


@pytest.mark.parametrize("magnet", [None, "far"])
def test_rests_on_the_floor_without_magnet(plant, params, magnet) -> None:
    start = plant.state
    assert start.position_m[2] == pytest.approx(params.scene.tank_min_m[2] + plant.body.radius_m)
    ms = None if magnet is None else above(start.position_m, 20.0)
    plant.step(ms, 2000)
    end = plant.state
    np.testing.assert_allclose(end.position_m, start.position_m, atol=1e-6)
    np.testing.assert_allclose(end.heading, start.heading, atol=1e-6)
    assert np.linalg.norm(end.velocity_m_s) < 1e-6
    contact = plant.last_force_n.contact
    assert contact[2] == pytest.approx(plant.body.apparent_weight_n, rel=1e-3)
    assert np.linalg.norm(plant.last_force_n.total) < 1e-6


def test_force_balance_at_the_dipole_equilibrium(plant, params) -> None:
    """Capsule pointing down at ‖p‖ = eq. (35) below the magnet: total force zero; it hovers."""
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    r_eq = mg.equilibrium_distance(ma, mc, params.capsule.apparent_weight_n)
    pc = np.asarray(params.scene.tank_center_m)
    ms = above(pc, r_eq)
    plant.reset(pc, DOWN)
    plant.step(ms)
    forces = plant.last_force_n
    np.testing.assert_allclose(forces.magnetic, [0, 0, plant.body.apparent_weight_n], rtol=1e-9)
    assert np.linalg.norm(forces.total) < 1e-12
    plant.step(ms, 499)
    np.testing.assert_allclose(plant.state.position_m, pc, atol=1e-6)
    # The cheap accessor agrees with the full state, and is a copy.
    np.testing.assert_array_equal(plant.position_m, plant.state.position_m)
    plant.position_m[0] = 99.0
    assert plant.state.position_m[0] != 99.0


def test_lifts_off_the_floor_and_hovers_for_a_while(plant, params) -> None:
    """Open loop the axial equilibrium is unstable (eq. 36: stiffness −4‖f_w‖/‖p‖, growth rate
    √(8 mN/m / M) ≈ 2 s⁻¹): 1 mm inside the equilibrium distance the capsule lifts off and stays
    near the equilibrium point for a short horizon; 1 mm outside it stays on the floor."""
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    r_eq = mg.equilibrium_distance(ma, mc, params.capsule.apparent_weight_n)
    plant.reset(heading=DOWN)
    standing = plant.state.position_m
    plant.step(above(standing, r_eq + 1e-3), 500)
    np.testing.assert_allclose(plant.state.position_m, standing, atol=1e-6)
    plant.reset(heading=DOWN)
    ms = above(standing, r_eq - 1e-3)
    equilibrium = standing + np.array([0.0, 0.0, -1e-3])  # where the force balances
    plant.step(ms, 500)
    s = plant.state
    assert s.position_m[2] > standing[2] + 1e-4  # lifted
    assert np.linalg.norm(plant.last_force_n.contact) == 0.0
    assert np.linalg.norm(s.position_m - equilibrium) < 4e-3
    assert angle_deg(s.heading, DOWN) < 0.01


@pytest.mark.parametrize("r", [0.21, 0.25])
def test_heading_aligns_with_the_field_within_a_second(plant, params, r) -> None:
    """From 90° off, in free water below the magnet: < 6° after 1 s, < 2° after 3 s."""
    pc = np.asarray(params.scene.tank_center_m)
    ms = above(pc, r)
    plant.reset(pc, np.array([1.0, 0.0, 0.0]))
    errors = []
    for _ in range(30):
        plant.step(ms, 100)
        s = plant.state
        errors.append(angle_deg(s.heading, plant.field.field(ms, s.position_m)))
    print(r, [round(e, 2) for e in errors[::5]])
    assert errors[9] < 6.0
    assert errors[-1] < 2.0


def test_magnetic_wrench_uses_the_actual_heading(params) -> None:
    pc = np.asarray(params.scene.tank_center_m)
    pa = pc + np.array([0.03, -0.02, 0.2])
    wrist = pa + np.array([[0.05, 0.0, 0.1], [0.0, -0.03, 0.03]])
    ms = MagnetState(pa, np.array([0.0, 0.6, -0.8]), wrist)
    for model in FieldModel:
        field = make_field(model, params)
        plant = CapsulePlant(params, field)
        u = np.array([0.3, -0.5, 0.2])
        u /= np.linalg.norm(u)
        plant.reset(pc, u)
        plant.step(ms)
        f, tau = field.force_torque(ms, pc, params.capsule.dipole_moment_a_m2 * u)
        np.testing.assert_allclose(plant.last_force_n.magnetic, f, rtol=1e-9)
        np.testing.assert_allclose(plant.last_torque_nm.magnetic, tau, rtol=1e-9)
        assert np.linalg.norm(tau) > 1e-6  # misaligned: a real torque


def test_tilted_capsule_topples_flat(plant, params) -> None:
    """Resting on one end, tilted: the floor's push at that end turns it flat (contact torque)."""
    u = np.array([math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))])
    plant.reset(heading=u)
    plant.step(None, 3000)
    s = plant.state
    assert abs(s.heading[2]) < 0.02
    floor = params.scene.tank_min_m[2]
    assert s.position_m[2] == pytest.approx(floor + plant.body.radius_m, abs=2e-4)
    assert_inside(plant, params)


# -- integration ------------------------------------------------------------------------------


def run_energy(params, r: float, seconds: float) -> np.ndarray:
    plant = CapsulePlant(params)
    pc = np.asarray(params.scene.tank_center_m)
    ms = above(pc, r)
    plant.reset(pc, np.array([1.0, 0.0, 0.0]))
    energy = [plant.energy_j(ms)]
    for _ in range(int(seconds * 1000)):
        plant.step(ms)
        energy.append(plant.energy_j(ms))
        assert np.isfinite(plant.state.position_m).all()
    assert_inside(plant, params)
    return np.array(energy)


def test_energy_does_not_grow_at_1khz_in_a_strong_field(params) -> None:
    """‖p‖ = 0.12 m, 90° off: the capsule swings into line (ω_n ≈ 80 rad/s) and is pulled to
    the lid. Drag and inelastic contacts only take energy out; the integrator must not add."""
    energy = run_energy(params, 0.12, 5.0)
    lost = energy[0] - energy.min()
    assert lost > 1e-3  # it did fall deep into the field
    assert energy.max() <= energy[0] + 1e-3 * lost
    assert np.diff(energy).max() < 1e-3 * lost


def test_energy_stays_bounded_without_drag(params) -> None:
    """The same without water (no drag): energy may wobble by the scheme's O(dt) error as the
    capsule plunges into the field, but stays bounded (no growth)."""
    dry = dataclasses.replace(
        params,
        plant=dataclasses.replace(
            params.plant, drag_cd_axial=0.0, drag_cd_transverse=0.0, water_viscosity_pa_s=1e-12
        ),
    )
    energy = run_energy(dry, 0.12, 5.0)
    depth = energy[0] - energy.min()
    assert energy.max() <= energy[0] + 0.05 * depth
    assert energy[-1000:].max() <= energy[0]


def sinking_speed(mass: float, c1: float, c2: float, force: float, t: float) -> float:
    """Exact v(t) of M v̇ = F − c1 v − c2 v², v(0) = 0 (roots U > 0 > v₋ of c2 v² + c1 v = F)."""
    u = terminal_speed_m_s(c1, c2, force)
    v_minus = -c1 / c2 - u
    a = (u / v_minus) * math.exp(-(c2 / mass) * (u - v_minus) * t)
    return (u - a * v_minus) / (1.0 - a)


def test_terminal_velocity_matches_the_drag_law(plant, params) -> None:
    """Free sinking from the lid, broadside and end-on: the speed follows the drag law's exact
    solution and reaches its terminal speed (0.079 m/s broadside, 0.112 m/s end-on)."""
    top = params.scene.tank_max_m[2]
    b = plant.body
    for heading, mass, c1, c2 in (
        (
            np.array([1.0, 0.0, 0.0]),
            b.mass_transverse_kg,
            b.drag_linear_transverse,
            b.drag_quadratic_transverse,
        ),
        (DOWN, b.mass_axial_kg, b.drag_linear_axial, b.drag_quadratic_axial),
    ):
        ext = b.radius_m if heading[2] == 0 else b.semi_axis_a_m
        pc = np.array([params.scene.tank_center_m[0], 0.0, top - ext])
        plant.reset(pc, heading)
        u = terminal_speed_m_s(c1, c2, b.apparent_weight_n)
        for t in (0.3, 0.6, 1.2):
            plant.step(None, round((t - plant.state.t_s) * 1000))
            want = sinking_speed(mass, c1, c2, b.apparent_weight_n, t)
            assert -plant.state.velocity_m_s[2] == pytest.approx(want, rel=3e-3)
        assert -plant.state.velocity_m_s[2] == pytest.approx(u, rel=0.01)
        np.testing.assert_allclose(plant.state.velocity_m_s[:2], 0.0, atol=1e-9)
        np.testing.assert_allclose(plant.state.heading, heading, atol=1e-9)
        assert plant.last_force_n.contact[2] == 0.0  # still falling freely


unit3 = st.tuples(*(st.floats(-1, 1),) * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    start=st.tuples(*(st.floats(0, 1),) * 3),
    heading=unit3,
    velocity=st.tuples(*(st.floats(-1.0, 1.0),) * 3),
    spin=st.tuples(*(st.floats(-60.0, 60.0),) * 3),
    push=st.tuples(*(st.floats(-0.5, 0.5),) * 3),
    magnet=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(0.02, 0.2)),
    dipole=unit3,
)
def test_walls_are_never_crossed(
    params, start, heading, velocity, spin, push, magnet, dipole
) -> None:
    plant = CapsulePlant(params)
    a = plant.body.semi_axis_a_m
    lo, hi = params.scene.tank_min_m + a, params.scene.tank_max_m - a
    plant.reset(
        lo + np.asarray(start) * (hi - lo),
        np.asarray(heading) / np.linalg.norm(heading),
        velocity,
        spin,
    )
    top_centre = np.array([*params.scene.tank_center_m[:2], params.scene.tank_max_m[2]])
    ms = MagnetState(top_centre + np.asarray(magnet), np.asarray(dipole) / np.linalg.norm(dipole))
    rng = np.random.default_rng(0)
    for _ in range(30):
        plant.step(ms, 10, external_force_n=np.asarray(push) * rng.uniform(-1, 1, 3))
        assert_inside(plant, params)
        q = plant.state.orientation_wxyz
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12


def test_substeps_keep_a_very_close_magnet_stable(params) -> None:
    """Magnet 4 cm above the lid (ω_n·dt ≈ 0.6 unsplit): the plant splits steps and stays sane."""
    plant = CapsulePlant(params)
    top = params.scene.tank_max_m[2]
    pc = np.array([*params.scene.tank_center_m[:2], top - 0.02])
    ms = MagnetState(np.array([*pc[:2], top + 0.02]), DOWN)
    plant.reset(pc, np.array([1.0, 0.0, 0.0]), angular_velocity_rad_s=[0.0, 30.0, 0.0])
    plant.step(ms, 2000)
    s = plant.state
    assert angle_deg(s.heading, DOWN) < 1.0
    assert np.linalg.norm(s.angular_velocity_rad_s) < 0.5
    assert_inside(plant, params)


# -- errors -------------------------------------------------------------------------


def test_typed_errors(params, plant) -> None:
    with pytest.raises(OutOfRangeError):
        CapsulePlant(params, dt_s=2e-3)
    with pytest.raises(OutOfRangeError):
        CapsulePlant(params, dt_s=0.0)
    with pytest.raises(InvalidInputError):
        plant.field = "dipole"  # type: ignore[assignment]
    with pytest.raises(OutOfRangeError):
        plant.reset(np.array([0.45, 0.0, 0.5]))
    with pytest.raises(OutOfRangeError):
        plant.reset(np.array([0.45, 0.0, params.scene.tank_min_m[2] + 0.001]), DOWN)
    with pytest.raises(NotUnitVectorError):
        plant.reset(heading=np.array([0.0, 0.0, 2.0]))
    with pytest.raises(NonFiniteError):
        plant.reset(velocity_m_s=[0.0, math.nan, 0.0])
    with pytest.raises(InvalidInputError):
        plant.step("magnet")  # type: ignore[arg-type]
    for bad in (0, -3, 1.5, True):
        with pytest.raises(OutOfRangeError):
            plant.step(None, bad)  # type: ignore[arg-type]
    with pytest.raises(NonFiniteError):
        plant.step(None, external_force_n=[0.0, 0.0, math.inf])
    with pytest.raises(InvalidInputError):
        plant.step(None, external_force_n=[0.0, 0.0])
    # Nothing above changed the state.
    np.testing.assert_allclose(
        plant.state.position_m[2], params.scene.tank_min_m[2] + plant.body.radius_m
    )


def test_heading_quaternion_and_state_views(plant, params) -> None:
    rng = np.random.default_rng(7)
    for h in [DOWN, np.array([0.0, 0.0, 1.0]), *rng.normal(size=(5, 3))]:
        h = h / np.linalg.norm(h)
        q = np.array(heading_quaternion(h))
        assert np.linalg.norm(q) == pytest.approx(1.0)
        pc = np.asarray(params.scene.tank_center_m)
        plant.reset(pc, h)
        np.testing.assert_allclose(plant.state.heading, h, atol=1e-12)
    plant.reset(pc, DOWN, angular_velocity_rad_s=[0.1, -0.2, 0.3])
    np.testing.assert_allclose(plant.state.angular_velocity_rad_s, [0.1, -0.2, 0.3], atol=1e-12)
    w = plant.last_force_n
    np.testing.assert_allclose(
        w.total, w.magnetic + w.apparent_weight + w.drag + w.contact + w.external
    )


class PythonPathField:
    """A real point-dipole or distorted field without its source array: the plant then takes
    the Python-field path (as for the cylinder) instead of the compiled loop."""

    def __init__(self, inner) -> None:
        self._inner = inner
        self.model = inner.model

    def field(self, state, points_m):
        return self._inner.field(state, points_m)

    def force_torque(self, state, capsule_position_m, capsule_moment_a_m2):
        return self._inner.force_torque(state, capsule_position_m, capsule_moment_a_m2)

    def force_torque_fast(self, state, px, py, pz, mx, my, mz):
        return self._inner.force_torque_fast(state, px, py, pz, mx, my, mz)


@pytest.mark.parametrize("model", [FieldModel.DIPOLE, FieldModel.DISTORTED])
def test_the_python_field_path_follows_the_compiled_one(params, model) -> None:
    """The two stepping loops (the kernel's, and the Python one the cylinder needs) agree:
    with DIPOLE a lift-off from the floor (contact, then flight), with DISTORTED the arm's
    magnet and wrist moving over a capsule in mid-tank; substeps included."""
    from sim.arm.model import ArmMagnet
    from sim.plant.fields import magnet_state
    from sim.scenario.presets import hover_configuration

    compiled = CapsulePlant(params, make_field(model, params))
    python = CapsulePlant(params, PythonPathField(make_field(model, params)))
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    r_eq = mg.equilibrium_distance(ma, mc, params.capsule.apparent_weight_n)
    centre = np.asarray(params.scene.tank_center_m)
    arm = ArmMagnet(params)
    q_hover = hover_configuration(arm, params)
    for plant in (compiled, python):
        plant.reset(heading=DOWN, position_m=None if model is FieldModel.DIPOLE else centre)
    start = compiled.state.position_m
    for k in range(50):
        if model is FieldModel.DIPOLE:  # just inside the equilibrium distance, a little aside
            state = above(start + np.array([0.004, 0.0, 0.0]), r_eq - 0.002 - 1e-5 * k)
        else:
            state = magnet_state(arm, q_hover + 0.001 * k, params.distortion)
        compiled.step(state, n_steps=10)
        python.step(state, n_steps=10)
    assert compiled.state.t_s == pytest.approx(0.5)
    assert np.linalg.norm(compiled.state.position_m - start) > 2e-4  # it moved: not at rest
    assert_same_state(compiled, python)


def test_the_python_field_path_splits_steps_like_the_compiled_one(params) -> None:
    """Magnet 4 cm above the lid, the capsule spinning (ω_n·dt ≈ 0.6 unsplit): substeps."""
    top = params.scene.tank_max_m[2]
    pc = np.array([*params.scene.tank_center_m[:2], top - 0.02])
    ms = MagnetState(np.array([*pc[:2], top + 0.02]), DOWN)
    compiled = CapsulePlant(params, make_field(FieldModel.DIPOLE, params))
    python = CapsulePlant(params, PythonPathField(make_field(FieldModel.DIPOLE, params)))
    for plant in (compiled, python):
        plant.reset(pc, np.array([1.0, 0.0, 0.0]), angular_velocity_rad_s=[0.0, 30.0, 0.0])
        plant.step(ms, 200)
    assert compiled._omega2 * compiled.dt_s**2 > 0.3**2  # the case that needs substeps
    assert_same_state(compiled, python)


def assert_same_state(a_plant: CapsulePlant, b_plant: CapsulePlant) -> None:
    a, b = a_plant.state, b_plant.state
    assert a.t_s == b.t_s
    np.testing.assert_allclose(b.position_m, a.position_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.orientation_wxyz, a.orientation_wxyz, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.velocity_m_s, a.velocity_m_s, rtol=0, atol=1e-12)
