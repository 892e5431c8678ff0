"""The EKF's matrix arithmetic, compiled with numba (``cache=True``).

:mod:`sim.estimation.ekf` documents the filter (semi-implicit Euler prediction with its exact
Jacobian,
Joseph-form position updates) and keeps its bookkeeping (history, delayed fusion, gating
counts); the 6×6 products live here. The filter runs several prediction and update steps per
control tick, and in CPython each costs ~10 numpy calls whose overhead dominates on these
small blocks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def predict(x, P, a, A_p, A_v, h, Q):
    """One prediction step of length ``h`` [s] with acceleration ``a`` and its Jacobians.

    Returns ``(x⁺, P⁺, F, finite)``: semi-implicit Euler ``v⁺ = v + h a``, ``p⁺ = p + h v⁺``,
    its Jacobian F, ``P⁺ = F P Fᵀ + Q`` symmetrized, and whether x⁺ and P⁺ are finite.
    """
    x_new = np.empty(6)
    for i in range(3):
        v_new = x[3 + i] + h * a[i]
        x_new[3 + i] = v_new
        x_new[i] = x[i] + h * v_new
    F = np.zeros((6, 6))
    for i in range(3):
        for j in range(3):
            F[3 + i, j] = h * A_p[i, j]
            F[3 + i, 3 + j] = h * A_v[i, j]
            F[i, j] = h * F[3 + i, j]
            F[i, 3 + j] = h * F[3 + i, 3 + j]
        F[i, 3 + i] += h
    for i in range(6):
        F[i, i] += 1.0
    P_new = propagate(F, P, Q)
    return x_new, P_new, F, np.isfinite(x_new).all() and np.isfinite(P_new).all()


@njit(cache=True)
def propagate(F, P, Q):
    """``F P Fᵀ + Q``, symmetrized."""
    P_new = F @ P @ F.T + Q
    return 0.5 * (P_new + P_new.T)


@njit(cache=True)
def kalman(x, P, z, r, gate):
    """Position update with per-axis variances ``r``: ``(x⁺, P⁺, d², y, accepted)``.

    ``y`` is the innovation and d² its squared Mahalanobis distance; when d² exceeds ``gate``
    (or the innovation covariance is degenerate, d² = inf) x and P come back unchanged and
    ``accepted`` is False. Joseph form: (I − KH) P (I − KH)ᵀ + K R Kᵀ stays symmetric
    positive definite.
    """
    y = z - x[:3]
    # S = P_pp + R is symmetric positive definite (R > 0): invert it by cofactors.
    a, b, c = P[0, 0] + r[0], P[0, 1], P[0, 2]
    d, e, f = P[1, 1] + r[1], P[1, 2], P[2, 2] + r[2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    if not (det > 0.0 and math.isfinite(det)):
        # A degenerate covariance (underflow, overflow): refuse the measurement, so that the
        # rejection count re-centres the filter, rather than divide by zero.
        return x, P, math.inf, y, False
    inv_det = 1.0 / det
    y0, y1, y2 = y[0], y[1], y[2]
    d2 = inv_det * (
        c00 * y0 * y0
        + c11 * y1 * y1
        + c22 * y2 * y2
        + 2.0 * (c01 * y0 * y1 + c02 * y0 * y2 + c12 * y1 * y2)
    )
    if not d2 <= gate:  # also rejects a NaN distance
        return x, P, d2, y, False
    S_inv = np.empty((3, 3))
    S_inv[0, 0], S_inv[0, 1], S_inv[0, 2] = c00, c01, c02
    S_inv[1, 0], S_inv[1, 1], S_inv[1, 2] = c01, c11, c12
    S_inv[2, 0], S_inv[2, 1], S_inv[2, 2] = c02, c12, c22
    K = np.ascontiguousarray(P[:, :3]) @ (S_inv * inv_det)  # H = [I 0]: P Hᵀ = P[:, :3]
    x_new = x + K @ y
    A = np.eye(6)
    A[:, :3] -= K
    P_new = A @ P @ A.T + (K * r) @ K.T
    return x_new, 0.5 * (P_new + P_new.T), d2, y, True
