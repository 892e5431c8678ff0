"""The single-configuration linearization of :mod:`sim.magnetics.dipole`, compiled with numba.

J_F (eq. 10) with f_m (eq. 8) and ĥ (eq. 7), one configuration, for the control loop: in
CPython these 36 entries cost an order of magnitude more float arithmetic time than compiled
(the bench's ``actuation_jacobian_us_p50``). The batched,
documented derivation is :func:`sim.magnetics.dipole.actuation_jacobian`; tests hold the two equal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def linearization(p0, p1, p2, m0, m1, m2, gamma_n_m4):
    """``(J_F (6×6), f_m (3,), ĥ (3,))`` at p = (p0, p1, p2) ≠ 0 [m], unit m̂_a, γ [N·m⁴]."""
    r = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    x = (p0 / r, p1 / r, p2 / r)
    m = (m0, m1, m2)
    c = m0 * x[0] + m1 * x[1] + m2 * x[2]
    n2 = 1.0 + 3.0 * c * c
    n = math.sqrt(n2)
    e = 1.0 + 4.0 * c * c
    g = np.empty(3)
    h = np.empty(3)
    u = np.empty(3)
    v = np.empty(3)
    w = np.empty(3)
    for i in range(3):
        g[i] = c * m[i] - e * x[i]
        h[i] = (3.0 * c * x[i] - m[i]) / n
        u[i] = m[i] - c * x[i]
        v[i] = x[i] - c * m[i]
        w[i] = m[i] - 2.0 * c * x[i]
    k3 = 3.0 * c / n2
    hx = h[0] * x[0] + h[1] * x[1] + h[2] * x[2]
    hm = h[0] * m0 + h[1] * m1 + h[2] * m2
    kf = gamma_n_m4 / (r**4 * n)  # ‖f_m‖ / ‖g‖, eq. (8)
    kp, km = kf / r, kf
    khp, khm = 3.0 / (n * r), 1.0 / n
    out = np.empty((6, 6))
    for i in range(3):
        xi, mi, hi, gi = x[i], m[i], h[i], g[i]
        a = kp * (-4.0 * gi + e * xi)
        b = mi - 8.0 * c * xi - k3 * gi
        bp, bm = kp * b, km * b
        s = xi - hx * hi
        sw, sv = khp * s, 3.0 * khm * s
        t = khm * (mi - hm * hi)
        cm, ch, hh = km * c * mi, khp * c * hi, khm * hi
        for j in range(3):
            out[i, j] = a * x[j] + bp * u[j]
            out[i, j + 3] = bm * v[j] - cm * m[j]
            out[i + 3, j] = sw * w[j] - ch * h[j]
            out[i + 3, j + 3] = sv * v[j] + t * m[j] + hh * h[j]
        out[i, i] -= kp * e
        out[i, i + 3] += km * c
        out[i + 3, i] += khp * c
        out[i + 3, i + 3] -= khm
    return out, kf * g, h
