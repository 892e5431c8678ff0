"""The CYLINDER truth field: the actuator as the finite, axially magnetized cylinder it is.

Field: magpylib's core solution for an axially magnetized cylinder (Derby & Olbert,
Am. J. Phys. 78(3), 2010), ``magpylib.core.magnet_cylinder_axial_Bfield``, called directly on the
points expressed in the magnet's cylindrical coordinates: the object interface
(``magpy.magnet.Cylinder(...).getH``) costs far more per call in bookkeeping than the field.

Polarization: along the dipole, of magnitude J = μ0 ‖m_a‖ / V with V = π (d/2)² h, so that the
cylinder's moment equals the paper's ‖m_a‖ = 26.2 A·m² exactly (a uniformly magnetized body has
m = M V = J V / μ0). For 31.75 × 31.75 mm that is J = 1.310 T, within 1 % of grade N42's nominal
remanence of 1.32 T (the N42 range is 1.28–1.32 T), so the paper's
moment and the grade agree; matching the moment keeps the far field identical to the dipole's.

Force and torque on the capsule dipole m_c at p_c: f = μ0 ∇(m_c·H) (H is curl-free outside the
magnet, so this equals μ0 (m_c·∇) H, eq. 6), by central differences of H with step
``fd_step_m`` (default 0.1 mm: truncation error ≈ (h/‖p‖)² ~ 1e-6 relative at ‖p‖ ≥ 0.1 m, round-off
≈ 1e-11); τ = μ0 m_c × H(p_c). Cost: 7 field points per capsule configuration, dominated by
numpy's and magpylib's call overhead for one configuration (cheap per configuration when
batched by thousands). A plant at 1 kHz with this field runs several times slower than with the
dipole: the bench's ``sim_realtime_factor_cylinder`` against ``sim_realtime_factor``.
"""

from __future__ import annotations

import math

import magpylib as magpy
import numpy as np

from sim.magnetics.dipole import MU0
from sim.magnetics.dipole_fast import wrench_and_field
from sim.plant.field_model import FieldModel, MagnetState
from sim.validation import positive_scalar, vector3

# Central-difference stencil: centre, then ±x, ±y, ±z.
_STENCIL = np.array(
    [[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)


class CylinderField:
    """Exact field of the axially magnetized actuator cylinder (module docstring).

    Args:
        moment_a_m2: ‖m_a‖ [A·m²]; sets the polarization J = μ0 ‖m_a‖ / V.
        diameter_m, height_m: The cylinder's size [m].
        fd_step_m: Central-difference step for the field gradient [m].
    """

    model = FieldModel.CYLINDER

    def __init__(
        self, moment_a_m2: float, diameter_m: float, height_m: float, fd_step_m: float = 1e-4
    ) -> None:
        self.moment_a_m2 = positive_scalar("moment_a_m2", moment_a_m2)
        self.radius_m = 0.5 * positive_scalar("diameter_m", diameter_m)
        self.height_m = positive_scalar("height_m", height_m)
        self.fd_step_m = positive_scalar("fd_step_m", fd_step_m)
        volume = math.pi * self.radius_m**2 * self.height_m
        #: Polarization J [T] along the dipole.
        self.polarization_t = MU0 * self.moment_a_m2 / volume

    def field(self, state: MagnetState, points_m: np.ndarray) -> np.ndarray:
        pts = vector3("points_m", points_m)
        return self._h(state, pts)

    def _h(self, state: MagnetState, pts: np.ndarray) -> np.ndarray:
        shape = pts.shape
        d = pts.reshape(-1, 3) - state.position_m
        axis = state.dipole
        z = d @ axis
        radial = d - z[:, None] * axis
        rho = np.linalg.norm(radial, axis=1)
        R = self.radius_m
        z0 = np.full(z.shape, 0.5 * self.height_m / R)
        b_rho, _, b_z = magpy.core.magnet_cylinder_axial_Bfield(z0, rho / R, z / R)
        inside = (rho <= R) & (np.abs(z) <= 0.5 * self.height_m)
        # H = B/μ0 outside; inside the magnet H = (B − J)/μ0 (J along the axis).
        b_z = b_z - inside.astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            rho_hat = np.where(rho[:, None] > 0.0, radial / rho[:, None], 0.0)
        k = self.polarization_t / MU0
        h = k * (b_rho[:, None] * rho_hat + b_z[:, None] * axis)
        return h.reshape(shape)

    def force_torque(
        self, state: MagnetState, capsule_position_m: np.ndarray, capsule_moment_a_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        pc = vector3("capsule_position_m", capsule_position_m)
        mc = vector3("capsule_moment_a_m2", capsule_moment_a_m2)
        shape = np.broadcast_shapes(pc.shape, mc.shape)
        pc = np.broadcast_to(pc, shape)
        mc = np.broadcast_to(mc, shape)
        pts = pc[..., None, :] + self.fd_step_m * _STENCIL  # (..., 7, 3)
        h = self._h(state, pts)
        mh = np.einsum("...j,...kj->...k", mc, h)  # m_c·H at the 7 points
        grad = (mh[..., 1::2] - mh[..., 2::2]) / (2.0 * self.fd_step_m)
        return MU0 * grad, MU0 * np.cross(mc, h[..., 0, :])

    def force_torque_fast(self, state, px, py, pz, mx, my, mz):
        pc = np.array([px, py, pz])
        mc = np.array([mx, my, mz])
        pts = pc + self.fd_step_m * _STENCIL
        h = self._h(state, pts)
        mh = h @ mc
        f = MU0 * (mh[1::2] - mh[2::2]) / (2.0 * self.fd_step_m)
        hx, hy, hz = h[0].tolist()
        fx, fy, fz = f.tolist()
        return wrench_and_field(fx, fy, fz, hx, hy, hz, mx, my, mz)
