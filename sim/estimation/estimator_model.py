"""The estimator's model of the capsule's acceleration: point-dipole force, weight, drag.

The EKF predicts with the force the controller believes in (the point dipole with the capsule
aligned, eq. 8, at the arm's current magnet pose) plus apparent weight and drag, divided by the
capsule's mass including the added mass of the water it drags along. ∂a/∂p comes from J_F's F_p
block (∂f/∂p_c = ∂f/∂p since p = p_c − p_a).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.magnetics.dipole import gamma, linearization_single
from sim.params import Params
from sim.plant.body_model import CapsuleBody

_ZERO33 = np.zeros((3, 3))
#: ∂a/∂p is re-evaluated past these changes; it only propagates the covariance (the mean is
#: predicted with the exact modelled force), where a few percent go unnoticed.
JACOBIAN_REUSE_M = 0.002
_COS_REUSE = math.cos(0.01)


class ModelAcceleration:
    """``accel_fn(p, v) -> (a, ∂a/∂p, ∂a/∂v)`` for :class:`sim.estimation.ekf.CapsuleEKF`.

    Isotropic approximation of the body: the transverse mass and drag coefficients (the capsule
    mostly moves sideways to its axis when pointing down). Contacts are not modelled.
    """

    def __init__(self, params: Params, body: CapsuleBody) -> None:
        self._ma = params.actuator.dipole_moment_a_m2
        self._mc = params.capsule.dipole_moment_a_m2
        self._gamma = gamma(self._ma, self._mc)
        self._fw = -params.capsule.apparent_weight_n
        self._mass = body.mass_transverse_kg
        self._c1 = body.drag_linear_transverse
        self._c2 = body.drag_quadratic_transverse
        self.magnet_position_m = np.zeros(3)
        self.magnet_dipole = np.array([0.0, 0.0, -1.0])
        self._jac_at: np.ndarray | None = None  # relative position of the cached ∂a/∂p
        self._jac_dipole = self.magnet_dipole.copy()
        self._da_dp = np.zeros((3, 3))

    def set_magnet(self, position_m: np.ndarray, dipole: np.ndarray) -> None:
        """Use this magnet pose from now on (the cached ∂a/∂p is kept if it did not move)."""
        dipole = np.asarray(dipole, dtype=float)
        if float(dipole @ self._jac_dipole) < _COS_REUSE:
            self._jac_at = None  # turned by > 10 mrad; a move shows in the relative position
        self.magnet_position_m = np.asarray(position_m, dtype=float)
        self.magnet_dipole = dipole

    def _force_jacobian(self, rel: np.ndarray) -> np.ndarray:
        """∂a/∂p, re-evaluated when p = p_c − p_a moved > 2 mm or the dipole turned > 10 mrad.

        F_p changes by ~4·δ/‖p‖ relative over a displacement δ (f ∝ ‖p‖⁻⁴): 3 % at 2 mm, and
        by O(1) per radian of dipole turn (1 % at 10 mrad); the J_F call is the model's main cost.
        """
        at = self._jac_at
        if at is None or _moved_sq(rel, at) > JACOBIAN_REUSE_M**2:
            j_f, _, _ = linearization_single(rel, self.magnet_dipole, self._gamma)
            self._da_dp = j_f[:3, :3] / self._mass
            self._jac_at = rel.copy()
            self._jac_dipole = self.magnet_dipole.copy()
        return self._da_dp

    def aligned_force(self, p_m: np.ndarray) -> np.ndarray:
        """Eq. (8) on one configuration [N]."""
        return _aligned_force(p_m, self.magnet_dipole, self._gamma)

    def __call__(self, p: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rel = p - self.magnet_position_m
        a, da_dv, ok = _acceleration(
            rel, v, self.magnet_dipole, self._gamma, self._fw, self._mass, self._c1, self._c2
        )
        if not ok:
            # A wild estimate (far outside the model's domain): predict without the magnet
            # rather than overflow; the next accepted measurement corrects it.
            return np.array([0.0, 0.0, self._fw / self._mass]), _ZERO33, _ZERO33
        return a, self._force_jacobian(rel), da_dv


def _moved_sq(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    return float(d.dot(d))


# Compiled (numba): the filter calls the model several times a control tick, and in CPython
# its 3-vector arithmetic costs ≈ 10 µs a call.


@njit(cache=True)
def _aligned_force(p, m, gamma_n_m4):
    """Eq. (8) at relative position ``p`` ≠ 0 [m] for the unit dipole ``m`` [N]."""
    r = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
    x = p / r
    c = m[0] * x[0] + m[1] * x[1] + m[2] * x[2]
    k = gamma_n_m4 / (r**4 * math.sqrt(1.0 + 3.0 * c * c))
    return k * (c * m - (1.0 + 4.0 * c * c) * x)


@njit(cache=True)
def _acceleration(rel, v, m, gamma_n_m4, weight_n, mass_kg, c1, c2):
    """``(a, ∂a/∂v, ok)``: (aligned force + weight − drag) / mass; ok = False off the domain."""
    r = math.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])
    speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if not (math.isfinite(r) and 0.02 < r < 2.0 and speed < 1.0):
        return np.zeros(3), np.zeros((3, 3)), False
    force = _aligned_force(rel, m, gamma_n_m4)
    force[2] += weight_n
    drag_k = c1 + c2 * speed
    inv_m = 1.0 / mass_kg
    a = (force - drag_k * v) * inv_m
    da_dv = np.zeros((3, 3))
    for i in range(3):
        da_dv[i, i] = -drag_k * inv_m
    if speed > 1e-12:
        k = c2 * inv_m / speed
        for i in range(3):
            for j in range(3):
                da_dv[i, j] -= k * v[i] * v[j]
    return a, da_dv, True
