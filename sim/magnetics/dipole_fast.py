"""Point-dipole field on one configuration, in scalar arithmetic, and the fast wrench tuple.

Same physics as :func:`sim.magnetics.dipole.dipole_field` (eq. 1), on Python floats: for 3-vectors
numpy's per-call overhead dominates. The force (eq. 6) on the plant's hot
path is compiled, in :func:`sim.plant.capsule_kernel.dipole_sum`. No input checks beyond the
zero-distance
guard: callers (sim.fields) pass validated, finite data.
"""

from __future__ import annotations

import math

from sim.errors import ZeroVectorError
from sim.magnetics.dipole import MU0
from sim.validation import MIN_LENGTH

_INV_4PI = 1.0 / (4.0 * math.pi)


def dipole_h(
    rx: float, ry: float, rz: float, ax: float, ay: float, az: float
) -> tuple[float, float, float]:
    """H [A/m] at ``r`` [m] (from the dipole to the point) of a dipole ``a`` [A·m²]."""
    r2 = rx * rx + ry * ry + rz * rz
    if not r2 >= MIN_LENGTH * MIN_LENGTH:
        raise ZeroVectorError("p", (rx, ry, rz), f"nonzero length (≥ {MIN_LENGTH:g})")
    inv_r = 1.0 / math.sqrt(r2)
    x, y, z = rx * inv_r, ry * inv_r, rz * inv_r
    k = _INV_4PI * inv_r * inv_r * inv_r
    ca3 = 3.0 * (ax * x + ay * y + az * z)
    return k * (ca3 * x - ax), k * (ca3 * y - ay), k * (ca3 * z - az)


def wrench_and_field(
    fx: float,
    fy: float,
    fz: float,
    hx: float,
    hy: float,
    hz: float,
    mx: float,
    my: float,
    mz: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """``(f, τ = μ0 m_c × H, H)`` as the 9 floats of ``TruthField.force_torque_fast``."""
    return (
        fx,
        fy,
        fz,
        MU0 * (my * hz - mz * hy),
        MU0 * (mz * hx - mx * hz),
        MU0 * (mx * hy - my * hx),
        hx,
        hy,
        hz,
    )
