"""Whether the reference is in a transient: a corner of the path, or a heading target that turns.

Gains quiet enough to hold a still target through localization noise are too soft for a
reference that changes: at a raster's corner the capsule, nearly weightless and lightly damped
in the fluid, coasts on past the corner while a low Kd brakes it; a heading target that turns
lags behind a heavily damped heading cost where the heading rows are weak. So the closed-loop
tuning (:mod:`sim.controller.tuning`) raises Kd for a short while after the reference's
velocity steps, and lowers the heading damping λ while the heading target moves.
:class:`ReferenceTransients` tells, one control tick at a time, whether either holds.

The thresholds are far above what noise or rounding in a reference can make: a velocity step
of 1 mm/s in one tick is a quarter of the slowest raster's speed, and 0.5°/s is a fifth of the
RCM's heading rate, while a still target moves by exactly zero.
"""

from __future__ import annotations

import math

import numpy as np

#: A change of the reference velocity between two ticks above this is a step [m/s].
VELOCITY_STEP_M_S = 1e-3
#: How long after a velocity step the transient gains stay [s]: about half the period of the
#: position loop's ringing at the quiet gains (≈ 2 s), the part where the overshoot builds.
VELOCITY_TRANSIENT_S = 0.75
#: The heading target turning faster than this counts as moving [rad/s].
HEADING_MOVING_RAD_S = math.radians(0.5)
#: How long after the last such tick the heading target still counts as moving [s] (a jog's
#: single step is followed for a while, not one tick).
HEADING_MOVING_HOLD_S = 0.5


class ReferenceTransients:
    """Two timers fed once per control tick with the reference; see the module docstring."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the previous reference (new session, after an e-stop)."""
        self._v_prev: np.ndarray | None = None
        self._h_prev: np.ndarray | None = None
        self._v_left_s = 0.0
        self._h_left_s = 0.0

    def velocity_step(self, v_target_m_s: np.ndarray | None, period_s: float) -> bool:
        """Advance one tick with the reference velocity [m/s] (None: a still target); True
        while within :data:`VELOCITY_TRANSIENT_S` of a step (the tick of the step included)."""
        v = np.zeros(3) if v_target_m_s is None else np.asarray(v_target_m_s, dtype=float)
        prev, self._v_prev = self._v_prev, v.copy()
        if prev is not None:
            d = v - prev
            if math.sqrt(float(d @ d)) > VELOCITY_STEP_M_S:
                self._v_left_s = VELOCITY_TRANSIENT_S
        active = self._v_left_s > 0.0
        self._v_left_s = max(0.0, self._v_left_s - period_s)
        return active

    def heading_moving(self, h_target: np.ndarray, period_s: float) -> bool:
        """Advance one tick with the heading target (unit vector); True while it turned faster
        than :data:`HEADING_MOVING_RAD_S` within the last :data:`HEADING_MOVING_HOLD_S`."""
        h = np.asarray(h_target, dtype=float)
        prev, self._h_prev = self._h_prev, h.copy()
        # Turned by more than the threshold's angle this tick: cos below its cosine (a dot
        # product, not atan2 of a cross product: numpy's cross costs ≈ 15 µs in the step).
        if prev is not None and float(prev @ h) < math.cos(HEADING_MOVING_RAD_S * period_s):
            self._h_left_s = HEADING_MOVING_HOLD_S
        active = self._h_left_s > 0.0
        self._h_left_s = max(0.0, self._h_left_s - period_s)
        return active
