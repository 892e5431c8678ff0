"""Figures of the control loop: one controller tick, and the simulator's speed."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from bench.timing import median_us
from sim.arm.model import ArmMagnet
from sim.arm.system import system_jacobians
from sim.controller.capsule_controller import (
    CapsuleController,
    constrained_joint_step,
    heading_step,
)
from sim.experiments.runner import RunSettings, simulation_for
from sim.params import load_params
from sim.plant.fields import FieldModel
from sim.scenario.presets import hover_configuration, make_maneuver

KEYS = {
    "control_step_us_p50": "control step core: kinematics, J_F, constrained LSQ solve, w [µs]",
    "controller_tick_us_p50": "one whole controller tick (PID, heading, limits, solve) [µs]",
    "sim_realtime_factor": "closed loop (dipole truth field) simulated s per wall s, RCM",
    "sim_realtime_factor_cylinder": "the same with the finite-cylinder truth field (magpylib)",
}
CYLINDER_SIM_S = 4.0
"""Simulated seconds of the cylinder run (it is the slow one)."""


def run() -> dict[str, float]:
    params = load_params()
    arm = ArmMagnet(params)
    q = hover_configuration(arm, params)
    centre = np.asarray(params.scene.tank_center_m)
    ctl = CapsuleController(arm, params)
    # A typical tick while hovering: 0.3 mm off target, creeping at 0.2 mm/s.
    p_est = centre + np.array([0.0002, -0.0002, 0.0001])
    v_est = np.array([0.0002, 0.0, -0.0001])
    heading = np.array([0.0, 0.02, -1.0]) / np.hypot(0.02, 1.0)
    # The definition: kinematics + J_F + solve + w for one step.
    jac0 = system_jacobians(arm, params, q, p_est)
    delta_f = ctl.wanted_force(p_est, v_est, centre, integrate=False) - (
        jac0.f_m_n + params.capsule.apparent_weight_vector_n
    )
    delta_h = heading_step(jac0.h_hat, heading, ctl.config.max_heading_step_rad)
    w_inv = np.ones(6)
    r_step = ctl.config.r_step_rad

    def core() -> float:
        jac = system_jacobians(arm, params, q, p_est)
        _, sol = constrained_joint_step(jac, delta_f, delta_h, w_inv, r_step)
        return float(np.prod(sol.b_singular_values))  # w, from the solver's SVD of B

    core_us = median_us(core, batch=50, batches=40)
    # The whole tick: the above plus PID, heading error, limits and the result record.
    tick_us = median_us(lambda: ctl.step(q, p_est, v_est, centre, heading), batch=50, batches=40)

    settings = RunSettings(field_model=FieldModel.DIPOLE, settle_s=0.0)
    sim = simulation_for(settings, params, arm)
    maneuver = make_maneuver("rcm", arm, params)
    sim.start_preset(maneuver)
    ticks = round(maneuver.duration_s / sim.config.controller.period_s)
    start = time.perf_counter()
    for _ in range(ticks):
        sim.step_control()
    wall = time.perf_counter() - start
    cylinder = simulation_for(replace(settings, field_model=FieldModel.CYLINDER), params, arm)
    cylinder.start_preset(maneuver)
    start = time.perf_counter()
    while cylinder.t_s < CYLINDER_SIM_S:
        cylinder.step_control()
    cylinder_wall = time.perf_counter() - start
    return {
        "control_step_us_p50": core_us,
        "controller_tick_us_p50": tick_us,
        "sim_realtime_factor": sim.t_s / wall,
        "sim_realtime_factor_cylinder": cylinder.t_s / cylinder_wall,
    }
