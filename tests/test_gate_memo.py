"""The jog memo: a memoized judgement is the one a fresh prediction gives, and any change of an
input (basis, target, settings, watchdog) is a miss."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.gate import GateDecision
from sim.gate_memo import JogMemo
from sim.simulation import Simulation


@pytest.fixture(scope="module")
def sim() -> Simulation:
    s = Simulation()
    for _ in range(50):  # 2 s: the capsule lifts off and settles
        s.step_control()
    return s


def _fresh(sim: Simulation, kind: str, frame: str, delta: np.ndarray) -> GateDecision:
    """The judgement without the memo."""
    memo, sim.jog_memo = sim.jog_memo, JogMemo()
    try:
        return sim.judge_jog(kind, frame, delta)
    finally:
        sim.jog_memo = memo


def _same(a: GateDecision, b: GateDecision) -> None:
    assert (a.accepted, a.code, a.reason) == (b.accepted, b.code, b.reason)
    assert a.w_predicted == b.w_predicted and a.w_along == b.w_along and a.w_hold == b.w_hold
    if a.accepted:
        np.testing.assert_array_equal(a.target_position_m, b.target_position_m)
        np.testing.assert_array_equal(a.target_heading, b.target_heading)
        np.testing.assert_array_equal(a.q_predicted_rad, b.q_predicted_rad)


def _random_jog(rng: np.random.Generator) -> tuple[str, str, np.ndarray]:
    kind = str(rng.choice(["position", "heading"]))
    frame = str(rng.choice(["world", "capsule"]))
    size = 0.004 if kind == "position" else math.radians(8.0)
    return kind, frame, rng.uniform(-size, size, 3)


def test_a_hit_is_the_fresh_judgement(sim: Simulation) -> None:
    rng = np.random.default_rng(7)
    accepted, previous = 0, None
    for _ in range(12):
        if previous is not None:  # judged before the state moved on: memo and fresh agree
            _same(sim.judge_jog(*previous), _fresh(sim, *previous))
        kind, frame, delta = previous = _random_jog(rng)
        first = sim.judge_jog(kind, frame, delta)
        hits = sim.jog_memo.hits
        again = sim.judge_jog(kind, frame, delta)
        assert sim.jog_memo.hits == hits + 1  # nothing changed in between: a hit
        _same(again, first)
        _same(again, _fresh(sim, kind, frame, delta))
        if sim.gate_jog(kind, frame, delta).accepted:  # a new target: the next jogs miss
            accepted += 1
            misses = sim.jog_memo.misses
            sim.judge_jog(kind, frame, delta)
            assert sim.jog_memo.misses == misses + 1
        for _ in range(int(rng.integers(0, 12))):  # the basis moves along the new way
            sim.step_control()
        sim.advance(int(rng.integers(1, 30)))  # and within a period
    assert accepted >= 3  # the loop applied jogs, not only refusals


def test_a_settings_change_is_a_miss(sim: Simulation) -> None:
    delta = np.array([0.0, 0.0, 0.001])
    before = sim.judge_jog("position", "world", delta)
    ctl = sim.config.controller
    sim.reconfigure(controller=replace(ctl, heading_damping=ctl.heading_damping * 0.5))
    misses = sim.jog_memo.misses
    after = sim.judge_jog("position", "world", delta)
    assert sim.jog_memo.misses == misses + 1
    _same(after, _fresh(sim, "position", "world", delta))
    assert after.w_hold != before.w_hold or after.w_predicted != before.w_predicted
    gate = sim.config.gate
    sim.reconfigure(gate=replace(gate, w_threshold=(after.w_predicted or 1.0) * 2.0))
    refused = sim.judge_jog("position", "world", delta)  # the new threshold, not the memo's
    assert refused.w_predicted == after.w_predicted and not refused.accepted
    sim.reconfigure(controller=ctl, gate=gate)


def test_the_watchdog_flag_is_part_of_the_key() -> None:
    memo = JogMemo()
    settings = (object(), object())
    basis_q, zero = np.zeros(6), np.zeros(3)

    class Basis:
        q_rad, capsule_m, w_hold = basis_q, zero, 3.0

    args = (settings, Basis, zero, zero, "position", "world", zero)
    decision = GateDecision(True, None, None, 1.0, 2.0, zero, zero)  # type: ignore[arg-type]
    memo.put(JogMemo.key(*args, False), settings, decision)
    assert memo.get(JogMemo.key(*args, True), settings, 1.5) is None
    hit = memo.get(JogMemo.key(*args, False), settings, 1.5)
    assert hit is not None and hit.w_now == 1.5 and hit.w_predicted == 2.0
    other = (object(), settings[1])  # the same ids can only mean the same, live objects
    assert memo.get(JogMemo.key(other, *args[1:], False), other, 1.5) is None
