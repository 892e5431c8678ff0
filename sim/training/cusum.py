"""The learning-curve CUSUM of a trainee's attempts (passes and failures), as in the surgical
learning-curve literature (Williams, Parry & Schlup, BMJ 304:1223, 1992; Bolsin & Colson,
Int. J. Qual. Health Care 12(5):433–438, 2000), after Wald's sequential probability ratio test.

Parameters: the acceptable failure rate ``p0``, the unacceptable one ``p1`` (> p0), the type I
error ``alpha`` (declaring a trainee inadequate who is adequate) and the type II error ``beta``
(declaring adequate a trainee who is not). With

    P = ln(p1 / p0),  Q = ln((1 − p0) / (1 − p1)),
    s = Q / (P + Q),
    h1 = ln((1 − β) / α) / (P + Q),   h0 = −ln((1 − α) / β) / (P + Q),

the curve starts at 0 and each attempt adds 1 − s if it failed and −s if it passed: a trainee
failing at the rate p0 drifts down, one at p1 drifts up. Crossing the lower limit h0 (drawn at
h0, 2·h0, … in the literature: :func:`lower_limits`) means the failure rate is
acceptable (p0) with the stated errors: the trainee is **proficient** there; crossing the upper
limit h1 means it is unacceptable (p1).

The defaults — p0 = 0.1, p1 = 0.2, α = 0.05, β = 0.2 — are the usual ones of procedural
learning curves (a 10 % failure rate acceptable, 20 % not).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from sim.errors import InvalidInputError, OutOfRangeError


@dataclass(frozen=True)
class CusumParameters:
    """The CUSUM's design (module docstring)."""

    p0: float = 0.1
    p1: float = 0.2
    alpha: float = 0.05
    beta: float = 0.2

    def __post_init__(self) -> None:
        for name in ("p0", "p1", "alpha", "beta"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 < value < 1.0):
                raise OutOfRangeError(name, value, "a probability in (0, 1)")
        if not self.p1 > self.p0:
            raise OutOfRangeError("p1", self.p1, f"> p0 = {self.p0}")

    @property
    def _pq(self) -> float:
        return math.log(self.p1 / self.p0) + math.log((1 - self.p0) / (1 - self.p1))

    @property
    def s(self) -> float:
        """What a pass subtracts (and a failure adds 1 − s)."""
        return math.log((1 - self.p0) / (1 - self.p1)) / self._pq

    @property
    def h1(self) -> float:
        """The upper limit (> 0): the failure rate is unacceptable above it."""
        return math.log((1 - self.beta) / self.alpha) / self._pq

    @property
    def h0(self) -> float:
        """The lower limit (< 0): the failure rate is acceptable below it."""
        return -math.log((1 - self.alpha) / self.beta) / self._pq


@dataclass(frozen=True)
class CusumCurve:
    """The curve of a sequence of attempts.

    Attributes:
        parameters: Its design.
        values: The CUSUM after each attempt (the first value is after attempt 1).
        proficient_at: The attempt (1-based) at which it first reached h0 or below; None if never.
        unacceptable_at: The attempt at which it first reached h1 or above; None if never.
    """

    parameters: CusumParameters
    values: tuple[float, ...]
    proficient_at: int | None
    unacceptable_at: int | None


def cusum(failures: Iterable[bool], parameters: CusumParameters = CusumParameters()) -> CusumCurve:
    """The CUSUM of attempts given in order as ``failures`` (True = failed)."""
    s = parameters.s
    values: list[float] = []
    level = 0.0
    proficient = unacceptable = None
    for k, failed in enumerate(failures, start=1):
        if not isinstance(failed, bool | int):
            raise InvalidInputError("failures", failed, "booleans (True = the attempt failed)")
        level += (1.0 - s) if failed else -s
        values.append(level)
        if proficient is None and level <= parameters.h0 + 1e-12:
            proficient = k
        if unacceptable is None and level >= parameters.h1 - 1e-12:
            unacceptable = k
    return CusumCurve(parameters, tuple(values), proficient, unacceptable)


def lower_limits(parameters: CusumParameters, n: int) -> Sequence[float]:
    """The lower limits h0, 2·h0, …, n·h0 (each crossing is another run of acceptable work)."""
    return [k * parameters.h0 for k in range(1, n + 1)]
