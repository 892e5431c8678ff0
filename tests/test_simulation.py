"""The simulation stepped in parts of a control period, as the backend samples it."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import OutOfRangeError
from sim.simulation import Simulation, SimulationConfig


def test_advancing_in_parts_is_the_same_trajectory_as_whole_periods() -> None:
    whole, parts = Simulation(), Simulation()
    times = []
    for i in range(60):
        whole.step_control()
        ended = False
        while not ended:
            ended = parts.advance(7)  # parts that do not divide the 40-step period
            times.append(parts.t_s)
        if i == 30:  # a jog in the middle: the controller moves the arm
            for sim in (whole, parts):
                assert sim.gate_jog("position", "world", np.array([0.003, 0.0, 0.0])).accepted
    a, b = whole.snapshot(), parts.snapshot()
    assert a.t_s == b.t_s
    for name in ("capsule_position_m", "q_rad", "magnet_position_m", "capsule_position_estimate_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # Each part ends 7 steps on, or at the period's end (steps 0, 7, ..., 35, 40).
    dt = parts.plant.dt_s
    assert np.diff([0.0, *times[:6]]) == pytest.approx([7 * dt] * 5 + [5 * dt])


def test_within_a_period_the_joints_and_magnet_move_and_the_capsule_with_them() -> None:
    # The backend's setting: the plant sees the magnet move as often as state samples it.
    sim = Simulation(config=SimulationConfig(magnet_update_hz=200.0))
    while sim.t_s < 2.0:  # lifting off the floor: the arm moves
        sim.step_control()
    samples = []
    for _ in range(8):
        assert sim.advance(5) is (len(samples) == 7)
        samples.append(sim.snapshot())
    q = np.array([s.q_rad for s in samples])
    p_a = np.array([s.magnet_position_m for s in samples])
    p_c = np.array([s.capsule_position_m for s in samples])
    assert (np.linalg.norm(np.diff(q, axis=0), axis=1) > 0).all()
    assert (np.linalg.norm(np.diff(p_c, axis=0), axis=1) > 0).all()
    assert (np.linalg.norm(np.diff(p_a, axis=0), axis=1) > 0).all()
    assert all(s.estimate_t_s <= s.t_s for s in samples)


def test_an_estop_within_a_period_stops_the_arm_and_magnet_at_once() -> None:
    sim = Simulation()
    while sim.t_s < 2.0:
        sim.step_control()
    sim.advance(12)
    assert sim.in_period and sim.steps_left == 28
    sim.set_estop()
    held = sim.snapshot()
    ended = False
    while not ended:
        ended = sim.advance(5)
        now = sim.snapshot()
        np.testing.assert_array_equal(now.q_rad, held.q_rad)
        np.testing.assert_array_equal(now.magnet_position_m, held.magnet_position_m)
    assert not sim.in_period


@pytest.mark.parametrize("bad", [0, -1, 2.5, "5"])
def test_bad_part_lengths_are_refused(bad: object) -> None:
    with pytest.raises(OutOfRangeError):
        Simulation().advance(bad)  # type: ignore[arg-type]
