"""The exam in the closed loop (stand-in stomach in the tank, noise, distorted field): coverage
grows, a localization outage pauses the tour and a re-plan resumes it, an operator's pause holds
it, and a resume re-plans what is still unseen."""

from __future__ import annotations

import numpy as np
import pytest

from sim.estimation.localization import SensorConfig
from sim.experiments.runner import RunSettings, simulation_for
from sim.scenario.exam.scenes import exam_planner, standin_lumen
from sim.scenario.exam.session import ExamPhase, ExamSession, ReplanReason
from sim.scenario.presets import PresetState

DOWN = np.array([0.0, 0.0, -1.0])


def _settled(params, outages=()):
    sim = simulation_for(RunSettings(seed=1), params)
    if outages:
        sim.reconfigure(sensor=SensorConfig(outages=outages))
    lumen = standin_lumen(params)
    planner = exam_planner(-1, sim, lumen)
    sim.target_position_m, sim.target_heading = planner.home_m.copy(), DOWN.copy()
    for _ in range(250):  # 10 s: lift off to the stand-in's roomiest point
        sim.step_control()
    return sim, planner


def _run(sim, session, seconds):
    phases = []
    for _ in range(round(seconds / sim.config.controller.period_s)):
        if session.phase is ExamPhase.REPLAN:
            session.replan(sim)
        sim.step_control()
        phases.append(session.tick(sim))
    return phases


@pytest.fixture(scope="module")
def outage_run(params):
    """An exam with a 1.5 s localization outage 20 s in (t of the simulation)."""
    sim, planner = _settled(params, outages=((30.0, 31.5),))
    session = ExamSession(planner)
    session.start()
    covered = []
    phases = []
    for _ in range(40):  # 40 s in 1 s chunks
        phases += _run(sim, session, 1.0)
        covered.append(session.coverage.total)
    return sim, session, covered, phases


def test_coverage_grows_and_the_tour_is_followed(outage_run) -> None:
    _, session, covered, _ = outage_run
    assert covered[-1] > 0.6 and covered[-1] > covered[4] > 0.0
    assert np.all(np.diff(covered) >= 0.0)
    assert session.gate_refusals == 0


def test_an_outage_pauses_and_a_replan_follows(outage_run) -> None:
    _, session, _, phases = outage_run
    assert ExamPhase.PAUSED in phases
    first_pause = phases.index(ExamPhase.PAUSED)
    assert ExamPhase.TOURING in phases[first_pause:]  # it went on after the outage
    assert session.replan_reasons[0] is ReplanReason.START
    assert ReplanReason.OFF_PATH in session.replan_reasons


def test_operator_pause_holds_and_resume_replans(params) -> None:
    sim, planner = _settled(params)
    session = ExamSession(planner)
    session.start()
    _run(sim, session, 4.0)
    session.pause(sim)
    assert session.phase is ExamPhase.PAUSED and sim.preset.state is PresetState.PAUSED
    held = sim.target_position_m.copy()
    seen = session.coverage.total
    _run(sim, session, 2.0)
    assert np.allclose(sim.target_position_m, held)
    assert session.phase is ExamPhase.PAUSED
    n_plans = len(session.plans)
    session.resume()
    assert session.phase is ExamPhase.REPLAN and session.reason is ReplanReason.RESUMED
    _run(sim, session, 3.0)
    assert len(session.plans) == n_plans + 1 and session.phase is ExamPhase.TOURING
    assert session.coverage.total >= seen
    # the new plan starts where the capsule was, and misses what was already seen
    assert np.linalg.norm(session.plans[-1].tour.positions_m[0] - held) < 0.01


def test_nothing_to_play_sends_the_capsule_home_on_the_gated_way_once(params) -> None:
    """A plan with no views (no tour leaves the pose: low w near a singularity) pauses the
    exam while the capsule goes home on reset's gated way; from home what is unseen is
    planned again, and a second empty plan ends the exam (no loop)."""
    from dataclasses import replace

    from sim.scenario.exam.session import GOING_HOME

    sim, planner = _settled(params)
    home = sim.home_position_m
    assert sim.gate_target(home + np.array([0.012, -0.008, 0.0]), DOWN).accepted
    for _ in range(150):
        sim.step_control()
    snap = sim.snapshot()
    assert np.linalg.norm(snap.capsule_position_estimate_m - home) > 0.008
    session = ExamSession(planner)
    session.start()
    plan = planner.plan(snap.q_rad, snap.capsule_position_estimate_m, DOWN)
    session.adopt(sim, replace(plan, views=[]))
    assert session.phase is ExamPhase.PAUSED and session.paused_why == GOING_HOME
    assert session.homings == 1
    for _ in range(500):  # ≤ 20 s
        sim.step_control()
        if session.tick(sim) is ExamPhase.REPLAN:
            break
    assert session.phase is ExamPhase.REPLAN and session.reason is ReplanReason.HOME
    assert np.linalg.norm(sim.snapshot().capsule_position_estimate_m - home) < 0.004
    session.adopt(sim, replace(plan, views=[]))
    assert session.phase is ExamPhase.DONE and session.homings == 1
