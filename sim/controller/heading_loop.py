"""Closed-loop heading: a PI law on the sphere that corrects the field heading the step asks for.

The paper controls heading open loop (sec. 3, Fig. 9): δh_d is the rotation from the field
heading modelled with eq. (7) to the target, on the assumption that the capsule points along the
field the controller computes. The truth field (soft iron in the wrist, the finite magnet), fluid
torques and any torque on the capsule break that assumption by a few degrees. With a measured
heading (a 5-DOF localizer, filtered by :class:`sim.estimation.heading_filter.HeadingFilter`)
the error between the target t and the *estimated* heading ĥ is known, and the field heading is
aimed past the target by a correction that cancels it:

    e = ĥ × log_ĥ(t)                      (rotation vector taking ĥ to t; its angle is the error)
    ρ_I ← ρ_I + k_I T clip(e, e_max)      (integral; kept perpendicular to t, ‖ρ_I‖ ≤ ρ_max)
    ρ = k_P e + ρ_I
    h_ref = R(ρ) t                        (the field heading the step aims at)

and δh_d = the capped rotation from the modelled field heading to h_ref, as before, into the same
constrained step (20)–(22) with the same bound r: force still comes first, and near a singularity
heading is still given up exactly as in the paper. Anti-windup (conditional integration): the
integral does not grow while heading is being given up, and it never sees errors beyond ``e_max``
(a target that jumps is reached by the feed-forward, not by winding up). With e = 0 and ρ_I = 0
the law is the paper's.

Gains: the capsule's heading follows the field as a lightly damped oscillator (ω_n ≈ 25–40 rad/s
at ‖p‖ = 0.2–0.25 m, damping ratio ≈ 0.05: a resonance peak of ≈ 10), and the estimate contains
that rocking, which localization noise keeps excited (the arm's force corrections jiggle the field
by ≈ 1° a tick). A proportional term feeds the rocking straight back into the field and was
measured to make it worse (k_P = 0.1: RCM and raster errors up by 0.5–2.5°), as was a derivative
term on the estimated rate (at 25 Hz the arm acts too late on a 4–6 Hz rocking). The default is
therefore k_P = 0 and a slow integral (k_I = 1/s, the error clipped to 1°: it learns a mismatch at
up to 1°/s): the loop removes the slowly varying mismatch between the modelled and the true field
direction and leaves the rocking alone. (Also tried: a larger clip, 2–4°, learns faster but lets
the rocking and the raster's corners wind the integral up; freezing the integral while the field
lags its aim helped at 8 mm/s and hurt at 4 mm/s.) Most of the rocking
was the position loop's: localization noise through Kp and Kd shakes the magnet; with heading
sensing the simulation therefore runs the quieter position tuning of
:mod:`sim.controller.tuning` (with its own heading damping), which brought the RCM's mean error
from ≈ 4.8° to ≈ 1.2°. The measured effect is in the experiments' metrics (``python -m
sim.experiments all --heading-sensing``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.errors import OutOfRangeError


@dataclass(frozen=True)
class HeadingLoopGains:
    """Gains and limits of :class:`HeadingLoop` (SI units).

    Attributes:
        kp: Proportional gain on the heading error (rad of correction per rad of error).
        ki_per_s: Integral gain [1/s].
        integral_limit_rad: Bound on the integral's rotation ‖ρ_I‖ [rad] (anti-windup).
        error_clip_rad: The integral sees the error clipped to this angle [rad].
    """

    kp: float = 0.0
    ki_per_s: float = 1.0
    integral_limit_rad: float = math.radians(20.0)
    error_clip_rad: float = math.radians(1.0)

    def __post_init__(self) -> None:
        for name in ("kp", "ki_per_s", "integral_limit_rad", "error_clip_rad"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise OutOfRangeError(name, value, "a non-negative finite number")


def rotation_vector(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation vector (axis × angle) of the shortest rotation taking unit a to unit b."""
    axis = np.cross(a, b)
    s = math.sqrt(float(axis @ axis))
    c = float(a @ b)
    if s < 1e-15:
        return np.zeros(3)  # equal, or exactly opposite (no preferred axis: no correction)
    return axis * (math.atan2(s, c) / s)


def rotate(v: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """``v`` turned by the rotation vector ``rho`` (Rodrigues)."""
    angle = math.sqrt(float(rho @ rho))
    if angle < 1e-15:
        return v.copy()
    n = rho / angle
    c, s = math.cos(angle), math.sin(angle)
    return c * v + s * np.cross(n, v) + (1.0 - c) * float(n @ v) * n


class HeadingLoop:
    """The PI heading law (module docstring); one :meth:`reference` per control tick."""

    def __init__(self, gains: HeadingLoopGains | None = None) -> None:
        self.gains = gains or HeadingLoopGains()
        self._integral = np.zeros(3)

    @property
    def integral_rad(self) -> np.ndarray:
        """ρ_I, the integral's rotation vector, world frame [rad]."""
        return self._integral.copy()

    def reset(self) -> None:
        """Forget the integral (new session, after an e-stop)."""
        self._integral = np.zeros(3)

    def reference(
        self,
        heading_estimate: np.ndarray,
        heading_target: np.ndarray,
        period_s: float,
        integrate: bool,
    ) -> tuple[np.ndarray, float]:
        """``(h_ref, error_rad)``: the field heading to aim at, and the estimated error angle.

        Args:
            heading_estimate: ĥ, unit 3-vector (world).
            heading_target: t, unit 3-vector (world).
            period_s: The control period T [s].
            integrate: Whether the integral may grow this tick (False while heading is given up).
        """
        g = self.gains
        e = rotation_vector(heading_estimate, heading_target)
        angle = math.sqrt(float(e @ e))
        if integrate and g.ki_per_s > 0.0:
            step = e if angle <= g.error_clip_rad else e * (g.error_clip_rad / angle)
            rho_i = self._integral + (g.ki_per_s * period_s) * step
            rho_i = rho_i - float(rho_i @ heading_target) * heading_target  # roll does nothing
            norm = math.sqrt(float(rho_i @ rho_i))
            if norm > g.integral_limit_rad:
                rho_i *= g.integral_limit_rad / norm
            self._integral = rho_i
        rho = g.kp * e + self._integral
        return rotate(heading_target, rho), angle
