"""Magnet poses that apply chosen total forces to the capsule (the paper's Figs. 3, 4 and 7).

With the actuator heading set by eq. (19) for a wanted field heading ĥ, the aligned magnetic
force f_m (eq. 8) depends on the relative position p = p_c − p_a alone, so a wanted total force
f = f_m + f_w (f_w the apparent weight) is three equations in the three coordinates of p. They
are solved by :func:`scipy.optimize.least_squares`, starting at the levitation pose (pose 0,
f = 0) and ramping the force up, so that each pose lies on the branch connected to pose 0.

The paper draws fifteen numbered forces of 0.3 mN on its two planes but does not list their
directions. This module fixes a documented set, :data:`FORCE_SET`: pose 0 the levitation pose;
1–8 in the y–z plane every 45° starting at +z and turning toward +y (1 = +z, 3 = +y, 5 = −z,
7 = −y); 9–14 in the x–z plane, the six directions there that are not ±z (9 = +x+z, 10 = +x,
11 = +x−z, 12 = −x−z, 13 = −x, 14 = −x+z). As in the paper, pose 13 is the force along −x.
Forces ±z (1, 5) and pose 0 belong to both planes. Together: 15 poses, 14 directions, including
±x, ±y and ±z.

Scaling ‖m_a‖‖m_c‖ by s (sec. 2.3, Fig. 7) scales f_m by s at fixed p, and f_m ∝ ‖p‖⁻⁴ along a
fixed p̂ (with m̂_a from eq. 19, which depends on p̂ only): the same force then needs p·s^(1/4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from sim.arm.ik import solve_magnet_ik
from sim.arm.model import ArmMagnet
from sim.magnetics.dipole import (
    actuator_heading,
    aligned_force,
    aligned_heading,
    equilibrium_distance,
)
from sim.params import Params
from sim.validation import positive_scalar, unit_vector3

#: Total force magnitude of the numbered poses, the paper's 0.3 mN [N].
FORCE_MAGNITUDE_N = 3.0e-4

#: Planes through the capsule: name → (horizontal axis, vertical axis) of the figure.
PLANE_AXES: dict[str, tuple[np.ndarray, np.ndarray]] = {
    "yz": (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])),
    "xz": (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])),
}


@dataclass(frozen=True)
class ForceSpec:
    """One numbered force: its unit direction (zero for pose 0) and the planes it is drawn on."""

    number: int
    direction: np.ndarray
    planes: tuple[str, ...]


def _in_plane(plane: str, angle_deg: float) -> np.ndarray:
    """Unit vector at ``angle_deg`` from +z toward the plane's horizontal axis."""
    u, v = PLANE_AXES[plane]
    a = math.radians(angle_deg)
    d = math.cos(a) * v + math.sin(a) * u
    d[np.abs(d) < 1e-15] = 0.0
    return d


def _force_set() -> tuple[ForceSpec, ...]:
    specs = [ForceSpec(0, np.zeros(3), ("yz", "xz"))]
    for k in range(8):  # 1–8: y–z plane, every 45° from +z toward +y
        planes = ("yz", "xz") if k in (0, 4) else ("yz",)
        specs.append(ForceSpec(1 + k, _in_plane("yz", 45.0 * k), planes))
    for number, angle in zip(range(9, 15), (45.0, 90.0, 135.0, 225.0, 270.0, 315.0), strict=True):
        specs.append(ForceSpec(number, _in_plane("xz", angle), ("xz",)))
    return tuple(specs)


#: The fifteen numbered forces (see the module docstring).
FORCE_SET: tuple[ForceSpec, ...] = _force_set()


@dataclass(frozen=True)
class ForcePose:
    """A magnet pose applying one numbered total force, and whether the arm can take it.

    Attributes:
        number: The force's number in :data:`FORCE_SET`.
        force_n: The wanted total force f [N] (world frame).
        p_m: Relative position p = p_c − p_a [m] that applies it.
        magnet_position_m: p_a = p_c − p [m].
        dipole: m̂_a from eq. (19).
        residual_n: ‖f(p) − f_wanted‖ after the solve [N].
        scale: Factor applied to ‖m_a‖‖m_c‖ (1 = the paper's magnets).
        reachable: Whether inverse kinematics found joints (within limits) for the pose.
        q_rad: Those joints [rad] (the best attempt when unreachable).
        sigma: Largest singular value of J̃_FA⁺ there (NaN when unreachable).
    """

    number: int
    force_n: np.ndarray
    p_m: np.ndarray
    magnet_position_m: np.ndarray
    dipole: np.ndarray
    residual_n: float
    scale: float
    reachable: bool
    q_rad: np.ndarray
    sigma: float

    def off_plane_m(self, plane: str) -> float:
        """Distance of the magnet from ``plane`` through the capsule [m] (0 when symmetric)."""
        u, v = PLANE_AXES[plane]
        return float(abs(self.p_m @ np.cross(u, v)))

    def as_dict(self) -> dict:
        return {
            "number": self.number,
            "force_n": self.force_n.tolist(),
            "p_m": self.p_m.tolist(),
            "distance_m": float(np.linalg.norm(self.p_m)),
            "magnet_position_m": self.magnet_position_m.tolist(),
            "dipole": self.dipole.tolist(),
            "residual_n": self.residual_n,
            "scale": self.scale,
            "reachable": self.reachable,
            "q_rad": self.q_rad.tolist(),
            "sigma": None if math.isnan(self.sigma) else self.sigma,
        }


def total_force(p: np.ndarray, heading: np.ndarray, params: Params, scale: float = 1.0):
    """Total force f = f_m + f_w [N] with m̂_a from eq. (19) for field heading ``heading``."""
    m_a = actuator_heading(p, heading)
    f_m = aligned_force(
        p,
        m_a,
        scale * params.actuator.dipole_moment_a_m2,
        params.capsule.dipole_moment_a_m2,
    )
    return f_m + params.capsule.apparent_weight_vector_n


def _solve(target_n, heading, params, scale, p0):
    weight = params.capsule.apparent_weight_n

    def residual(p):
        if np.linalg.norm(p) < 1e-3:  # keep clear of the dipole's singular centre
            return np.full(3, 1e3)
        return (total_force(p, heading, params, scale) - target_n) / weight

    sol = least_squares(residual, p0, x_scale=0.1, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return sol.x, float(np.linalg.norm(sol.fun)) * weight


def levitation_p(params: Params, heading: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """p [m] of pose 0: f_m balances the apparent weight, capsule field along ``heading``.

    Starts straight above the capsule (exact for ĥ = ±z and horizontal ĥ, where the aligned
    force there is vertical) at the on-axis equilibrium distance (eq. 35).
    """
    heading = unit_vector3("heading", heading)
    d0 = equilibrium_distance_for(params, scale)
    p, res = _solve(np.zeros(3), heading, params, scale, np.array([0.0, 0.0, -d0]))
    if res > 1e-9 * params.capsule.apparent_weight_n + 1e-15:
        # A tilted heading can move pose 0 off the vertical; retry from a shorter distance.
        p, res = _solve(np.zeros(3), heading, params, scale, np.array([0.0, 0.0, -0.8 * d0]))
    return p


def equilibrium_distance_for(params: Params, scale: float = 1.0) -> float:
    """Eq. (35) [m] for the parameter set, with ‖m_a‖‖m_c‖ scaled by ``scale``."""
    return equilibrium_distance(
        scale * params.actuator.dipole_moment_a_m2,
        params.capsule.dipole_moment_a_m2,
        params.capsule.apparent_weight_n,
    )


def force_p(
    params: Params,
    heading: np.ndarray,
    force_n: np.ndarray,
    scale: float = 1.0,
    steps: int = 6,
) -> tuple[np.ndarray, float]:
    """p [m] applying total force ``force_n`` [N], continued from pose 0; and the residual [N]."""
    heading = unit_vector3("heading", heading)
    scale = positive_scalar("scale", scale)
    p = levitation_p(params, heading, scale)
    res = 0.0
    force_n = np.asarray(force_n, dtype=float)
    if not np.any(force_n):
        return p, res
    # Continuation in the force magnitude keeps the solve on the branch connected to pose 0.
    for k in range(1, steps + 1):
        p, res = _solve(force_n * (k / steps), heading, params, scale, p)
    return p, res


def solve_force_poses(
    arm: ArmMagnet,
    params: Params,
    heading: np.ndarray,
    *,
    magnitude_n: float = FORCE_MAGNITUDE_N,
    scale: float = 1.0,
    specs: tuple[ForceSpec, ...] = FORCE_SET,
    q_seed_rad: np.ndarray | None = None,
) -> list[ForcePose]:
    """Every pose of ``specs``: position by :func:`force_p`, m̂_a by eq. (19), joints by IK.

    The IK of each pose starts from pose 0's joints (and a few random seeds): "the arm
    cannot apply force k" means no joint configuration within limits places the magnet so.
    """
    from sim.analysis.ik_sweep import sigma_at

    heading = unit_vector3("heading", heading)
    capsule = np.asarray(params.scene.tank_center_m, dtype=float)
    out: list[ForcePose] = []
    seed = q_seed_rad
    for spec in specs:
        force = magnitude_n * spec.direction
        p, res = force_p(params, heading, force, scale)
        dipole = actuator_heading(p, heading)
        magnet = capsule - p
        ik = solve_magnet_ik(arm, magnet, dipole, seed, extra_seeds=12, seed=spec.number)
        sigma = sigma_at(arm, params, ik.q_rad, capsule) if ik.converged else math.nan
        if spec.number == 0 and ik.converged:
            seed = ik.q_rad
        out.append(
            ForcePose(
                spec.number, force, p, magnet, dipole, res, scale, ik.converged, ik.q_rad, sigma
            )
        )
    return out


def field_heading_error_rad(pose: ForcePose, heading: np.ndarray) -> float:
    """Angle between the field the pose applies at the capsule (eq. 7) and ``heading`` [rad]."""
    h = aligned_heading(pose.p_m, pose.dipole)
    return float(np.arccos(np.clip(h @ heading, -1.0, 1.0)))
