"""An attempt's scores: the normalized jerk against its closed form, the counts and seconds of
contacts, fixture limits and sacrificed heading, the margin of w, and the overall score."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.teleop import LimitedBy
from sim.training.drills import DrillName, DrillProgress
from sim.training.scores import AttemptScorer, TickSample, normalized_jerk, overall_score


def progress(found: int, total: int, elapsed: float, limit: float, found_at=()) -> DrillProgress:
    done = found >= total or elapsed >= limit
    return DrillProgress(DrillName.COMPASS, 0, elapsed, limit, found, total, None, done,
                         found >= total if done else None, tuple(found_at))  # fmt: skip


def test_the_normalized_jerk_of_a_minimum_jerk_reach_is_sqrt_360() -> None:
    # x(τ) = L (10τ³ − 15τ⁴ + 6τ⁵): jerk = L/D³ (60 − 360τ + 360τ²), whose square integrates
    # over τ in [0, 1] to 720; so ∫ jerk² dt = 720 L² / D⁵ and NJ = √(½ · 720) = √360.
    duration, length = 2.0, 0.075
    t = np.linspace(0.0, duration, 2001)
    tau = t / duration
    x = np.zeros((len(t), 3))
    x[:, 0] = length * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    assert normalized_jerk(t, x) == pytest.approx(math.sqrt(360.0), rel=0.01)
    # Dimensionless: the same shape, ten times longer and three times slower, the same figure.
    assert normalized_jerk(3 * t, 10 * x) == pytest.approx(normalized_jerk(t, x), rel=1e-6)


def test_a_constant_velocity_path_has_no_jerk_and_a_still_one_no_figure() -> None:
    t = np.arange(50) * 0.04
    line = np.outer(t, [0.01, 0.0, 0.0])
    assert normalized_jerk(t, line) == pytest.approx(0.0, abs=1e-6)
    assert normalized_jerk(t, np.zeros((50, 3))) is None
    assert normalized_jerk(t[:3], line[:3]) is None
    jerky = line.copy()
    jerky[25:] += [0.005, 0.0, 0.0]  # a jump: far from smooth
    assert normalized_jerk(t, jerky) > 100.0


def test_counts_and_seconds_of_contacts_fixture_limits_and_heading_given_up() -> None:
    s = AttemptScorer()
    dt = 0.04
    #             contact, limited_by,          sacrificed, w
    script = [(False, None, False, 30.0)] * 5 + [(True, LimitedBy.WORKSPACE, True, 20.0)] * 10
    script += [(False, LimitedBy.SPEED, False, 12.5)] * 5 + [
        (True, LimitedBy.GATE, False, 25.0)
    ] * 5
    for k, (contact, limited, sacrificed, w) in enumerate(script):
        s.add(TickSample(k * dt, np.array([k * 0.001, 0.0, 0.0]), np.array([k * 0.001, 0, 0]),
                         w, 10.0, sacrificed, limited, contact))  # fmt: skip
    s.refused()
    r = s.scores(progress(2, 4, (len(script) - 1) * dt, 60.0, (0.3, 0.8)))
    assert r.wall_contacts == 2 and r.contact_s == pytest.approx(14 * dt)
    assert r.fixture_limits == 2 and r.fixture_limited_s == pytest.approx(14 * dt)
    assert r.heading_sacrificed_s == pytest.approx(10 * dt)
    assert r.min_w_margin == pytest.approx(2.5)
    assert r.path_length_m == pytest.approx(0.024) and r.mean_speed_m_s == pytest.approx(
        0.024 / (24 * dt)
    )
    assert r.refusals == 1 and r.target_times_s == pytest.approx([0.3, 0.5])
    assert not r.completed and not r.passed and r.coverage is None
    assert AttemptScorer().scores(progress(0, 4, 60.0, 60.0)).target_times_s == []
    assert r.to_dict()["score"] == r.score


def test_the_overall_score() -> None:
    base = dict(found=4, total=4, completed=True, time_s=30.0, limit_s=60.0, contact_s=0.0,
                fixture_limited_s=0.0, refusals=0)  # fmt: skip
    assert overall_score(**base) == pytest.approx(100 * (0.5 + 0.3 * 0.5 + 0.2))
    assert overall_score(**{**base, "time_s": 0.0}) == pytest.approx(100.0)
    touched = overall_score(**{**base, "contact_s": 3.0, "fixture_limited_s": 3.0, "refusals": 2})
    assert touched == pytest.approx(100 * (0.5 + 0.15 + 0.2 * (1 - 0.2 - 0.1)))
    failed = overall_score(**{**base, "found": 1, "completed": False, "time_s": 60.0})
    assert failed == pytest.approx(100 * (0.5 * 0.25 + 0.2))
    assert overall_score(**{**base, "refusals": 40}) == pytest.approx(100 * 0.65)
