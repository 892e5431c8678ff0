"""Command handling: decode → flood limit → lease → apply (through the gate) → acknowledgement.

:meth:`CommandHandler.handle` takes a query's key and payload and returns the :class:`Reply` and
the :class:`Event` that records it; it never raises. Order of the checks, cheapest first, so that
bad input and floods cost microseconds and never reach the simulation lock:

1. key and payload (:func:`server.protocol.decode_command`: size, JSON, types, ranges, NaN/inf);
2. the sender's token bucket (``rate_limited``), before anything expensive;
3. the lease: only the holder moves things; the e-stop is open to every client (stopping must
   never need permission);
4. under the simulation lock: e-stop, running preset and localization loss block motion; then
   the gate of :mod:`sim.gate` judges every jog and target (the backend is the authority,
   whatever a console does) and the simulation applies what it accepts.

Policies: jogs and targets are refused while a preset is active (running or paused: its
reference drives the target), while the e-stop is engaged and while localization is lost. A
preset is started only when none is active and the gate accepts its whole reference (refused
with the time, position and w of the first bad point). ``reset`` clears the e-stop, stops any
preset and sends the capsule home (the scene's home, pointing down) on a way the gate accepts leg
by leg (:meth:`sim.simulation.Simulation.reset`); when none passes, the capsule holds where it
is. A finished preset is stopped by the loop one tick after it reports ``done``, so that jogs
work again. ``config`` holds the threshold between the backend's floor and the home pose's w with
a margin. The gate's own decisions (a watchdog violation, a preset paused) become events.

The gate costs a fraction of a millisecond to a few; it runs in the Zenoh callback under the
simulation lock (which commands get before the loop, see :mod:`server.simlock`), so an
acknowledgement does not wait for the next control tick. The gate preview is published every
``PREVIEW_PERIOD_S`` and at once when the arm is predicted to have arrived at a new target; a
click on a button it judged is answered from the simulation's memo (:mod:`sim.gate_memo`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import msgspec
import numpy as np

from server import protocol as proto
from server.deadman import DeadMan, HeldTwist
from server.drill_control import DrillControl, DrillStartError
from server.exam_driver import ExamDriver, ExamUnavailableError
from server.lease import LeaseLoss, LeaseManager
from server.preset_factory import PresetFactory, UnknownPresetError
from server.protocol import CommandName, Event, ProtocolError, RejectCode, Reply
from server.ratelimit import ClientRateLimiter
from server.simlock import SimLock
from sim.errors import InvalidInputError, OutOfRangeError, ShapeError
from sim.gate import GateCode, GateDecision, GateNotice
from sim.plant.fields import FieldModel
from sim.scenario.maneuvers import ManeuverName
from sim.scenario.presets import PresetState
from sim.simulation import LocalizationStatus, Simulation

log = logging.getLogger(__name__)

GATE_CODES: dict[GateCode, RejectCode] = {
    GateCode.NON_FINITE: RejectCode.NON_FINITE,
    GateCode.OVERSIZED: RejectCode.OVERSIZED,
    GateCode.OUT_OF_TANK: RejectCode.OUT_OF_TANK,
    GateCode.TOO_CLOSE: RejectCode.TOO_CLOSE,
    GateCode.JOINT_LIMIT: RejectCode.JOINT_LIMIT,
    GateCode.NO_SOLUTION: RejectCode.UNREACHABLE,
    GateCode.SINGULAR: RejectCode.GATE,
    GateCode.VIOLATION: RejectCode.GATE_VIOLATION,
}
"""The wire's rejection code of each gate verdict."""

PREVIEW_PERIOD_S = 0.25
"""The gate preview is evaluated and published this often [s] (wall clock): 4 Hz."""

_LOGGED_INTERNAL_ERRORS = 20
"""Full tracebacks are logged for this many internal errors, then one in a hundred."""


@dataclass(frozen=True)
class Outcome:
    """A command's acknowledgement and the event that records it."""

    reply: Reply
    event: Event


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


class CommandHandler:
    """Judges and applies commands; one instance serves every Zenoh callback thread."""

    def __init__(
        self,
        sim: Simulation,
        lock: SimLock,
        lease: LeaseManager,
        deadman: DeadMan,
        limiter: ClientRateLimiter,
        presets: PresetFactory,
        *,
        w_now: Callable[[], float | None] = lambda: None,
        exam: ExamDriver | None = None,
        drills: DrillControl | None = None,
    ) -> None:
        self.sim = sim
        self.lock = lock
        self.lease = lease
        self.deadman = deadman
        self.limiter = limiter
        self.presets = presets
        self.exam = exam or ExamDriver(sim)
        self.drills = drills
        """The training drills (None: this handler refuses ``drill`` commands)."""
        self._w_now = w_now
        self._counts: Counter[str] = Counter()
        self._counts_lock = threading.Lock()
        self._internal_errors = 0
        self._dispatch: dict[CommandName, Callable[[Any], Reply]] = {
            CommandName.JOG: self._jog,
            CommandName.TARGET: self._target,
            CommandName.PRESET: self._preset,
            CommandName.ESTOP: self._estop,
            CommandName.RESET: self._reset,
            CommandName.CONFIG: self._config,
            CommandName.LEASE: self._lease,
            CommandName.PREVIEW: self._preview,
            CommandName.TWIST: self._twist,
            CommandName.DRILL: self._drill,
        }
        self.preview_request: proto.PreviewCommand | None = None
        """The latest preview command of the holder (frame and steps the preview evaluates)."""
        self.preview_period_s = PREVIEW_PERIOD_S
        self._preview_due_s = -math.inf
        self._was_settled = False
        self.publish_preview: Callable[[proto.GatePreview], None] | None = None
        """Where :meth:`before_tick` sends each gate preview (the backend's publisher)."""

    # -- entry point ----------------------------------------------------------------------------

    def handle(self, key_expr: str, payload: Any) -> Outcome:
        """Judge one query: its key ``magcap/cmd/<name>`` and payload (ZBytes, bytes or None)."""
        name: CommandName | None = None
        client: str | None = None
        seq: int | None = None
        try:
            name = proto.command_from_key(key_expr)
            cmd = proto.decode_command(name, payload)
            client, seq = cmd.client, cmd.seq
            if not self.limiter.allow(self._sender(cmd)):
                reply = Reply.reject(seq, RejectCode.RATE_LIMITED, self.limiter.reason())
            else:
                reply = self._dispatch[name](cmd)
        except ProtocolError as error:
            if error.seq is None and error.client is None and name is None:
                error.seq, error.client = proto.peek(payload)  # unknown key: still echo the seq
            client = client or error.client
            reply = Reply.from_error(error)
        except Exception as error:  # a bug: reply, log, keep serving
            reply = self._internal(seq, error)
        self._count(reply)
        return Outcome(reply, Event.of(self.sim.t_s, name, client, reply))

    def _sender(self, cmd: Any) -> str:
        """The rate limiter's key for ``cmd``: one nobody else can spend.

        The lease holder's commands (with the valid token) count against the token, which only
        the holder knows; every other command counts against the id it claims. A flood in the
        holder's name without its token therefore spends a bucket the holder never uses.
        """
        token = getattr(cmd, "token", None)
        if self.lease.valid_token(token):
            return f"token:{token}"
        return f"id:{cmd.client}"

    def counts(self) -> dict[str, int]:
        """Replies so far by outcome (``accepted`` or the rejection code), for the logs."""
        with self._counts_lock:
            return dict(self._counts)

    def _count(self, reply: Reply) -> None:
        key = "accepted" if reply.accepted else str(reply.code)
        with self._counts_lock:
            self._counts[key] += 1

    def _internal(self, seq: int | None, error: Exception) -> Reply:
        self._internal_errors += 1
        n = self._internal_errors
        if n <= _LOGGED_INTERNAL_ERRORS or n % 100 == 0:
            log.exception("internal error #%d while handling a command", n)
        text = f"internal error: {type(error).__name__}: {error}"
        return Reply.reject(seq, RejectCode.INTERNAL, text[: proto.MAX_REASON_CHARS])

    # -- shared checks --------------------------------------------------------------------------

    def _not_holder(self, cmd: Any, *, gated: bool = False) -> Reply | None:
        """The refusal of a lease-gated command whose sender does not prove it holds the lease
        (its id and the lease's token), else None."""
        if self.lease.is_holder(cmd.client, cmd.token):
            return None
        w = _finite(self._w_now()) if gated else None
        reason = self.lease.reason_not_holder(cmd.client, cmd.token)
        return Reply.reject(cmd.seq, RejectCode.NOT_LEASE_HOLDER, reason, w_now=w)

    def _motion_blocked(self, seq: int, *, gated: bool = True) -> Reply | None:
        """Why the capsule may not be moved by a command now (call under the lock)."""
        sim = self.sim
        w = _finite(self._w_now()) if gated else None
        if sim.estop:
            return Reply.reject(
                seq, RejectCode.ESTOP_ACTIVE, "the e-stop is engaged: send reset first", w_now=w
            )
        if sim.preset is not None:
            return Reply.reject(
                seq,
                RejectCode.PRESET_ACTIVE,
                f"preset {sim.preset.name!r} is {sim.preset.state.value}: stop it first",
                w_now=w,
            )
        if sim.localization is LocalizationStatus.LOST:
            timeout = sim.config.localization_timeout_s
            return Reply.reject(
                seq,
                RejectCode.LOCALIZATION_LOST,
                f"localization lost (no measurement for more than {timeout:g} s): "
                "the arm holds until measurements return",
                w_now=w,
            )
        return None

    @staticmethod
    def _from_gate(seq: int, decision: GateDecision) -> Reply:
        w = {
            "w_now": _finite(decision.w_now),
            "w_predicted": _finite(decision.w_predicted),
            "w_hold": _finite(decision.w_hold),
            "w_along": _finite(decision.w_along),
        }
        if decision.accepted:
            return Reply.accept(seq, **w)
        code = GATE_CODES.get(decision.code, RejectCode.INTERNAL)
        reason = decision.reason or f"refused by the gate ({decision.code.value})"
        return Reply.reject(seq, code, reason, **w)

    # -- commands -------------------------------------------------------------------------------

    def _jog(self, cmd: proto.JogCommand) -> Reply:
        if bad := self._not_holder(cmd, gated=True):
            return bad
        with self.lock.command():
            if bad := self._not_holder(cmd, gated=True):
                return bad
            if cmd.hold and (held := self.deadman.refresh(cmd)) is not None:
                # A refresh of the active hold: the loop applies it at each tick, and gates it.
                return Reply.accept(cmd.seq, w_now=held.w_now, w_predicted=held.w_predicted)
            self.deadman.cancel()  # any other jog ends a hold in progress: a new intent
            if self._exam_playing():  # the operator takes over: the exam's tour stops
                self.exam.take_over()
            if bad := self._motion_blocked(cmd.seq):
                return bad
            decision = self.sim.gate_jog(cmd.kind.value, cmd.frame.value, np.array(cmd.delta))
            if decision.accepted and cmd.hold:
                self.deadman.start(cmd, decision.w_now, decision.w_predicted)
        return self._from_gate(cmd.seq, decision)

    def _twist(self, cmd: proto.TwistCommand) -> Reply:
        """Drive (or refresh, or stop with a zero twist) rate control; see ``TwistCommand``.

        The first twist of a drive applies its first increment at once (the operator's
        latency), later ones only refresh the velocities the loop integrates at each tick."""
        if bad := self._not_holder(cmd, gated=True):
            return bad
        with self.lock.command():
            if bad := self._not_holder(cmd, gated=True):
                return bad
            held = self.deadman.active
            driving = isinstance(held, HeldTwist) and held.client == cmd.client
            if driving and cmd.seq <= held.seq:
                return Reply.reject(
                    cmd.seq,
                    RejectCode.STALE,
                    f"twist seq {cmd.seq} is not newer than the driving twist's {held.seq}",
                )
            if not (any(cmd.linear) or any(cmd.angular)):  # a zero twist: stop now
                if driving:
                    self.deadman.cancel()
                self.sim.end_twist()
                return Reply.accept(cmd.seq, w_now=_finite(self._w_now()))
            if driving and self.deadman.due() is held:
                self.deadman.twist(cmd)
                return Reply.accept(
                    cmd.seq, w_now=_finite(self._w_now()), w_hold=_finite(self.sim.w_hold)
                )
            self.deadman.cancel()  # a held jog, or an expired twist: a new intent
            if self._exam_playing():
                self.exam.take_over()
            if bad := self._motion_blocked(cmd.seq):
                return bad
            self.deadman.twist(cmd)
            step = self.sim.gate_twist(cmd.frame, np.array(cmd.linear), np.array(cmd.angular))
        decision = step.decision or step.refusal
        w = {} if decision is None else {
            "w_now": _finite(decision.w_now),
            "w_predicted": _finite(decision.w_predicted),
            "w_hold": _finite(decision.w_hold),
        }  # fmt: skip
        return Reply.accept(cmd.seq, **w)

    def _target(self, cmd: proto.TargetCommand) -> Reply:
        if bad := self._not_holder(cmd, gated=True):
            return bad
        with self.lock.command():
            if bad := self._not_holder(cmd, gated=True):
                return bad
            self.deadman.cancel()
            if bad := self._motion_blocked(cmd.seq):
                return bad
            decision = self.sim.gate_target(np.array(cmd.position), np.array(cmd.heading))
        return self._from_gate(cmd.seq, decision)

    def _exam_playing(self) -> bool:
        """Whether the simulation's preset is the auto-exam's tour (call under the lock)."""
        preset = self.sim.preset
        return self.exam.active and (preset is None or preset.name == ManeuverName.AUTO_EXAM)

    def _exam_command(self, cmd: proto.PresetCommand) -> Reply | None:
        """The preset command when it concerns the auto-exam (under the lock), else None."""
        action, sim = cmd.action, self.sim
        if action is proto.PresetAction.START:
            if cmd.name != ManeuverName.AUTO_EXAM:
                return None
            if bad := self._motion_blocked(cmd.seq, gated=False):
                return bad
            try:
                self.exam.start()
            except ExamUnavailableError as error:
                return Reply.reject(cmd.seq, RejectCode.UNREACHABLE, f"auto-exam: {error}")
            self.deadman.cancel()
            return Reply.accept(cmd.seq)
        if not self._exam_playing():
            return None
        if action is proto.PresetAction.PAUSE:
            if not self.exam.pause():
                return Reply.reject(cmd.seq, RejectCode.NO_PRESET, "the exam is not running")
        elif action is proto.PresetAction.RESUME:
            if sim.estop:
                return Reply.reject(
                    cmd.seq, RejectCode.ESTOP_ACTIVE, "the e-stop is engaged: send reset first"
                )
            if not self.exam.resume():
                return Reply.reject(cmd.seq, RejectCode.NO_PRESET, "the exam is not paused")
        else:  # STOP
            self.exam.stop()
        return Reply.accept(cmd.seq)

    def _preset(self, cmd: proto.PresetCommand) -> Reply:
        if bad := self._not_holder(cmd):
            return bad
        if cmd.name == ManeuverName.AUTO_EXAM or cmd.action is not proto.PresetAction.START:
            with self.lock.command():
                if bad := self._not_holder(cmd):
                    return bad
                if (reply := self._exam_command(cmd)) is not None:
                    return reply
        action = cmd.action
        maneuver = None
        if action is proto.PresetAction.START:
            try:
                maneuver = self.presets.build(cmd.name or "")
            except UnknownPresetError as error:
                return Reply.reject(cmd.seq, RejectCode.UNKNOWN_PRESET, f"unknown preset: {error}")
            except InvalidInputError as error:
                return Reply.reject(cmd.seq, RejectCode.UNREACHABLE, f"preset unavailable: {error}")
        with self.lock.command():
            if bad := self._not_holder(cmd):
                return bad
            sim, preset = self.sim, self.sim.preset
            if action is proto.PresetAction.START:
                if bad := self._motion_blocked(cmd.seq, gated=False):
                    return bad
                self.deadman.cancel()
                # Its whole reference is predicted first; refused with the first bad point.
                return self._from_gate(cmd.seq, sim.start_preset(maneuver))
            elif action is proto.PresetAction.PAUSE:
                if preset is None or preset.state is PresetState.DONE:
                    return Reply.reject(cmd.seq, RejectCode.NO_PRESET, "no preset is running")
                preset.pause(sim.t_s)
            elif action is proto.PresetAction.RESUME:
                if preset is None or preset.state is PresetState.DONE:
                    return Reply.reject(cmd.seq, RejectCode.NO_PRESET, "no preset is paused")
                if sim.estop:
                    return Reply.reject(
                        cmd.seq, RejectCode.ESTOP_ACTIVE, "the e-stop is engaged: send reset first"
                    )
                preset.resume(sim.t_s)
            else:  # STOP: always accepted, stopping nothing is fine
                sim.stop_preset()
        return Reply.accept(cmd.seq)

    def _drill(self, cmd: proto.DrillCommand) -> Reply:
        """Start a drill from home (gated like a preset's start and a reset), or abort the
        running attempt; see ``DrillCommand``."""
        if bad := self._not_holder(cmd):
            return bad
        drills = self.drills
        if drills is None:
            return Reply.reject(
                cmd.seq, RejectCode.RECORDS_UNAVAILABLE, "this backend runs no training drills"
            )
        if cmd.action is proto.DrillAction.ABORT:
            with self.lock.command():
                if bad := self._not_holder(cmd):
                    return bad
                if not drills.abort():
                    return Reply.reject(cmd.seq, RejectCode.NO_DRILL, "no drill attempt is running")
            return Reply.accept(cmd.seq)
        if drills.running:  # cheap refusal first; checked again under the lock
            return self._drill_active(cmd.seq)
        try:  # outside the lock: the drill is built and the records file opened
            runner = drills.prepare(cmd.name or "", cmd.trainee or "", cmd.seed)
        except DrillStartError as refused:
            return Reply.reject(cmd.seq, refused.code, refused.reason)
        installed = False
        try:
            with self.lock.command():
                if bad := self._not_holder(cmd):
                    return bad
                if drills.running:
                    return self._drill_active(cmd.seq)
                if bad := self._motion_blocked(cmd.seq, gated=False):
                    return bad
                self.deadman.cancel()
                self.exam.stop()
                decision = self.sim.go_home()  # reset's gated way: every drill starts at home
                if not decision.accepted:
                    reply = self._from_gate(cmd.seq, decision)
                    why = f"the drill starts at home, and no way home passes: {reply.reason}"
                    return msgspec.structs.replace(reply, reason=why[: proto.MAX_REASON_CHARS])
                drills.install(runner)
                installed = True
        finally:
            if not installed:
                runner.close()
        return self._from_gate(cmd.seq, decision)

    @staticmethod
    def _drill_active(seq: int) -> Reply:
        return Reply.reject(
            seq, RejectCode.DRILL_ACTIVE, "a drill attempt is running: abort it first"
        )

    def _estop(self, cmd: proto.EstopCommand) -> Reply:
        # Any client may stop the arm: stopping must never wait for a lease.
        with self.lock.command():
            self.deadman.cancel()
            self.sim.set_estop()
        return Reply.accept(cmd.seq)

    def _reset(self, cmd: proto.ResetCommand) -> Reply:
        if bad := self._not_holder(cmd):
            return bad
        with self.lock.command():
            if bad := self._not_holder(cmd):
                return bad
            self.deadman.cancel()
            self.exam.stop()
            decision = self.sim.reset()  # the way home is planned and gated leg by leg
        if not decision.accepted:
            log.info("reset: holding where the capsule is; no way home: %s", decision.reason)
        return Reply.accept(
            cmd.seq,
            w_now=_finite(decision.w_now),
            w_predicted=_finite(decision.w_predicted),
            w_hold=_finite(decision.w_hold),
            w_along=_finite(decision.w_along),
        )

    def _config(self, cmd: proto.ConfigCommand) -> Reply:
        if bad := self._not_holder(cmd):
            return bad
        with self.lock.command():
            if bad := self._not_holder(cmd):
                return bad
            try:
                changes = self._config_changes(cmd)
            except InvalidInputError as error:
                return Reply.reject(cmd.seq, RejectCode.OUT_OF_RANGE, f"config: {error}")
            sim = self.sim
            sim.reconfigure(**changes)
            preset = sim.preset
            if preset is not None and preset.maneuver.weights is not None:
                # A running preset keeps the weights it asked for (restored when it stops).
                sim.controller.reconfigure(weights=preset.maneuver.weights)
        return Reply.accept(cmd.seq)

    def _config_changes(self, cmd: proto.ConfigCommand) -> dict[str, Any]:
        """The settings to apply, all validated before any is applied (all or nothing)."""
        cfg = self.sim.config
        changes: dict[str, Any] = {}
        if cmd.w_threshold is not None:
            changes["gate"] = replace(cfg.gate, w_threshold=self._threshold(cmd.w_threshold))
        sensor = {}
        if cmd.localization_hz is not None:
            sensor["rate_hz"] = float(cmd.localization_hz)
        if cmd.noise_std_m is not None:
            sensor["noise_std_m"] = float(cmd.noise_std_m)
        if cmd.heading_sensing is not None:
            sensor["heading_sensing"] = bool(cmd.heading_sensing)
        if cmd.heading_noise_std_rad is not None:
            sensor["heading_noise_std_rad"] = float(cmd.heading_noise_std_rad)
        if sensor:
            changes["sensor"] = replace(cfg.sensor, **sensor)
        controller = {}
        if cmd.weights is not None:
            n = self.sim.arm.n_joints
            if len(cmd.weights) != n:
                raise ShapeError("weights", list(cmd.weights), f"{n} weights, one per joint")
            controller["weights"] = tuple(float(x) for x in cmd.weights)
        if cmd.r is not None:
            controller["r_rad_s"] = float(cmd.r)
        ctl = cfg.controller
        if cmd.heading_damping is not None:
            ctl = ctl.with_heading_damping(float(cmd.heading_damping))
        if controller:
            ctl = replace(ctl, **controller)
        if ctl is not cfg.controller:
            changes["controller"] = ctl
        if cmd.field_model is not None:
            changes["field_model"] = FieldModel(cmd.field_model.value)
        speeds = {}
        if cmd.max_linear_speed is not None:
            speeds["linear_m_s"] = float(cmd.max_linear_speed)
        if cmd.max_angular_speed is not None:
            speeds["angular_rad_s"] = float(cmd.max_angular_speed)
        if speeds:
            changes["teleop"] = replace(cfg.teleop, **speeds)
        return changes

    def _threshold(self, value: float) -> float:
        """``value`` when within the floor and the ceiling, else :class:`OutOfRangeError`.

        The floor is the backend's ``--w-threshold-min`` (0 only with ``--allow-gate-off``:
        no client can switch the gate off); the ceiling is the home pose's predicted w with a
        margin, so that reset always has a gated way home.
        """
        lo, hi = self.sim.config.gate.w_threshold_min, self.sim.w_threshold_max
        if value < lo:
            off = " (turning the gate off takes --allow-gate-off on the backend)" if lo else ""
            raise OutOfRangeError(
                "w_threshold", value, f"at least the floor {lo:g} (--w-threshold-min){off}"
            )
        if value > hi:
            raise OutOfRangeError(
                "w_threshold", value, f"at most {hi:.3g}, the home pose's w with a margin"
            )
        return float(value)

    def _lease(self, cmd: proto.LeaseCommand) -> Reply:
        if cmd.action is proto.LeaseAction.TAKE:
            decision = self.lease.take(cmd.client, cmd.token)
        else:
            decision = self.lease.release(cmd.client, cmd.token)
        if decision.accepted:
            with self.lock.command():
                held = self.deadman.active
                if held is not None and self.lease.holder != held.client:
                    self.deadman.cancel()  # a hold never outlives its holder's lease
            return Reply.accept(cmd.seq, token=decision.token)
        return Reply.reject(cmd.seq, decision.code or RejectCode.INTERNAL, decision.reason or "")

    def _preview(self, cmd: proto.PreviewCommand) -> Reply:
        if bad := self._not_holder(cmd):
            return bad
        self.preview_request = cmd
        self._preview_due_s = -math.inf  # the next tick previews the new steps
        return Reply.accept(cmd.seq)

    def gate_preview(self) -> proto.GatePreview | None:
        """What the gate would answer now to each jog button (call under the simulation
        lock); None while motion is blocked (e-stop, preset, localization lost)."""
        sim = self.sim
        if self._motion_blocked(0, gated=False) is not None:
            return None
        req = self.preview_request
        if req is not None and self.lease.holder != req.client:
            req = self.preview_request = None  # the holder it was for is gone
        frame = proto.JogFrame.WORLD if req is None else req.frame
        pos, head = (
            proto.PREVIEW_DEFAULT_STEPS if req is None else (req.position_step, req.heading_step)
        )
        threshold = sim.config.gate.w_threshold
        start = time.perf_counter()
        buttons = []
        for spec in proto.JOG_BUTTONS:
            delta = spec.delta(pos, head)
            d = sim.judge_jog(spec.kind.value, frame.value, np.array(delta))
            w = _finite(d.w_gate)
            if not d.accepted:
                code, reject = proto.PreviewCode.REFUSED, GATE_CODES.get(d.code, RejectCode.GATE)
            elif w is not None and w < proto.PREVIEW_NEAR_RATIO * threshold:
                code, reject = proto.PreviewCode.NEAR, None
            else:
                code, reject = proto.PreviewCode.ALLOWED, None
            buttons.append(
                proto.PreviewButton(
                    label=spec.label, kind=spec.kind, delta=delta, accepted=d.accepted,
                    w_predicted=w, code=code, reject=reject,
                )
            )  # fmt: skip
        return proto.GatePreview(
            t=sim.t_s,
            frame=frame,
            position_step=pos,
            heading_step=head,
            w_hold=_finite(sim.w_hold),
            w_threshold=threshold,
            compute_ms=(time.perf_counter() - start) * 1e3,
            buttons=tuple(buttons),
        )

    # -- called by the loop at each tick, under the simulation lock ------------------------------

    def before_tick(self) -> list[Event]:
        """Repeat the held jog, stop a finished preset, free an orphaned lease; their events."""
        events: list[Event] = []
        sim = self.sim
        events += [self._notice_event(n) for n in sim.drain_notices()]
        if (loss := self.lease.expire()) is not None:
            self.deadman.cancel(loss.client)
            events.append(self._lease_lost_event(loss))
        self.exam.tick()  # the auto-exam: adopt a finished plan, watch coverage and the path
        preset = sim.preset
        if preset is not None and preset.state is PresetState.DONE:
            sim.stop_preset()
        now = time.monotonic()
        settled = sim.hold_settled
        if settled and not self._was_settled:
            # The arm is predicted to have arrived: preview from there at once (fresh marks on
            # the buttons, and the next click finds its judgement memoized).
            self._preview_due_s = -math.inf
        self._was_settled = settled
        if self.publish_preview is not None and now >= self._preview_due_s:
            self._preview_due_s = now + self.preview_period_s
            if (preview := self.gate_preview()) is not None:
                self.publish_preview(preview)
        held = self.deadman.due()
        if not isinstance(held, HeldTwist):
            sim.end_twist()  # a twist ended (expired, cancelled, replaced): its motion stops
        if held is None:
            return events
        if self.lease.holder != held.client:
            self.deadman.cancel()
            sim.end_twist()
            return events
        name = CommandName.TWIST if isinstance(held, HeldTwist) else CommandName.JOG
        if bad := self._motion_blocked(held.seq, gated=False):
            self.deadman.cancel()
            sim.end_twist()
            reply = msgspec.structs.replace(bad, reason=f"held {name} stopped: {bad.reason}")
            events.append(Event.of(sim.t_s, name, held.client, reply))
            return events
        if isinstance(held, HeldTwist):
            if held.skip_tick:  # its first increment went out as it arrived, this period
                held.skip_tick = False
            else:
                sim.gate_twist(held.frame, np.array(held.linear), np.array(held.angular))
            return events
        decision = sim.gate_jog(held.kind.value, held.frame.value, np.array(held.delta))
        held.w_now, held.w_predicted = decision.w_now, decision.w_predicted
        if decision.accepted:
            held.repeats += 1
        else:
            self.deadman.cancel()
            reply = self._from_gate(held.seq, decision)
            reply = msgspec.structs.replace(reply, reason=f"held jog stopped: {reply.reason}")
            events.append(Event.of(sim.t_s, CommandName.JOG, held.client, reply))
        return events

    def _notice_event(self, notice: GateNotice) -> Event:
        """The event of a decision the gate took by itself (accepted: it was taken)."""
        reply = Reply(
            seq=None, accepted=True, reason=notice.reason, w_now=_finite(notice.w), w_predicted=None
        )
        return Event.of(notice.t_s, None, None, reply, notice=notice.kind)

    def token_disappeared(self, client: str) -> Event | None:
        """A client's liveliness token vanished (Zenoh thread): free its lease; the event."""
        loss = self.lease.token_disappeared(client)
        if loss is None:
            return None
        with self.lock.command():
            self.deadman.cancel(loss.client)
        return self._lease_lost_event(loss)

    def _lease_lost_event(self, loss: LeaseLoss) -> Event:
        """The event announcing a lease the backend freed (accepted: it is a decision made)."""
        reply = Reply(seq=None, accepted=True, reason=loss.reason, w_now=None, w_predicted=None)
        return Event.of(self.sim.t_s, CommandName.LEASE, loss.client, reply)
