"""Late measurements in a filter's history (shared by :mod:`sim.estimation.ekf` and
:mod:`sim.estimation.heading_filter`): a measurement's age, and the stored step it is fused at.

Both filters keep their recent steps (time, posterior, the measurements fused there) so that a
measurement that arrives late (the localizer's latency) is fused at the step nearest the time
it was taken and the steps after it are predicted again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

from sim.errors import NonFiniteError, OutOfRangeError

TIME_TOLERANCE_S = 1e-6
"""Times closer than this [s] count as equal (plant clocks built by summing steps drift by less)."""


class Dated(Protocol):
    t: float


def measurement_age_s(t_measured_s: float | None, t_now_s: float) -> float:
    """How long before the filter time ``t_now_s`` a measurement was taken [s], ≥ 0
    (``None``: now).

    Raises:
        NonFiniteError: ``t_measured_s`` is NaN or infinite.
        OutOfRangeError: ``t_measured_s`` is later than the filter time.
    """
    if t_measured_s is None:
        return 0.0
    t_m = float(t_measured_s)
    if not math.isfinite(t_m):
        raise NonFiniteError("t_measured_s", t_measured_s, "a finite time [s]")
    if t_m > t_now_s + TIME_TOLERANCE_S:
        raise OutOfRangeError(
            "t_measured_s", t_measured_s, f"a time ≤ the filter time {t_now_s!r} s"
        )
    return max(t_now_s - t_m, 0.0)


def history_index(history: Sequence[Dated], t_now_s: float, age_s: float) -> int | None:
    """The index of the stored step nearest the measurement's time ``t_now_s − age_s`` (the
    last for a fresh one), or None when it is older than the whole history (the caller then
    fuses it now, moved over its age)."""
    j = len(history) - 1
    if age_s <= TIME_TOLERANCE_S:
        return j
    t_m = t_now_s - age_s
    if t_m < history[0].t - TIME_TOLERANCE_S:
        return None
    while j > 0 and history[j].t > t_m:
        j -= 1
    if j + 1 < len(history) and history[j + 1].t - t_m < t_m - history[j].t:
        j += 1
    return j
