"""Simulated capsule localization: the paper's camera triangulation as a noisy, late, lossy sensor.

The paper (sec. 3) triangulates the capsule's position with two orthogonal cameras at 90 Hz
(also 60 and 30 Hz). :class:`PositionSensor` stands in for that system inside the plant loop.
With ``heading_sensing`` it is a 5-DOF localizer (as magnetic localizers in the field are, which
estimate the capsule magnet's position and the direction of its moment): each sample then also
carries the measured heading, taken at the same instant and delivered, delayed and lost with the
position (one pose per sample).

* samples are due at the times ``k / rate_hz`` (k = 0, 1, ...); the plant calls
  :meth:`PositionSensor.sample` at its own rate (≥ 1 kHz) and the sensor takes a sample at the
  first call at or after each due time, stamped with that call's time ``t_s`` (the instant whose
  true position it saw), so the sample count per second is exact and the stamp is honest;
* each sample is the true position plus independent Gaussian noise, σ per world axis [m];
* with heading sensing, the true heading (unit vector) turned by a rotation vector perpendicular
  to it whose two components are independent Gaussians of σ ``heading_noise_std_rad`` each (the
  noise "per axis" of a unit vector: it has two); that noise comes from a stream of its own, so
  switching heading sensing on or off leaves the position noise as it was;
* it is delivered ``latency_s`` after it was taken (:meth:`PositionSensor.deliver`);
* it is lost with probability ``dropout_probability``, and always lost when either its
  measurement time or its delivery time lies in a scheduled outage window
  ``[t_start, t_end)`` [s]: nothing is seen during an outage and nothing arrives during it
  (used to test loss of localization).

Frames and units: positions are in the world frame (the arm's base frame, z up) [m]; times are
simulation seconds.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from sim.errors import NonFiniteError, OutOfRangeError, ShapeError
from sim.validation import scalar_in_range, unit_vector3, vector3


class LocalizationStatus(StrEnum):
    """Whether the capsule localization is delivering fresh measurements (the one definition:
    ``server.protocol`` sends it)."""

    OK = "ok"
    """An accepted measurement arrived within the simulation's localization timeout."""
    LOST = "lost"
    """None did: the loop holds the arm still."""


#: The paper's localization rates [Hz]; 90 Hz is its default.
PAPER_RATES_HZ = (30.0, 60.0, 90.0)
#: Valid sensor rates [Hz]: above the plant rate the sensor would just sample every plant step.
RATE_RANGE_HZ = (1.0, 1000.0)
#: Valid noise standard deviations per axis [m] (0 = an ideal sensor).
NOISE_RANGE_M = (0.0, 0.05)
#: Valid latencies [s].
LATENCY_RANGE_S = (0.0, 1.0)
#: Valid heading noise standard deviations per tangent axis [rad] (0 = exact headings; ≤ 30°).
HEADING_NOISE_RANGE_RAD = (0.0, math.radians(30.0))
#: Default heading noise of the 5-DOF localizer [rad]: 1° per axis.
HEADING_NOISE_STD_RAD = math.radians(1.0)
#: Slack on time comparisons [s]: plant clocks built by summing steps drift by far less.
TIME_TOLERANCE_S = 1e-9


def _outage_windows(value: object) -> tuple[tuple[float, float], ...]:
    expected = "a sequence of (t_start_s, t_end_s) pairs of finite times with t_start < t_end"
    try:
        pairs = [tuple(w) for w in value]  # type: ignore[union-attr]
    except TypeError as exc:
        raise ShapeError("outages", value, expected) from exc
    out = []
    for w in pairs:
        if len(w) != 2:
            raise ShapeError("outages", value, expected)
        try:
            t0, t1 = float(w[0]), float(w[1])
        except (TypeError, ValueError) as exc:
            raise OutOfRangeError("outages", value, expected) from exc
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise NonFiniteError("outages", value, expected)
        if not t0 < t1:
            raise OutOfRangeError("outages", value, expected)
        out.append((t0, t1))
    return tuple(sorted(out))


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Settings of the simulated localization system, checked on construction.

    Attributes:
        rate_hz: Sample rate [Hz], in ``RATE_RANGE_HZ``; the paper uses 90, 60 and 30.
        noise_std_m: Standard deviation of the Gaussian noise on each world axis [m]
            (default 0.5 mm); 0 gives exact positions.
        latency_s: Delay from taking a sample to delivering it [s].
        dropout_probability: Probability in [0, 1] that a sample is lost, independently.
        outages: Scheduled windows ``(t_start_s, t_end_s)`` [s], half open, in which nothing is
            measured and nothing is delivered. Stored sorted, as a tuple of float pairs.
        heading_sensing: Whether each sample also measures the capsule's heading (a 5-DOF
            localizer); off by default (the paper's 3-DOF position localization).
        heading_noise_std_rad: σ of the heading noise per tangent axis [rad], in
            ``HEADING_NOISE_RANGE_RAD`` (default 1°; 0 gives exact headings). Used only with
            ``heading_sensing``.

    Raises:
        OutOfRangeError, NonFiniteError, ShapeError: a field is invalid (the error names it).
    """

    rate_hz: float = 90.0
    noise_std_m: float = 0.0005
    latency_s: float = 0.0
    dropout_probability: float = 0.0
    outages: tuple[tuple[float, float], ...] = field(default=())
    heading_sensing: bool = False
    heading_noise_std_rad: float = HEADING_NOISE_STD_RAD

    def __post_init__(self) -> None:
        # Frozen: normalised values go in through object.__setattr__.
        set_ = object.__setattr__
        set_(self, "rate_hz", scalar_in_range("rate_hz", self.rate_hz, *RATE_RANGE_HZ))
        set_(
            self,
            "noise_std_m",
            scalar_in_range("noise_std_m", self.noise_std_m, *NOISE_RANGE_M),
        )
        set_(self, "latency_s", scalar_in_range("latency_s", self.latency_s, *LATENCY_RANGE_S))
        set_(
            self,
            "dropout_probability",
            scalar_in_range("dropout_probability", self.dropout_probability, 0.0, 1.0),
        )
        set_(self, "outages", _outage_windows(self.outages))
        if not isinstance(self.heading_sensing, bool | np.bool_):
            raise OutOfRangeError("heading_sensing", self.heading_sensing, "True or False")
        set_(self, "heading_sensing", bool(self.heading_sensing))
        set_(
            self,
            "heading_noise_std_rad",
            scalar_in_range(
                "heading_noise_std_rad", self.heading_noise_std_rad, *HEADING_NOISE_RANGE_RAD
            ),
        )

    def in_outage(self, t_s: float) -> bool:
        """Whether time ``t_s`` [s] lies in one of the outage windows."""
        return any(t0 <= t_s < t1 for t0, t1 in self.outages)


@dataclass(frozen=True, slots=True, eq=False)
class Measurement:
    """One delivered sample: a position, and a heading when the sensor measures it.

    Attributes:
        t_measured_s: Time the capsule was at the measured position [s].
        t_delivered_s: Time the sample becomes available, ``t_measured_s + latency_s`` [s].
        position_m: Measured capsule position, world frame [m], shape (3,), read-only.
        noise_std_m: The noise σ per axis [m] it was taken with (for the filter's R).
        heading: Measured heading, world frame, unit vector of shape (3,), read-only; None
            without heading sensing.
        heading_noise_std_rad: The heading noise σ per tangent axis [rad] it was taken with
            (0 without heading sensing).
    """

    t_measured_s: float
    t_delivered_s: float
    position_m: np.ndarray
    noise_std_m: float
    heading: np.ndarray | None = None
    heading_noise_std_rad: float = 0.0


def perturbed_heading(heading: np.ndarray, sigma_rad: float, normal3: np.ndarray) -> np.ndarray:
    """``heading`` turned by the tangent rotation ``σ · (n − (n·h) h)`` (``n = normal3``).

    With ``n`` three independent standard normals, the projection onto the tangent plane has two
    independent standard-normal components in any orthonormal tangent basis: the measured
    heading's angular error has σ per tangent axis (its angle is Rayleigh distributed).
    """
    h = heading / math.sqrt(float(heading @ heading))
    t = sigma_rad * (normal3 - float(normal3 @ h) * h)
    angle = math.sqrt(float(t @ t))
    if angle < 1e-15:
        return h.copy()
    z = math.cos(angle) * h + (math.sin(angle) / angle) * t
    return z / math.sqrt(float(z @ z))


class PositionSensor:
    """Noisy, delayed, lossy position (and optionally heading) sensor sampled from inside the
    plant loop.

    Call :meth:`sample` every plant step with the true position and :meth:`deliver` whenever
    the consumer wants what has arrived. Both are nearly free when nothing is due (a couple of
    float comparisons), since they run at the plant rate.

    Args:
        config: Sensor settings.
        seed: Seed of the sensor's own ``numpy.random.Generator`` (noise and dropouts), or a
            Generator to use directly. Every due sample draws the same numbers whether or not it
            is dropped, so changing the dropout settings does not reshuffle the noise. The heading
            noise has a stream of its own, spawned from this one's seed.
    """

    def __init__(
        self, config: SensorConfig | None = None, seed: int | np.random.Generator | None = 0
    ) -> None:
        self._config = SensorConfig() if config is None else self._checked_config(config)
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        # Spawning derives a child seed without drawing from the position stream.
        self._heading_rng = self._rng.spawn(1)[0]
        self._queue: list[tuple[float, int, Measurement]] = []
        self._seq = 0
        self.reset()

    @staticmethod
    def _checked_config(config: object) -> SensorConfig:
        if not isinstance(config, SensorConfig):
            raise OutOfRangeError("config", config, "a SensorConfig")
        return config

    # -- state --------------------------------------------------------------------------------

    @property
    def config(self) -> SensorConfig:
        """Current settings."""
        return self._config

    @property
    def next_sample_s(self) -> float:
        """Time [s] at or after which the next sample will be taken."""
        return self._next_sample_s

    @property
    def next_delivery_s(self) -> float:
        """Delivery time [s] of the oldest sample in flight (+inf when none)."""
        return self._queue[0][0] if self._queue else math.inf

    @property
    def pending(self) -> int:
        """Number of samples taken but not yet delivered."""
        return len(self._queue)

    @property
    def samples_taken(self) -> int:
        """Samples that fell due (delivered, pending or lost)."""
        return self._taken

    @property
    def samples_dropped(self) -> int:
        """Samples lost to random dropouts."""
        return self._dropped

    @property
    def samples_in_outage(self) -> int:
        """Samples lost to scheduled outage windows."""
        return self._outaged

    def reset(self) -> None:
        """Forget the queue, the counters and the clock (for restarting a simulation at any t)."""
        self._queue.clear()
        self._last_t_s = -math.inf
        self._last_sample_s: float | None = None
        self._next_sample_s = -math.inf
        self._taken = self._dropped = self._outaged = 0

    def reconfigure(self, config: SensorConfig) -> None:
        """Change the settings at run time; samples already in flight keep their delivery time.

        A new rate continues its own grid ``k / rate_hz`` after the last sample taken, so the
        gap across the change is never longer than the slower period. New noise, latency,
        dropout and outage settings apply to samples taken from now on.
        """
        self._config = self._checked_config(config)
        if self._last_sample_s is not None:
            self._next_sample_s = self._grid_after(self._last_sample_s)

    def _grid_after(self, t_s: float) -> float:
        rate = self._config.rate_hz
        # The tolerance keeps a sample taken exactly on the grid from re-scheduling itself.
        return (math.floor(t_s * rate + rate * TIME_TOLERANCE_S) + 1) / rate

    # -- plant side ---------------------------------------------------------------------------

    def sample(
        self, t_s: float, true_position_m: object, true_heading: object = None
    ) -> Measurement | None:
        """Offer the true pose at plant time ``t_s`` [s]; take a sample if one is due.

        Args:
            t_s: Plant time [s], non-decreasing between calls (see :meth:`reset`).
            true_position_m: True capsule position, world frame [m], shape (3,). Only read (and
                checked) when a sample is due, which keeps the common call cheap.
            true_heading: True capsule heading, world frame, unit vector (3,): required when
                the sensor measures heading (read only when a sample is due), ignored otherwise.

        Returns:
            The sample taken and queued, or ``None`` if none was due or it was lost. A queued
            sample is also returned (for logging) but consumers should read :meth:`deliver`.

        Raises:
            OutOfRangeError: ``t_s`` is earlier than the previous call's.
            NonFiniteError: ``t_s`` or the position is not finite.
            ShapeError: the position is not of shape (3,).
        """
        t = float(t_s)
        if not t >= self._last_t_s:  # NaN, or time running backwards
            self._bad_time(t)
        self._last_t_s = t
        if t < self._next_sample_s - TIME_TOLERANCE_S:
            return None
        return self._take(t, true_position_m, true_heading)

    def _bad_time(self, t: float) -> None:
        if math.isnan(t):
            raise NonFiniteError("t_s", t, "a finite time [s]")
        raise OutOfRangeError("t_s", t, f"a time ≥ the previous call's ({self._last_t_s!r} s)")

    def _take(self, t: float, true_position_m: object, true_heading: object) -> Measurement | None:
        if not math.isfinite(t):
            raise NonFiniteError("t_s", t, "a finite time [s]")
        p = vector3("true_position_m", true_position_m)
        if p.shape != (3,):
            raise ShapeError("true_position_m", true_position_m, "an array of shape (3,)")
        cfg = self._config
        heading = None
        if cfg.heading_sensing:
            h = unit_vector3("true_heading", true_heading)
            if h.shape != (3,):
                raise ShapeError("true_heading", true_heading, "a unit vector of shape (3,)")
            # Drawn for every due sample, like the position noise.
            heading = perturbed_heading(
                h, cfg.heading_noise_std_rad, self._heading_rng.standard_normal(3)
            )
            heading.flags.writeable = False
        self._taken += 1
        self._last_sample_s = t
        self._next_sample_s = self._grid_after(t)
        # Draw both numbers for every due sample so the stream does not depend on the dropouts.
        noise = self._rng.standard_normal(3)
        lost = self._rng.random() < cfg.dropout_probability
        t_delivered = t + cfg.latency_s
        if cfg.outages and (cfg.in_outage(t) or cfg.in_outage(t_delivered)):
            self._outaged += 1
            return None
        if lost:
            self._dropped += 1
            return None
        z = p + cfg.noise_std_m * noise
        z.flags.writeable = False
        m = Measurement(
            t,
            t_delivered,
            z,
            cfg.noise_std_m,
            heading,
            cfg.heading_noise_std_rad if heading is not None else 0.0,
        )
        # A heap, not a FIFO: after a latency change, samples may overtake earlier ones.
        heapq.heappush(self._queue, (t_delivered, self._seq, m))
        self._seq += 1
        return m

    # -- consumer side ------------------------------------------------------------------------

    def deliver(self, t_s: float) -> list[Measurement]:
        """Samples whose delivery time is ≤ ``t_s`` [s], oldest delivery first; removes them."""
        if t_s != t_s:  # NaN would silently hold everything back
            raise NonFiniteError("t_s", t_s, "a finite time [s]")
        q = self._queue
        if not q or q[0][0] > t_s + TIME_TOLERANCE_S:
            return []
        out = []
        while q and q[0][0] <= t_s + TIME_TOLERANCE_S:
            out.append(heapq.heappop(q)[2])
        return out
