"""Point-dipole magnetics of the actuator magnet and the capsule (the paper's sec. 2, App. C).

Conventions:
    * ``p = p_c - p_a`` [m] is the vector from the actuator magnet's centre to the capsule's
      magnet (eq. 1).
    * ``m_a``, ``m_c`` are dipole moment vectors [A·m²]; ``m_a_hat`` is the unit actuator heading
      and ``m_a_norm``, ``m_c_norm`` the constant magnitudes.
    * Fields are H [A/m]; forces [N]; torques [N·m]; ``MU0`` [N/A²].
    * Every function accepts leading batch dimensions, ``(..., 3)``, broadcast against each other.

The actuation Jacobian J_F (eq. 10) is derived afresh here rather than copied from Appendix C:
as printed, eq. (43) for ∂f/∂p does not match finite differences (see
``tests/magnetics/test_dipole.py``).
Its m̂_a columns are derivatives along the tangent plane of the unit sphere (they vanish along
m̂_a), the same space the arm moves m̂_a in (eq. 3).
"""

from __future__ import annotations

import math

import numpy as np

from sim.magnetics.dipole_kernel import linearization
from sim.validation import (
    MIN_LENGTH,
    UNIT_TOLERANCE,
    nonzero_vector3,
    positive_scalar,
    unit_vector3,
    vector3,
)

#: Permeability of free space [N/A²].
MU0 = 4.0e-7 * math.pi


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., :, None] * b[..., None, :]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


_I3 = np.eye(3)


def skew(v: np.ndarray) -> np.ndarray:
    """S(v) of Appendix B (eq. 37): ``skew(v) @ x == cross(v, x)``; batched, ``(..., 3, 3)``."""
    v = vector3("v", v)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def gamma(m_a_norm: float, m_c_norm: float) -> float:
    """γ = 3 μ0 ‖m_a‖ ‖m_c‖ / (4π) [N·m⁴] (eq. 48)."""
    return 3.0 * MU0 * m_a_norm * m_c_norm / (4.0 * math.pi)


def dipole_field(p: np.ndarray, m_a: np.ndarray) -> np.ndarray:
    """Field H [A/m] of a point dipole ``m_a`` [A·m²] at relative position ``p`` [m] (eq. 1)."""
    p, r = nonzero_vector3("p", p)
    m_a = vector3("m_a", m_a)
    p_hat = p / r[..., None]
    return (3.0 * p_hat * _dot(p_hat, m_a)[..., None] - m_a) / (4.0 * math.pi * r[..., None] ** 3)


def magnetic_torque(p: np.ndarray, m_a: np.ndarray, m_c: np.ndarray) -> np.ndarray:
    """Torque τ = μ0 m_c × H [N·m] on the capsule dipole ``m_c`` (eq. 5)."""
    m_c = vector3("m_c", m_c)
    return MU0 * np.cross(m_c, dipole_field(p, m_a))


def magnetic_force(p: np.ndarray, m_a: np.ndarray, m_c: np.ndarray) -> np.ndarray:
    """Force f_m = μ0 (m_c·∇) H [N] on the capsule dipole ``m_c`` for any heading (eq. 6)."""
    p, r = nonzero_vector3("p", p)
    m_a = vector3("m_a", m_a)
    m_c = vector3("m_c", m_c)
    p_hat = p / r[..., None]
    ca = _dot(m_a, p_hat)[..., None]
    cc = _dot(m_c, p_hat)[..., None]
    inner = _dot(m_a, m_c)[..., None]
    vec = m_a * cc + m_c * ca + (inner - 5.0 * ca * cc) * p_hat
    return 3.0 * MU0 / (4.0 * math.pi * r[..., None] ** 4) * vec


def aligned_heading(p: np.ndarray, m_a_hat: np.ndarray) -> np.ndarray:
    """Unit field heading ĥ = D(p̂) m̂_a / ‖D(p̂) m̂_a‖ that the capsule aligns with (eq. 7)."""
    p, r = nonzero_vector3("p", p)
    m = unit_vector3("m_a_hat", m_a_hat)
    p_hat = p / r[..., None]
    dm = 3.0 * p_hat * _dot(p_hat, m)[..., None] - m
    return dm / np.linalg.norm(dm, axis=-1, keepdims=True)


def aligned_force(
    p: np.ndarray, m_a_hat: np.ndarray, m_a_norm: float, m_c_norm: float
) -> np.ndarray:
    """Magnetic force [N] on a capsule aligned with the field, eq. (8)."""
    p, r = nonzero_vector3("p", p)
    m = unit_vector3("m_a_hat", m_a_hat)
    g0 = gamma(positive_scalar("m_a_norm", m_a_norm), positive_scalar("m_c_norm", m_c_norm))
    p_hat = p / r[..., None]
    c = _dot(m, p_hat)[..., None]
    n = np.sqrt(1.0 + 3.0 * c**2)
    return g0 / (r[..., None] ** 4 * n) * (c * m - (1.0 + 4.0 * c**2) * p_hat)


def actuation_map(
    p: np.ndarray,
    m_a_hat: np.ndarray,
    m_a_norm: float,
    m_c_norm: float,
    apparent_weight: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The actuation map F of eq. (9): total force f = f_m + f_w [N] and field heading ĥ.

    Args:
        apparent_weight: f_w [N], weight plus buoyancy as a vector (points down for a capsule
            heavier than the water it displaces).
    """
    f_w = vector3("apparent_weight", apparent_weight)
    return aligned_force(p, m_a_hat, m_a_norm, m_c_norm) + f_w, aligned_heading(p, m_a_hat)


def actuation_jacobian(
    p: np.ndarray, m_a_hat: np.ndarray, m_a_norm: float, m_c_norm: float
) -> np.ndarray:
    """J_F of eq. (10), shape ``(..., 6, 6)``: rows (f [N], ĥ), columns (p [m], m̂_a).

    The capsule is assumed aligned with the field (eq. 7). The m̂_a columns act on tangent
    vectors of the unit sphere at m̂_a and annihilate m̂_a itself.
    """
    p_arr = np.asarray(p, dtype=float)
    m_arr = np.asarray(m_a_hat, dtype=float)
    if p_arr.shape == (3,) and m_arr.shape == (3,):
        return _actuation_jacobian_single(p_arr, m_arr, m_a_norm, m_c_norm)
    p_arr, r = nonzero_vector3("p", p_arr)
    m = unit_vector3("m_a_hat", m_arr)
    g0 = gamma(positive_scalar("m_a_norm", m_a_norm), positive_scalar("m_c_norm", m_c_norm))
    p_arr, m = np.broadcast_arrays(p_arr, m)
    r = np.linalg.norm(p_arr, axis=-1)[..., None]
    ph = p_arr / r
    c = _dot(m, ph)[..., None]
    n = np.sqrt(1.0 + 3.0 * c**2)
    e = 1.0 + 4.0 * c**2
    g = c * m - e * ph
    h = (3.0 * c * ph - m) / n
    u = m - c * ph  # (I − p̂p̂ᵀ) m̂_a
    v = ph - c * m  # (I − m̂_a m̂_aᵀ) p̂
    b = m - 8.0 * c * ph - (3.0 * c / n**2) * g
    a = -4.0 * g + e * ph
    q = _I3 - _outer(h, h)  # projector orthogonal to ĥ
    s = ph - h * _dot(h, ph)[..., None]
    t = m - h * _dot(h, m)[..., None]
    c3 = c[..., None]
    out = np.empty((*ph.shape[:-1], 6, 6))
    out[..., :3, :3] = (g0 / (r**5 * n))[..., None] * (
        _outer(a, ph) + _outer(b, u) - e[..., None] * _I3
    )
    out[..., :3, 3:] = (g0 / (r**4 * n))[..., None] * (_outer(b, v) + c3 * (_I3 - _outer(m, m)))
    out[..., 3:, :3] = (3.0 / (n * r))[..., None] * (_outer(s, m - 2.0 * c * ph) + c3 * q)
    out[..., 3:, 3:] = (1.0 / n)[..., None] * (3.0 * _outer(s, v) + _outer(t, m) - q)
    return out


def _actuation_jacobian_single(
    p: np.ndarray, m_a_hat: np.ndarray, m_a_norm: float, m_c_norm: float
) -> np.ndarray:
    """One configuration of :func:`actuation_jacobian` in scalar arithmetic, with its checks."""
    m0, m1, m2 = m_a_hat.tolist()
    if not abs(math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) - 1.0) <= UNIT_TOLERANCE:
        unit_vector3("m_a_hat", m_a_hat)
    g0 = gamma(positive_scalar("m_a_norm", m_a_norm), positive_scalar("m_c_norm", m_c_norm))
    return linearization_single(p, m_a_hat, g0)[0]


def linearization_single(
    p: np.ndarray, m_a_hat: np.ndarray, gamma_n_m4: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J_F (eq. 10), f_m (eq. 8) and ĥ (eq. 7) on one configuration (the control loop's hot path).

    The same rank-one sums as the batched :func:`actuation_jacobian`, compiled
    (:func:`sim.magnetics.dipole_kernel.linearization`). ``p`` is checked (finite, nonzero);
    ``m_a_hat`` must be a unit vector (a rotation's column) and ``gamma_n_m4`` is
    :func:`gamma` of the two moments: neither is checked.
    """
    p0, p1, p2 = p.tolist()
    r = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    if not (math.isfinite(r) and r >= MIN_LENGTH):
        nonzero_vector3("p", p)  # raises the precise error
    m0, m1, m2 = m_a_hat.tolist()
    return linearization(p0, p1, p2, m0, m1, m2, gamma_n_m4)


def nondimensional_jacobian(
    p: np.ndarray, m_a_hat: np.ndarray, m_a_norm: float, m_c_norm: float
) -> np.ndarray:
    """J̃_F of eq. (16): force rows divided by ‖f_m‖, position columns multiplied by ‖p‖."""
    jac = actuation_jacobian(p, m_a_hat, m_a_norm, m_c_norm).copy()
    f_m = np.linalg.norm(aligned_force(p, m_a_hat, m_a_norm, m_c_norm), axis=-1)
    r = np.linalg.norm(np.asarray(p, dtype=float), axis=-1)
    jac[..., :3, :] /= f_m[..., None, None]
    jac[..., :, :3] *= r[..., None, None]
    return jac


def actuator_heading(p: np.ndarray, h_hat: np.ndarray) -> np.ndarray:
    """Actuator heading m̂_a that makes the field at ``p`` point along ``h_hat`` (eq. 19).

    Uses D⁻¹(p̂) = (D(p̂) − I)/2, so m̂_a ∝ D⁻¹ ĥ = (3 p̂ p̂ᵀ − 2 I) ĥ / 2, normalized. The
    paper's eq. (19), m̂_a = −D⁻¹ ẑ, is the case ĥ = −ẑ.
    """
    p, r = nonzero_vector3("p", p)
    h = unit_vector3("h_hat", h_hat)
    ph = p / r[..., None]
    m = 1.5 * ph * _dot(ph, h)[..., None] - h
    return m / np.linalg.norm(m, axis=-1, keepdims=True)


def equilibrium_distance(m_a_norm: float, m_c_norm: float, weight_n: float) -> float:
    """‖p‖ [m] where on-axis attraction balances the apparent weight ``weight_n`` [N] (eq. 35).

    The actuator is straight above the capsule, both dipoles pointing down (or both up).
    """
    ma = positive_scalar("m_a_norm", m_a_norm)
    mc = positive_scalar("m_c_norm", m_c_norm)
    fw = positive_scalar("weight_n", weight_n)
    return (3.0 * MU0 * ma * mc / (2.0 * math.pi * fw)) ** 0.25


def force_slope(m_a_norm: float, m_c_norm: float, weight_n: float) -> float:
    """d‖f‖/d‖p‖ [N/m] at the equilibrium distance (eq. 36); negative."""
    return (
        -4.0
        * positive_scalar("weight_n", weight_n)
        / equilibrium_distance(m_a_norm, m_c_norm, weight_n)
    )
