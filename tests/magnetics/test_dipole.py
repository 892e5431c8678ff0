"""Point-dipole magnetics against finite differences, magpylib, physical laws and the paper."""

from __future__ import annotations

import magpylib as magpy
import numpy as np
import pytest

from sim import magnetics as mg
from sim.errors import (
    NonFiniteError,
    NotUnitVectorError,
    OutOfRangeError,
    ShapeError,
    ZeroVectorError,
)
from tests.conftest import along_sphere, random_unit, tangent_basis

MA, MC = 26.2, 0.126
FW = np.array([0.0, 0.0, -0.0005])
N_CONFIGS = 200


def random_configs(seed: int, n: int = N_CONFIGS) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = random_unit(rng, n) * rng.uniform(0.08, 0.40, size=(n, 1))
    return p, random_unit(rng, n)


def stacked_map(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    f, h = mg.actuation_map(p, m, MA, MC, FW)
    return np.concatenate([f, h], axis=-1)


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def fd_actuation_jacobian(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Central differences of eq. (9): p per axis, m̂_a along its tangent plane (6×3 and 6×2)."""
    cols = []
    step = 1e-5 * np.linalg.norm(p)
    for i in range(3):
        d = np.zeros(3)
        d[i] = step
        cols.append((stacked_map(p + d, m) - stacked_map(p - d, m)) / (2 * step))
    jp = np.stack(cols, axis=1)
    t1, t2 = tangent_basis(m)
    eps = 1e-5
    jm = np.stack(
        [
            (stacked_map(p, along_sphere(m, t, eps)) - stacked_map(p, along_sphere(m, t, -eps)))
            / (2 * eps)
            for t in (t1, t2)
        ],
        axis=1,
    )
    return jp, jm, np.stack([t1, t2], axis=1)


class TestActuationJacobian:
    def test_all_four_blocks_match_central_differences(self) -> None:
        ps, ms = random_configs(seed=1)
        worst = {"F_p": 0.0, "H_p": 0.0, "F_m": 0.0, "H_m": 0.0}
        for p, m in zip(ps, ms, strict=True):
            jac = mg.actuation_jacobian(p, m, MA, MC)
            jp, jm, tangents = fd_actuation_jacobian(p, m)
            worst["F_p"] = max(worst["F_p"], relative_error(jac[:3, :3], jp[:3]))
            worst["H_p"] = max(worst["H_p"], relative_error(jac[3:, :3], jp[3:]))
            worst["F_m"] = max(worst["F_m"], relative_error(jac[:3, 3:] @ tangents, jm[:3]))
            worst["H_m"] = max(worst["H_m"], relative_error(jac[3:, 3:] @ tangents, jm[3:]))
        assert max(worst.values()) <= 1e-6, worst

    def test_heading_columns_annihilate_the_radial_direction(self) -> None:
        ps, ms = random_configs(seed=2, n=50)
        jac = mg.actuation_jacobian(ps, ms, MA, MC)
        assert np.abs(np.einsum("nij,nj->ni", jac[:, :, 3:], ms)).max() < 1e-12 * np.abs(jac).max()

    def test_batched_and_single_paths_agree(self) -> None:
        ps, ms = random_configs(seed=3, n=64)
        batched = mg.actuation_jacobian(ps.reshape(8, 8, 3), ms.reshape(8, 8, 3), MA, MC)
        single = np.stack(
            [mg.actuation_jacobian(p, m, MA, MC) for p, m in zip(ps, ms, strict=True)]
        )
        np.testing.assert_allclose(batched.reshape(64, 6, 6), single, rtol=1e-12, atol=1e-18)

    def test_fused_linearization_returns_eq8_force_and_eq7_heading(self) -> None:
        ps, ms = random_configs(seed=7, n=64)
        g0 = mg.gamma(MA, MC)
        for p, m in zip(ps, ms, strict=True):
            j_f, f_m, h_hat = mg.linearization_single(p, m, g0)
            np.testing.assert_allclose(j_f, mg.actuation_jacobian(p, m, MA, MC), rtol=1e-12)
            np.testing.assert_allclose(f_m, mg.aligned_force(p, m, MA, MC), rtol=1e-12)
            np.testing.assert_allclose(h_hat, mg.aligned_heading(p, m), rtol=1e-12, atol=1e-15)
        with pytest.raises(ZeroVectorError):
            mg.linearization_single(np.zeros(3), ms[0], g0)

    def test_appendix_c_eq43_as_printed_fails_finite_differences(self) -> None:
        """Documents the typo: ∂f/∂p of eq. (43), chained as in eq. (42), is not J_F's F_p."""
        ps, ms = random_configs(seed=4, n=20)
        errors = []
        for p, m in zip(ps, ms, strict=True):
            jp, _, _ = fd_actuation_jacobian(p, m)
            errors.append(relative_error(_appendix_c_f_p(p, m), jp[:3]))
            # The other printed pieces are right: with eq. (43) corrected, the chain matches.
            assert relative_error(_appendix_c_f_p(p, m, corrected=True), jp[:3]) < 1e-6
        assert np.median(errors) > 0.5

    def test_nondimensional_jacobian_scaling(self) -> None:
        ps, ms = random_configs(seed=5, n=30)
        jac = mg.actuation_jacobian(ps, ms, MA, MC)
        nd = mg.nondimensional_jacobian(ps, ms, MA, MC)
        f = np.linalg.norm(mg.aligned_force(ps, ms, MA, MC), axis=-1)
        r = np.linalg.norm(ps, axis=-1)
        for k in range(len(ps)):
            left = np.diag([1 / f[k]] * 3 + [1.0] * 3)
            right = np.diag([r[k]] * 3 + [1.0] * 3)
            np.testing.assert_allclose(nd[k], left @ jac[k] @ right, rtol=1e-12)


def _appendix_c_f_p(p: np.ndarray, m: np.ndarray, corrected: bool = False) -> np.ndarray:
    """F_p from eqs. (42)–(44), (46), (48)–(51) of Appendix C.

    As printed, eq. (43) ends in −5‖Dm̂_a‖p̂p̂ᵀ. Differentiating eq. (6) with ĥ held fixed gives
    instead −5βI + 5(7β + ĥᵀm̂_a)p̂p̂ᵀ with β = (ĥᵀp̂)(m̂_aᵀp̂) (``corrected=True``).
    """
    r = np.linalg.norm(p)
    ph = p / r
    eye = np.eye(3)
    d = 3 * np.outer(ph, ph) - eye
    z = eye - 5 * np.outer(ph, ph)
    dm = d @ m
    h = dm / np.linalg.norm(dm)
    g = mg.gamma(MA, MC)
    y = np.outer(m, h) + np.outer(h, m) + (h @ m) * eye
    s_h = mg.skew(h)
    s_p = mg.skew(ph)
    pp = np.outer(ph, ph)
    if corrected:
        beta = (h @ ph) * (m @ ph)
        tail = -5 * beta * eye + 5 * (7 * beta + h @ m) * pp
    else:
        tail = -5 * np.linalg.norm(dm) * pp
    df_dp = g / r**5 * (y - 5 * pp @ y - 5 * y @ pp + tail)
    df_dh = -g / r**4 * (np.outer(m, ph) + np.outer(ph, m) + (m @ ph) * z) @ s_h @ s_h
    dh_dp = (
        3 / (np.linalg.norm(dm) * r) * s_h @ s_h @ ((ph @ m) * eye + np.outer(ph, m)) @ s_p @ s_p
    )
    return df_dp + df_dh @ dh_dp


class TestAgainstMagpylib:
    def test_field_force_and_torque_match_magpylib_dipole(self) -> None:
        rng = np.random.default_rng(6)
        for _ in range(25):
            p = random_unit(rng) * rng.uniform(0.1, 0.35)
            m_a = random_unit(rng) * MA
            m_c = random_unit(rng) * MC
            source = magpy.misc.Dipole(moment=m_a)
            target = magpy.misc.Dipole(moment=m_c, position=p)
            h_ref = source.getH(p)
            force_ref, torque_ref = magpy.getFT(source, target, eps=1e-7 * np.linalg.norm(p))
            assert relative_error(mg.dipole_field(p, m_a), h_ref) <= 1e-5
            assert relative_error(mg.magnetic_force(p, m_a, m_c), force_ref) <= 1e-5
            assert relative_error(mg.magnetic_torque(p, m_a, m_c), torque_ref) <= 1e-5

    def test_aligned_force_is_eq6_with_the_capsule_on_the_field(self) -> None:
        ps, ms = random_configs(seed=7, n=100)
        h = mg.aligned_heading(ps, ms)
        np.testing.assert_allclose(
            mg.aligned_force(ps, ms, MA, MC), mg.magnetic_force(ps, ms * MA, h * MC), rtol=1e-12
        )


class TestPhysicalProperties:
    def test_torque_vanishes_when_capsule_is_parallel_to_the_field(self) -> None:
        ps, ms = random_configs(seed=8, n=100)
        m_c = mg.aligned_heading(ps, ms) * MC
        torque = mg.magnetic_torque(ps, ms * MA, m_c)
        scale = mg.MU0 * MA * MC / (4 * np.pi * np.linalg.norm(ps, axis=-1) ** 3)
        assert np.abs(torque).max(axis=-1).max() / scale.min() < 1e-12

    def test_force_direction_is_scale_free_and_magnitude_goes_as_p_to_minus_4(self) -> None:
        ps, ms = random_configs(seed=9, n=100)
        f1 = mg.aligned_force(ps, ms, MA, MC)
        for k in (0.5, 1.7, 3.0):
            fk = mg.aligned_force(k * ps, ms, MA, MC)
            np.testing.assert_allclose(fk, f1 * k**-4, rtol=1e-12)

    def test_aligned_force_is_attractive(self) -> None:
        ps, ms = random_configs(seed=10, n=200)
        f = mg.aligned_force(ps, ms, MA, MC)
        assert (np.einsum("ni,ni->n", f, ps) < 0).all()

    def test_eq19_points_the_field_where_wanted(self) -> None:
        rng = np.random.default_rng(11)
        ps = random_unit(rng, 300) * 0.2
        wanted = random_unit(rng, 300)
        m_a = mg.actuator_heading(ps, wanted)
        np.testing.assert_allclose(mg.aligned_heading(ps, m_a), wanted, atol=1e-12)
        # The paper's form for ĥ = −ẑ: m̂_a = −D⁻¹ ẑ with D⁻¹ = (D − I)/2.
        ph = ps[0] / np.linalg.norm(ps[0])
        d_inv = (3 * np.outer(ph, ph) - 2 * np.eye(3)) / 2
        paper = -d_inv @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(
            mg.actuator_heading(ps[0], [0, 0, -1]), paper / np.linalg.norm(paper)
        )

    def test_equilibrium_distance_pointing_down_is_the_papers(self) -> None:
        d = mg.equilibrium_distance(MA, MC, 0.0153 - 0.0148)
        assert d == pytest.approx(0.252, abs=1.5e-3)  # the paper: 252 mm (sec. 2.1 and 2.3)
        # At that distance, straight below a downward magnet, the total force vanishes.
        f, h = mg.actuation_map([0, 0, -d], [0, 0, -1], MA, MC, FW)
        assert np.linalg.norm(f) < 1e-12
        np.testing.assert_allclose(h, [0, 0, -1])

    def test_sideways_levitation_is_closer(self) -> None:
        # Capsule along −x, magnet straight above: the paper finds 212 mm (sec. 2.1).
        d = (mg.gamma(MA, MC) / 0.0005) ** 0.25
        f, h = mg.actuation_map([0, 0, -d], mg.actuator_heading([0, 0, -d], [-1, 0, 0]), MA, MC, FW)
        assert d == pytest.approx(0.212, abs=1.5e-3)
        assert np.linalg.norm(f) < 1e-12
        np.testing.assert_allclose(h, [-1, 0, 0], atol=1e-12)

    def test_force_slope_matches_a_numerical_derivative(self) -> None:
        fw = 0.0005
        d = mg.equilibrium_distance(MA, MC, fw)
        fm = lambda r: np.linalg.norm(mg.aligned_force([0, 0, -r], [0, 0, -1], MA, MC))  # noqa: E731
        numeric = (fm(d + 1e-6) - fm(d - 1e-6)) / 2e-6
        assert mg.force_slope(MA, MC, fw) == pytest.approx(numeric, rel=1e-6)
        assert mg.force_slope(MA, MC, fw) == pytest.approx(-4 * fw / d)


class TestBadInput:
    @pytest.mark.parametrize(
        ("call", "error", "argument"),
        [
            (lambda: mg.dipole_field([0, 0, 0], [0, 0, MA]), ZeroVectorError, "p"),
            (lambda: mg.actuation_jacobian([0, 0, 0], [0, 0, 1], MA, MC), ZeroVectorError, "p"),
            (
                lambda: mg.actuation_jacobian([0, 0, 0.2], [0, 0, 2], MA, MC),
                NotUnitVectorError,
                "m_a_hat",
            ),
            (
                lambda: mg.actuation_jacobian([0, 0, 0.2], [0, 0, 0], MA, MC),
                NotUnitVectorError,
                "m_a_hat",
            ),
            (
                lambda: mg.actuation_jacobian([0, np.nan, 0.2], [0, 0, 1], MA, MC),
                NonFiniteError,
                "p",
            ),
            (
                lambda: mg.actuation_jacobian([0, 0, 0.2], [0, 0, 1], -1.0, MC),
                OutOfRangeError,
                "m_a_norm",
            ),
            (lambda: mg.actuation_jacobian([0, 0.2], [0, 0, 1], MA, MC), ShapeError, "p"),
            (
                lambda: mg.aligned_force([[0, 0, 0.2]] * 2, [[0, 0, 1.0]] * 2, MA, float("inf")),
                Exception,
                "m_c_norm",
            ),
            (
                lambda: mg.magnetic_force([0, 0, 0.2], [0, 0, np.inf], [0, 0, 1]),
                NonFiniteError,
                "m_a",
            ),
            (
                lambda: mg.aligned_heading([[0, 0, 0.2], [0, 0, 0]], [[0, 0, 1]] * 2),
                ZeroVectorError,
                "p",
            ),
            (lambda: mg.actuator_heading([0, 0, 0.2], [0, 1, 1]), NotUnitVectorError, "h_hat"),
            (lambda: mg.equilibrium_distance(MA, MC, 0.0), OutOfRangeError, "weight_n"),
            (lambda: mg.dipole_field("abc", [0, 0, 1]), ShapeError, "p"),
        ],
    )
    def test_raises_a_typed_error_naming_the_argument(self, call, error, argument) -> None:
        with pytest.raises(error) as info:
            call()
        assert info.value.argument == argument
        assert argument in str(info.value)
