"""Closed-loop heading in simulation: the filter knows the heading, the loop rejects a torque
disturbance the paper's open loop cannot, and near a singularity heading is still given up."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.controller.tuning import tuned_for
from sim.estimation.localization import SensorConfig
from sim.experiments.log import run_metrics
from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
from sim.experiments.suite import PAPER_HEADING_DAMPING, PAPER_R_RAD_S, variants
from sim.magnetics.dipole import aligned_heading
from sim.plant.fields import FieldModel
from sim.scenario.maneuvers import ManeuverName
from sim.scenario.presets import SINGULAR_W3, make_maneuver
from sim.simulation import Simulation, SimulationConfig


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, float(a @ b)))))


def test_heading_filter_tracks_the_true_heading_in_a_seeded_run(params, arm) -> None:
    """σ 1° at 90 Hz, distorted field, σ 0.5 mm: the estimate beats the sensor σ and eq. (7)."""
    sensor = SensorConfig(heading_sensing=True)
    sim = Simulation(params, SimulationConfig(sensor=sensor, seed=5), arm=arm)
    filt, eq7 = [], []
    for k in range(25 * 25):
        sim.step_control()
        if k >= 25 * 15:
            snap = sim.snapshot()
            filt.append(angle_deg(snap.capsule_heading_estimate, snap.capsule_heading))
            model = aligned_heading(
                snap.capsule_position_estimate_m - snap.magnet_position_m, snap.magnet_dipole
            )
            eq7.append(angle_deg(model, snap.capsule_heading))
    print(f"heading estimate error: filter {np.mean(filt):.2f}°, eq. (7) {np.mean(eq7):.2f}°")
    # Seeds 0–19 (AMD EPYC): the filter 0.56–0.66° and 0.30–0.42 of eq. (7)'s, 99.9–100 % of
    # the samples accepted; each bound 2× the worst but the filter under σ (1.5×), the claim
    # itself, left as is.
    assert np.mean(filt) < math.degrees(sensor.heading_noise_std_rad)
    assert np.mean(filt) < 0.85 * np.mean(eq7)
    assert sim.heading_filter.accepted_count > 0.99 * 90 * 25


def hover_with_torque_bias(params, arm, heading_sensing: bool, bias_nm) -> tuple[float, float]:
    """Mean heading error [°] and position error [mm] over the last 5 s of 20 s under the bias."""
    cfg = SimulationConfig(
        field_model=FieldModel.DIPOLE,  # the controller's own model: the bias is the mismatch
        sensor=SensorConfig(heading_sensing=heading_sensing),
        seed=4,
    )
    sim = Simulation(params, cfg, arm=arm)
    for _ in range(25 * 10):
        sim.step_control()
    sim.plant.torque_bias_nm = bias_nm
    heading, position = [], []
    for k in range(25 * 20):
        sim.step_control()
        if k >= 25 * 15:
            snap = sim.snapshot()
            heading.append(angle_deg(snap.capsule_heading, snap.target_heading))
            position.append(np.linalg.norm(snap.capsule_position_m - snap.target_position_m))
    return float(np.mean(heading)), 1e3 * float(np.mean(position))


def test_closed_loop_rejects_a_constant_torque_the_open_loop_cannot(params, arm) -> None:
    bias = (8e-6, 0.0, 0.0)  # N·m about world x: tilts the hovering capsule ≈ 12° off the field
    open_heading, open_position = hover_with_torque_bias(params, arm, False, bias)
    closed_heading, closed_position = hover_with_torque_bias(params, arm, True, bias)
    print(
        f"torque bias: heading error open {open_heading:.2f}°, closed {closed_heading:.2f}°; "
        f"position {open_position:.2f} / {closed_position:.2f} mm"
    )
    # Seeds 0–19 (AMD EPYC): open 11.4–11.8°, closed 1.30–1.83° and 6.4–8.8× below open; the
    # heading bounds are 2× the worst. Position (5-s means under the σ 0.5 mm localizer): open
    # 0.27–0.47 mm, closed 0.30–0.62 mm, closed − open −0.09 to +0.16 mm (1.1 × open + 0.1 mm,
    # asserted before, broke on 5 seeds); the bounds are 2× the worst excess and value.
    assert open_heading > 5.5
    assert closed_heading < 4.0 and closed_heading < open_heading / 3.0
    assert closed_position < open_position + 0.31
    assert closed_position < 1.25


@pytest.fixture(scope="module")
def singular_runs(params, arm) -> dict[bool, dict]:
    """The singular levitation (Fig. 14, w3 = 20) in open and closed loop, the suite's settings."""
    base = RunSettings(
        r_rad_s=PAPER_R_RAD_S, heading_damping=PAPER_HEADING_DAMPING, settle_s=15.0, seed=1
    )
    out = {}
    weights = (1.0, 1.0, 1.0, SINGULAR_W3, 1.0, 1.0)
    for sensing in (False, True, "open loop, closed-loop tuning"):
        settings = replace(base, heading_sensing=sensing is True)
        sim = simulation_for(settings, params, arm)
        if isinstance(sensing, str):  # what the heading loop alone changes
            sim.reconfigure(controller=tuned_for(sim.config.controller, heading_sensing=True))
        maneuver = make_maneuver(ManeuverName.SINGULAR_LEVITATE, sim.arm, sim.params, w3=20.0)
        log, wall = run_maneuver(sim, maneuver, settings, weights=weights)
        out[sensing] = run_metrics(log, wall)
    return out


def test_singular_preset_still_gives_up_heading_and_keeps_force(singular_runs) -> None:
    open_loop, closed = singular_runs[False], singular_runs[True]
    same_tuning = singular_runs["open loop, closed-loop tuning"]
    print(
        f"heading given up: open {open_loop['heading_sacrificed_fraction']:.2f} (with the "
        f"closed loop's tuning {same_tuning['heading_sacrificed_fraction']:.2f}), closed "
        f"{closed['heading_sacrificed_fraction']:.2f}; max position error "
        f"{open_loop['position_error_mm_max']:.2f} / {closed['position_error_mm_max']:.2f} mm"
    )
    # Heading is given up near the singularity, as often as the open loop does with the same
    # position tuning (the quieter tuning shakes the arm less, so both give up less than the
    # paper's gains do), and force (position) is kept. Seeds 0–19 (AMD EPYC): given up
    # 0.28–0.40 of the time; the bound is half the worst (it was 0.3, which 5 seeds broke).
    assert closed["heading_sacrificed_fraction"] > 0.14
    assert (
        abs(closed["heading_sacrificed_fraction"] - same_tuning["heading_sacrificed_fraction"])
        < 0.1
    )
    assert closed["position_error_mm_max"] < 1.5  # the paper's bound
    # The weighted joint is still truncated at r / w3 (Fig. 14).
    assert (
        math.degrees(closed["joint_speed_max_rad_s"][3]) < math.degrees(PAPER_R_RAD_S) / 20.0 + 0.1
    )


_GOAL_RUNS = [
    (name, var)
    for name in (ManeuverName.RCM, ManeuverName.RASTER, ManeuverName.HEADING, ManeuverName.USHAPE)
    for var in variants(name)
]


def _heading_goal_deg(name: ManeuverName, kwargs: dict) -> float | None:
    """The issue's heading goal for a run: ≤ 1.5° on the RCM and the raster up to 8 mm/s,
    ≤ 5° at 16 mm/s; None where it sets none (the closed loop must then beat the open loop)."""
    if name == ManeuverName.RCM:
        return 1.5
    if name == ManeuverName.RASTER:
        return 1.5 if kwargs["speed_m_s"] <= 0.008 + 1e-12 else 5.0
    return None


@pytest.mark.parametrize(
    ("name", "var"), _GOAL_RUNS, ids=[f"{n}-{v.label}".replace(" ", "") for n, v in _GOAL_RUNS]
)
def test_closed_loop_meets_the_goals_against_the_open_loop(params, arm, name, var) -> None:
    """The issue's goals on the experiments (seed 0, distorted field, σ 0.5 mm, σ 1°, 90 Hz):
    heading within its goal, position no worse than open loop by more than 10 %, the busiest
    wrist joint no faster than open loop."""
    runs = {}
    for sensing in (False, True):
        settings = RunSettings(heading_sensing=sensing)
        sim = simulation_for(settings, params, arm)
        maneuver = make_maneuver(name, sim.arm, sim.params, **var.kwargs)
        log, wall = run_maneuver(sim, maneuver, settings, weights=var.weights)
        runs[sensing] = run_metrics(log, wall)
    open_loop, closed = runs[False], runs[True]

    def wrist(m: dict) -> float:
        return math.degrees(max(m["joint_speed_rms_rad_s"][3:]))

    print(
        f"{name} {var.label}: position {open_loop['position_error_mm_mean']:.3f} / "
        f"{closed['position_error_mm_mean']:.3f} mm, heading "
        f"{open_loop['heading_error_deg_mean']:.2f} / {closed['heading_error_deg_mean']:.2f}°, "
        f"wrist {wrist(open_loop):.1f} / {wrist(closed):.1f} °/s (open / closed)"
    )
    assert closed["position_error_mm_mean"] <= 1.1 * open_loop["position_error_mm_mean"]
    assert wrist(closed) <= wrist(open_loop)
    goal = _heading_goal_deg(name, var.kwargs)
    if goal is None:
        assert closed["heading_error_deg_mean"] < 0.7 * open_loop["heading_error_deg_mean"]
    else:
        assert closed["heading_error_deg_mean"] <= goal
