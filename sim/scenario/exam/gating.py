"""The planner's use of the gate: every pose and every sample of every segment is judged by
:func:`sim.gate.judge_hold` (the gate the operator's commands go through: the same prediction,
the controller's own step, compiled), with a stricter w.

:class:`PoseGate` asks the gate about one (position, heading) from a start configuration (the
configuration predicted for the previous pose or sample, so that the predictions follow the
branch the controller follows along the tour) and accepts only when the gate accepts *and* the
predicted w is at least ``w_threshold · (1 + w_margin)``: the plan keeps a margin above the line
the gate draws for the operator, so noise and the truth field's mismatch stay on the safe side.
Where the gate's prediction gives up heading (near a wrist singularity the force rows leave no
room for it), the heading reached is reported: the planner then scores the pose the arm will
actually take, not the one it wished for.

The plan also keeps the wrist :data:`WRIST_MARGIN_RAD` away from its singularity (q5 → 0 or π):
there the controller gives heading up, the noise shakes the wrist, and the realized w fell to
a fifth of the prediction for the reference (seen on stomach variants with a plan margin of
2× the threshold); the operator's gate has no such rule (the paper's point: force control is
kept there), the planner only prefers to stay clear of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from sim.arm.model import ArmMagnet
from sim.controller.capsule_controller import CapsuleController, ControllerConfig
from sim.errors import OutOfRangeError
from sim.gate import GateCode, GateDecision, GateLimits, Predictor, judge_hold
from sim.magnetics.dipole import aligned_heading
from sim.params import Params

#: Code of a pose the gate accepted but whose w is within the planner's margin.
MARGIN = "w_margin"
#: Code of a magnet pose inside the body envelope.
ENVELOPE = "body_envelope"
#: Code of a holding configuration with the wrist near its singularity (q5 near 0 or π).
WRIST = "wrist_singular"
#: The plan keeps the wrist-2 angle this far from 0 and π [rad] (see :class:`PoseGate`). At 15°
#: the real arm, shaken by the noise (wrist 1 by ±15° where heading is given up), still crossed
#: the singularity on tours whose predicted way kept clear of it (the realized w fell to 0.95
#: against 8.9 predicted, threshold 2); at 25° no run of the sweep's failing ones did.
WRIST_MARGIN_RAD = math.radians(25.0)
#: A leg out of a start within that margin may come this much nearer the singularity than its
#: start (|sin q5| of ≈ 5°): a wrist resting at the singularity (an operator's pose looking
#: sideways) leaves it through configurations that wobble around it, or across it.
WRIST_ESCAPE_SINE = math.sin(math.radians(5.0))


@dataclass(frozen=True)
class PoseVerdict:
    """What the gate says about one capsule pose.

    Attributes:
        ok: Accepted by the gate with the planner's margin.
        code: The gate's code (:class:`sim.gate.GateCode` value), or :data:`MARGIN` /
            :data:`ENVELOPE`.
        reason: Human-readable reason when refused.
        q_rad: Predicted holding configuration (None when the gate found none).
        w: Predicted w there (None when unknown).
        heading: The heading the capsule is predicted to take there (the field's, eq. 7).
        magnet_m: The magnet's predicted position [m].
    """

    ok: bool
    code: str
    reason: str | None
    q_rad: np.ndarray | None
    w: float | None
    heading: np.ndarray | None
    magnet_m: np.ndarray | None


def wrist_sine(q_rad: np.ndarray) -> float:
    """|sin q5|: 0 at the wrist singularity (q5 = 0 or π), 1 farthest from it."""
    return abs(math.sin(float(q_rad[4])))


def near_wrist_singularity(q_rad: np.ndarray) -> bool:
    """Within :data:`WRIST_MARGIN_RAD` of the wrist singularity (the plan's wrist rule)."""
    return wrist_sine(q_rad) < math.sin(WRIST_MARGIN_RAD)


def crosses_wrist_singularity(q_a_rad: np.ndarray, q_b_rad: np.ndarray) -> bool:
    """Whether wrist 2 passes q5 = kπ (the singularity) between two configurations: two
    samples of a leg on either side of it can each be clear of the rule's margin while the
    arm's way between them goes through it (measured: the realized w fell to 0.95 against a
    predicted 8.9 where a tour did, the threshold being 2)."""
    return math.floor(float(q_a_rad[4]) / math.pi) != math.floor(float(q_b_rad[4]) / math.pi)


class PoseGate:
    """Judges capsule poses with the gate (module docstring).

    Args:
        arm, params: The system.
        limits: The gate's limits (the backend's); the threshold is the operator's.
        w_margin: Relative margin above the threshold the plan keeps, ≥ 0.
        weights: W the controller runs with (None: the gate's default).
        magnet_clear: Extra check of a magnet position [m] (e.g. outside the body envelope),
            returning None when fine or the reason; None = only the gate's own checks.
    """

    def __init__(
        self,
        arm: ArmMagnet,
        params: Params,
        limits: GateLimits,
        w_margin: float = 0.25,
        weights: np.ndarray | None = None,
        magnet_clear: Callable[[np.ndarray], str | None] | None = None,
    ) -> None:
        if not (math.isfinite(w_margin) and w_margin >= 0.0):
            raise OutOfRangeError("w_margin", w_margin, ">= 0")
        self.arm, self.params, self.limits = arm, params, limits
        self.w_margin = w_margin
        self.w_plan = limits.w_threshold * (1.0 + w_margin)
        self.weights = weights
        self.magnet_clear = magnet_clear
        # The gate's "raises w" exception does not apply to a plan: judge at the plan's w.
        self._limits = replace(limits, w_threshold=self.w_plan)
        config = ControllerConfig() if weights is None else ControllerConfig(weights=tuple(weights))
        from sim.gate_kernel import CompiledPredictor  # compiled once per process (numba)

        self.predictor = Predictor(
            CapsuleController(arm, params, config), CompiledPredictor(arm, params)
        )
        self.calls = 0

    def escapes(
        self,
        verdict: PoseVerdict,
        q_rad: np.ndarray,
        position_m: np.ndarray,
        heading: np.ndarray,
        q_leg_rad: np.ndarray,
        w_leg: float,
    ) -> bool:
        """Whether a leg sample refused only by the plan's preferences may still be taken, on a
        leg that leaves a poor start (a re-plan after the tour stopped near a singularity): the
        wrist rule, when the sample is no nearer the wrist singularity than the leg's start
        ``q_leg_rad`` (less :data:`WRIST_ESCAPE_SINE`); w below the plan's margin, when the
        operator's gate accepts the sample (judged from ``q_rad``) with w no lower than the
        leg's start ``w_leg``."""
        if verdict.q_rad is None:
            return False
        if verdict.code == WRIST:
            return wrist_sine(verdict.q_rad) >= wrist_sine(q_leg_rad) - WRIST_ESCAPE_SINE
        if verdict.code in (MARGIN, GateCode.SINGULAR.value):
            d = self.judge(q_rad, position_m, heading)
            return bool(d.accepted and d.w_gate is not None and d.w_gate >= w_leg)
        return False

    def judge(
        self, q_start_rad: np.ndarray, position_m: np.ndarray, heading: np.ndarray
    ) -> GateDecision:
        """The operator's gate (its threshold, no margin) on holding this pose from
        ``q_start_rad``: what the backend answers to the same reference."""
        return judge_hold(self.predictor, self.limits, q_start_rad, position_m, heading)

    def check(self, q_start_rad: np.ndarray, position_m: np.ndarray, heading: np.ndarray):
        """The verdict on holding the capsule at ``position_m`` with ``heading``."""
        self.calls += 1
        d = judge_hold(self.predictor, self._limits, q_start_rad, position_m, heading)
        if d.q_predicted_rad is None:
            return PoseVerdict(False, d.code.value, d.reason, None, d.w_predicted, None, None)
        q = d.q_predicted_rad
        magnet = self.arm.magnet_pose(q)
        reached = aligned_heading(np.asarray(position_m, float) - magnet.position_m, magnet.dipole)
        if not d.accepted:
            return PoseVerdict(False, d.code.value, d.reason, q, d.w_predicted, reached, None)
        if d.w_predicted is None or d.w_predicted < self.w_plan:
            why = f"w {d.w_predicted:.2f} below the plan's {self.w_plan:.2f}"
            return PoseVerdict(False, MARGIN, why, q, d.w_predicted, reached, magnet.position_m)
        magnet_m = magnet.position_m
        if self.magnet_clear is not None:
            why = self.magnet_clear(magnet_m)
            if why is not None:
                return PoseVerdict(False, ENVELOPE, why, q, d.w_predicted, reached, magnet_m)
        # Last, so that a WRIST verdict means every other check passed (a leg that leaves the
        # singularity may then be taken: :meth:`escapes`).
        if near_wrist_singularity(q):
            why = (
                f"wrist-2 at {math.degrees(float(q[4])):.0f}°, within "
                f"{math.degrees(WRIST_MARGIN_RAD):.0f}° of its singularity"
            )
            return PoseVerdict(False, WRIST, why, q, d.w_predicted, reached, magnet_m)
        return PoseVerdict(True, GateCode.OK.value, None, q, d.w_predicted, reached, magnet_m)
