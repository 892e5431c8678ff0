"""The real-time loop: steps the simulation paced to wall-clock time and publishes its samples.

Sampling. A control period (40 ms at 25 Hz: the plant at 1 kHz, the servo, the sensor, the
EKF; the controller at its end) is advanced in parts of :attr:`Pacing.state_hz`'s period of
wall-clock time (5 ms at the defaults, rounded to whole plant steps: 5 steps at speed 1), with
:meth:`sim.simulation.Simulation.advance`. After each part the true capsule pose, the joints
(the servo moves them between commands), the magnet pose the plant feels, the forces, and the
latest estimate and controller outputs are one sample, published at once with ``t`` = its
simulation time. Nothing is published twice: every message is new content, dated by the time
it was sampled. The control rate is unchanged; held jogs and finished presets are handled at
each period's start (``before_tick``), commands between any two parts (the lock is free there).

Pacing. The simulated clock is anchored to the wall clock: the part ending at simulated time t
runs as soon as the wall clock, scaled by ``speed``, reaches t, so a sample goes out as its
time is reached. Parts are scheduled from the anchor, not from the previous part, so sleep
overshoot never accumulates. After a hiccup (a busy machine) parts run back to back until the
clock has caught up; a loop more than :attr:`Pacing.catch_up_s` behind (it cannot keep up with
``speed``) re-anchors its clock, logs it and counts an overrun, rather than run back to back
forever. ``free_run`` runs whole periods back to back (for tests), with publication throttled
to :attr:`Pacing.free_run_publish_hz`.

Drift is measured on what subscribers see: ``t`` published versus the paced clock at the moment
of publication (:attr:`LoopStats.max_drift_s`).
"""

from __future__ import annotations

import logging
import math
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from server import protocol as proto
from server.simlock import SimLock
from server.state import build_state
from sim.errors import OutOfRangeError
from sim.simulation import Simulation

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Pacing:
    """How the loop keeps time.

    Attributes:
        speed: Simulated seconds per wall-clock second (> 0); ignored when ``free_run``.
        free_run: Run control ticks back to back, as fast as the machine allows.
        state_hz: Samples taken and published per wall-clock second [Hz]: the sampling period
            in simulated time is ``speed / state_hz``, rounded to whole plant steps (at least
            one, at most a control period).
        free_run_publish_hz: At most this many samples per wall-clock second in free run [Hz].
        catch_up_s: After a hiccup (a slow tick, a busy machine) ticks run back to back to catch
            up with the wall clock when it is at most this far ahead [s, wall]; further behind,
            the loop re-anchors its clock (it cannot keep up with ``speed``).
        stats_every_s: Log the measured rates this often [s] (0: never).
    """

    speed: float = 1.0
    free_run: bool = False
    state_hz: float = 200.0
    free_run_publish_hz: float = 100.0
    catch_up_s: float = 0.5
    stats_every_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("speed", "state_hz", "free_run_publish_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 < value < math.inf):
                raise OutOfRangeError(name, value, "a positive finite number")
        if not (isinstance(self.catch_up_s, int | float) and 0.0 <= self.catch_up_s < math.inf):
            raise OutOfRangeError("catch_up_s", self.catch_up_s, "a finite number >= 0")


@dataclass
class LoopStats:
    """What the loop measured (wall-clock rates, tick cost, drift).

    Attributes:
        ticks: Control periods completed.
        published: State samples published (each a new sample).
        overruns: Times the loop fell more than one period behind and re-anchored.
        errors: Steps that raised (the arm was then e-stopped), samples that could not be built
            or published.
        max_drift_s: Largest |published t − paced clock| [s].
        max_lag_s: Largest lag of the simulation behind the paced clock after a sample [s].
        tick_ms: Durations of recent steps (a part of a period, or a whole one in free run,
            with its sample) [ms].
        started_s: Monotonic wall time the loop started [s].
    """

    ticks: int = 0
    published: int = 0
    overruns: int = 0
    errors: int = 0
    max_drift_s: float = 0.0
    max_lag_s: float = 0.0
    tick_ms: deque[float] = field(default_factory=lambda: deque(maxlen=2000))
    started_s: float = 0.0

    def summary(self, now_s: float) -> str:
        wall = max(now_s - self.started_s, 1e-9)
        ticks = sorted(self.tick_ms)
        p50 = statistics.median(ticks) if ticks else math.nan
        p99 = ticks[min(len(ticks) - 1, int(0.99 * len(ticks)))] if ticks else math.nan
        return (
            f"{self.ticks / wall:.1f} ticks/s, {self.published / wall:.1f} states/s, "
            f"step {p50:.2f} ms p50 / {p99:.2f} ms p99, max drift {self.max_drift_s * 1e3:.1f} ms, "
            f"{self.overruns} overruns, {self.errors} errors"
        )


class ControlLoop:
    """Runs on one thread (the main one); everything it touches in ``sim`` is under ``lock``."""

    def __init__(
        self,
        sim: Simulation,
        lock: SimLock,
        pacing: Pacing,
        *,
        publish_state: Callable[[proto.State], None],
        publish_events: Callable[[list[proto.Event]], None],
        before_tick: Callable[[], list[proto.Event]] = list,
        lease_holder: Callable[[], str | None] = lambda: None,
        exam_status: Callable[[], proto.ExamStatus | None] = lambda: None,
        drill_status: Callable[[], proto.DrillStatus | None] = lambda: None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.sim = sim
        self.lock = lock
        self.pacing = pacing
        self._publish_state = publish_state
        self._publish_events = publish_events
        self._before_tick = before_tick
        self._lease_holder = lease_holder
        self._exam_status = exam_status  # called under the lock, with the state's snapshot
        self._drill_status = drill_status
        self._clock = clock
        self._sleep = sleep
        self.stats = LoopStats()
        self.latest: proto.State | None = None
        """The latest sample built (read by command threads for ``w_now``)."""
        self._seq = 0
        self._measured_speed = pacing.speed
        self._measure_drift = False

    # -- clock ----------------------------------------------------------------------------------

    def _anchor(self, now: float) -> None:
        self._wall0, self._sim0 = now, self.sim.t_s

    def _paced_t(self, now: float) -> float:
        """The simulated time the wall clock says it is [s]."""
        return self._sim0 + (now - self._wall0) * self.pacing.speed

    # -- the loop -------------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        """Step and publish until ``stop`` is set."""
        now = self._clock()
        self.stats.started_s = self._last_stats_s = now
        self._last_pub_s = -math.inf
        self._anchor(now)
        self._measure_drift = False  # the first period pays one-off costs (caches, imports)
        self._step(now, self.sim.steps_left)
        self._anchor(self._clock())  # the first sample is "now"; pace from there
        self._measure_drift = True
        if self.pacing.free_run:
            self._run_free(stop)
        else:
            self._run_paced(stop)

    def steps_per_sample(self) -> int:
        """Plant steps between two samples at the current speed (see :class:`Pacing`)."""
        dt = self.sim.plant.dt_s
        wanted = round(self.pacing.speed / (self.pacing.state_hz * dt))
        return min(max(1, wanted), self.sim.steps_per_period)

    def _run_paced(self, stop: threading.Event) -> None:
        speed = self.pacing.speed
        while not stop.is_set():
            steps = min(self.steps_per_sample(), self.sim.steps_left)
            t_next = self.sim.t_s + steps * self.sim.plant.dt_s
            if not self._sleep_until(self._wall0 + (t_next - self._sim0) / speed, stop):
                return
            now = self._clock()
            self._step(now, steps)
            behind = self._paced_t(self._clock()) - self.sim.t_s
            self.stats.max_lag_s = max(self.stats.max_lag_s, behind)
            period = self.sim.config.controller.period_s
            if behind > max(period, self.pacing.catch_up_s * speed):
                self.stats.overruns += 1
                if self.stats.overruns <= 10 or self.stats.overruns % 100 == 0:
                    log.warning(
                        "loop fell %.0f ms behind the wall clock (speed %g): re-anchoring",
                        behind * 1e3,
                        speed,
                    )
                self._anchor(self._clock())
            self._maybe_log_stats(now)

    def _run_free(self, stop: threading.Event) -> None:
        min_gap = 1.0 / self.pacing.free_run_publish_hz
        last_wall, last_t = self._clock(), self.sim.t_s
        while not stop.is_set():
            now = self._clock()
            self._step(now, self.sim.steps_left, publish=now - self._last_pub_s >= min_gap)
            if now - last_wall >= 0.5:  # the speed actually reached, reported in state
                self._measured_speed = (self.sim.t_s - last_t) / (now - last_wall)
                last_wall, last_t = now, self.sim.t_s
            self._maybe_log_stats(now)
            self._sleep(0)  # let command threads in (they also go first at the lock)

    def _sleep_until(self, wall_s: float, stop: threading.Event) -> bool:
        """Sleep until ``wall_s`` (monotonic) in slices short enough to notice ``stop``."""
        while True:
            if stop.is_set():
                return False
            left = wall_s - self._clock()
            if left <= 0:
                return True
            self._sleep(min(left, 0.05))

    # -- one step -------------------------------------------------------------------------------

    def _step(self, now: float, steps: int, *, publish: bool = True) -> None:
        """Advance ``steps`` plant steps (within the period), then build and publish the sample."""
        events: list[proto.Event] = []
        state = None
        start = self._clock()
        with self.lock.loop():
            try:
                if not self.sim.in_period:
                    events = self._before_tick()
                if self.sim.advance(steps):
                    self.stats.ticks += 1
            except Exception:
                events += self._tick_failed()
            try:
                self._seq += 1
                speed = self._measured_speed if self.pacing.free_run else self.pacing.speed
                state = build_state(
                    self.sim,
                    self.sim.snapshot(),
                    seq=self._seq,
                    sim_speed=speed,
                    lease=self._lease_holder(),
                    exam=self._exam_status(),
                    drill=self._drill_status(),
                )
            except Exception:
                self._seq -= 1  # nothing published under this number
                self.stats.errors += 1
                if self.stats.errors <= 10 or self.stats.errors % 100 == 0:
                    log.exception("could not build the state sample; skipping it")
        self.stats.tick_ms.append((self._clock() - start) * 1e3)
        if state is not None:
            self.latest = state
            if publish:
                self._emit(state, now)
        if events:
            self._publish_events(events)

    def _tick_failed(self) -> list[proto.Event]:
        """A tick raised (a bug): stop the arm, say so, keep the process and the state going."""
        self.stats.errors += 1
        if self.stats.errors <= 10 or self.stats.errors % 100 == 0:
            log.exception("control tick failed; engaging the e-stop")
        try:
            self.sim.set_estop()
        except Exception:
            log.exception("could not engage the e-stop after a failed tick")
        reply = proto.Reply.reject(
            None, proto.RejectCode.INTERNAL, "control tick failed: the e-stop was engaged"
        )
        return [proto.Event.of(self.sim.t_s, proto.CommandName.ESTOP, None, reply)]

    def _emit(self, state: proto.State, now: float) -> None:
        if self._measure_drift and not self.pacing.free_run:
            drift = abs(state.t - self._paced_t(self._clock()))
            self.stats.max_drift_s = max(self.stats.max_drift_s, drift)
        try:
            self._publish_state(state)
        except Exception:
            self.stats.errors += 1
            if self.stats.errors <= 10 or self.stats.errors % 100 == 0:
                log.exception("publishing state failed")
        self.stats.published += 1
        self._last_pub_s = now

    def _maybe_log_stats(self, now: float) -> None:
        every = self.pacing.stats_every_s
        if every > 0 and now - self._last_stats_s >= every:
            self._last_stats_s = now
            log.info("loop: %s", self.stats.summary(now))
