"""The position loop's tuning follows the localizer: the paper's gains open loop, quieter ones
when heading is measured and closed (:mod:`sim.controller.heading_loop`).

Why two. Localization noise (σ 0.5 mm) reaches the arm through the PID (Kp on the position,
Kd on the filtered velocity) and shakes the magnet: without noise the wrist turns at ≈ 10°/s RMS
on the RCM, with it at ≈ 38°/s. Open loop that shake costs little more heading than the model's
mismatch already does. Closed loop it is what is left: the capsule, a lightly damped oscillator
(ζ ≈ 0.05 at 4–6 Hz), rocks on the shaken field, and a damped heading cost (λ), there to keep
the shaken wrist slow, lags the aim where the heading rows are weak. Closed loop therefore:

- Kp 0.015 N/m and Kd 0.005 N·s/m (from 0.02 and 0.01): half of what the noise excites;
- Kd back to 0.01 for 0.75 s after the reference's velocity steps
  (:mod:`sim.controller.transients`): at a raster's corner the nearly weightless capsule coasts
  on, and the quiet Kd alone let it overshoot (8 mm/s: ≈ 1.0 mm mean error against 0.7 open
  loop);
- λ 0.25 while the heading target holds, 0.14 while it turns: holding, the damping keeps the
  wrist from chasing the noise through weak heading rows (the U-shape, heading down: the null
  space's heading gains are 0.13–0.19, and λ 0.1 ran the wrist at 28°/s RMS against 17 open
  loop); turning, the lower λ keeps the aim (the RCM at λ 0.2 throughout: 1.7° mean error,
  and up to 4° where its rows are weak);
- r 150°/s (from 90; the UR5's joints allow 180): a corner's force change and the heading's
  null-space motion then fit in one tick's bound together more often, so heading is given up
  less there.

Measured with ``python -m sim.experiments all --heading-sensing`` (distorted field, σ 0.5 mm,
σ 1°, 90 Hz); the figures are in its ``summary.md``. Tried and not kept: λ scheduled on the
heading error, λ capped per null-space direction, a smaller heading step, a lower EKF process
noise (smoother, but biased by the field's mismatch), a mass and drag feed-forward at corners
(the corner's force then tilts the field, and heading follows it).

:func:`tuned_for` swaps a field only while it holds the other profile's value: a setting a
user chose (``config`` or the command line) is kept across a switch of the localizer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from sim.controller.capsule_controller import ControllerConfig


@dataclass(frozen=True)
class PositionTuning:
    """The settings that differ between the profiles (SI units, as in :class:`ControllerConfig`;
    None: the setting is off, as in the paper)."""

    kp_n_m: float
    kd_n_s_m: float
    heading_damping: float
    r_rad_s: float
    kd_transient_n_s_m: float | None
    heading_damping_moving: float | None


_DEFAULT = ControllerConfig()
OPEN_LOOP = PositionTuning(
    _DEFAULT.kp_n_m,
    _DEFAULT.kd_n_s_m,
    _DEFAULT.heading_damping,
    _DEFAULT.r_rad_s,
    _DEFAULT.kd_transient_n_s_m,
    _DEFAULT.heading_damping_moving,
)
"""The paper's experiments' tuning: :class:`ControllerConfig`'s defaults."""
CLOSED_LOOP = PositionTuning(
    kp_n_m=0.015,
    kd_n_s_m=0.005,
    heading_damping=0.25,
    r_rad_s=math.radians(150.0),
    kd_transient_n_s_m=0.01,
    heading_damping_moving=0.14,
)
"""With heading measured and closed (module docstring)."""


def tuned_for(config: ControllerConfig, heading_sensing: bool) -> ControllerConfig:
    """``config`` with the profile of the localizer (closed loop when ``heading_sensing``);
    fields that hold neither profile's value are the user's and stay."""
    new, old = (CLOSED_LOOP, OPEN_LOOP) if heading_sensing else (OPEN_LOOP, CLOSED_LOOP)
    changes = {
        f.name: getattr(new, f.name)
        for f in fields(PositionTuning)
        if getattr(config, f.name) == getattr(old, f.name)
    }
    return replace(config, **changes) if changes else config
