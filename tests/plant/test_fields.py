"""Truth field models: the dipole equals sim.magnetics, the cylinder approaches it far away,
the wrist distortion shifts the levitation point as in the paper's Fig. 13, paths agree."""

from __future__ import annotations

import magpylib as magpy
import numpy as np
import pytest
from scipy.optimize import root
from scipy.spatial.transform import Rotation

from sim import magnetics as mg
from sim.arm.ik import solve_magnet_ik
from sim.errors import (
    InvalidInputError,
    NonFiniteError,
    NotUnitVectorError,
    OutOfRangeError,
    ShapeError,
    ZeroVectorError,
)
from sim.plant.field_cylinder import CylinderField
from sim.plant.fields import (
    DipoleField,
    DistortedField,
    FieldModel,
    MagnetState,
    TruthField,
    magnet_state,
    make_field,
)
from tests.conftest import random_unit

MC = 0.126


@pytest.fixture(scope="module")
def fields(params) -> dict[FieldModel, TruthField]:
    return {m: make_field(m, params) for m in FieldModel}


@pytest.fixture(scope="module")
def state(arm) -> MagnetState:
    q = arm.q_home_rad + np.array([0.2, -0.1, 0.15, 0.3, -0.4, 0.5])
    return magnet_state(arm, q)


def capsule_points(state: MagnetState, seed: int, n: int, r_min: float, r_max: float):
    rng = np.random.default_rng(seed)
    p = random_unit(rng, n) * rng.uniform(r_min, r_max, size=(n, 1))
    return state.position_m + p, MC * random_unit(rng, n)


def test_factory_and_protocol(fields) -> None:
    for model, fld in fields.items():
        assert isinstance(fld, TruthField)
        assert fld.model is model
    assert isinstance(fields[FieldModel.CYLINDER], CylinderField)
    assert isinstance(fields[FieldModel.DIPOLE], DipoleField)
    with pytest.raises(InvalidInputError):
        make_field("spherical", None)  # type: ignore[arg-type]


def test_magnet_state_matches_arm(arm, params) -> None:
    import pinocchio as pin

    q = arm.q_home_rad + 0.3
    st = magnet_state(arm, q, params.distortion)
    pose = arm.magnet_pose(q)
    np.testing.assert_allclose(st.position_m, pose.position_m, atol=1e-12)
    np.testing.assert_allclose(st.dipole, pose.dipole, atol=1e-12)
    pin.forwardKinematics(arm.model, arm.data, q)
    points = params.distortion.points()
    # The UR5's wrist_2 and wrist_3: the second-to-last joint and the last.
    assert [arm.joint_names[-k] for k, _, _ in points] == ["wrist_2_joint", "wrist_3_joint"]
    for point, (from_last, offset, _) in zip(st.wrist_points_m, points, strict=True):
        oMi = arm.data.oMi[arm.n_joints + 1 - from_last]
        np.testing.assert_allclose(point, oMi.rotation @ offset + oMi.translation, atol=1e-12)
    assert not st.position_m.flags.writeable


def test_dipole_equals_magnetics(fields, state) -> None:
    pc, mc = capsule_points(state, 1, 100, 0.05, 0.4)
    fld = fields[FieldModel.DIPOLE]
    p, m_a = pc - state.position_m, 26.2 * state.dipole
    f, tau = fld.force_torque(state, pc, mc)
    np.testing.assert_allclose(f, mg.magnetic_force(p, m_a, mc), rtol=1e-12)
    np.testing.assert_allclose(tau, mg.magnetic_torque(p, m_a, mc), rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(fld.field(state, pc), mg.dipole_field(p, m_a), rtol=1e-12)
    for i in range(10):
        fast = fld.force_torque_fast(state, *pc[i], *mc[i])
        np.testing.assert_allclose(fast[:3], f[i], rtol=1e-12)
        np.testing.assert_allclose(fast[3:6], tau[i], rtol=1e-10, atol=1e-20)
        np.testing.assert_allclose(fast[6:], mg.dipole_field(p[i], m_a), rtol=1e-12)


def test_distorted_without_steel_is_the_dipole(fields, state) -> None:
    pc, mc = capsule_points(state, 2, 50, 0.08, 0.4)
    no_steel = DistortedField(26.2, (0.0, 0.0))
    f0, t0 = fields[FieldModel.DIPOLE].force_torque(state, pc, mc)
    f1, t1 = no_steel.force_torque(state, pc, mc)
    np.testing.assert_allclose(f1, f0, rtol=1e-12)
    np.testing.assert_allclose(t1, t0, rtol=1e-12, atol=1e-20)


def test_distorted_induced_moments(fields, state, params) -> None:
    fld = fields[FieldModel.DISTORTED]
    m_i = fld.induced_moments_a_m2(state)
    alphas = [a for _, _, a in params.distortion.points()]
    for point, m, alpha in zip(state.wrist_points_m, m_i, alphas, strict=True):
        h = mg.dipole_field(point - state.position_m, 26.2 * state.dipole)
        np.testing.assert_allclose(m, alpha * h, rtol=1e-12)
    # Strength: the wrist_3 body carries a sizable fraction of the actuator's moment.
    assert 0.05 < np.linalg.norm(m_i[1]) / 26.2 < 0.5


def test_cylinder_field_matches_magpylib_objects(fields, state) -> None:
    """Our direct call of magpylib's core equals its object interface, inside and outside."""
    cyl = fields[FieldModel.CYLINDER]
    assert isinstance(cyl, CylinderField)
    rng = np.random.default_rng(3)
    pts = state.position_m + rng.normal(size=(60, 3)) * 0.03
    rot, _ = Rotation.align_vectors([state.dipole], [[0.0, 0.0, 1.0]])
    magnet = magpy.magnet.Cylinder(
        polarization=(0.0, 0.0, cyl.polarization_t),
        dimension=(0.03175, 0.03175),
        position=state.position_m,
        orientation=rot,
    )
    want = magnet.getH(pts)
    np.testing.assert_allclose(cyl.field(state, pts), want, atol=1e-9 * np.abs(want).max())
    # Its moment is the paper's: J V / μ0 = 26.2 A·m², and J is N42's remanence to within 1 %.
    volume = np.pi * 0.015875**2 * 0.03175
    assert cyl.polarization_t * volume / mg.MU0 == pytest.approx(26.2)
    assert cyl.polarization_t == pytest.approx(1.32, rel=0.01)


def test_cylinder_approaches_dipole_far_away(fields, state) -> None:
    """< 1 % field error beyond 113 mm (Petruska & Abbott 2013, quoted in sec. 3); not near."""
    cyl, dip = fields[FieldModel.CYLINDER], fields[FieldModel.DIPOLE]
    rng = np.random.default_rng(4)
    for r, lo, hi in ((0.113, 0.0, 0.01), (0.15, 0.0, 0.006), (0.25, 0.0, 0.002), (0.05, 0.03, 1)):
        pts = state.position_m + r * random_unit(rng, 500)
        hc, hd = cyl.field(state, pts), dip.field(state, pts)
        err = np.linalg.norm(hc - hd, axis=-1) / np.linalg.norm(hd, axis=-1)
        assert lo < err.max() < hi, (r, err.max())
    # Forces too (the capsule aligned with the field): within 2 % at 113 mm, 0.5 % at 200 mm.
    for r, tol in ((0.113, 0.02), (0.2, 0.005)):
        pts = state.position_m + r * random_unit(rng, 200)
        hd = dip.field(state, pts)
        mc = MC * hd / np.linalg.norm(hd, axis=-1, keepdims=True)
        fc, tc = cyl.force_torque(state, pts, mc)
        fd, _ = dip.force_torque(state, pts, mc)
        err = np.linalg.norm(fc - fd, axis=-1) / np.linalg.norm(fd, axis=-1)
        assert err.max() < tol, (r, err.max())


@pytest.mark.parametrize("model", list(FieldModel))
def test_batched_field_consistent_with_force_torque(fields, state, model) -> None:
    """τ = μ0 m × H(p_c) and f = μ0 ∇(m·H) by central differences of the batched field()."""
    fld = fields[model]
    pc, mc = capsule_points(state, 5, 20, 0.1, 0.35)
    f, tau = fld.force_torque(state, pc, mc)
    h = fld.field(state, pc)
    np.testing.assert_allclose(tau, mg.MU0 * np.cross(mc, h), rtol=1e-10, atol=1e-18)
    eps = 1e-5
    grad = np.empty_like(pc)
    for k in range(3):
        step = np.zeros(3)
        step[k] = eps
        up = np.sum(mc * fld.field(state, pc + step), axis=-1)
        down = np.sum(mc * fld.field(state, pc - step), axis=-1)
        grad[:, k] = (up - down) / (2 * eps)
    # (CYLINDER's own gradient is a central difference too: both carry ≈ 1e-6 errors.)
    np.testing.assert_allclose(f, mg.MU0 * grad, rtol=1e-4, atol=1e-6 * np.abs(f).max())
    for i in range(5):
        fast = fld.force_torque_fast(state, *pc[i], *mc[i])
        np.testing.assert_allclose(fast[:3], f[i], rtol=1e-9, atol=1e-12 * np.abs(f).max())
        np.testing.assert_allclose(fast[3:6], tau[i], rtol=1e-9, atol=1e-16)
        np.testing.assert_allclose(fast[6:], h[i], rtol=1e-9)
    # Batch shapes broadcast: one moment against many positions, and (2, 10, 3).
    f1, _ = fld.force_torque(state, pc, mc[0])
    np.testing.assert_allclose(f1[0], f[0], rtol=1e-12)
    f2, t2 = fld.force_torque(state, pc.reshape(2, 10, 3), mc.reshape(2, 10, 3))
    assert f2.shape == t2.shape == (2, 10, 3)
    assert fld.field(state, pc.reshape(2, 10, 3)).shape == (2, 10, 3)


# -- the wrist distortion against the paper's Fig. 13 ------------------------------------------


def levitation_configs(arm, params) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Joint angles the point dipole predicts for levitation at the tank centre, per heading.

    Down (−z): magnet straight above at the on-axis equilibrium distance (eq. 35). Sideways
    (±y): magnet straight above, where the aligned force with a horizontal dipole (eq. 8 with
    m̂_a ⊥ p̂: ‖f‖ = γ/‖p‖⁴) balances the apparent weight.
    """
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    fw = params.capsule.apparent_weight_n
    pc = np.asarray(params.scene.tank_center_m)
    r_down = mg.equilibrium_distance(ma, mc, fw)
    r_side = (mg.gamma(ma, mc) / fw) ** 0.25
    out = {}
    for name, heading, r in (("-z", (0, 0, -1), r_down), ("-y", (0, -1, 0), r_side)) + (
        ("+y", (0, 1, 0), r_side),
    ):
        pa = pc + np.array([0.0, 0.0, r])
        m_hat = mg.actuator_heading(pc - pa, np.asarray(heading, dtype=float))
        # Default tolerances from the home seed pick the natural branch (wrist above the
        # magnet); then polish: the sideways equilibrium is cube-root sensitive to residuals.
        ik = solve_magnet_ik(arm, pa, m_hat)
        ik = solve_magnet_ik(
            arm,
            pa,
            m_hat,
            ik.q_rad,
            position_tol_m=1e-10,
            heading_tol_rad=1e-10,
            max_iterations=1000,
            extra_seeds=0,
        )
        assert ik.converged
        # The dipole's own prediction is exact here: aligned force + weight = 0, heading right.
        f, h = mg.actuation_map(pc - pa, m_hat, ma, mc, params.capsule.apparent_weight_vector_n)
        assert np.linalg.norm(f) < 1e-9
        np.testing.assert_allclose(h, heading, atol=1e-9)
        out[name] = (ik.q_rad, pc)
    return out


def truth_equilibrium(fld: TruthField, st: MagnetState, params, guess: np.ndarray) -> np.ndarray:
    """The capsule position nearest ``guess`` where the truth total force vanishes, the capsule
    aligned with the truth field. Multi-start: on the sideways configurations the lateral
    force grows with the cube of the offset (∂f_y/∂y = 0 there), so Newton from the guess alone
    is ill-posed."""
    mc, fw = params.capsule.dipole_moment_a_m2, params.capsule.apparent_weight_vector_n

    def residual_mn(x: np.ndarray) -> np.ndarray:
        h = fld.field(st, x)
        f, _ = fld.force_torque(st, x, mc * h / np.linalg.norm(h))
        return (f + fw) * 1e3

    best = None
    for dy in (-0.03, -0.015, 0.0, 0.015, 0.03):
        for dz in (-0.01, 0.0, 0.01):
            sol = root(residual_mn, guess + np.array([0.0, dy, dz]), tol=1e-13)
            if np.linalg.norm(residual_mn(sol.x)) < 1e-10 and (
                best is None or np.linalg.norm(sol.x - guess) < np.linalg.norm(best - guess)
            ):
                best = sol.x
    assert best is not None
    return best


def test_distortion_shifts_levitation_like_fig13(arm, params, fields) -> None:
    """Paper: ≈ 7 mm pointing down, ≈ 21 mm sideways. Bands: 4–12 mm and 12–30 mm."""
    shifts, wrists = {}, {}
    for name, (q, pc) in levitation_configs(arm, params).items():
        st = magnet_state(arm, q, params.distortion)
        wrists[name] = st.wrist_points_m - st.position_m
        dipole_eq = truth_equilibrium(fields[FieldModel.DIPOLE], st, params, pc)
        # The dipole truth agrees with itself (to the cube-root sensitivity sideways, below).
        assert np.linalg.norm(dipole_eq - pc) < 5e-4
        eq = truth_equilibrium(fields[FieldModel.DISTORTED], st, params, pc)
        shifts[name] = eq - pc
    print({k: np.round(v * 1e3, 2).tolist() for k, v in shifts.items()})
    # The wrist sits above the magnet (Fig. 13), mirrored between the two sideways headings.
    assert (wrists["-z"][:, 2] > 0).all() and (wrists["-y"][:, 2] >= -1e-9).all()
    np.testing.assert_allclose(wrists["+y"] * [1, -1, 1], wrists["-y"], atol=1e-6)
    down = np.linalg.norm(shifts["-z"])
    assert 0.004 < down < 0.012
    assert shifts["-z"][2] < 0  # the extra moment pulls harder: the capsule hangs lower
    for name in ("-y", "+y"):
        assert 0.012 < np.linalg.norm(shifts[name]) < 0.030
    # The two sideways headings mirror each other (the wrist's geometry is symmetric).
    assert abs(shifts["-y"][1] + shifts["+y"][1]) < 1e-3


# -- speed and typed errors --------------------------------------------------------------------


def test_typed_errors(fields, state) -> None:
    dip = fields[FieldModel.DIPOLE]
    with pytest.raises(NotUnitVectorError):
        MagnetState(np.zeros(3), np.array([0.0, 0.0, 2.0]))
    with pytest.raises(ShapeError):
        MagnetState(np.zeros(2), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(NonFiniteError):
        MagnetState(np.array([0.0, np.nan, 0.0]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(NonFiniteError):
        dip.force_torque(state, [np.inf, 0.0, 0.0], [0.0, 0.0, MC])
    with pytest.raises(ShapeError):
        dip.field(state, [1.0, 2.0])
    with pytest.raises(ZeroVectorError):
        dip.force_torque_fast(state, *state.position_m.tolist(), 0.0, 0.0, MC)
    with pytest.raises(ZeroVectorError):
        dip.force_torque(state, state.position_m, [0.0, 0.0, MC])
    no_wrist = MagnetState(state.position_m, state.dipole)
    with pytest.raises(ShapeError):
        fields[FieldModel.DISTORTED].force_torque(no_wrist, [0.4, 0.0, 0.0], [0.0, 0.0, MC])
    with pytest.raises(OutOfRangeError):
        DistortedField(26.2, (-1e-4,))
    with pytest.raises(OutOfRangeError):
        CylinderField(26.2, 0.03, -0.03)


def test_between_interpolates_and_renormalizes() -> None:
    a = MagnetState(np.array([0.4, 0.0, 0.1]), np.array([0.0, 0.0, -1.0]), np.zeros((2, 3)))
    b = MagnetState(
        np.array([0.5, 0.1, 0.2]), np.array([1.0, 0.0, 0.0]), np.array([[1.0, 0, 0], [0, 1, 0]])
    )
    mid = MagnetState.between(a, b, 0.25)
    np.testing.assert_allclose(mid.position_m, [0.425, 0.025, 0.125], atol=1e-15)
    expected = np.array([0.25, 0.0, -0.75]) / np.hypot(0.25, 0.75)
    np.testing.assert_allclose(mid.dipole, expected, atol=1e-15)
    np.testing.assert_allclose(mid.wrist_points_m, [[0.25, 0, 0], [0, 0.25, 0]], atol=1e-15)
    # The same state as the checked constructor builds, and as frozen.
    checked = MagnetState(mid.position_m, mid.dipole, mid.wrist_points_m)
    assert mid._pa == checked._pa and mid._ma == checked._ma and mid._wrist == checked._wrist
    assert not mid.position_m.flags.writeable and not mid.wrist_points_m.flags.writeable
    assert MagnetState.between(a, b, 0.0) is a and MagnetState.between(a, b, 1.0) is b
    # Opposite dipoles have no midpoint: the nearer end.
    flip = MagnetState(a.position_m, -a.dipole, a.wrist_points_m)
    assert MagnetState.between(a, flip, 0.4) is a
    assert MagnetState.between(a, flip, 0.6) is flip
