"""The position loop's tuning follows the localizer, and a user's setting survives a switch."""

from __future__ import annotations

import math
from dataclasses import fields, replace

from sim.controller.capsule_controller import ControllerConfig
from sim.controller.tuning import CLOSED_LOOP, OPEN_LOOP, PositionTuning, tuned_for
from sim.estimation.localization import SensorConfig
from sim.simulation import Simulation, SimulationConfig


def _tuning(cfg: ControllerConfig) -> PositionTuning:
    return PositionTuning(**{f.name: getattr(cfg, f.name) for f in fields(PositionTuning)})


def test_the_profiles_differ_and_open_loop_is_the_default() -> None:
    assert _tuning(ControllerConfig()) == OPEN_LOOP
    assert OPEN_LOOP.heading_damping == 0.3 and OPEN_LOOP.kd_transient_n_s_m is None
    closed = tuned_for(ControllerConfig(), heading_sensing=True)
    assert _tuning(closed) == CLOSED_LOOP
    for f in fields(PositionTuning):
        assert getattr(CLOSED_LOOP, f.name) != getattr(OPEN_LOOP, f.name), f.name
    assert tuned_for(closed, heading_sensing=False) == ControllerConfig()


def test_a_users_setting_is_kept() -> None:
    mine = replace(ControllerConfig(), heading_damping=0.7, r_rad_s=math.radians(45.0))
    closed = tuned_for(mine, heading_sensing=True)
    assert closed.heading_damping == 0.7 and closed.r_rad_s == math.radians(45.0)
    assert closed.kp_n_m == CLOSED_LOOP.kp_n_m
    assert closed.heading_damping_moving == CLOSED_LOOP.heading_damping_moving
    assert tuned_for(closed, heading_sensing=False) == mine


def test_the_simulation_switches_with_its_localizer() -> None:
    sim = Simulation(config=SimulationConfig(sensor=SensorConfig(heading_sensing=True)))
    assert _tuning(sim.controller.config) == CLOSED_LOOP
    sim.reconfigure(sensor=replace(sim.config.sensor, heading_sensing=False))
    assert sim.controller.config == sim.config.controller == ControllerConfig()
    sim.reconfigure(
        sensor=replace(sim.config.sensor, heading_sensing=True),
        controller=replace(sim.config.controller, r_rad_s=1.0),
    )
    assert sim.controller.config.r_rad_s == 1.0  # the same call's own change is kept
    assert sim.controller.config.kd_n_s_m == CLOSED_LOOP.kd_n_s_m
    plain = Simulation()
    assert plain.controller.config == ControllerConfig()  # no heading sensing: as the paper
