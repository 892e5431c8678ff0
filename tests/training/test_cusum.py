"""The learning-curve CUSUM against a worked example computed by hand."""

from __future__ import annotations

import pytest

from sim.errors import OutOfRangeError
from sim.training.cusum import CusumParameters, cusum, lower_limits


def test_the_design_of_the_usual_curve_by_hand() -> None:
    # p0 = 0.1, p1 = 0.2, α = 0.05, β = 0.2:
    #   P = ln(0.2 / 0.1) = ln 2 = 0.693147,  Q = ln(0.9 / 0.8) = ln 1.125 = 0.117783
    #   P + Q = 0.810930
    #   s  = 0.117783 / 0.810930 = 0.145244
    #   h1 = ln(0.8 / 0.05) / 0.810930 = ln 16 / 0.810930 = 2.772589 / 0.810930 = 3.419023
    #   h0 = −ln(0.95 / 0.2) / 0.810930 = −ln 4.75 / 0.810930 = −1.558145 / 0.810930 = −1.921429
    p = CusumParameters(p0=0.1, p1=0.2, alpha=0.05, beta=0.2)
    assert p.s == pytest.approx(0.145244, abs=2e-6)
    assert p.h1 == pytest.approx(3.419023, abs=2e-6)
    assert p.h0 == pytest.approx(-1.921429, abs=2e-6)
    assert CusumParameters() == p, "the documented defaults"
    assert lower_limits(p, 3) == pytest.approx([-1.921429, -3.842857, -5.764286], abs=1e-5)


def test_a_worked_sequence_by_hand() -> None:
    # Fail, pass, pass, fail, fail, then five passes: each failure adds 1 − s = 0.854756,
    # each pass subtracts s = 0.145244.
    outcomes = [True, False, False, True, True, False, False, False, False, False]
    expected = [0.854756, 0.709512, 0.564268, 1.419024, 2.273780,
                2.128536, 1.983292, 1.838048, 1.692804, 1.547560]  # fmt: skip
    curve = cusum(outcomes)
    assert curve.values == pytest.approx(expected, abs=1e-5)
    assert curve.proficient_at is None and curve.unacceptable_at is None


def test_proficiency_and_unacceptable_performance_by_hand() -> None:
    # Passes only: 13 s = 1.888172 > 1.921429 > 14 s = 2.033416: proficient at attempt 14.
    curve = cusum([False] * 20)
    assert curve.proficient_at == 14
    assert curve.values[12] == pytest.approx(-1.888172, abs=1e-5)
    # Failures only: 4 (1 − s) = 4 ln 2 / (P + Q) = ln 16 / (P + Q) = h1 exactly (here
    # (1 − β)/α = 16 = (p1/p0)⁴): reaching the limit counts, at attempt 4.
    assert cusum([True] * 6).unacceptable_at == 4
    # Another design: p0 = 0.05, p1 = 0.15, α = β = 0.1:
    #   P = ln 3 = 1.098612, Q = ln(0.95 / 0.85) = 0.111226, s = 0.111226 / 1.209838 = 0.091934
    #   h1 = ln 9 / 1.209838 = 2.197225 / 1.209838 = 1.816131 = −h0 (α = β)
    other = CusumParameters(p0=0.05, p1=0.15, alpha=0.1, beta=0.1)
    assert other.s == pytest.approx(0.091934, abs=2e-6)
    assert other.h1 == pytest.approx(1.816131, abs=2e-6) and other.h0 == pytest.approx(-other.h1)
    # 1.816131 / 0.091934 = 19.75: proficient at the 20th straight pass.
    assert cusum([False] * 25, other).proficient_at == 20


def test_bad_designs_are_refused_with_the_value() -> None:
    with pytest.raises(OutOfRangeError, match="p1"):
        CusumParameters(p0=0.2, p1=0.1)
    with pytest.raises(OutOfRangeError, match="alpha"):
        CusumParameters(alpha=0.0)
