"""Closed-loop behaviour in simulation: lift-off, settling, tracking, and the gate's guarantee."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.estimation.localization import SensorConfig
from sim.gate import GateCode, GateLimits, JogFrame, JogKind, raises_w
from sim.plant.fields import FieldModel
from sim.simulation import LocalizationStatus, Simulation, SimulationConfig


@pytest.fixture(scope="module")
def settled(params, arm) -> Simulation:
    """Capsule lifted off the floor and settled at the tank centre (distorted truth field)."""
    sim = Simulation(params, SimulationConfig(seed=3), arm=arm)
    for _ in range(25 * 20):
        sim.step_control()
    return sim


def error_mm(sim: Simulation) -> float:
    snap = sim.snapshot()
    return float(np.linalg.norm(snap.capsule_position_m - snap.target_position_m) * 1e3)


def test_capsule_lifts_off_the_floor_and_the_error_shrinks(params, arm) -> None:
    sim = Simulation(params, SimulationConfig(seed=1), arm=arm)
    floor_z = sim.snapshot().capsule_position_m[2]
    # Starts resting on the floor, standing on its end (aligned with the field): centre 12 mm up.
    assert floor_z < params.scene.tank_min_m[2] + 0.0125
    errors = []
    for k in range(25 * 20):
        sim.step_control()
        if k % 25 == 0:
            errors.append(error_mm(sim))
    # Seeds 0–19 (AMD EPYC): the last error 0.12–1.04 mm, the first five seconds' mean over the
    # last five's 45–156; each bound is at least 2× the worst seed's.
    assert sim.snapshot().capsule_position_m[2] > floor_z + 0.05  # lifted ~63 mm
    assert errors[0] > 30 and errors[-1] < 2.5, errors
    assert np.mean(errors[-5:]) < np.mean(errors[:5]) / 10


def test_settles_at_a_new_target(settled) -> None:
    target = settled.target_position_m + [0.0, 0.01, 0.005]
    d = settled.gate_target(target, settled.target_heading)
    assert d.accepted, d.reason
    first = error_mm(settled)
    for _ in range(25 * 15):
        settled.step_control()
    errs = []
    for _ in range(25 * 5):
        settled.step_control()
        errs.append(error_mm(settled))
    # The first error is the 11.2 mm jump; the settled mean 0.31–0.52 mm over seeds 0–19.
    assert first > 8 and np.mean(errs) < 1.5, (first, np.mean(errs))


def test_localization_loss_holds_the_arm_and_recovers(params, arm) -> None:
    """A 1 s outage: the arm holds still while lost (the capsule, unstable without control,
    drifts: 7–63 mm at the worst over seeds 0–19), then the loop brings it back. Measured on
    seeds 0–19: the last 2 s of 8 after the outage average 0.4–2.0 mm, and the peak is 15× that
    or more; the bounds are 2× the worst seed's."""
    sensor = SensorConfig(outages=((21.0, 22.0),))
    sim = Simulation(params, SimulationConfig(sensor=sensor, seed=2), arm=arm)
    for _ in range(25 * 21):
        sim.step_control()
    for _ in range(10):  # 0.4 s into the outage, past the 0.3 s timeout
        sim.step_control()
    assert sim.localization is LocalizationStatus.LOST
    q = sim.q_rad.copy()
    sim.step_control()
    np.testing.assert_array_equal(sim.q_rad, q)
    errors = [error_mm(sim)]
    for _ in range(25 * 2):
        sim.step_control()
        errors.append(error_mm(sim))
    assert sim.localization is LocalizationStatus.OK
    for _ in range(25 * 8 - 50 + 14):  # to 8 s after the outage's end
        sim.step_control()
        errors.append(error_mm(sim))
    settled = float(np.mean(errors[-50:]))
    assert settled < 4.0 and max(errors) > 7.0 * settled, (settled, max(errors))


def test_estop_freezes_the_arm_until_reset(settled) -> None:
    settled.set_estop()
    q = settled.q_rad.copy()
    for _ in range(25):
        settled.step_control()
    np.testing.assert_array_equal(settled.q_rad, q)
    settled.reset()
    for _ in range(25):
        settled.step_control()
    assert not settled.estop


MAX_STEP = {JogKind.POSITION: GateLimits().max_position_step_m,
            JogKind.HEADING: GateLimits().max_heading_step_rad}  # fmt: skip

motions = st.lists(
    st.tuples(
        st.sampled_from([JogKind.POSITION, JogKind.HEADING, "target"]),
        st.sampled_from([JogFrame.WORLD, JogFrame.CAPSULE]),
        st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
        st.integers(0, 50),  # pause after it [control ticks]
    ),
    min_size=2,
    max_size=7,
)


@pytest.fixture(scope="module")
def hovering(params, arm) -> dict:
    """Settled simulations to copy, per truth field."""
    out = {}
    for field in (FieldModel.DIPOLE, FieldModel.DISTORTED):
        sim = Simulation(params, SimulationConfig(field_model=field, seed=5), arm=arm)
        for _ in range(25 * 12):
            sim.step_control()
        out[field] = sim
    return out


def _delta(kind: JogKind, raw: list[float]) -> np.ndarray:
    v = np.array(raw)
    n = float(np.linalg.norm(v))
    return v * (MAX_STEP[kind] / n) if n > 1.0 else v * MAX_STEP[kind]


@settings(
    max_examples=16,
    deadline=None,
    derandomize=True,  # the same sequences on every CI run
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    field=st.sampled_from([FieldModel.DIPOLE, FieldModel.DISTORTED]),
    fraction=st.sampled_from([0.7, 0.8, 0.9]),
    sequence=motions,
)
def test_the_gate_holds_its_rule_and_the_realized_w(hovering, field, fraction, sequence) -> None:
    """Random jogs and targets (both kinds, both frames, up to the largest sizes, random
    pauses) at thresholds of 0.7–0.9 × the hover's predicted w:

    - every accepted motion's predicted w (end and way) is above the threshold, or it raised
      w over the current target's predicted w;
    - a refused jog's opposite is accepted whenever its own prediction raises w;
    - the realized w never stays below 0.9 × threshold for more than 0.5 s.
    """
    sim = copy.deepcopy(hovering[field])
    threshold = fraction * sim.w_home
    sim.reconfigure(gate=replace(sim.config.gate, w_threshold=threshold))
    first = sim.gate_jog(JogKind.POSITION, JogFrame.WORLD, np.array([0.0, 0.0, 0.0005]))
    # The hover's prediction is above every threshold tried: only the watchdog may refuse.
    assert first.accepted or (first.code is GateCode.VIOLATION and sim.gate_violation), first
    below_s = longest = 0.0
    for kind, frame, raw, pause in sequence:
        if kind == "target":
            position = sim.target_position_m + 0.02 * np.array(raw)
            heading = sim.target_heading + 0.5 * np.array(raw)
            d = sim.gate_target(position, heading / np.linalg.norm(heading))
        else:
            delta = _delta(kind, raw)
            d = sim.gate_jog(kind, frame, delta)
            if not d.accepted and d.code is GateCode.SINGULAR:
                back = sim.judge_jog(kind, frame, -delta)
                if back.prediction is not None and raises_w(back.prediction, back.w_hold):
                    assert back.accepted or back.code is not GateCode.SINGULAR, back.reason
        if d.accepted:
            assert d.w_gate >= threshold or d.w_predicted > d.w_hold, d
        for _ in range(pause + 1):
            sim.step_control()
            below = sim.snapshot().w < 0.9 * threshold
            below_s = below_s + sim.config.controller.period_s if below else 0.0
            longest = max(longest, below_s)
    assert longest <= 0.5, longest


#: Relative error of the realized w against the predicted, (median, worst) bounds per truth
#: field. Measured over seeds 0–19 (AMD EPYC): on the dipole field (the controller's own model)
#: a median of 0.2–0.7 % and a worst jog of 1.5 %; on the distorted field, whose mismatch with
#: the model is systematic, 8.4–9.2 % and 11.2 %. Each bound is 2× the worst seed's.
REALIZED_W_BOUNDS = {FieldModel.DIPOLE: (0.015, 0.035), FieldModel.DISTORTED: (0.19, 0.23)}


@pytest.mark.parametrize("field", list(REALIZED_W_BOUNDS))
def test_realized_w_after_a_settled_jog_is_the_predicted_w(params, arm, field) -> None:
    """The prediction is the controller: after an accepted jog has settled, the realized w
    (mean over 1 s) is the jog's ``w_predicted``, up to the truth field's mismatch with the
    controller's model (the default 0.5 mm localization noise in both)."""
    sim = Simulation(params, SimulationConfig(seed=7, field_model=field), arm=arm)
    assert sim.config.sensor.noise_std_m > 0
    for _ in range(25 * 15):
        sim.step_control()
    jogs = [
        (JogKind.POSITION, JogFrame.WORLD, [0.005, 0, 0]),
        (JogKind.POSITION, JogFrame.WORLD, [0, -0.008, 0]),
        (JogKind.HEADING, JogFrame.WORLD, [math.radians(10), 0, 0]),
        (JogKind.HEADING, JogFrame.WORLD, [0, math.radians(-12), 0]),
        (JogKind.POSITION, JogFrame.CAPSULE, [0.004, 0.004, 0]),
        (JogKind.HEADING, JogFrame.WORLD, [math.radians(-15), 0, 0]),
    ]
    errors = []
    for kind, frame, delta in jogs:
        d = sim.gate_jog(kind, frame, np.array(delta))
        assert d.accepted, d.reason
        for _ in range(25 * 4):
            sim.step_control()
        w = []
        for _ in range(25):
            sim.step_control()
            w.append(sim.snapshot().w)
        errors.append(abs(float(np.mean(w)) - d.w_predicted) / d.w_predicted)
    print([round(100 * e, 1) for e in errors])
    median_bound, worst_bound = REALIZED_W_BOUNDS[field]
    assert np.median(errors) <= median_bound and max(errors) <= worst_bound, errors


def test_heading_damping_keeps_the_wrist_calm_under_localization_noise(params, arm) -> None:
    """At the hover with 0.5 mm noise the undamped step (the paper's) spends the whole bound
    cancelling heading changes the noisy force corrections cause; the damped one does not,
    and tracks position as well."""
    from dataclasses import replace

    from sim.controller.capsule_controller import ControllerConfig

    default = ControllerConfig().heading_damping
    results = {}
    for damping in (0.0, default):
        ctl = replace(ControllerConfig(), heading_damping=damping)
        sim = Simulation(params, SimulationConfig(seed=4, controller=ctl), arm=arm)
        for _ in range(25 * 15):
            sim.step_control()
        speeds, errors = [], []
        for _ in range(25 * 10):
            sim.step_control()
            speeds.append(sim.servo.qd_rad_s.copy())
            errors.append(error_mm(sim))
        wrist_rms = np.degrees(np.sqrt(np.mean(np.square(speeds), axis=0)))[3:5].max()
        results[damping] = (wrist_rms, float(np.mean(errors)))
    (calm, err_damped), (busy, err_paper) = results[default], results[0.0]
    print({k: (round(s, 1), round(e, 2)) for k, (s, e) in results.items()})
    # Seeds 0–19 (AMD EPYC): busy 56–59 °/s, busy over calm 2.9–3.6, the damped error
    # 0.33–0.54 mm and never above the undamped one; each bound 2× the worst seed's.
    assert busy > 28.0 and calm < busy / 1.45, results
    assert err_damped < 1.1 and err_damped < err_paper + 0.1, results


def _rcm_mean_error_mm(arm_name: str) -> float:
    from sim.experiments.log import run_metrics
    from sim.experiments.runner import RunSettings, run_maneuver, simulation_for
    from sim.scenario.presets import make_maneuver

    settings = RunSettings(seed=1, field_model=FieldModel.DIPOLE, settle_s=8.0, arm=arm_name)
    sim = simulation_for(settings)
    maneuver = make_maneuver("rcm", sim.arm, sim.params, speed_m_s=0.016)
    assert sim.check_preset(maneuver).accepted  # the gate lets the whole maneuver run
    log, wall = run_maneuver(sim, maneuver, settings)
    assert sim.preset is not None and sim.preset.state.value == "done"
    return run_metrics(log, wall)["position_error_mm_mean"]


def test_another_six_joint_arm_tracks_the_rcm_as_well_as_the_ur5() -> None:
    """The UR10 (placed and homed by sim.arm.placement) on the UR5's seed and field: its mean
    RCM error within 20 % of the UR5's. (The Panda's RCM is refused by the gate: its joint 5
    reaches its limit on the way to the cone's tilt; see docs/contributing.md.)"""
    # Seeds 0–19 (AMD EPYC): the UR5's mean 2.07–2.24 mm, the UR10 within 1.1 % of it.
    ur5, ur10 = _rcm_mean_error_mm("ur5"), _rcm_mean_error_mm("ur10")
    assert ur5 < 4.5
    assert abs(ur10 - ur5) <= 0.2 * ur5, (ur5, ur10)
