"""The real-time loop in process (no Zenoh): pacing, publication rate, drift, failures."""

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


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


def run_for(loop: ControlLoop, seconds: float) -> None:
    stop = threading.Event()
    thread = threading.Thread(target=loop.run, args=(stop,))
    thread.start()
    time.sleep(seconds)
    stop.set()
    thread.join(5.0)
    assert not thread.is_alive()


def make_loop(sim: Simulation, pacing: Pacing, states: list, events: list) -> ControlLoop:
    return ControlLoop(
        sim,
        SimLock(),
        pacing,
        publish_state=lambda s: states.append((time.monotonic(), s)),
        publish_events=events.extend,
        lease_holder=lambda: "someone",
    )


def test_paced_at_speed_one_the_clock_follows_the_wall(sim: Simulation) -> None:
    states: list = []
    loop = make_loop(sim, Pacing(speed=1.0, stats_every_s=0), states, [])
    t0 = sim.t_s
    run_for(loop, 2.0)
    # The clock is anchored after the first period, whose one-off costs (caches) come first:
    # the precise check is on the published samples below.
    assert sim.t_s - t0 == pytest.approx(2.0, abs=0.2)
    assert loop.stats.ticks == pytest.approx(50, abs=5)
    assert loop.stats.max_drift_s < sim.config.controller.period_s
    assert loop.stats.overruns == 0
    # Every message is a new sample, 5 ms of simulated time after the one before (200 Hz at
    # speed 1): never a copy with a later t.
    dt = loop.steps_per_sample() * sim.plant.dt_s
    assert dt == pytest.approx(0.005)
    gaps = [b.t - a.t for (_, a), (_, b) in zip(states, states[1:], strict=False)]
    assert len(gaps) > 300 and gaps == pytest.approx([dt] * len(gaps), abs=1e-9)
    assert all(
        a.capsule_position != b.capsule_position or a.q != b.q
        for (_, a), (_, b) in zip(states, states[1:], strict=False)
    )
    # Published t advances with the wall clock; seq by one per sample.
    (w0, s0), (w1, s1) = states[0], states[-1]
    assert s1.t - s0.t == pytest.approx(w1 - w0, abs=0.05)
    assert len(states) / (w1 - w0) >= 150.0
    assert [s.seq for _, s in states] == list(range(s0.seq, s0.seq + len(states)))
    assert all(s.lease == "someone" for _, s in states)
    summary = loop.stats.summary(time.monotonic())
    rates = re.match(r"(?P<ticks>\S+) ticks/s, (?P<states>\S+) states/s", summary)
    assert rates is not None, summary
    assert float(rates["ticks"]) == pytest.approx(25.0, rel=0.15), summary
    assert float(rates["states"]) == pytest.approx(200.0, rel=0.15), summary


def test_speed_factor_and_free_run(sim: Simulation) -> None:
    states: list = []
    t0 = sim.t_s
    run_for(make_loop(sim, Pacing(speed=4.0, stats_every_s=0), states, []), 1.0)
    assert sim.t_s - t0 == pytest.approx(4.0, abs=0.3)
    assert states[-1][1].sim_speed == 4.0
    # The same 200 samples per wall-clock second: 20 ms of simulated time apart.
    assert states[-1][1].t - states[-2][1].t == pytest.approx(0.02, abs=1e-9)
    t1 = sim.t_s
    free = make_loop(sim, Pacing(free_run=True, stats_every_s=0), states, [])
    run_for(free, 1.0)
    assert sim.t_s - t1 > 5.0  # much faster than real time on any machine that runs the tests
    assert free.stats.published <= 110  # publication throttled to 100 Hz in free run
    assert free.latest.sim_speed > 5.0


def test_a_failing_tick_engages_the_estop_and_state_keeps_coming(sim: Simulation) -> None:
    states: list = []
    events: list = []
    loop = make_loop(sim, Pacing(speed=1.0, stats_every_s=0), states, events)
    real = sim.advance
    calls = {"n": 0}

    def flaky(n_steps: int) -> bool:
        calls["n"] += 1
        if calls["n"] == 20:
            raise RuntimeError("boom")
        return real(n_steps)

    sim.advance = flaky
    try:
        run_for(loop, 0.6)
    finally:
        del sim.advance
        sim.reset()
    assert loop.stats.errors == 1
    assert any(e.code == proto.RejectCode.INTERNAL and "e-stop" in e.reason for e in events)
    assert states[-1][1].estop is True
    assert len(states) > 90


def test_bad_pacing_is_a_typed_error() -> None:
    with pytest.raises(OutOfRangeError):
        Pacing(speed=0.0)
    with pytest.raises(OutOfRangeError):
        Pacing(state_hz=float("nan"))
