"""The planner's gate: the gate's verdicts with a margin; the workspace's exact magnet shortcut."""

from __future__ import annotations

import numpy as np

from sim.gate import GateCode, GateLimits, default_predictor, judge_hold
from sim.scenario.exam.gating import MARGIN, PoseGate
from sim.scene import Scene, scene_setup

DOWN = np.array([0.0, 0.0, -1.0])


def test_the_magnet_check_with_its_box_shortcut_decides_as_the_exact_distance(params) -> None:
    """The shortcut (far from the envelope's bounding box: far from the skin) changes no
    verdict: each of 150 magnets around the stomach is judged as the exact distance says."""
    ws = scene_setup(Scene.STOMACH, params).workspace
    rng = np.random.default_rng(5)
    home = np.asarray(params.scene.tank_center_m)
    # magnets around the stomach: far above, at the skin, inside the body
    pts = home + rng.uniform([-0.25, -0.3, -0.05], [0.25, 0.3, 0.35], (150, 3))
    exact = ws.envelope.signed_distance_m(pts, ws.surface) >= ws.required_magnet_m
    verdicts = np.array([ws.check_magnet(p) is None for p in pts])
    assert exact.any() and not exact.all()
    np.testing.assert_array_equal(verdicts, exact)
    # A way is judged at its worst point.
    assert (ws.check_magnet(pts) is None) == bool(exact.all())


def test_pose_gate_keeps_a_margin_above_the_threshold(arm, params, q_hover) -> None:
    centre = np.asarray(params.scene.tank_center_m)
    predictor = default_predictor(arm, params)
    w_hover = judge_hold(predictor, GateLimits(), q_hover, centre, DOWN).w_predicted
    limits = GateLimits(w_threshold=0.8 * w_hover)
    assert judge_hold(predictor, limits, q_hover, centre, DOWN).accepted
    strict = PoseGate(arm, params, limits, w_margin=0.5).check(q_hover, centre, DOWN)
    # judged at the plan's w: by the gate itself, or by the margin where the gate's "raises w"
    # exception would have let it through
    assert not strict.ok and strict.code in (GateCode.SINGULAR.value, MARGIN)
    loose = PoseGate(arm, params, limits, w_margin=0.1).check(q_hover, centre, DOWN)
    assert loose.ok and loose.w >= 0.88 * w_hover
    assert np.degrees(np.arccos(np.clip(loose.heading @ DOWN, -1, 1))) < 2.0


def test_a_leg_may_leave_a_poor_start_but_not_get_nearer_the_wrist_singularity(
    arm, params, q_hover
) -> None:
    """The plan's wrist rule is a preference: a leg that starts near the singularity (a re-plan
    where the tour stopped) may go on while it moves away from it, or wobbles no more than
    WRIST_ESCAPE_SINE nearer it, never farther toward it; any other refusal stands."""
    from sim.scenario.exam.gating import WRIST, WRIST_ESCAPE_SINE, PoseVerdict

    gate = PoseGate(arm, params, GateLimits())
    centre = np.asarray(params.scene.tank_center_m)

    def wrist(q5_deg: float) -> np.ndarray:
        q = np.array(q_hover, dtype=float)
        q[4] = np.radians(q5_deg)
        return q

    def verdict(q5_deg: float, code: str = WRIST) -> PoseVerdict:
        return PoseVerdict(False, code, "near", wrist(q5_deg), 30.0, DOWN, centre)

    start = wrist(8.0)
    assert np.sin(np.radians(8.0)) - np.sin(np.radians(4.0)) < WRIST_ESCAPE_SINE
    assert gate.escapes(verdict(10.0), start, centre, DOWN, start, 30.0)  # away
    assert gate.escapes(verdict(4.0), start, centre, DOWN, start, 30.0)  # a wobble nearer
    far = wrist(12.0)
    assert np.sin(np.radians(12.0)) - np.sin(np.radians(1.0)) > WRIST_ESCAPE_SINE
    assert not gate.escapes(verdict(1.0), far, centre, DOWN, far, 30.0)  # toward it
    assert not gate.escapes(verdict(10.0, "joint_limit"), start, centre, DOWN, start, 30.0)


def test_crossing_the_wrist_singularity_between_two_samples_is_seen(q_hover) -> None:
    """Two configurations on either side of q5 = kπ: the way between them passes it."""
    from sim.scenario.exam.gating import crosses_wrist_singularity

    def wrist(q5_deg: float) -> np.ndarray:
        q = np.array(q_hover, dtype=float)
        q[4] = np.radians(q5_deg)
        return q

    assert crosses_wrist_singularity(wrist(-170.0), wrist(-190.0))
    assert crosses_wrist_singularity(wrist(10.0), wrist(-10.0))
    assert crosses_wrist_singularity(wrist(175.0), wrist(185.0))
    assert not crosses_wrist_singularity(wrist(-100.0), wrist(-160.0))
    assert not crosses_wrist_singularity(wrist(20.0), wrist(160.0))
