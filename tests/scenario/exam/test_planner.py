"""The planner on the stand-in stomach: coverage planned, every part of the tour gated and clear."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.gate import GateLimits, default_predictor, judge_hold

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def plan(planner, q_hover):
    return planner.plan(q_hover, planner.home_m, DOWN)


def test_plan_covers_the_mucosa_and_every_landmark(planner, plan) -> None:
    assert len(plan.views) >= 4
    assert plan.planned_total >= 0.95
    assert min(plan.planned_landmarks) >= 0.90
    assert plan.planned_total <= plan.reachable_total + 1e-9
    assert plan.w_min >= planner.gate.w_plan


def test_the_whole_tour_passes_the_gate_every_fifth_of_a_second(arm, params, plan, q_hover):
    """Independent of the planner's own sampling: the backend's rule for presets."""
    limits = GateLimits()
    tour = plan.tour
    q = q_hover
    predictor = default_predictor(arm, params)
    worst = math.inf
    for t in np.arange(0.0, tour.duration_s, 0.2):
        ref = tour.reference(float(t))
        d = judge_hold(predictor, limits, q, ref.position_m, ref.heading)
        assert d.accepted, (t, d.reason)
        q = d.q_predicted_rad
        worst = min(worst, d.w_predicted)
    assert worst >= limits.w_threshold


def test_the_capsule_clears_the_wall_along_the_tour(lumen, plan) -> None:
    t = np.arange(0.0, plan.tour.duration_s, 0.1)
    refs = [plan.tour.reference(float(x)) for x in t]
    gap = lumen.capsule_clearance_m(
        np.array([r.position_m for r in refs[1:]]), np.array([r.heading for r in refs[1:]])
    )
    assert gap.min() >= 0.0


def test_the_tour_moves_at_speeds_the_loop_tracks(planner, plan) -> None:
    timing = planner.settings.timing
    t = np.arange(0.0, plan.tour.duration_s, 0.04)
    refs = [plan.tour.reference(float(x)) for x in t]
    p = np.array([r.position_m for r in refs])
    h = np.array([r.heading for r in refs])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.04
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", h[1:], h[:-1]), -1, 1)) / 0.04
    assert speed.max() <= timing.speed_m_s * 1.01
    assert turn.max() <= timing.turn_rad_s * 1.05
    assert len(plan.tour.view_times_s) == len(plan.views)


def test_nothing_is_planned_once_everything_is_seen(planner, q_hover) -> None:
    seen = np.ones(planner.lumen.scene.n_faces, bool)
    again = planner.plan(q_hover, planner.home_m, DOWN, seen=seen)
    assert len(again.views) == 0 and again.planned_total == 1.0


def test_a_replan_covers_what_is_left(planner, plan, q_hover) -> None:
    """After the first half of the views, the plan for the rest misses none of their faces."""
    seen = np.zeros(planner.lumen.scene.n_faces, bool)
    for v in plan.views[: len(plan.views) // 2]:
        seen[v.faces] = True
    rest = planner.plan(q_hover, planner.home_m, DOWN, seen=seen)
    assert 0 < len(rest.views) < len(plan.views)
    assert rest.planned_total >= plan.planned_total - 0.01
