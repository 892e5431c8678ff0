"""The planner's gate: the gate's verdicts with a margin, and an exact shortcut for the magnet."""

from __future__ import annotations

import numpy as np

from sim.gate import GateCode, GateLimits, gate_target
from sim.scenario.exam.gating import MARGIN, PoseGate, QuickMagnetCheck
from sim.scene import Scene, scene_setup

DOWN = np.array([0.0, 0.0, -1.0])


def test_quick_magnet_check_decides_as_the_stomach_workspace(params) -> None:
    ws = scene_setup(Scene.STOMACH, params).workspace
    quick = QuickMagnetCheck(ws)
    rng = np.random.default_rng(5)
    home = np.asarray(params.scene.tank_center_m)
    # magnets around the stomach: far above, at the skin, inside the body
    pts = home + rng.uniform([-0.25, -0.3, -0.05], [0.25, 0.3, 0.35], (150, 3))
    outcomes = set()
    for p in pts:
        a, b = ws.check_magnet(p), quick.check_magnet(p)
        assert (a is None) == (b is None)
        outcomes.add(a is None)
    assert outcomes == {True, False}
    t = home + [0.0, 0.0, 0.01]
    assert (ws.check_target(t) is None) == (quick.check_target(t) is None)


def test_pose_gate_keeps_a_margin_above_the_threshold(arm, params, q_hover) -> None:
    centre = np.asarray(params.scene.tank_center_m)
    w_hover = gate_target(arm, params, GateLimits(), q_hover, centre, centre, DOWN).w_predicted
    limits = GateLimits(w_threshold=0.8 * w_hover)
    assert gate_target(arm, params, limits, q_hover, centre, centre, DOWN).accepted
    strict = PoseGate(arm, params, limits, w_margin=0.5).check(q_hover, centre, DOWN)
    # judged at the plan's w: by the gate itself, or by the margin where the gate's "raises w"
    # exception would have let it through
    assert not strict.ok and strict.code in (GateCode.SINGULAR.value, MARGIN)
    loose = PoseGate(arm, params, limits, w_margin=0.1).check(q_hover, centre, DOWN)
    assert loose.ok and loose.w >= 0.88 * w_hover
    assert np.degrees(np.arccos(np.clip(loose.heading @ DOWN, -1, 1))) < 2.0
