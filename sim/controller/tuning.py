"""The position loop's tuning follows the localizer: the paper's gains open loop, quieter ones
when heading is measured and closed (:mod:`sim.controller.heading_loop`).

Why two. Localization noise (σ 0.5 mm) reaches the arm through the PID (Kp on the position,
Kd on the filtered velocity) and shakes the magnet: without noise the wrist turns at ≈ 10°/s RMS
on the RCM, with it at ≈ 38°/s. Open loop that shake costs little more heading than the model's
mismatch already does. Closed loop it is what is left: the capsule, a lightly damped oscillator
(ζ ≈ 0.05 at 4–6 Hz), rocks by ≈ 2.7° on the shaken field, and the damped heading cost
(λ = 0.3), there to keep the shaken wrist slow, lags the aim by 6–10° where the heading rows are
weak. Halving what the noise excites (Kp 0.02 → 0.015 N/m, Kd 0.01 → 0.005 N·s/m) leaves the
wrist quiet enough to lower λ to 0.1 and let the heading loop aim. Measured (``python -m
sim.experiments all --heading-sensing``, distorted field, σ 0.5 mm, σ 1°, 90 Hz; the figures are
in its ``summary.md``): RCM heading 4.8° → ≈ 1.1°, raster (2–8 mm/s) ≈ 5.5° → ≈ 0.5°, with the
wrist slower than open loop there; the costs are the raster's corners at 8 mm/s, where the lower
Kd lets the capsule overshoot (mean position error ≈ 1.0 mm against 0.7 open loop), and a faster
wrist on the U-shape (≈ 28°/s RMS against 17), whose heading the loop now holds (1.9° against
3.7). Gains that keep the 8 mm/s corners (Kp 0.02, Kd 0.0075) leave the RCM at ≈ 2.2°.

:func:`tuned_for` swaps a field only while it holds the other profile's value: a setting a
user chose (``config`` or the command line) is kept across a switch of the localizer.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from sim.controller.capsule_controller import ControllerConfig


@dataclass(frozen=True)
class PositionTuning:
    """The settings that differ between the profiles (SI units, as in :class:`ControllerConfig`)."""

    kp_n_m: float
    kd_n_s_m: float
    heading_damping: float


_DEFAULT = ControllerConfig()
OPEN_LOOP = PositionTuning(_DEFAULT.kp_n_m, _DEFAULT.kd_n_s_m, _DEFAULT.heading_damping)
"""The paper's experiments' tuning: :class:`ControllerConfig`'s defaults."""
CLOSED_LOOP = PositionTuning(kp_n_m=0.015, kd_n_s_m=0.005, heading_damping=0.1)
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
