"""Run one of the paper's experiments headless, faster than real time, and report.

Each run: the capsule starts on the tank floor; the loop lifts it to the maneuver's first
reference and lets it settle (``settle_s``); then the maneuver plays and every control tick is
logged. Errors are measured between the capsule's *true* position and the reference.
``heading_sensing`` runs the closed-loop heading (a 5-DOF localizer, the heading filter and the
PI heading law); without it heading is open loop, as in the paper.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from sim.controller.capsule_controller import ControllerConfig
from sim.estimation.localization import HEADING_NOISE_STD_RAD, SensorConfig
from sim.experiments.log import RunLog
from sim.params import Params, load_params
from sim.plant.fields import FieldModel
from sim.scenario.maneuvers import Maneuver
from sim.scene import Scene
from sim.simulation import Simulation, SimulationConfig


@dataclass(frozen=True)
class RunSettings:
    """What varies between runs of an experiment.

    Attributes:
        localization_hz: Sensor rate [Hz].
        noise_std_m: Sensor noise per axis [m].
        field_model: The truth field.
        seed: Seed of the noise.
        control_rate_hz: Arm update rate [Hz].
        r_rad_s: The step bound r [rad/s], or None for the controller's default.
        heading_damping: λ of the damped heading cost, or None for the controller's default
            (0 = the paper's exact minimization); a λ given holds throughout
            (:meth:`ControllerConfig.with_heading_damping`).
        settle_s: Time to lift off and settle before the maneuver [s].
        tail_s: Time logged after the maneuver's end [s].
        scene: Where the capsule swims (the paper's experiments: the tank).
        heading_sensing: The localizer also measures heading and the controller closes the
            heading loop on its estimate (closed loop); False is the paper's open loop.
        heading_noise_std_rad: σ of the measured heading per tangent axis [rad].
        mcap: Also write each run as MCAP (``DIR/runs/<variant>.mcap``,
            :mod:`sim.experiments.mcap_log`).
        arm, arm_urdf, arm_tip: The arm (``--arm NAME``, or ``--arm-urdf FILE --arm-tip
            FRAME``); None = the parameter file's (the UR5).
    """

    localization_hz: float = 90.0
    noise_std_m: float = 0.0005
    field_model: FieldModel = FieldModel.DISTORTED
    seed: int = 0
    control_rate_hz: float = 25.0
    r_rad_s: float | None = None
    heading_damping: float | None = None
    settle_s: float = 20.0
    tail_s: float = 2.0
    scene: Scene = Scene.TANK
    heading_sensing: bool = False
    heading_noise_std_rad: float = HEADING_NOISE_STD_RAD
    mcap: bool = False
    arm: str | None = None
    arm_urdf: str | None = None
    arm_tip: str | None = None

    def params(self) -> Params:
        """The parameter file's parameters with this run's arm."""
        return load_params(arm=self.arm, arm_urdf=self.arm_urdf, arm_tip=self.arm_tip)


def simulation_config(settings: RunSettings) -> SimulationConfig:
    """The simulation's configuration for ``settings`` (the tank scene)."""
    return SimulationConfig(
        field_model=settings.field_model,
        sensor=SensorConfig(
            rate_hz=settings.localization_hz,
            noise_std_m=settings.noise_std_m,
            heading_sensing=settings.heading_sensing,
            heading_noise_std_rad=settings.heading_noise_std_rad,
        ),
        controller=_controller_config(settings),
        seed=settings.seed,
        scene=settings.scene,
    )


def simulation_for(settings: RunSettings, params: Params | None = None, arm=None) -> Simulation:
    return Simulation(params or settings.params(), simulation_config(settings), arm=arm)


def _controller_config(settings: RunSettings) -> ControllerConfig:
    cfg = ControllerConfig(control_rate_hz=settings.control_rate_hz)
    if settings.r_rad_s is not None:
        cfg = replace(cfg, r_rad_s=settings.r_rad_s)
    if settings.heading_damping is not None:
        cfg = cfg.with_heading_damping(settings.heading_damping)
    return cfg


def run_maneuver(
    sim: Simulation, maneuver: Maneuver, settings: RunSettings, weights: tuple | None = None
) -> tuple[RunLog, float]:
    """Settle at the maneuver's start, then play it; return the log and the wall time [s]."""
    start = time.perf_counter()
    first = maneuver.reference(0.0)
    if weights is not None:
        sim.controller.reconfigure(weights=weights)
    sim.target_position_m, sim.target_heading = first.position_m, first.heading
    period = sim.config.controller.period_s
    for _ in range(round(settings.settle_s / period)):
        sim.step_control()
    sim.start_preset(replace(maneuver, weights=weights or maneuver.weights))
    log = RunLog()
    t0 = sim.t_s
    for _ in range(round((maneuver.duration_s + settings.tail_s) / period)):
        sim.step_control()
        ref = maneuver.reference(sim.t_s - t0)
        snap = sim.snapshot()
        log.t_s.append(snap.t_s)
        log.p_true_m.append(snap.capsule_position_m)
        log.p_est_m.append(snap.capsule_position_estimate_m)
        log.p_ref_m.append(ref.position_m)
        log.h_true.append(snap.capsule_heading)
        log.h_ref.append(ref.heading)
        if settings.heading_sensing:
            log.h_est.append(snap.capsule_heading_estimate)
        log.magnet_m.append(snap.magnet_position_m)
        log.w.append(snap.w)
        log.q_rad.append(snap.q_rad)
        log.qd_rad_s.append(
            sim.last_step.dq_rad / period
            if sim.last_step is not None
            else np.zeros(sim.arm.n_joints)
        )
        log.sacrificed.append(snap.heading_sacrificed)
    return log, time.perf_counter() - start
