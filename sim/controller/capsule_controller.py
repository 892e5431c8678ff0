"""The paper's controller (sec. 2.2 and 3, Fig. 9): PID on position, open-loop heading, and the
constrained least-squares joint step (20)–(22) that keeps force control and gives up heading.

One control tick:
    1. Linearize at the joint angles q and the *estimated* capsule position p̂_c (J_FA, eq. 13).
    2. PID on the position error with a gravity-compensating feed-forward gives the wanted
       total force f_d (zero when holding still: the magnet then cancels the apparent weight);
       δf_d = f_d − F_f(p̂_c, q), the change the arm must make.
    3. δh_d: the rotation from the heading estimated with eq. (7) to the wanted heading, capped.
       With a measured heading (a 5-DOF localizer) the wanted field heading is the target
       corrected by the PI law of :mod:`sim.controller.heading_loop` on the error between the
       target and the *estimated* heading (closed-loop heading); without one, the target
       (the paper's open loop).
    4. Solve min ‖∂h/∂q δq − δh_d‖ s.t. ∂f/∂q δq = δf_d, ‖W δq‖ ≤ r·T (eqs. 20–22) via
       :func:`solve_step` on v = W δq, force rows scaled by 1/‖f_m‖ (eq. 16) for conditioning.
    5. Enforce joint speed and position limits on δq.

w = sqrt(det(B Bᵀ)) (eq. 34) is reported on the nondimensional B: the force rows of J̃_FA
(eq. 18, rows divided by ‖f_m‖, no W), so its scale does not depend on the weights chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.system import SystemJacobians, system_jacobians
from sim.controller.heading_loop import HeadingLoop, HeadingLoopGains
from sim.controller.lsq import (
    StepSolution,
    StepStatus,
    singularity_metric,
    solve_step,
    solve_step_unchecked,
)
from sim.controller.transients import ReferenceTransients
from sim.errors import OutOfRangeError, ShapeError
from sim.params import Params

__all__ = [
    "CapsuleController",
    "ControllerConfig",
    "ControlStep",
    "constrained_joint_step",
    "StepSolution",
    "StepStatus",
    "heading_step",
    "singularity_metric",
    "solve_step",
]


#: Heading correction left undone in one tick beyond which heading counts as given up [rad].
HEADING_GIVEN_UP_RAD = math.radians(1.0)


#: The settings of :class:`ControllerConfig` that None switches off (the paper's behaviour).
_OPTIONAL_SETTINGS = ("kd_transient_n_s_m", "heading_damping_moving")


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and limits of the controller (SI units).

    Attributes:
        control_rate_hz: Arm update rate (the paper's arm: 25 Hz).
        kp_n_m, ki_n_m_s, kd_n_s_m: PID gains on the position error [N/m, N/(m·s), N·s/m].
            Kd near critical damping of the capsule's mass (≈ 2.3 g with added mass): the
            EKF's velocity reacts to the modelled force within a tick, so a large Kd closes a
            fast loop arm → force → velocity → arm that chatters.
        derivative_filter_s: Time constant of a first-order low-pass on the estimated velocity
            in the D term [s] (0 = none): it keeps localization noise out of the arm.
        max_error_m: The proportional term sees the position error clipped to this length
            [m]: a far target is approached at a bounded force, not flung at.
        max_force_n: Bound on ‖f_d‖, the total force the PID asks for [N] (the paper's
            force-pose maps use 0.3 mN).
        integral_limit_n: Anti-windup bound on the integral term's force [N].
        weights: Diagonal of W in ‖W δq‖ ≤ r (eq. 22): one per joint, or one weight shared by
            every joint (all equal: the default's six ones fit any arm; see :func:`joint_weights`).
        r_rad_s: The bound r as a rate: each tick allows ‖W δq‖ ≤ r / rate [rad]. The paper
            used 60°/s on its MH5; on the UR5 here 90°/s (half the UR5's joint speed limit)
            halves the tracking error and the time heading is given up (measured on the
            raster, RCM and heading maneuvers), so it is the default. The singular-case
            experiments (Fig. 14–15) use the paper's 60°/s.
        max_force_change_n: Cap on ‖δf_d‖ per tick [N]: keeps the step in the linear regime.
        max_heading_step_rad: Cap on ‖δh_d‖ per tick [rad].
        joint_margin_rad: Joints stop this far from their position limits [rad].
        heading_damping: λ of the damped heading cost ‖A v − b‖² + λ ‖v‖² (see
            :func:`sim.controller.lsq.solve_step`; 0 = the paper's exact minimization). The
            heading is reached through the null space of the force rows, which at the hover
            moves it by only ≈ 0.15 rad per rad of joint motion; undamped, the step cancels
            every heading change that the noisy force corrections cause, and the wrist then
            moves at the bound r all the time (≈ 57°/s RMS at 0.5 mm noise). λ = 0.3 cuts
            that to ≈ 15°/s with the same position error, for ≈ 0.5–1° more heading error
            (measured on the hover and the experiments).
        heading_loop: Gains of the closed-loop heading law (used only when the step is given a
            heading estimate; :mod:`sim.controller.heading_loop`).
        kd_transient_n_s_m: Kd for a while after the reference's velocity steps (a path's
            corner, a preset's start or end) [N·s/m]; None = ``kd_n_s_m`` throughout (the
            paper). :mod:`sim.controller.transients` says when.
        heading_damping_moving: λ while the heading target turns, in closed-loop heading only
            (the open-loop step keeps no state: the gate iterates it); None = ``heading_damping``
            throughout. :mod:`sim.controller.transients` says when.
    """

    control_rate_hz: float = 25.0
    kp_n_m: float = 0.02
    ki_n_m_s: float = 0.005
    kd_n_s_m: float = 0.01
    derivative_filter_s: float = 0.15
    max_error_m: float = 0.005
    max_force_n: float = 0.3e-3
    integral_limit_n: float = 0.3e-3
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    r_rad_s: float = math.radians(90.0)
    max_force_change_n: float = 0.25e-3
    max_heading_step_rad: float = math.radians(2.0)
    joint_margin_rad: float = 0.02
    heading_damping: float = 0.3
    heading_loop: HeadingLoopGains = field(default_factory=HeadingLoopGains)
    kd_transient_n_s_m: float | None = None
    heading_damping_moving: float | None = None

    def __post_init__(self) -> None:
        for name in ("control_rate_hz", "r_rad_s", "max_force_change_n", "max_heading_step_rad"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise OutOfRangeError(name, value, "a positive finite number")
        for name in (
            "kp_n_m",
            "ki_n_m_s",
            "kd_n_s_m",
            "derivative_filter_s",
            "max_error_m",
            "max_force_n",
            "integral_limit_n",
            "joint_margin_rad",
            "heading_damping",
            *_OPTIONAL_SETTINGS,
        ):
            value = getattr(self, name)
            if value is None and name in _OPTIONAL_SETTINGS:
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise OutOfRangeError(name, value, "a non-negative finite number")
        w = np.asarray(self.weights, dtype=float)
        if w.ndim != 1 or w.size == 0 or not np.isfinite(w).all() or (w <= 0).any():
            raise OutOfRangeError("weights", self.weights, "positive finite weights")
        if not isinstance(self.heading_loop, HeadingLoopGains):
            raise OutOfRangeError("heading_loop", self.heading_loop, "a HeadingLoopGains")

    @property
    def period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    def with_heading_damping(self, damping: float) -> ControllerConfig:
        """This config with λ = ``damping`` throughout, while the heading target turns too: a
        λ chosen for a run or by an operator is the one the step uses."""
        return replace(self, heading_damping=damping, heading_damping_moving=damping)

    @property
    def r_step_rad(self) -> float:
        """The bound r of eq. (22) for one tick [rad]."""
        return self.r_rad_s / self.control_rate_hz


@dataclass(frozen=True)
class ControlStep:
    """What one tick decided, for logs, the UI and the gate.

    Attributes:
        q_command_rad: q + δq, the joint command sent to the arm [rad].
        dq_rad: δq [rad].
        w: sqrt(det(B Bᵀ)) on the nondimensional force rows at q (before the step).
        heading_sacrificed: Heading was given up to keep force control: the force change could
            not be met within the bound (or B lost rank), so heading was ignored; or the bound
            cut the heading correction and left more than ``HEADING_GIVEN_UP_RAD`` of it undone
            this tick. (The solver's own flag is raised whenever the bound is active at all,
            which with localization noise is most ticks: too often to tell an operator.)
        status: The solver's status.
        force_model_n: Modelled total force at (p̂_c, q) [N].
        force_wanted_n: f_d, the PID's total force [N].
        heading_model: Heading estimated with eq. (7) at (p̂_c, q).
        force_residual_n: ‖∂f/∂q δq − δf_d‖ after limits [N].
        heading_residual_rad: ‖∂h/∂q δq − δh_d‖ after limits.
        limited: Joint speed or position limits cut the step.
        heading_reference: The field heading the step aimed at: the target (open loop) or the
            target corrected by the heading loop (closed loop).
        heading_error_estimate_rad: Angle from the estimated heading to the target [rad] in
            closed loop; None in open loop (no heading measured).
    """

    q_command_rad: np.ndarray
    dq_rad: np.ndarray
    w: float
    heading_sacrificed: bool
    status: StepStatus
    force_model_n: np.ndarray
    force_wanted_n: np.ndarray
    heading_model: np.ndarray
    force_residual_n: float
    heading_residual_rad: float
    limited: bool
    heading_reference: np.ndarray | None = None
    heading_error_estimate_rad: float | None = None


def joint_weights(weights: tuple[float, ...], n_joints: int) -> np.ndarray:
    """The diagonal of W for an arm of ``n_joints``: ``weights`` itself when it has one entry
    per joint, its value on every joint when all its entries are equal (a uniform weighting,
    such as the default, fits any arm), else :class:`ShapeError`."""
    w = np.asarray(weights, dtype=float)
    if w.size == n_joints:
        return w
    if w.size and bool(np.all(w == w[0])):
        return np.full(n_joints, w[0])
    raise ShapeError("weights", weights, f"{n_joints} weights, one per joint of the arm")


def _norm(v: np.ndarray) -> float:
    # np.linalg.norm costs ~4 µs on a 3-vector; this ~0.5 µs.
    return math.sqrt(float(v @ v))


def heading_step(current: np.ndarray, wanted: np.ndarray, max_step_rad: float) -> np.ndarray:
    """Tangent vector at ``current`` toward ``wanted`` with length min(angle, max_step) [rad]."""
    c0, c1, c2 = current.tolist()
    w0, w1, w2 = wanted.tolist()
    cos = min(1.0, max(-1.0, c0 * w0 + c1 * w1 + c2 * w2))
    t0, t1, t2 = w0 - cos * c0, w1 - cos * c1, w2 - cos * c2
    t_norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    angle = math.atan2(t_norm, cos)
    if t_norm < 1e-12:
        if cos > 0:
            return np.zeros(3)
        # Opposite headings: any tangent direction; pick one deterministically.
        helper = np.array([1.0, 0.0, 0.0]) if abs(c0) < 0.9 else np.array([0.0, 1.0, 0.0])
        t0, t1, t2 = np.cross(current, helper).tolist()
        t_norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    k = min(angle, max_step_rad) / t_norm
    return np.array((t0 * k, t1 * k, t2 * k))


def constrained_joint_step(
    jac: SystemJacobians,
    delta_f_n: np.ndarray,
    delta_h: np.ndarray,
    w_inv: np.ndarray,
    r_step_rad: float,
    locked: np.ndarray | None = None,
    damping: float = 0.0,
) -> tuple[np.ndarray, StepSolution]:
    """δq solving (20)–(22) for one linearization; joints in ``locked`` do not move.

    ``damping``: λ of the damped heading cost (:attr:`ControllerConfig.heading_damping`).

    Works on v = W δq: A = ∂h/∂q W⁻¹, B = (∂f/∂q / ‖f_m‖) W⁻¹, c = δf_d / ‖f_m‖, b = δh_d.
    Scaling the force rows leaves the solution unchanged and makes B nondimensional.
    """
    scale = 1.0 / jac.f_m_norm_n
    cols = w_inv if locked is None else w_inv * (~locked)
    a = jac.j_fa[3:] * cols
    b = jac.j_fa[:3] * (scale * cols)
    c = delta_f_n * scale
    # The inputs are products of checked Jacobians and vectors built here: skip the checks.
    sol = solve_step_unchecked(a, b, delta_h, c, r_step_rad, damping=damping)
    return sol.v * cols, sol


class CapsuleController:
    """PID + constrained least-squares controller of Fig. 9, one :meth:`step` per control tick."""

    def __init__(self, arm: ArmMagnet, params: Params, config: ControllerConfig | None = None):
        self.arm = arm
        self.params = params
        self.config = config or ControllerConfig()
        self._integral_n = np.zeros(3)
        self._v_filtered = np.zeros(3)
        self._heading_loop = HeadingLoop(self.config.heading_loop)
        self._transients = ReferenceTransients()
        self._heading_given_up = False
        self._f_w = params.capsule.apparent_weight_vector_n
        self._derive_from_config()

    def _derive_from_config(self) -> None:
        cfg = self.config
        self._heading_loop.gains = cfg.heading_loop
        self._w_inv = 1.0 / joint_weights(cfg.weights, self.arm.n_joints)
        self._unweighted = bool(np.all(self._w_inv == 1.0))
        # The limits _limit enforces, as floats: [rad] with the margin, [rad] per tick.
        margin = cfg.joint_margin_rad
        self._q_lo = (self.arm.q_lower_rad + margin).tolist()
        self._q_hi = (self.arm.q_upper_rad - margin).tolist()
        self._dq_cap = (self.arm.qd_max_rad_s * cfg.period_s).tolist()

    @property
    def joint_weights(self) -> np.ndarray:
        """The diagonal of W on this arm's joints (:func:`joint_weights` of the config's)."""
        return 1.0 / self._w_inv

    def step_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The live limits :meth:`joint_step` enforces, for a compiled copy of the step
        (:mod:`sim.gate_kernel`, bound to it by a test): (W⁻¹ diagonal, lower and upper joint
        limits with the margin [rad], the largest joint step per tick [rad])."""
        return (
            self._w_inv.copy(),
            np.array(self._q_lo),
            np.array(self._q_hi),
            np.array(self._dq_cap),
        )

    def reconfigure(self, **changes: object) -> None:
        """Replace some settings (validated); the integral state is kept."""
        self.config = replace(self.config, **changes)
        self._derive_from_config()

    def reset(self) -> None:
        """Forget the integral and filter states (new session, after e-stop)."""
        self._integral_n = np.zeros(3)
        self._v_filtered = np.zeros(3)
        self._heading_loop.reset()
        self._transients.reset()
        self._heading_given_up = False

    @property
    def heading_loop(self) -> HeadingLoop:
        """The closed-loop heading law and its integral state."""
        return self._heading_loop

    def wanted_force(
        self,
        p_est_m: np.ndarray,
        v_est_m_s: np.ndarray,
        p_target_m: np.ndarray,
        integrate: bool,
        v_target_m_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """f_d of the PID [N]: total force wanted on the capsule (zero = hover).

        The D term acts on the velocity error against the reference's velocity when a moving
        reference gives one (a preset): without it, Kd·v alone would hold a moving capsule
        back by Kd·v / Kp (4 mm at 8 mm/s with the default gains). Its gain is
        ``kd_transient_n_s_m`` for a while after that velocity steps, when one is set. Call it
        once per tick: it advances that timer.
        """
        cfg = self.config
        kd = cfg.kd_n_s_m
        if self._transients.velocity_step(v_target_m_s, cfg.period_s):
            kd = kd if cfg.kd_transient_n_s_m is None else cfg.kd_transient_n_s_m
        err = p_target_m - p_est_m
        if integrate and cfg.ki_n_m_s > 0:
            self._integral_n = self._integral_n + cfg.ki_n_m_s * err * cfg.period_s
            norm = _norm(self._integral_n)
            if norm > cfg.integral_limit_n:
                self._integral_n *= cfg.integral_limit_n / norm
        # Derivative on the estimated velocity (not on the error): no kick when the target jumps.
        if cfg.derivative_filter_s > 0:
            alpha = cfg.period_s / (cfg.derivative_filter_s + cfg.period_s)
            self._v_filtered = self._v_filtered + alpha * (v_est_m_s - self._v_filtered)
        else:
            self._v_filtered = np.asarray(v_est_m_s, dtype=float)
        e_norm = _norm(err)
        e_p = err * (cfg.max_error_m / e_norm) if e_norm > cfg.max_error_m else err
        f = cfg.kp_n_m * e_p + self._integral_n - kd * self._v_filtered
        f = f if v_target_m_s is None else f + kd * v_target_m_s
        f_norm = _norm(f)
        return f * (cfg.max_force_n / f_norm) if f_norm > cfg.max_force_n else f

    def step(
        self,
        q_rad: np.ndarray,
        p_est_m: np.ndarray,
        v_est_m_s: np.ndarray,
        p_target_m: np.ndarray,
        h_target: np.ndarray,
        *,
        integrate: bool = True,
        v_target_m_s: np.ndarray | None = None,
        heading_estimate: np.ndarray | None = None,
    ) -> ControlStep:
        """One control tick; see the module docstring. ``v_target_m_s``: the reference's
        velocity [m/s] when it moves (feed-forward on the D term). ``heading_estimate``: the
        filtered measured heading (unit vector) for closed-loop heading; None = open loop."""
        for name, vec in (
            ("p_est_m", p_est_m),
            ("v_est_m_s", v_est_m_s),
            ("p_target_m", p_target_m),
        ):
            if np.shape(vec) != (3,):
                raise ShapeError(name, vec, "a 3-vector")
        jac = system_jacobians(self.arm, self.params, q_rad, p_est_m)
        f_wanted = self.wanted_force(p_est_m, v_est_m_s, p_target_m, integrate, v_target_m_s)
        step = self.joint_step(
            q_rad, jac, f_wanted, h_target, heading_estimate=heading_estimate, integrate=integrate
        )
        self._heading_given_up = step.heading_sacrificed
        return step

    def joint_step(
        self,
        q_rad: np.ndarray,
        jac: SystemJacobians,
        f_wanted_n: np.ndarray,
        h_target: np.ndarray,
        *,
        heading_estimate: np.ndarray | None = None,
        integrate: bool = True,
    ) -> ControlStep:
        """Steps 2–5 of a tick for a wanted total force ``f_wanted_n`` [N] at the
        linearization ``jac`` (at ``q_rad``): the joint step with the live settings (W, r, λ,
        the caps on δf_d and δh_d, joint locking, speed limits). Open loop (no
        ``heading_estimate``) it reads and writes no state but the settings, so the gate
        iterates it to predict where the controller goes (:mod:`sim.gate`); closed loop it
        advances the heading law's integral (when ``integrate``) and the heading target's
        motion timer (``heading_damping_moving``)."""
        cfg = self.config
        f_model = jac.f_m_n + self._f_w
        h_model = jac.h_hat
        f_wanted = f_wanted_n
        delta_f = f_wanted - f_model
        df_norm = math.sqrt(float(delta_f @ delta_f))
        if df_norm > cfg.max_force_change_n:
            delta_f *= cfg.max_force_change_n / df_norm
        h_ref, heading_error = h_target, None
        damping = cfg.heading_damping
        if heading_estimate is not None:
            if np.shape(heading_estimate) != (3,):
                raise ShapeError("heading_estimate", heading_estimate, "a unit 3-vector")
            h_ref, heading_error = self._heading_loop.reference(
                np.asarray(heading_estimate, dtype=float),
                np.asarray(h_target, dtype=float),
                cfg.period_s,
                integrate and not self._heading_given_up,
            )
            moving = self._transients.heading_moving(h_target, cfg.period_s)
            if moving and cfg.heading_damping_moving is not None:
                damping = cfg.heading_damping_moving
        delta_h = heading_step(h_model, h_ref, cfg.max_heading_step_rad)
        dq, sol = constrained_joint_step(
            jac, delta_f, delta_h, self._w_inv, cfg.r_step_rad, damping=damping
        )
        # w is defined on the unweighted B; with W = I the solver's SVD of B already gives it.
        w = (
            float(np.prod(sol.b_singular_values))
            if self._unweighted
            else singularity_metric(jac.j_fa_nondim[:3])
        )
        dq, limited = self._limit(q_rad, dq, jac, delta_f, delta_h, damping)
        heading_residual = _norm(jac.j_fa[3:] @ dq - delta_h)
        sacrificed = sol.status in (StepStatus.INFEASIBLE_BALL, StepStatus.RANK_DEFICIENT) or (
            sol.heading_sacrificed and heading_residual > HEADING_GIVEN_UP_RAD
        )
        return ControlStep(
            q_command_rad=np.asarray(q_rad) + dq,
            dq_rad=dq,
            w=w,
            heading_sacrificed=sacrificed,
            status=sol.status,
            force_model_n=f_model,
            force_wanted_n=f_wanted,
            heading_model=h_model,
            force_residual_n=_norm(jac.j_fa[:3] @ dq - delta_f),
            heading_residual_rad=heading_residual,
            limited=limited,
            heading_reference=h_ref,
            heading_error_estimate_rad=heading_error,
        )

    def _limit(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        jac: SystemJacobians,
        delta_f: np.ndarray,
        delta_h: np.ndarray,
        damping: float,
    ) -> tuple[np.ndarray, bool]:
        """Keep joints inside their limits (lock those that would cross, re-solve) and speeds."""
        limited = False
        q_list, dq_list = q.tolist(), dq.tolist()
        crossing = [
            (qi + di < lo and di < 0.0) or (qi + di > hi and di > 0.0)
            for qi, di, lo, hi in zip(q_list, dq_list, self._q_lo, self._q_hi, strict=True)
        ]
        if any(crossing):
            limited = True
            dq, _ = constrained_joint_step(
                jac,
                delta_f,
                delta_h,
                self._w_inv,
                self.config.r_step_rad,
                locked=np.array(crossing),
                damping=damping,
            )
            lo, hi = np.array(self._q_lo), np.array(self._q_hi)
            dq = np.clip(q + dq, np.minimum(lo, q), np.maximum(hi, q)) - q
            dq_list = dq.tolist()
        ratio = max(abs(di) / cap for di, cap in zip(dq_list, self._dq_cap, strict=True))
        if ratio > 1.0:
            limited = True
            dq = dq / ratio
        return dq, limited
