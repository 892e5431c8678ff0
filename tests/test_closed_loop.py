"""Closed-loop behaviour in simulation: lift-off, settling, tracking, and the gate's guarantee."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.estimation.localization import SensorConfig
from sim.gate import GateLimits, JogFrame, JogKind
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
    assert sim.snapshot().capsule_position_m[2] > floor_z + 0.05  # lifted ~63 mm
    assert errors[0] > 30 and errors[-1] < 2.0, errors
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
    assert first > 8 and np.mean(errs) < 1.5, (first, np.mean(errs))


def test_localization_loss_holds_the_arm_and_recovers(params, arm) -> None:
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
    for _ in range(25 * 2):
        sim.step_control()
    assert sim.localization is LocalizationStatus.OK
    assert error_mm(sim) < 10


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


jogs = st.lists(
    st.tuples(
        st.sampled_from([JogKind.POSITION, JogKind.HEADING]),
        st.sampled_from([JogFrame.WORLD, JogFrame.CAPSULE]),
        st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    ),
    min_size=3,
    max_size=8,
)


@settings(
    max_examples=12,
    deadline=None,
    derandomize=True,  # the same sequences on every CI run
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(sequence=jogs)
def test_accepted_jogs_keep_w_above_ninety_percent_of_the_threshold(params, arm, sequence) -> None:
    """From a configuration above threshold, any accepted jog sequence keeps w ≥ 0.9 × threshold
    at every control tick (threshold set just below the hover's w so that the gate works)."""
    config = SimulationConfig(
        field_model=FieldModel.DIPOLE, seed=5, gate=GateLimits(w_threshold=12.0)
    )
    sim = Simulation(params, config, arm=arm)
    for _ in range(25 * 12):
        sim.step_control()
    assert sim.snapshot().w >= 12.0
    for kind, frame, raw in sequence:
        scale = 0.004 if kind is JogKind.POSITION else math.radians(12)
        sim.gate_jog(kind, frame, np.array(raw) * scale)
        for _ in range(25 * 2):
            sim.step_control()
            assert sim.snapshot().w >= 0.9 * 12.0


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
    assert busy > 40.0 and calm < busy / 2.5, results
    assert err_damped < 0.6 and err_damped < err_paper + 0.1, results
