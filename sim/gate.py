"""The w gate: every motion is judged, before it reaches the controller, on one rule.

**The rule** (one basis: predicted against predicted). A motion — a jog, a target, a preset's
start and each of its reference steps, reset's way home — is refused when w = sqrt(det(B Bᵀ))
(eq. 34, nondimensional force rows) at the configuration predicted to hold it, or anywhere on
the predicted way there, is below the threshold; unless it *raises* w compared with
``w_hold``, the predicted w of the current target's holding configuration (its end w above
``w_hold``, and nowhere on the way below the predicted w it starts from). The realized w of
the noisy arm (``w_now``) is shown, never compared: the gate compares two predictions.
While the realized w has stayed below the threshold for more than
:attr:`GateLimits.violation_delay_s` (what prediction cannot see: the truth field, noise), the
:class:`Watchdog` reports a violation and only motions that raise w pass.

**The prediction is the controller.** :func:`predict_path` iterates the controller's own
:meth:`~sim.controller.capsule_controller.CapsuleController.joint_step` with its live settings
(W, r, λ, the caps on δf and δh, joint locking, speed limits), one call per control period,
with the capsule assumed to travel from where the current prediction has it now toward the new
target at :attr:`GateLimits.capsule_speed_m_s` (the PID's proportional force pulling it, its
other terms at rest), then held there until the arm settles. So the prediction covers the way
at the controller's pace, not only its end. :mod:`sim.gate_kernel` is the same iteration
compiled end to end (kinematics included); tests bind the two.

Workspace limits are refused too: targets outside the scene's workspace (the tank's box, or the
stomach's lumen with room for the capsule: :mod:`sim.workspace`), a magnet inside the tank or
the patient's body anywhere on the sampled way (:func:`magnet_way_m`), magnets closer than a
minimum distance, configurations beyond the joint limits with a margin, and non-finite or
oversized deltas. Every decision says why, with
``w_now``, ``w_predicted`` (end), ``w_along`` (smallest on the way) and ``w_hold``.

Pure functions and small value classes: the same inputs give the same decision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.system import system_jacobians
from sim.controller.capsule_controller import CapsuleController
from sim.controller.lsq import singularity_metric
from sim.frames import capsule_frame, rotation_from_vector
from sim.gate_kernel import CompiledPredictor
from sim.gate_prediction import (
    FORCE_TOLERANCE,
    SETTLED_STEP_RAD,
    PathPrediction,
)
from sim.params import Params
from sim.workspace import StomachWorkspace, TankWorkspace


class JogKind(StrEnum):
    """What a jog moves: the capsule's position or its heading."""

    POSITION = "position"
    HEADING = "heading"


class JogFrame(StrEnum):
    """The axes a jog's delta is expressed in."""

    WORLD = "world"
    """The world frame (the arm's base frame, z up)."""
    CAPSULE = "capsule"
    """The capsule's frame (:mod:`sim.frames`): z along its heading, x horizontal."""


class GateCode(StrEnum):
    """Why a command was accepted or refused."""

    OK = "ok"
    NON_FINITE = "non_finite"
    OVERSIZED = "oversized"
    OUT_OF_TANK = "out_of_tank"
    TOO_CLOSE = "too_close"
    JOINT_LIMIT = "joint_limit"
    NO_SOLUTION = "no_solution"
    SINGULAR = "gate"
    VIOLATION = "gate_violation"


class NoticeKind(StrEnum):
    """A decision the gate takes by itself (published as an event by the backend)."""

    GATE_VIOLATION = "gate_violation"
    """The realized w stayed below the threshold too long: the target froze."""
    GATE_CLEARED = "gate_cleared"
    """The realized w is back above the threshold."""
    PRESET_PAUSED = "preset_paused"
    """A preset's next reference step would cross the gate: the preset paused."""
    ROUTE_ABANDONED = "route_abandoned"
    """Reset's way home met a refused leg: the capsule holds where it is."""


@dataclass(frozen=True)
class GateNotice:
    """One :class:`NoticeKind` decision: when, why, and the realized w then."""

    kind: NoticeKind
    t_s: float
    reason: str
    w: float | None = None


@dataclass(frozen=True)
class GateLimits:
    """Thresholds of the gate.

    Attributes:
        w_threshold: Refuse motions predicted to pass or end below this w (nondimensional B,
            eq. 34), unless they raise w (see the module docstring).
        w_threshold_min: The lowest threshold a client may set (``--w-threshold-min``; 0
            only with ``--allow-gate-off``).
        ceiling_margin: A client may set the threshold up to the home pose's w times
            (1 − this), so that reset always has a gated way home.
        max_position_step_m: Largest position jog accepted [m].
        max_heading_step_rad: Largest heading jog accepted [rad].
        min_magnet_distance_m: Smallest ‖p‖ allowed on the predicted way [m].
        tank_margin_m: Targets keep this far from the tank's walls, floor and surface [m].
        magnet_clearance_m: The magnet's centre stays this far above the tank's top [m].
        joint_margin_rad: Predicted joints stay this far inside their limits [rad].
        workspace: The scene's workspace checks (:mod:`sim.workspace`, e.g. from
            :func:`sim.scene.scene_setup`); None = the tank of the parameters, with the margins
            above.
        capsule_speed_m_s: The capsule's pace toward a new target in the prediction [m/s]
            (the closed loop's, measured: the PID's clipped error pulls it at ≈ this speed).
        max_ticks: Longest prediction after the capsule's travel, in control periods.
        violation_delay_s: Realized w below the threshold for longer than this is a
            violation [s].
        preset_sample_s: A preset's reference is predicted at least every this long [s].
        rebase_rad: When the real arm is farther than this from the current target's predicted
            way on any joint [rad] (the truth field or the capsule's lag took it elsewhere, e.g.
            past the predicted wrist angle near its singularity), the next motion is predicted
            from the real joints and the capsule's estimate (see :class:`GateBasis`).
    """

    w_threshold: float = 2.0
    w_threshold_min: float = 1.0
    ceiling_margin: float = 0.1
    max_position_step_m: float = 0.02
    max_heading_step_rad: float = math.radians(30.0)
    min_magnet_distance_m: float = 0.15
    tank_margin_m: float = 0.012
    magnet_clearance_m: float = 0.02
    joint_margin_rad: float = 0.05
    workspace: TankWorkspace | StomachWorkspace | None = None
    capsule_speed_m_s: float = 0.006
    max_ticks: int = 250
    violation_delay_s: float = 0.2
    preset_sample_s: float = 0.2
    rebase_rad: float = math.radians(6.0)


@dataclass(frozen=True)
class GateBasis:
    """What a new motion is judged from: the current target's prediction, now; or, when the
    real arm has left that prediction by more than :attr:`GateLimits.rebase_rad`, the real
    joints and the capsule's estimate (the way is then predicted from where the arm is, and so
    is the way of holding the current target, for ``w_still_min``; ``w_hold`` stays the current
    target's predicted w).

    Attributes:
        q_rad: The predicted joints now (on the current target's predicted way) [rad].
        capsule_m: The capsule position assumed there [m].
        w_hold: The predicted w of the current target's holding configuration.
        w_still_min: The smallest predicted w on the way of holding the current target from
            here (rebased only: from the real arm the controller's first ticks re-balance the
            force, and that way can dip below where it starts; inf on the prediction's own way).
            A motion whose way dips no lower is no worse than holding still (:func:`raises_w`).
    """

    q_rad: np.ndarray
    capsule_m: np.ndarray
    w_hold: float
    w_still_min: float = math.inf


@dataclass(frozen=True)
class GateDecision:
    """A gate verdict, with what a person needs to understand it."""

    accepted: bool
    code: GateCode
    reason: str | None
    w_now: float | None
    w_predicted: float | None
    target_position_m: np.ndarray | None
    target_heading: np.ndarray | None
    q_predicted_rad: np.ndarray | None = None
    w_along: float | None = None
    w_hold: float | None = None
    prediction: PathPrediction | None = None

    @property
    def w_gate(self) -> float | None:
        """The smallest predicted w (the way and the end), None before any prediction."""
        if self.w_predicted is None:
            return None
        return min(self.w_predicted, self.w_along if self.w_along is not None else math.inf)


def w_at(arm: ArmMagnet, params: Params, q_rad: np.ndarray, capsule_m: np.ndarray) -> float:
    """w = sqrt(det(B Bᵀ)) on the nondimensional force rows at (q, p_c)."""
    return singularity_metric(system_jacobians(arm, params, q_rad, capsule_m).j_fa_nondim[:3])


# --------------------------------------------------------------------------------------------
# The prediction (Python reference of sim.gate_kernel)
# --------------------------------------------------------------------------------------------


def predict_path(
    controller: CapsuleController,
    q_rad: np.ndarray,
    capsule_m: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
    *,
    capsule_speed_m_s: float = GateLimits.capsule_speed_m_s,
    max_ticks: int = GateLimits.max_ticks,
) -> PathPrediction:
    """Iterate the controller's joint step from (``q_rad``, capsule at ``capsule_m``) toward
    the target; see the module docstring. Each iteration is one control period; the capsule's
    travel, then at most ``max_ticks`` more for the arm to settle."""
    arm, params, cfg = controller.arm, controller.params, controller.config
    f_w = params.capsule.apparent_weight_vector_n
    tol_f = FORCE_TOLERANCE * params.capsule.apparent_weight_n
    target = np.asarray(target_m, dtype=float)
    heading = np.asarray(heading, dtype=float)
    p = np.asarray(capsule_m, dtype=float).copy()
    q = np.asarray(q_rad, dtype=float).copy()
    reach = capsule_speed_m_s * cfg.period_s
    # The travel at the capsule's pace, then up to max_ticks to settle.
    max_ticks = max_ticks + math.ceil(math.sqrt(float((target - p) @ (target - p))) / reach)
    qs, ps, ms = [q.copy()], [p.copy()], []
    w_min = math.inf
    p_min = math.inf
    w_start = math.nan
    settled = 0
    for k in range(max_ticks + 1):
        jac = system_jacobians(arm, params, q, p)
        force = jac.f_m_n + f_w
        f_err = math.sqrt(float(force @ force))
        gap = target - p
        gap_norm = math.sqrt(float(gap @ gap))
        e_norm = gap_norm
        e_p = gap * (cfg.max_error_m / e_norm) if e_norm > cfg.max_error_m else gap
        f_wanted = cfg.kp_n_m * e_p
        f_norm = math.sqrt(float(f_wanted @ f_wanted))
        if f_norm > cfg.max_force_n:
            f_wanted = f_wanted * (cfg.max_force_n / f_norm)
        step = controller.joint_step(q, jac, f_wanted, heading)
        w = step.w
        if k == 0:
            w_start = w
        w_min = min(w_min, w)
        p_norm = math.sqrt(float(jac.p_m @ jac.p_m))
        p_min = min(p_min, p_norm)
        ms.append(jac.pose.position_m.copy())
        dq_max = float(np.abs(step.dq_rad).max())
        at_target = gap_norm == 0.0
        settled = settled + 1 if at_target and f_err < tol_f and dq_max < SETTLED_STEP_RAD else 0
        if settled >= 2 or k == max_ticks:
            h_err = math.acos(min(1.0, max(-1.0, float(jac.h_hat @ heading))))
            return PathPrediction.of_way(
                qs,
                ps,
                ms,
                force_tolerance_n=tol_f,
                force_error_n=f_err,
                heading_error_rad=h_err,
                w=w,
                w_min_along=w_min,
                w_start=w_start,
                p_norm_m=p_norm,
                p_norm_min_m=p_min,
            )
        q = step.q_command_rad
        p = target.copy() if gap_norm <= reach else p + gap * (reach / gap_norm)
        qs.append(q.copy())
        ps.append(p.copy())
    raise AssertionError("unreachable")  # pragma: no cover


def predict_holding_configuration(
    arm: ArmMagnet,
    params: Params,
    q_rad: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
    *,
    controller: CapsuleController | None = None,
    max_ticks: int = 400,
) -> PathPrediction:
    """The configuration the controller settles at holding the capsule at ``target_m``
    (capsule placed there at once), through the compiled loop. ``controller`` defaults to one
    with default settings."""
    predictor = default_predictor(arm, params)
    ctl = controller or predictor.controller
    return predictor.compiled.predict_path(
        ctl, q_rad, target_m, target_m, heading,
        capsule_speed_m_s=GateLimits.capsule_speed_m_s, max_ticks=max_ticks,
    )  # fmt: skip


_DEFAULT_PREDICTORS: dict[tuple[int, int], Predictor] = {}


def default_predictor(arm: ArmMagnet, params: Params) -> Predictor:
    """A compiled predictor with the controller's default settings, one per (arm, params)."""
    key = (id(arm), id(params))
    if key not in _DEFAULT_PREDICTORS:
        _DEFAULT_PREDICTORS[key] = Predictor(
            CapsuleController(arm, params), CompiledPredictor(arm, params)
        )
    return _DEFAULT_PREDICTORS[key]


# --------------------------------------------------------------------------------------------
# The rule
# --------------------------------------------------------------------------------------------

#: The way may dip this fraction below its starting w and still count as raising w (the
#: first ticks re-balance the force).
RAISE_TOLERANCE = 0.02


def raises_w(prediction: PathPrediction, w_hold: float, w_still_min: float = math.inf) -> bool:
    """The rule's exception: the end w above ``w_hold`` and the way never below where it
    starts, nor below where holding still would take it (``w_still_min``, see
    :class:`GateBasis`), within :data:`RAISE_TOLERANCE`."""
    floor = min(w_hold, prediction.w_start, w_still_min) * (1.0 - RAISE_TOLERANCE)
    return prediction.w > w_hold and prediction.w_min_along >= floor


def jogged_target(
    kind: JogKind,
    frame: JogFrame,
    delta: np.ndarray,
    target_m: np.ndarray,
    heading: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The target after a jog: a position delta [m] or a heading rotation vector [rad]."""
    axes = capsule_frame(heading) if frame is JogFrame.CAPSULE else np.eye(3)
    world_delta = axes @ np.asarray(delta, dtype=float)
    if kind is JogKind.POSITION:
        return target_m + world_delta, heading
    new_heading = rotation_from_vector(world_delta) @ heading
    return target_m, new_heading / np.linalg.norm(new_heading)


MAGNET_WAY_SAMPLES = 12
"""Magnet centres of a predicted way checked against the workspace (the end included)."""


def magnet_way_m(pred: PathPrediction) -> np.ndarray:
    """(k, 3) magnet centres [m] along ``pred``'s way, evenly sampled, its end and its lowest
    point included: what the workspace's magnet check judges (the body envelope's exact
    distance costs about a millisecond per query, so the way is sampled rather than checked at
    each of its ticks)."""
    path = pred.magnet_path_m
    return path[way_ticks(len(path) - 1, int(np.argmin(path[:, 2])))]


def way_ticks(n: int, lowest: int) -> list[int]:
    """The sorted ticks of a way of ``n`` ticks that :func:`magnet_way_m` samples: ``min(n + 1,
    MAGNET_WAY_SAMPLES)`` evenly spaced from 0 to n (as ``np.linspace(0, n, k).round()``: in
    plain Python, it runs in every judgement) and ``lowest``."""
    k = min(n + 1, MAGNET_WAY_SAMPLES)
    step = n / (k - 1) if k > 1 else 0.0
    ticks = {round(i * step) for i in range(k - 1)}
    ticks.update((n, lowest))
    return sorted(ticks)


class Predictor:
    """What the gate predicts with: the controller (live settings) and a prediction function.

    ``predict`` is :func:`predict_path` (the Python reference) unless a compiled one is given
    (:class:`sim.gate_kernel.CompiledPredictor`); both take the same arguments.
    """

    def __init__(self, controller: CapsuleController, compiled: object | None = None) -> None:
        self.controller = controller
        self.compiled = compiled

    def predict(
        self,
        limits: GateLimits,
        q_rad: np.ndarray,
        capsule_m: np.ndarray,
        target_m: np.ndarray,
        heading: np.ndarray,
    ) -> PathPrediction:
        fn = predict_path if self.compiled is None else self.compiled.predict_path
        return fn(
            self.controller,
            q_rad,
            capsule_m,
            target_m,
            heading,
            capsule_speed_m_s=limits.capsule_speed_m_s,
            max_ticks=limits.max_ticks,
        )


def _refuse(
    code: GateCode,
    reason: str,
    w_now: float | None,
    w_hold: float | None,
    pred: PathPrediction | None = None,
) -> GateDecision:
    return GateDecision(
        False,
        code,
        reason,
        w_now,
        None if pred is None else pred.w,
        None,
        None,
        None if pred is None else pred.q_rad,
        None if pred is None else pred.w_min_along,
        w_hold,
        pred,
    )


def _current(w_hold: float) -> str:
    return f" (the current target's is {w_hold:.2f})" if math.isfinite(w_hold) else ""


def judge_target(
    predictor: Predictor,
    limits: GateLimits,
    basis: GateBasis,
    new_target_m: np.ndarray,
    new_heading: np.ndarray,
    *,
    w_now: float | None = None,
    violation: bool = False,
    may_raise: bool = True,
) -> GateDecision:
    """Judge a new target pose on the rule (see the module docstring).

    Args:
        basis: The current target's prediction now (where the way starts, and ``w_hold``).
        w_now: The realized w, reported only.
        violation: The watchdog reports a violation: only motions that raise w pass.
        may_raise: Whether the rule's exception applies (presets' references: no).
    """
    w_hold = basis.w_hold
    new_target_m = np.asarray(new_target_m, dtype=float)
    new_heading = np.asarray(new_heading, dtype=float)
    if new_target_m.shape != (3,) or new_heading.shape != (3,):
        return _refuse(
            GateCode.NON_FINITE, "target position and heading must be 3-vectors", w_now, w_hold
        )
    if not (np.isfinite(new_target_m).all() and np.isfinite(new_heading).all()):
        return _refuse(GateCode.NON_FINITE, "target contains NaN or infinity", w_now, w_hold)
    h_norm = float(np.linalg.norm(new_heading))
    if h_norm < 1e-6:
        return _refuse(GateCode.NON_FINITE, "target heading has zero length", w_now, w_hold)
    new_heading = new_heading / h_norm
    ctl = predictor.controller
    space = limits.workspace or TankWorkspace(
        ctl.params, limits.tank_margin_m, limits.magnet_clearance_m
    )
    if (outside := space.check_target(new_target_m)) is not None:
        return _refuse(GateCode.OUT_OF_TANK, outside.reason, w_now, w_hold)
    pred = predictor.predict(limits, basis.q_rad, basis.capsule_m, new_target_m, new_heading)
    if not pred.converged:
        return _refuse(
            GateCode.NO_SOLUTION,
            f"no arm configuration found that holds the target (force error "
            f"{pred.force_error_n * 1e3:.2f} mN)",
            w_now,
            w_hold,
            pred,
        )
    arm = ctl.arm
    margin = limits.joint_margin_rad
    if not arm.within_limits(pred.q_rad, margin):
        bad = [
            i
            for i, x in enumerate(pred.q_rad)
            if x < arm.q_lower_rad[i] + margin or x > arm.q_upper_rad[i] - margin
        ]
        return _refuse(
            GateCode.JOINT_LIMIT,
            f"holding the target needs joints {bad} beyond their limits",
            w_now,
            w_hold,
            pred,
        )
    if pred.p_norm_min_m < limits.min_magnet_distance_m:
        return _refuse(
            GateCode.TOO_CLOSE,
            f"magnet would come {pred.p_norm_min_m * 1e3:.0f} mm from the capsule "
            f"(minimum {limits.min_magnet_distance_m * 1e3:.0f} mm)",
            w_now,
            w_hold,
            pred,
        )
    if (inside := space.check_magnet(magnet_way_m(pred))) is not None:
        return _refuse(GateCode.TOO_CLOSE, inside.reason, w_now, w_hold, pred)
    w_gate = min(pred.w, pred.w_min_along)
    raising = may_raise and raises_w(pred, w_hold, basis.w_still_min)
    if violation and not raising:
        return _refuse(
            GateCode.VIOLATION,
            f"the realized w is below the threshold {limits.w_threshold:.2f}: only motions that "
            f"raise the predicted w (now {w_hold:.2f}) pass, this one ends at {pred.w:.2f}",
            w_now,
            w_hold,
            pred,
        )
    if w_gate < limits.w_threshold and not raising:
        where = "on the way" if pred.w_min_along < pred.w else "holding the target"
        return _refuse(
            GateCode.SINGULAR,
            f"would drive w to {w_gate:.2f} {where}, below the threshold "
            f"{limits.w_threshold:.2f}{_current(w_hold)}: force control would be lost near an "
            "arm singularity",
            w_now,
            w_hold,
            pred,
        )
    return GateDecision(
        True,
        GateCode.OK,
        None,
        w_now,
        pred.w,
        new_target_m,
        new_heading,
        pred.q_rad,
        pred.w_min_along,
        w_hold,
        pred,
    )


def judge_hold(
    predictor: Predictor,
    limits: GateLimits,
    q_rad: np.ndarray,
    position_m: np.ndarray,
    heading: np.ndarray,
) -> GateDecision:
    """Judge holding the capsule at a pose from the configuration ``q_rad``, the capsule
    placed there (a planner's question: nothing is committed, and the rule's "raises w"
    exception does not apply, there being no current target to compare with)."""
    position_m = np.asarray(position_m, dtype=float)
    basis = GateBasis(np.asarray(q_rad, dtype=float), position_m, math.nan)
    return judge_target(predictor, limits, basis, position_m, heading, may_raise=False)


def check_delta(
    limits: GateLimits, kind: JogKind, delta: np.ndarray
) -> tuple[GateCode, str] | None:
    """Why a jog's delta is refused before any prediction (shape, NaN, size), else None."""
    delta = np.asarray(delta, dtype=float)
    if delta.shape != (3,):
        return GateCode.NON_FINITE, "delta must be a 3-vector"
    if not np.isfinite(delta).all():
        return GateCode.NON_FINITE, "delta contains NaN or infinity"
    size = float(np.linalg.norm(delta))
    if kind is JogKind.POSITION and size > limits.max_position_step_m:
        return GateCode.OVERSIZED, (
            f"position jog of {size * 1e3:.1f} mm exceeds {limits.max_position_step_m * 1e3:.0f} mm"
        )
    if kind is JogKind.HEADING and size > limits.max_heading_step_rad:
        return GateCode.OVERSIZED, (
            f"heading jog of {math.degrees(size):.1f}° exceeds "
            f"{math.degrees(limits.max_heading_step_rad):.0f}°"
        )
    return None


def judge_jog(
    predictor: Predictor,
    limits: GateLimits,
    basis: GateBasis,
    target_m: np.ndarray,
    heading: np.ndarray,
    kind: JogKind,
    frame: JogFrame,
    delta: np.ndarray,
    *,
    w_now: float | None = None,
    violation: bool = False,
) -> GateDecision:
    """Judge a jog of the current target; see :func:`judge_target`."""
    if (bad := check_delta(limits, kind, delta)) is not None:
        return _refuse(bad[0], bad[1], w_now, basis.w_hold)
    new_p, new_h = jogged_target(
        kind, frame, np.asarray(delta, float), np.asarray(target_m, float), np.asarray(heading)
    )
    return judge_target(predictor, limits, basis, new_p, new_h, w_now=w_now, violation=violation)


# --------------------------------------------------------------------------------------------
# The current target's prediction, and the watchdog
# --------------------------------------------------------------------------------------------


class HoldPlan:
    """The current target's predicted way, dated: where the prediction has the arm now."""

    def __init__(self, prediction: PathPrediction, t0_s: float, period_s: float) -> None:
        self.prediction = prediction
        self.t0_s = t0_s
        self.period_s = period_s

    @property
    def w_hold(self) -> float:
        return self.prediction.w

    def basis(self, t_s: float) -> GateBasis:
        """The basis of a motion judged at ``t_s``: the predicted state that many periods on."""
        k = int(math.floor((t_s - self.t0_s) / self.period_s + 1e-6))
        k = min(max(k, 0), self.prediction.ticks)
        return GateBasis(
            self.prediction.q_path_rad[k].copy(),
            self.prediction.p_path_m[k].copy(),
            self.prediction.w,
        )

    def settled(self, t_s: float) -> bool:
        """Whether the predicted way has ended by ``t_s``."""
        return t_s - self.t0_s >= self.prediction.ticks * self.period_s - 1e-9


class Watchdog:
    """Realized w below the threshold for longer than a delay: a violation, until w is back."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self.active = False
        self._below_since: float | None = None

    def reset(self) -> None:
        self.active = False
        self._below_since = None

    def update(self, t_s: float, w: float, threshold: float) -> GateNotice | None:
        """Feed the realized w at ``t_s``; the notice when the violation starts or clears."""
        if w >= threshold:
            self._below_since = None
            if self.active:
                self.active = False
                return GateNotice(
                    NoticeKind.GATE_CLEARED,
                    t_s,
                    f"realized w {w:.2f} is back above the threshold {threshold:.2f}",
                    w,
                )
            return None
        if self._below_since is None:
            self._below_since = t_s
        if not self.active and t_s - self._below_since > self.delay_s:
            self.active = True
            return GateNotice(
                NoticeKind.GATE_VIOLATION,
                t_s,
                f"realized w {w:.2f} has stayed below the threshold {threshold:.2f} for more "
                f"than {self.delay_s:g} s: the target is frozen; only motions that raise w, "
                "and reset, are accepted",
                w,
            )
        return None


# --------------------------------------------------------------------------------------------
# Whole plans: a preset's reference, reset's way home
# --------------------------------------------------------------------------------------------


def check_reference(
    predictor: Predictor,
    limits: GateLimits,
    basis: GateBasis,
    reference,
    duration_s: float,
) -> tuple[GateDecision, GateDecision | None]:
    """Judge a whole timed reference before it starts (a preset).

    ``reference(t_s)`` gives the wanted position and heading (``.position_m``, ``.heading``).
    The reference is predicted every :attr:`GateLimits.preset_sample_s` or less of its
    timeline, each sample from the previous one's holding configuration, the first from
    ``basis`` (so the way to the start is covered too); the rule's exception does not apply.

    Returns:
        (verdict, first): ``verdict`` refuses with the time, position and w of the first
        offending sample, or accepts; ``first`` is the decision for the sample at t = 0 (the
        target the preset starts with), None when that one is refused.
    """
    n = max(1, math.ceil(duration_s / limits.preset_sample_s - 1e-9))
    first: GateDecision | None = None
    w_min, t_min = math.inf, 0.0
    for i in range(n + 1):
        t = min(duration_s, i * duration_s / n)
        ref = reference(t)
        d = judge_target(predictor, limits, basis, ref.position_m, ref.heading, may_raise=False)
        if not d.accepted:
            mm = np.round(np.asarray(ref.position_m) * 1e3, 1).tolist()
            w_text = "" if d.w_gate is None else f", w {d.w_gate:.2f}"
            reason = f"at t = {t:.1f} s of the preset (position {mm} mm{w_text}): {d.reason}"
            return replace_reason(d, reason), first
        if i == 0:
            first = d
        if d.w_gate is not None and d.w_gate < w_min:
            w_min, t_min = d.w_gate, t
        basis = GateBasis(d.prediction.q_rad, np.asarray(ref.position_m, float), d.w_predicted)
    assert first is not None
    summary = GateDecision(
        True,
        GateCode.OK,
        f"lowest predicted w {w_min:.2f} at t = {t_min:.1f} s",
        first.w_now,
        first.w_predicted,
        first.target_position_m,
        first.target_heading,
        first.q_predicted_rad,
        w_min,
        first.w_hold,
        first.prediction,
    )
    return summary, first


def replace_reason(decision: GateDecision, reason: str) -> GateDecision:
    """The same decision with another reason."""
    return replace(decision, reason=reason)


def plan_route(
    predictor: Predictor,
    limits: GateLimits,
    basis: GateBasis,
    start_position_m: np.ndarray,
    start_heading: np.ndarray,
    goal_position_m: np.ndarray,
    goal_heading: np.ndarray,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[GateDecision]]:
    """A gated way to a goal pose (reset's way home): legs the gate accepts one after the
    other, each predicted from the previous one's holding configuration.

    Tried in order: straight there; the heading first (at the start position), then the
    position; the position first, then the heading. The first route whose every leg passes is
    returned with its decisions; ``([], [refusal])`` when none does.
    """
    p0, h0 = np.asarray(start_position_m, float), np.asarray(start_heading, float)
    p1, h1 = np.asarray(goal_position_m, float), np.asarray(goal_heading, float)
    routes = [[(p1, h1)], [(p0, h1), (p1, h1)], [(p1, h0), (p1, h1)]]
    last: GateDecision | None = None
    for legs in routes:
        b = basis
        decisions = []
        for p, h in legs:
            d = judge_target(predictor, limits, b, p, h)
            if not d.accepted:
                last = d
                break
            decisions.append(d)
            b = GateBasis(d.prediction.q_rad, p, d.w_predicted)
        else:
            return legs, decisions
    assert last is not None
    return [], [last]
