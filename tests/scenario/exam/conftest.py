"""The stand-in lumen and a planner on it, built once per test session (≈ 10 s)."""

from __future__ import annotations

import pytest

from sim.gate import GateLimits
from sim.scenario.exam.planner import ExamPlanner
from sim.scenario.exam.scenes import standin_lumen
from sim.scenario.presets import hover_configuration


@pytest.fixture(scope="session")
def lumen(params):
    return standin_lumen(params)


@pytest.fixture(scope="session")
def q_hover(arm, params):
    return hover_configuration(arm, params)


@pytest.fixture(scope="session")
def planner(lumen, arm, params, q_hover):
    return ExamPlanner(lumen, arm, params, GateLimits(), q_hover)
