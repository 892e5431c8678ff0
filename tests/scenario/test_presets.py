"""Presets: every named maneuver builds, the runner pauses and resumes, the singular scan works."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import InvalidInputError
from sim.scenario.maneuvers import PAPER_MANEUVERS
from sim.scenario.presets import PresetRunner, PresetState, find_singular_heading, make_maneuver
from sim.simulation import Simulation, SimulationConfig


@pytest.mark.parametrize("name", [m.value for m in PAPER_MANEUVERS])
def test_every_preset_stays_in_the_tank(arm, params, name) -> None:
    m = make_maneuver(name, arm, params)
    lo, hi = params.scene.tank_min_m + 0.012, params.scene.tank_max_m - 0.012
    for t in np.linspace(0, m.duration_s, 200):
        ref = m.reference(t)
        assert (ref.position_m >= lo).all() and (ref.position_m <= hi).all()
        assert np.linalg.norm(ref.heading) == pytest.approx(1.0)


def test_unknown_preset_is_a_typed_error(arm, params) -> None:
    with pytest.raises(InvalidInputError, match="one of"):
        make_maneuver("loop-the-loop", arm, params)


def test_runner_pauses_and_resumes(arm, params) -> None:
    m = make_maneuver("ushape", arm, params)
    run = PresetRunner(m, t_start_s=10.0)
    assert run.progress(10.0 + m.duration_s / 2) == pytest.approx(0.5)
    run.pause(10.0 + m.duration_s / 2)
    assert run.progress(1e6) == pytest.approx(0.5) and run.state is PresetState.PAUSED
    run.resume(100.0)
    assert run.progress(100.0) == pytest.approx(0.5)
    run.reference(100.0 + m.duration_s)
    assert run.state is PresetState.DONE and run.progress(0) == 1.0


def test_singular_heading_sits_next_to_the_wrist_singularity_with_force_kept(arm, params) -> None:
    s = find_singular_heading(arm, params)
    assert abs(s.q5_deg) <= 6.5
    assert s.w >= 6.0
    assert abs(np.linalg.norm(s.heading) - 1) < 1e-12


def test_simulation_plays_and_stops_a_preset(arm, params) -> None:
    sim = Simulation(params, SimulationConfig(seed=4), arm=arm)
    m = make_maneuver("ushape", arm, params)
    sim.start_preset(m)
    for _ in range(25 * 5):
        sim.step_control()
    snap = sim.snapshot()
    assert snap.preset == "ushape" and 0 < snap.preset_progress < 1
    np.testing.assert_allclose(snap.target_position_m, m.reference(snap.t_s).position_m, atol=1e-3)
    sim.stop_preset()
    held = sim.target_position_m.copy()
    sim.step_control()
    np.testing.assert_array_equal(sim.target_position_m, held)
    assert sim.snapshot().preset is None
