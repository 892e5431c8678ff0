"""Figures of the physics core: one configuration's force and actuation Jacobian."""

from __future__ import annotations

import numpy as np

from bench.timing import median_us
from sim import magnetics as mg
from sim.params import load_params

KEYS = {
    "dipole_force_us_p50": "point-dipole force on the capsule, one configuration [µs]",
    "aligned_force_us_p50": "aligned-capsule force f_m (eq. 6 with eq. 7) [µs]",
    "actuation_jacobian_us_p50": "actuation Jacobian J_F (eq. 10), one configuration [µs]",
}


def run() -> dict[str, float]:
    params = load_params()
    ma, mc = params.actuator.dipole_moment_a_m2, params.capsule.dipole_moment_a_m2
    p = np.array([0.012, -0.020, -0.231])
    m_hat = np.array([0.0, 0.6, -0.8])
    m_a, m_c = m_hat * ma, np.array([0.0, 0.0, -mc])
    return {
        "dipole_force_us_p50": median_us(lambda: mg.magnetic_force(p, m_a, m_c)),
        "aligned_force_us_p50": median_us(lambda: mg.aligned_force(p, m_hat, ma, mc)),
        "actuation_jacobian_us_p50": median_us(lambda: mg.actuation_jacobian(p, m_hat, ma, mc)),
    }
