"""Late measurements: their age, and the stored step each is fused at (both filters use these)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sim.errors import NonFiniteError, OutOfRangeError
from sim.estimation.delayed import history_index, measurement_age_s


def test_the_step_is_the_nearest_stored_one_or_none_before_the_history() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        times = np.cumsum(rng.uniform(0.005, 0.03, rng.integers(1, 30)))
        history = [SimpleNamespace(t=float(t)) for t in times]
        t_now = float(times[-1]) + rng.uniform(0.0, 0.01)
        age = rng.uniform(0.0, t_now - times[0] + 0.05)
        j = history_index(history, t_now, age)
        t_m = t_now - age
        if t_m < times[0] - 1e-6:
            assert j is None
        else:
            assert j is not None
            assert abs(times[j] - t_m) <= np.abs(times - t_m).min() + 1e-12
    fresh = [SimpleNamespace(t=0.0), SimpleNamespace(t=0.01)]
    assert history_index(fresh, 0.02, 0.0) == 1  # a fresh one: the last step


def test_the_age_is_checked() -> None:
    assert measurement_age_s(None, 2.0) == 0.0
    assert measurement_age_s(1.5, 2.0) == pytest.approx(0.5)
    with pytest.raises(OutOfRangeError):
        measurement_age_s(2.1, 2.0)
    with pytest.raises(NonFiniteError):
        measurement_age_s(float("nan"), 2.0)
