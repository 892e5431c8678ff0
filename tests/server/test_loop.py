"""The real-time loop in process (no Zenoh): pacing, publication rate, drift, failures.

The pacing rules (a sample goes out when the clock reaches its time, back-to-back catch-up after
a hiccup, re-anchoring when too far behind) are checked on a simulated wall clock, which makes
them exact on any machine; the loop's behaviour on the real clock is checked only for what it
guarantees there (never early, every sample new). Its real-time figures (drift, tick cost) are
the bench's (``max_drift_ms_camera_off``, ``tick_ms_p50_camera_off``).
"""

from __future__ import annotations

import re
import threading
import time

import pytest

from server import protocol as proto
from server.loop import ControlLoop, Pacing
from server.simlock import SimLock
from sim.errors import OutOfRangeError
from sim.simulation import Simulation

#: What a plant step costs on the simulated wall clock [s]: 10 µs, a real step's order.
STEP_COST_S = 1e-5


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


class FakeClock:
    """A wall clock that moves only when the loop sleeps or a plant step costs time."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.now_s += max(0.0, seconds)


class FakeRun:
    """A loop on a :class:`FakeClock`, run on this thread until ``n_samples`` are published.

    Each plant step costs :data:`STEP_COST_S`; ``hiccups`` maps a sample's index to wall time
    lost right after it was published (a busy machine), ``fail_at`` makes that call of
    ``sim.advance`` raise.
    """

    def __init__(
        self,
        sim: Simulation,
        pacing: Pacing,
        n_samples: int,
        *,
        hiccups: dict[int, float] | None = None,
        fail_at: int | None = None,
    ) -> None:
        self.clock = FakeClock()
        self.states: list[tuple[float, proto.State]] = []
        self.events: list[proto.Event] = []
        self._stop = threading.Event()
        self._hiccups = hiccups or {}
        self._n = n_samples
        self._fail_at = fail_at
        self._advances = 0
        self.sim = sim
        self.loop = ControlLoop(
            sim,
            SimLock(),
            pacing,
            publish_state=self._publish,
            publish_events=self.events.extend,
            lease_holder=lambda: "someone",
            clock=self.clock,
            sleep=self.clock.sleep,
        )

    def _publish(self, state: proto.State) -> None:
        self.states.append((self.clock(), state))
        self.clock.sleep(self._hiccups.get(len(self.states) - 1, 0.0))
        if len(self.states) >= self._n:
            self._stop.set()

    def _advance(self, real, n_steps: int) -> bool:
        self._advances += 1
        if self._advances == self._fail_at:
            raise RuntimeError("boom")
        self.clock.sleep(n_steps * STEP_COST_S)
        return real(n_steps)

    def run(self) -> FakeRun:
        real = self.sim.advance
        self.sim.advance = lambda n: self._advance(real, n)
        try:
            self.loop.run(self._stop)
        finally:
            del self.sim.advance
        return self

    @property
    def walls(self) -> list[float]:
        return [w for w, _ in self.states]

    @property
    def ts(self) -> list[float]:
        return [s.t for _, s in self.states]


def paced_lateness(run: FakeRun, first: int, last: int) -> list[float]:
    """How late samples ``first..last`` went out against the clock anchored at ``first`` [s]."""
    (w0, t0) = run.walls[first], run.ts[first]
    return [
        (w - w0) - (t - t0)
        for w, t in zip(run.walls[first : last + 1], run.ts[first : last + 1], strict=True)
    ]


def test_paced_at_speed_one_each_sample_goes_out_at_its_time(sim: Simulation) -> None:
    run = FakeRun(sim, Pacing(speed=1.0, stats_every_s=0), 400).run()
    loop = run.loop
    # Every message is a new sample, 5 ms of simulated time after the one before (200 Hz at
    # speed 1): never a copy with a later t.
    dt = loop.steps_per_sample() * sim.plant.dt_s
    assert dt == pytest.approx(0.005)
    gaps = [b - a for a, b in zip(run.ts, run.ts[1:], strict=False)]
    assert gaps == pytest.approx([dt] * len(gaps), abs=1e-9)
    assert all(
        a.capsule_position != b.capsule_position or a.q != b.q
        for (_, a), (_, b) in zip(run.states, run.states[1:], strict=False)
    )
    # Each goes out when the clock reaches its time, late only by its own part's cost.
    part_cost = loop.steps_per_sample() * STEP_COST_S
    late = paced_lateness(run, 1, len(run.states) - 1)
    assert min(late) >= -1e-9 and max(late) <= part_cost + 1e-9
    assert loop.stats.max_drift_s <= part_cost + 1e-9
    assert loop.stats.overruns == 0
    assert [s.seq for _, s in run.states] == list(range(1, 401))
    assert all(s.lease == "someone" for _, s in run.states)
    # 2 s of wall clock: 50 control periods, 400 samples; the summary says the same.
    assert loop.stats.ticks in (50, 51)
    summary = loop.stats.summary(run.clock())
    rates = re.match(r"(?P<ticks>\S+) ticks/s, (?P<states>\S+) states/s", summary)
    assert rates is not None, summary
    assert float(rates["ticks"]) == pytest.approx(25.0, rel=0.03), summary
    assert float(rates["states"]) == pytest.approx(200.0, rel=0.03), summary


def test_after_a_hiccup_the_loop_catches_up_back_to_back(sim: Simulation) -> None:
    """300 ms lost after sample 100 (less than ``catch_up_s``): the next 60 samples go out at
    once, then the clock is followed again, with no time lost and no overrun."""
    run = FakeRun(sim, Pacing(speed=1.0, stats_every_s=0), 400, hiccups={100: 0.3}).run()
    loop = run.loop
    part_cost = loop.steps_per_sample() * STEP_COST_S
    burst = [b - a for a, b in zip(run.walls[100:], run.walls[101:], strict=False)]
    back_to_back = next(i for i, g in enumerate(burst[1:], 1) if g > 2 * part_cost)
    assert back_to_back == pytest.approx(0.3 / 0.005, abs=1)
    # Caught up: from then on each sample is on time against the original anchor.
    late = paced_lateness(run, 1, len(run.states) - 1)
    assert max(late[100 + back_to_back :]) <= part_cost + 1e-9
    assert loop.stats.max_drift_s == pytest.approx(0.3, abs=0.006)
    assert loop.stats.overruns == 0
    assert run.walls[-1] - run.walls[1] == pytest.approx(run.ts[-1] - run.ts[1], abs=part_cost)


def test_too_far_behind_the_loop_re_anchors_and_counts_an_overrun(sim: Simulation) -> None:
    """800 ms lost (more than ``catch_up_s`` = 0.5 s): the loop does not race to win it back;
    it re-anchors once, then paces from there, the lost time lost."""
    run = FakeRun(sim, Pacing(speed=1.0, stats_every_s=0), 400, hiccups={100: 0.8}).run()
    loop = run.loop
    part_cost = loop.steps_per_sample() * STEP_COST_S
    assert loop.stats.overruns == 1
    late = paced_lateness(run, 102, len(run.states) - 1)
    assert min(late) >= -1e-9 and max(late) <= part_cost + 1e-9
    lost = (run.walls[-1] - run.walls[1]) - (run.ts[-1] - run.ts[1])
    assert lost == pytest.approx(0.8, abs=2 * part_cost)


def test_speed_factor_and_free_run(sim: Simulation) -> None:
    run = FakeRun(sim, Pacing(speed=4.0, stats_every_s=0), 202).run()
    # 200 samples per wall-clock second, 20 ms of simulated time apart: 4 s in 1 s.
    assert run.ts[-1] - run.ts[1] == pytest.approx(4.0, abs=1e-6)
    assert run.walls[-1] - run.walls[1] == pytest.approx(1.0, abs=0.01)
    assert run.states[-1][1].sim_speed == 4.0
    assert run.ts[-1] - run.ts[-2] == pytest.approx(0.02, abs=1e-9)
    # Free run: periods back to back, as fast as the steps cost (10 µs each: 100 × real
    # time), publication throttled to 100 per wall-clock second.
    free = FakeRun(sim, Pacing(free_run=True, stats_every_s=0), 150).run()
    wall = free.walls[-1] - free.walls[0]
    assert (free.ts[-1] - free.ts[0]) / wall == pytest.approx(100.0, rel=0.05)
    assert (len(free.states) - 1) / wall <= 100.0 * 1.02
    assert free.states[-1][1].sim_speed == pytest.approx(100.0, rel=0.05)


def test_a_failing_tick_engages_the_estop_and_state_keeps_coming(sim: Simulation) -> None:
    run = FakeRun(sim, Pacing(speed=1.0, stats_every_s=0), 150, fail_at=20)
    try:
        run.run()
    finally:
        sim.reset()
    assert run.loop.stats.errors == 1
    assert any(e.code == proto.RejectCode.INTERNAL and "e-stop" in e.reason for e in run.events)
    assert run.states[-1][1].estop is True
    assert not run.states[10][1].estop
    assert len(run.states) == 150  # the loop went on 130 samples past the failure


def test_on_the_real_clock_no_sample_goes_out_early(sim: Simulation) -> None:
    """What the loop guarantees on a busy machine too: a sample is never published before its
    time on the wall clock (re-anchoring only delays), and each is new, 5 ms after the last."""
    states: list[tuple[float, proto.State]] = []
    loop = ControlLoop(
        sim,
        SimLock(),
        Pacing(speed=1.0, stats_every_s=0),
        publish_state=lambda s: states.append((time.monotonic(), s)),
        publish_events=lambda _: None,
    )
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,))
    thread.start()
    time.sleep(1.0)
    stop.set()
    thread.join(5.0)
    assert not thread.is_alive()
    assert len(states) > 20
    # The clock is anchored right after the first sample went out.
    (w0, s0) = states[0]
    assert all(w - w0 >= (s.t - s0.t) - 1e-3 for w, s in states)
    gaps = [b.t - a.t for (_, a), (_, b) in zip(states, states[1:], strict=False)]
    assert gaps[1:] == pytest.approx([0.005] * (len(gaps) - 1), abs=1e-9)


def test_bad_pacing_is_a_typed_error() -> None:
    with pytest.raises(OutOfRangeError):
        Pacing(speed=0.0)
    with pytest.raises(OutOfRangeError):
        Pacing(state_hz=float("nan"))
