"""The position loop's tuning follows the localizer, and a user's setting survives a switch."""

from __future__ import annotations

from dataclasses import replace

from sim.controller.capsule_controller import ControllerConfig
from sim.controller.tuning import CLOSED_LOOP, OPEN_LOOP, tuned_for
from sim.estimation.localization import SensorConfig
from sim.simulation import Simulation, SimulationConfig


def _tuning(cfg: ControllerConfig) -> tuple[float, float, float]:
    return cfg.kp_n_m, cfg.kd_n_s_m, cfg.heading_damping


def test_the_profiles_differ_and_open_loop_is_the_default() -> None:
    assert _tuning(ControllerConfig()) == (OPEN_LOOP.kp_n_m, OPEN_LOOP.kd_n_s_m, 0.3)
    closed = tuned_for(ControllerConfig(), heading_sensing=True)
    assert _tuning(closed) == (CLOSED_LOOP.kp_n_m, CLOSED_LOOP.kd_n_s_m, 0.1)
    assert all(a != b for a, b in zip(_tuning(closed), _tuning(ControllerConfig()), strict=True))
    assert tuned_for(closed, heading_sensing=False) == ControllerConfig()


def test_a_users_setting_is_kept() -> None:
    mine = replace(ControllerConfig(), heading_damping=0.7)
    closed = tuned_for(mine, heading_sensing=True)
    assert closed.heading_damping == 0.7 and closed.kp_n_m == CLOSED_LOOP.kp_n_m
    assert tuned_for(closed, heading_sensing=False) == mine


def test_the_simulation_switches_with_its_localizer() -> None:
    sim = Simulation(config=SimulationConfig(sensor=SensorConfig(heading_sensing=True)))
    assert _tuning(sim.controller.config) == _tuning(tuned_for(ControllerConfig(), True))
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
