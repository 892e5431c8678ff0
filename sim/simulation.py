"""The closed loop of Fig. 9 in simulation: plant, arm servo, localization, EKF, controller.

One :meth:`Simulation.step_control` advances one control period (40 ms at 25 Hz), or
:meth:`Simulation.advance` part of one (to observe the plant within it): the plant
integrates at its rate (1 kHz) while the servo moves the arm toward the last joint command and
the sensor samples the capsule; measurements are fused by the EKF as they are delivered; then
the controller computes the next joint command from the estimate. The controller sees only
what a real one would: joint angles, and localized positions through the EKF. With heading
sensing (a 5-DOF localizer, ``SensorConfig.heading_sensing``) the measured headings go through
:class:`sim.estimation.heading_filter.HeadingFilter` and the controller closes the heading loop
on its estimate, with the position loop's closed-loop tuning (:mod:`sim.controller.tuning`);
without it heading is open loop, as in the paper.

Safety handled here (the backend adds leases, floods and the wire): e-stop holds the arm until
:meth:`reset`; localization loss (no accepted measurement for ``localization_timeout_s``) holds
the arm until measurements return; every new target goes through :mod:`sim.gate`, on its one
rule: jogs and targets, a preset's whole reference before it starts and each of its reference
steps while it runs, and reset's way home. The gate's watchdog watches the realized w.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.servo import JointServo
from sim.controller.capsule_controller import CapsuleController, ControllerConfig, ControlStep
from sim.controller.tuning import tuned_for
from sim.errors import InvalidInputError, OutOfRangeError
from sim.estimation.ekf import CapsuleEKF, EKFConfig
from sim.estimation.estimator_model import ModelAcceleration
from sim.estimation.heading_filter import HeadingFilter, HeadingModel
from sim.estimation.localization import LocalizationStatus, PositionSensor, SensorConfig
from sim.gate import (
    GateBasis,
    GateDecision,
    GateLimits,
    GateNotice,
    HoldPlan,
    JogFrame,
    JogKind,
    NoticeKind,
    Predictor,
    Watchdog,
    check_reference,
    judge_jog,
    judge_target,
    plan_route,
    w_at,
)
from sim.gate_kernel import CompiledPredictor
from sim.gate_memo import JogMemo
from sim.magnetics.dipole import aligned_heading
from sim.magnetics.dipole_fast import dipole_h
from sim.params import Params, load_params
from sim.plant.capsule import CapsulePlant
from sim.plant.fields import FieldModel, MagnetState, magnet_state, make_field
from sim.scenario.maneuvers import Maneuver
from sim.scenario.presets import PresetRunner, PresetState, hover_configuration
from sim.scene import Scene, SceneSetup, scene_setup
from sim.teleop import Fixture, SpeedLimits, TeleopStep, twist_to_world

DOWN = np.array([0.0, 0.0, -1.0])
#: Smallest heading noise σ the filter is told [rad]: an ideal sensor is fused as a 0.05° one.
HEADING_SIGMA_FLOOR_RAD = math.radians(0.05)


@dataclass(frozen=True)
class SimulationConfig:
    """Settings of a simulation run.

    Attributes:
        field_model: The truth field the plant feels (the controller always uses the dipole).
        sensor: Localization rate, noise, latency, dropouts.
        controller: Gains, W, r, control rate.
        gate: Thresholds of the command gate.
        localization_timeout_s: No accepted measurement for this long = localization lost [s].
        magnet_update_hz: Rate at which the plant sees the moving magnet's pose [Hz]. Poses
            between a tick's start and end are interpolated from one forward kinematics per
            tick: the arm moves < 1 mm per tick in normal operation.
        seed: Seed of every random stream (sensor noise and dropouts).
        scene: Where the capsule swims (:class:`sim.scene.Scene`): its walls for the plant, its
            workspace for the gate (unless ``gate.workspace`` is given), its home point.
        teleop: The speed limits of rate control (:meth:`Simulation.gate_twist`).
    """

    field_model: FieldModel = FieldModel.DISTORTED
    sensor: SensorConfig = field(default_factory=SensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    gate: GateLimits = field(default_factory=GateLimits)
    localization_timeout_s: float = 0.3
    magnet_update_hz: float = 125.0
    seed: int = 0
    scene: Scene = Scene.TANK
    teleop: SpeedLimits = field(default_factory=SpeedLimits)


@dataclass(frozen=True)
class Snapshot:
    """Everything an observer needs at ``t_s`` (SI units, world frame).

    Taken at the end of a control period or within one (:meth:`Simulation.advance`): the true
    capsule pose, joints, magnet pose and forces are those at ``t_s``; the estimate is the
    filter's latest (``estimate_t_s`` ≤ ``t_s``: it moves on as measurements are fused); ``w``
    and ``heading_sacrificed`` are the latest period end's (the controller runs there).
    """

    t_s: float
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    magnet_position_m: np.ndarray
    magnet_dipole: np.ndarray
    capsule_position_m: np.ndarray
    capsule_heading: np.ndarray
    capsule_orientation_wxyz: np.ndarray
    capsule_position_estimate_m: np.ndarray
    capsule_velocity_estimate_m_s: np.ndarray
    capsule_heading_estimate: np.ndarray
    estimate_t_s: float
    target_position_m: np.ndarray
    target_heading: np.ndarray
    w: float
    w_threshold: float
    heading_sacrificed: bool
    force_magnetic_n: np.ndarray
    force_weight_n: np.ndarray
    force_total_n: np.ndarray
    localization: LocalizationStatus
    localization_age_s: float
    estop: bool
    preset: str | None
    preset_state: PresetState
    preset_progress: float
    gate_violation: bool = False
    w_hold: float | None = None
    preset_reason: str | None = None


@dataclass(eq=False)
class _Tick:
    """The control period in progress: ``k`` of its ``n`` plant steps done since ``t0_s``.

    The magnet moves from ``start`` (its pose at step ``k_plan``) to ``end`` (its pose at the
    period's end), updated every ``every`` plant steps.
    """

    t0_s: float
    n: int
    every: int
    k: int = 0
    k_plan: int = 0
    start: MagnetState | None = None
    end: MagnetState | None = None
    moving: bool = False


class Simulation:
    """The whole system, stepped one control period at a time (or in parts of one)."""

    def __init__(
        self,
        params: Params | None = None,
        config: SimulationConfig | None = None,
        arm: ArmMagnet | None = None,
        setup: SceneSetup | None = None,
        *,
        compiled_gate: bool = True,
    ) -> None:
        """``setup``: the scene's walls, workspace and home, e.g. a generated phantom's
        (:func:`sim.scene.stomach_setup`); None = :func:`sim.scene.scene_setup` of
        ``config.scene``. ``compiled_gate``: False predicts with the Python reference
        (:func:`sim.gate.predict_path`, the same iteration, slower and with nothing to
        compile; the warm-up's loop part uses it to leave the gate's kernel to another
        process)."""
        self.params = params or load_params()
        self.config = config or SimulationConfig()
        self.arm = arm or ArmMagnet(self.params)
        gate = self.config.gate
        self.setup = setup or scene_setup(
            self.config.scene,
            self.params,
            tank_margin_m=gate.tank_margin_m,
            magnet_clearance_m=gate.magnet_clearance_m,
        )
        if gate.workspace is None:
            self.config = replace(self.config, gate=replace(gate, workspace=self.setup.workspace))
        if self.config.sensor.heading_sensing:  # the position loop's closed-loop profile
            ctl = tuned_for(self.config.controller, heading_sensing=True)
            self.config = replace(self.config, controller=ctl)
        self.plant = CapsulePlant(
            self.params, make_field(self.config.field_model, self.params), walls=self.setup.walls
        )
        self.sensor = PositionSensor(self.config.sensor, seed=self.config.seed)
        self.controller = CapsuleController(self.arm, self.params, self.config.controller)
        self._model = ModelAcceleration(self.params, self.plant.body)
        self._heading_model = HeadingModel.from_body(self.plant.body)
        self._q_hover = hover_configuration(self.arm, self.params)
        # The gate predicts with the controller itself, through the compiled loop.
        compiled = CompiledPredictor(self.arm, self.params) if compiled_gate else None
        self.predictor = Predictor(self.controller, compiled)
        self.jog_memo = JogMemo()
        """Jog judgements by their inputs: the preview's are reused by the jog that follows."""
        self.watchdog = Watchdog(self.config.gate.violation_delay_s)
        self.notices: list[GateNotice] = []
        """Decisions the gate took by itself since the caller last drained them."""
        self.teleop: TeleopStep | None = None
        """The latest period of rate control (:meth:`gate_twist`); None when no twist drives."""
        self._rebased: tuple[tuple, GateBasis] | None = None
        home = self._predict(self._q_hover, self.home_position_m, DOWN)
        self.w_home = home.w
        """The predicted w holding the home pose (the scene's home point, pointing down)."""
        self.restart()

    # -- lifecycle ------------------------------------------------------------------------------

    def restart(self, q_rad: np.ndarray | None = None) -> None:
        """Capsule resting on the wall below home (the tank's floor, the stomach's posterior
        wall), arm at the hover configuration."""
        cfg = self.config.controller
        q0 = self._q_hover if q_rad is None else self.arm.check_q(q_rad)
        self.servo = JointServo(self.arm, q0, cfg.period_s)
        self._magnet = magnet_state(self.arm, self.servo.q_rad, self.params.distortion)
        self.plant.field = make_field(self.config.field_model, self.params)
        p = self._magnet.position_m
        h0 = aligned_heading(self.setup.home_m - p, self._magnet.dipole)
        self.plant.reset(heading=h0)
        self.sensor.reset()
        self._tick: _Tick | None = None
        start = self.plant.state.position_m
        # Sub-steps of up to 25 ms: the capsule's dynamics are slow (magnetic stiffness and
        # drag give rates of a few rad/s), and one sub-step per measurement halves the cost.
        self.ekf = CapsuleEKF(
            start, t_s=0.0, position_std_m=0.005, config=EKFConfig(max_step_s=0.025)
        )
        self.heading_filter = HeadingFilter(h0, self._heading_model, t_s=0.0)
        self.controller.reset()
        self._t = 0.0
        self.preset: PresetRunner | None = None
        self.preset_reason: str | None = None
        self._route: list[tuple[np.ndarray, np.ndarray]] = []
        self.watchdog.reset()
        target = self.home_position_m
        self._commit(target, DOWN.copy(), self._predict(q0, target, DOWN))
        self.estop = False
        self.localization = LocalizationStatus.OK
        self.last_step: ControlStep | None = None
        self._w = w_at(self.arm, self.params, self.servo.q_rad, start)

    @property
    def t_s(self) -> float:
        return self._t

    @property
    def q_rad(self) -> np.ndarray:
        return self.servo.q_rad

    # -- operator commands ----------------------------------------------------------------------

    @property
    def home_position_m(self) -> np.ndarray:
        """The home pose's position: the scene's home point (the tank's centre, the stomach's
        body); its heading points down."""
        return np.asarray(self.setup.home_m, dtype=float)

    @property
    def w_threshold_max(self) -> float:
        """The highest threshold a client may set: the home pose's w with the margin."""
        return self.w_home * (1.0 - self.config.gate.ceiling_margin)

    @property
    def gate_violation(self) -> bool:
        """The watchdog's verdict: the realized w stayed below the threshold too long."""
        return self.watchdog.active

    @property
    def w_hold(self) -> float:
        """The predicted w of the current target's holding configuration (the gate's basis)."""
        return self._hold.w_hold

    def gate_basis(self, hold_still: bool = True) -> GateBasis:
        """What a motion judged now starts from: the current target's prediction, now, or the
        real arm and the capsule's estimate when the arm has left it (:class:`GateBasis`).
        ``hold_still`` False: the caller uses only where the way starts (a re-prediction of
        the target), so the rebased way of holding still is not predicted."""
        basis = self._hold.basis(self._t)
        q = self.servo.q_rad
        if float(np.abs(q - basis.q_rad).max()) > self.config.gate.rebase_rad:
            if not hold_still:
                return GateBasis(q.copy(), self.ekf.position_m.copy(), basis.w_hold)
            return self._rebased_basis(q, basis.w_hold)
        return basis

    def _rebased_basis(self, q: np.ndarray, w_hold: float) -> GateBasis:
        """The basis from the real arm and the capsule's estimate, with the way of holding the
        current target from there (its smallest w: :attr:`GateBasis.w_still_min`); predicted
        once per tick and target, however many motions the tick judges."""
        capsule = self.ekf.position_m
        key = (self._t, q.tobytes(), capsule.tobytes(), self.target_position_m.tobytes(),
               self.target_heading.tobytes(), w_hold)  # fmt: skip
        if self._rebased is None or self._rebased[0] != key:
            still = self.predictor.predict(
                self.config.gate, q, capsule, self.target_position_m, self.target_heading
            )
            basis = GateBasis(q.copy(), capsule.copy(), w_hold, still.w_min_along)
            self._rebased = (key, basis)
        return self._rebased[1]

    def _predict(self, q: np.ndarray, capsule_m: np.ndarray, heading: np.ndarray):
        return self.predictor.predict(self.config.gate, q, capsule_m, capsule_m, heading)

    def gate_jog(self, kind: JogKind, frame: JogFrame, delta: np.ndarray) -> GateDecision:
        """Judge a jog of the target on the gate's rule; apply it when accepted.

        Presets are the caller's business (the backend refuses jogs while one runs).
        """
        return self._apply(self.judge_jog(kind, frame, delta))

    def judge_jog(self, kind: JogKind, frame: JogFrame, delta: np.ndarray) -> GateDecision:
        """What :meth:`gate_jog` would answer now, without applying it (the gate preview).

        Memoized on all its inputs (:mod:`sim.gate_memo`): a jog the preview judged is
        answered without predicting again."""
        basis, delta = self.gate_basis(), np.asarray(delta, dtype=float)
        settings = (self.config, self.controller.config)
        key = JogMemo.key(
            settings, basis, self.target_position_m, self.target_heading, kind, frame, delta,
            self.gate_violation,
        )  # fmt: skip
        if (hit := self.jog_memo.get(key, settings, self._w)) is not None:
            return hit
        decision = judge_jog(
            self.predictor, self.config.gate, basis, self.target_position_m,
            self.target_heading, JogKind(kind), JogFrame(frame), delta,
            w_now=self._w, violation=self.gate_violation,
        )  # fmt: skip
        self.jog_memo.put(key, settings, decision)
        return decision

    def gate_target(self, position_m: np.ndarray, heading: np.ndarray) -> GateDecision:
        """Judge a new target pose; apply it when accepted."""
        return self._apply(self.judge_pose(position_m, heading))

    def judge_pose(self, position_m: np.ndarray, heading: np.ndarray) -> GateDecision:
        """What :meth:`gate_target` would answer now, without applying it."""
        return judge_target(
            self.predictor, self.config.gate, self.gate_basis(),
            np.asarray(position_m, dtype=float), np.asarray(heading, dtype=float),
            w_now=self._w, violation=self.gate_violation,
        )  # fmt: skip

    def gate_twist(self, frame: JogFrame, linear: np.ndarray, angular: np.ndarray) -> TeleopStep:
        """One control period of rate control: the twist's increment of the target (linear
        [m/s], angular [rad/s], in ``frame``: :func:`sim.teleop.twist_to_world`) through the
        gate's fixture (:class:`sim.teleop.Fixture`), applied as far as the gate accepts it.
        The step is kept in :attr:`teleop` for observers."""
        v, w = twist_to_world(JogFrame(frame), linear, angular, self.target_heading)
        fixture = Fixture(
            self.judge_pose, self.config.gate.workspace, self.config.teleop,
            self.config.controller.period_s,
        )  # fmt: skip
        step = fixture.step(v, w, self.target_position_m, self.target_heading)
        if step.decision is not None:
            self._apply(step.decision)
        self.teleop = step
        return step

    def end_twist(self) -> None:
        """Rate control stopped: the target holds where the last increment left it."""
        self.teleop = None

    def _apply(self, decision: GateDecision) -> GateDecision:
        if decision.accepted:
            self._route = []
            self._commit(decision.target_position_m, decision.target_heading, decision.prediction)
        return decision

    def _commit(self, position_m: np.ndarray, heading: np.ndarray, prediction) -> None:
        """Make a judged pose the target, its prediction the basis of the next judgement."""
        # Copies: a memoized judgement (sim.gate_memo) must not change with the target.
        self.target_position_m = np.array(position_m, dtype=float)
        self.target_heading = np.array(heading, dtype=float)
        self._hold = HoldPlan(prediction, self._t, self.config.controller.period_s)

    def _rehold(self) -> None:
        """Predict the current target again from where its prediction is now (settings
        changed: the controller's way there and its end may differ)."""
        b = self.gate_basis(hold_still=False)
        pred = self.predictor.predict(
            self.config.gate, b.q_rad, b.capsule_m, self.target_position_m, self.target_heading
        )
        self._hold = HoldPlan(pred, self._t, self.config.controller.period_s)

    def _weights(self) -> np.ndarray:
        if self.preset is not None and self.preset.maneuver.weights is not None:
            return np.asarray(self.preset.maneuver.weights)
        return np.asarray(self.config.controller.weights)

    def check_preset(self, maneuver: Maneuver) -> GateDecision:
        """Judge a maneuver's whole reference (with its weights) before it starts."""
        return self._check_preset(maneuver)[0]

    def _check_preset(self, maneuver: Maneuver):
        ctl = self.controller
        saved = ctl.config
        if maneuver.weights is not None:
            ctl.reconfigure(weights=maneuver.weights)
        try:
            return check_reference(
                self.predictor, self.config.gate, self.gate_basis(), maneuver.reference,
                maneuver.duration_s,
            )  # fmt: skip
        finally:
            ctl.config = saved
            ctl.reconfigure()

    def start_preset(self, maneuver: Maneuver) -> GateDecision:
        """Play a maneuver from now when the gate accepts its whole reference; its reference
        then replaces the target while it runs, each step gated (:meth:`step_control`)."""
        verdict, first = self._check_preset(maneuver)
        if not verdict.accepted:
            return verdict
        self._route = []
        self.preset = PresetRunner(maneuver, self._t)
        self.preset_reason = None
        if maneuver.weights is not None:
            self.controller.reconfigure(weights=maneuver.weights)
        self._commit(first.target_position_m, first.target_heading, first.prediction)
        return verdict

    def stop_preset(self) -> None:
        """Stop the preset and hold its last accepted reference step (the target)."""
        if self.preset is not None:
            self.preset = None
            self.preset_reason = None
            self.controller.reconfigure(weights=self.config.controller.weights)
            self._rehold()

    def set_estop(self) -> None:
        """Freeze the arm until :meth:`reset`."""
        self.estop = True
        self.servo.hold()
        if self._tick is not None:  # mid-period: the magnet stops where it is now
            self._plan_magnet()
        if self.preset is not None:
            self.preset.pause(self._t)

    def reset(self) -> GateDecision:
        """Clear an e-stop, stop any preset and go home on a gated way (:func:`plan_route`).

        The way is planned from where the arm and the capsule are now (the e-stop may have
        left the prediction behind). When no way home passes the gate, the capsule holds
        where it is estimated to be. Returns the decision on the first leg (or the refusal).
        """
        self.estop = False
        self.stop_preset()
        self.controller.reset()
        return self._route_home("reset")

    def go_home(self) -> GateDecision:
        """Stop any preset and go home on reset's gated way (:func:`plan_route`), keeping the
        controller's state: the auto-exam's way out of a pose no tour leaves (a re-plan there
        found nothing the gate accepts). Returns the decision on the first leg (or the
        refusal); :attr:`route_done` says when the way has ended."""
        self.stop_preset()
        return self._route_home("going home")

    @property
    def hold_settled(self) -> bool:
        """Whether the current target's predicted way has ended (the basis stays put)."""
        return self._hold.settled(self._t)

    @property
    def route_done(self) -> bool:
        """No leg of a way home is left and the last one's predicted way has ended."""
        return not self._route and self.hold_settled

    def _route_home(self, what: str) -> GateDecision:
        here = self.ekf.position_m.copy()
        heading = self.target_heading
        start = self.predictor.predict(self.config.gate, self.servo.q_rad, here, here, heading)
        self._commit(here, heading, start)
        legs, decisions = plan_route(
            self.predictor, self.config.gate, self.gate_basis(), here, heading,
            self.home_position_m, DOWN,
        )  # fmt: skip
        if not legs:
            self._route = []
            self.notices.append(
                GateNotice(
                    NoticeKind.ROUTE_ABANDONED,
                    self._t,
                    f"{what}: no gated way home, holding where the capsule is "
                    f"({decisions[0].reason})",
                    self._w,
                )
            )
            return decisions[0]
        first = decisions[0]
        self._commit(first.target_position_m, first.target_heading, first.prediction)
        self._route = legs[1:]
        return first

    def _advance_route(self) -> None:
        """The way home's next leg once the current one's predicted way has ended (gated
        again)."""
        if not self._route or not self.hold_settled:
            return
        p, h = self._route.pop(0)
        d = judge_target(self.predictor, self.config.gate, self.gate_basis(), p, h)
        if d.accepted:
            self._commit(p, h, d.prediction)
        else:
            self._route = []
            self.notices.append(
                GateNotice(NoticeKind.ROUTE_ABANDONED, self._t, f"way home: {d.reason}", self._w)
            )

    def _follow_reference(self) -> np.ndarray | None:
        """Gate the running preset's reference step; the reference's velocity when followed.

        A step the gate refuses pauses the preset (with the reason, and a notice) instead of
        being followed: the target stays at the last accepted step.
        """
        preset = self.preset
        ref = preset.reference(self._t)
        if preset.state is not PresetState.RUNNING:
            return None
        d = judge_target(
            self.predictor, self.config.gate, self.gate_basis(), ref.position_m, ref.heading,
            w_now=self._w, violation=self.gate_violation,
        )  # fmt: skip
        if not d.accepted:
            self._pause_preset(f"its next reference step was refused: {d.reason}")
            return None
        self._commit(ref.position_m, ref.heading, d.prediction)
        dt = self.plant.dt_s
        ahead = preset.maneuver.reference(preset.elapsed_s(self._t) + dt)
        return (ahead.position_m - ref.position_m) / dt

    def _pause_preset(self, reason: str) -> None:
        preset = self.preset
        if preset is None or preset.state is not PresetState.RUNNING:
            return
        preset.pause(self._t)
        self.preset_reason = f"preset {preset.name!r} paused: {reason}"
        self.notices.append(
            GateNotice(NoticeKind.PRESET_PAUSED, self._t, self.preset_reason, self._w)
        )

    def drain_notices(self) -> list[GateNotice]:
        """The gate's own decisions since the last call."""
        out, self.notices = self.notices, []
        return out

    def reconfigure(self, **changes: object) -> None:
        """Change settings at run time (validated by their dataclasses); state is kept."""
        sensor = changes.pop("sensor", None)
        controller = changes.pop("controller", None)
        gate = changes.pop("gate", None)
        if "scene" in changes and changes["scene"] != self.config.scene:
            raise InvalidInputError("scene", changes["scene"], f"{self.config.scene} (fixed)")
        new = replace(self.config, **changes)
        if sensor is not None:
            new = replace(new, sensor=sensor)
            self.sensor.reconfigure(sensor)
            if sensor.heading_sensing and not self.config.sensor.heading_sensing:
                # Switched on: start from the modelled heading, now (eq. 7).
                self.heading_filter.reset(self._model_heading(), t_s=self._t)
            if sensor.heading_sensing != self.config.sensor.heading_sensing:
                # The position loop's tuning follows the localizer (sim.controller.tuning).
                controller = tuned_for(controller or self.config.controller, sensor.heading_sensing)
        if controller is not None:
            new = replace(new, controller=controller)
            self.controller.config = controller
            self.controller.reconfigure()
        if gate is not None:
            if gate.workspace is None:  # the scene's workspace stays
                gate = replace(gate, workspace=self.config.gate.workspace)
            new = replace(new, gate=gate)
            self.watchdog.delay_s = gate.violation_delay_s
        if new.field_model != self.config.field_model:
            self.plant.field = make_field(new.field_model, self.params)
        self.config = new
        if controller is not None or gate is not None:
            self._rehold()

    # -- the loop -------------------------------------------------------------------------------

    def step_control(self) -> ControlStep | None:
        """Advance to the end of the control period in progress (a whole one when none is) and
        return the controller's decision there (None when holding)."""
        if self._tick is None:
            self._begin_tick()
        self._integrate(self._tick.n)
        return self._end_tick()

    def advance(self, n_steps: int) -> bool:
        """Advance at most ``n_steps`` plant steps, never past the end of the control period.

        The loop that publishes state calls this to sample the plant within a period: after it
        returns, :meth:`snapshot` is the true state at :attr:`t_s`. A period begins with the
        first call after the previous one ended and ends (the EKF catches up, the controller
        commands the servo) on the call that reaches its last plant step; commands may arrive
        between calls (an e-stop re-plans the magnet's motion over the rest of the period).
        Stepping with :meth:`advance` and :meth:`step_control` gives the same trajectory.

        Returns:
            True when this call ended the control period.

        Raises:
            OutOfRangeError: ``n_steps`` is not a positive integer.
        """
        if not (isinstance(n_steps, int | np.integer) and n_steps >= 1):
            raise OutOfRangeError("n_steps", n_steps, "a positive integer")
        if self._tick is None:
            self._begin_tick()
        tick = self._tick
        self._integrate(min(tick.k + int(n_steps), tick.n))
        if tick.k < tick.n:
            return False
        self._end_tick()
        return True

    @property
    def steps_per_period(self) -> int:
        """Plant steps in one control period."""
        return max(1, round(self.config.controller.period_s / self.plant.dt_s))

    @property
    def in_period(self) -> bool:
        """Whether a control period has begun and not ended (see :meth:`advance`)."""
        return self._tick is not None

    @property
    def steps_left(self) -> int:
        """Plant steps to the end of the control period in progress (a whole one if none is)."""
        tick = self._tick
        return self.steps_per_period if tick is None else tick.n - tick.k

    def _begin_tick(self) -> None:
        dt = self.plant.dt_s
        n = self.steps_per_period
        every = max(1, round(1.0 / (self.config.magnet_update_hz * dt)))
        self._tick = _Tick(t0_s=self._t, n=n, every=every)
        self._plan_magnet()

    def _plan_magnet(self) -> None:
        """The magnet's motion over the rest of the period: from where it is now to the pose
        the servo reaches at the period's end (one forward kinematics per plan)."""
        tick = self._tick
        tick.k_plan, tick.start = tick.k, self._magnet
        tick.moving = self.servo.moving
        remaining = (tick.n - tick.k) * self.plant.dt_s
        tick.end = (
            magnet_state(self.arm, self.servo.q_after(remaining), self.params.distortion)
            if tick.moving
            else self._magnet
        )

    def _integrate(self, k_stop: int) -> None:
        """Integrate the plant from the period's step ``tick.k`` to ``k_stop`` (≤ ``tick.n``)."""
        tick = self._tick
        dt = self.plant.dt_s
        n, every = tick.n, tick.every
        sensor = self.sensor
        k = tick.k
        # Integrate in batches between events (a magnet pose update, a sensor sample or a
        # delivery): the plant's per-call overhead then counts a few times a tick, not 40.
        while k < k_stop:
            steps = k_stop - k
            if tick.moving:
                steps = min(steps, every - k % every)
            gap = min(sensor.next_sample_s, sensor.next_delivery_s) - self._t
            if gap < math.inf:  # a sample or a delivery falls due: stop on its step
                steps = min(steps, max(1, math.ceil(gap / dt - 1e-6)) if gap > 0 else 1)
            self.plant.step(self._magnet, n_steps=steps)
            self.servo.advance(steps * dt)
            k += steps
            tick.k = k
            self._t = tick.t0_s + k * dt
            if tick.moving and k % every == 0:
                s = (k - tick.k_plan) / (n - tick.k_plan)
                self._magnet = MagnetState.between(tick.start, tick.end, s)
            if self._t + 1e-9 >= sensor.next_sample_s:
                heading = self.plant.heading if sensor.config.heading_sensing else None
                sensor.sample(self._t, self.plant.position_m, heading)
            for meas in sensor.deliver(self._t):
                self._fuse(meas)

    def _end_tick(self) -> ControlStep | None:
        cfg = self.config
        tick, self._tick = self._tick, None
        self._magnet = tick.end
        self._model.set_magnet(self._magnet.position_m, self._magnet.dipole)
        self.ekf.predict_to(self._t, self._model)
        heading_sensing = cfg.sensor.heading_sensing
        if heading_sensing:
            self.heading_filter.predict_to(self._t, self._model_field())
        lost = self.ekf.time_since_update_s > cfg.localization_timeout_s
        self.localization = LocalizationStatus.LOST if lost else LocalizationStatus.OK
        v_ref = None
        if self.preset is not None and not (self.estop or lost):
            v_ref = self._follow_reference()
        elif self._route and not (self.estop or lost):
            self._advance_route()
        if self.estop or lost:
            self.servo.hold()
            self.last_step = None
            self._w = w_at(self.arm, self.params, self.servo.q_rad, self.ekf.position_m)
            return None
        step = self.controller.step(
            self.servo.q_rad,
            self.ekf.position_m,
            self.ekf.velocity_m_s,
            self.target_position_m,
            self.target_heading,
            v_target_m_s=v_ref,
            heading_estimate=self.heading_filter.heading if heading_sensing else None,
        )
        self.servo.command(step.q_command_rad)
        self.last_step = step
        self._w = step.w
        self._watch(cfg.gate.w_threshold)
        return step

    def _watch(self, threshold: float) -> None:
        """Feed the watchdog the realized w; a violation freezes the target (a running
        preset pauses, reset's way home stops)."""
        notice = self.watchdog.update(self._t, self._w, threshold)
        if notice is None:
            return
        self.notices.append(notice)
        if notice.kind is NoticeKind.GATE_VIOLATION:
            self._route = []
            self._pause_preset("the realized w stayed below the threshold")

    def _fuse(self, meas) -> None:
        self._model.set_magnet(self._magnet.position_m, self._magnet.dipole)
        if meas.t_measured_s > self.ekf.t_s:
            self.ekf.predict_to(meas.t_measured_s, self._model)
        # An ideal sensor (σ = 0) is fused as a 50 µm one: the filter needs R > 0, and a tinier R
        # would gate out the honest model mismatch (actual vs aligned heading, drag).
        sigma = max(meas.noise_std_m, 5e-5)
        self.ekf.update(meas.position_m, sigma, t_measured_s=meas.t_measured_s)
        if meas.heading is not None and self.config.sensor.heading_sensing:
            hf = self.heading_filter
            if meas.t_measured_s > hf.t_s:
                hf.predict_to(meas.t_measured_s, self._model_field())
            # Likewise an ideal heading sensor is fused as a 0.05° one.
            sigma_h = max(meas.heading_noise_std_rad, HEADING_SIGMA_FLOOR_RAD)
            hf.update(meas.heading, sigma_h, t_measured_s=meas.t_measured_s)

    def _model_field(self) -> np.ndarray:
        """The controller's field model at the estimated capsule position: the point dipole at
        the magnet's current pose [A/m] (what the heading filter predicts with)."""
        r = self.ekf.position_m - self._magnet.position_m
        m = self.params.actuator.dipole_moment_a_m2 * self._magnet.dipole
        return np.array(dipole_h(*r.tolist(), *m.tolist()))

    def _model_heading(self) -> np.ndarray:
        """Eq. (7) at the estimated position: the field heading the paper's controller assumes."""
        return aligned_heading(self.ekf.position_m - self._magnet.position_m, self._magnet.dipole)

    @property
    def heading_estimate(self) -> np.ndarray:
        """The capsule heading the controller works with: the heading filter's with heading
        sensing, else the modelled field heading (eq. 7)."""
        if self.config.sensor.heading_sensing:
            return self.heading_filter.heading.copy()
        return self._model_heading()

    # -- observation ----------------------------------------------------------------------------

    @property
    def magnet(self) -> MagnetState:
        return self._magnet

    def snapshot(self) -> Snapshot:
        state = self.plant.state
        forces = self.plant.last_force_n
        est = self.ekf.position_m
        preset = self.preset
        return Snapshot(
            t_s=self._t,
            q_rad=self.servo.q_rad.copy(),
            qd_rad_s=self.servo.qd_rad_s.copy(),
            magnet_position_m=self._magnet.position_m.copy(),
            magnet_dipole=self._magnet.dipole.copy(),
            capsule_position_m=state.position_m,
            capsule_heading=state.heading,
            capsule_orientation_wxyz=state.orientation_wxyz,
            capsule_position_estimate_m=est.copy(),
            capsule_velocity_estimate_m_s=self.ekf.velocity_m_s.copy(),
            capsule_heading_estimate=self.heading_estimate,
            estimate_t_s=self.ekf.t_s,
            target_position_m=self.target_position_m.copy(),
            target_heading=self.target_heading.copy(),
            w=self._w,
            w_threshold=self.config.gate.w_threshold,
            heading_sacrificed=bool(self.last_step and self.last_step.heading_sacrificed),
            force_magnetic_n=forces.magnetic,
            force_weight_n=forces.apparent_weight,
            force_total_n=forces.magnetic + forces.apparent_weight,
            localization=self.localization,
            localization_age_s=self.ekf.time_since_update_s,
            estop=self.estop,
            preset=None if preset is None else preset.name,
            preset_state=PresetState.IDLE if preset is None else preset.state,
            preset_progress=0.0 if preset is None else preset.progress(self._t),
            gate_violation=self.gate_violation,
            w_hold=self.w_hold,
            preset_reason=self.preset_reason,
        )
