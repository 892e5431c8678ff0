"""The exam as it runs: coverage from the capsule's true pose, progress, pauses and re-planning.

An :class:`ExamSession` watches the closed loop once per control tick (:meth:`ExamSession.tick`):

- it adds what the capsule's camera sees to the exam's :class:`sim.camera.Coverage` at
  ``coverage_hz`` (the camera node's rule and rate; the true pose, as the camera renders);
- it pauses the tour when the capsule is **off its path** (the estimate farther than
  ``off_path_m`` from the reference for ``off_path_s``) or localization is lost, and asks for a
  re-plan once localization is back;
- when a tour ends with the goals not met (views the loop did not quite reach), it asks for a
  re-plan of what is still unseen, at most ``max_replans`` times;
- a resume after an operator's pause (or a take-over: a jog pauses the exam) re-plans too,
  from wherever the operator left the capsule.

Planning itself (:meth:`ExamSession.replan`) takes wall time (seconds): the experiment calls it
inline, the backend off the simulation lock. The session never moves the arm itself: a plan
becomes the simulation's preset (:meth:`sim.simulation.Simulation.start_preset`), which the
loop plays like the paper's maneuvers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from sim.camera import LANDMARK_COMPLETE_FRACTION, Coverage
from sim.errors import OutOfRangeError
from sim.estimation.localization import LocalizationStatus
from sim.scenario.exam.phase import ExamPhase
from sim.scenario.exam.planner import ExamPlan, ExamPlanner
from sim.scenario.exam.views import ViewComputer
from sim.scenario.presets import PresetState

#: Why the session paused a tour by itself (the operator's pauses carry their own words).
LOCALIZATION_LOST = "localization lost"
OFF_PATH = "off path"
GOING_HOME = "going home to plan again"
#: A capsule this close to home [m] is home: no way home is tried from there.
HOME_TOLERANCE_M = 0.005


#: Time between the samples at which a tour is re-judged before it plays [s].
TOUR_CHECK_STEP_S = 0.5


class ReplanReason(StrEnum):
    """Why the session asks for a new plan."""

    START = "start"
    RESUMED = "resumed"
    OFF_PATH = "off_path"
    UNSEEN_LEFT = "unseen_left"
    GATE = "gate"
    """The backend's gate refused the tour at its start or paused it at a step (the plan's
    check and the gate's run-time judgement differ: another start, the watchdog)."""
    HOME = "home"
    """No tour left the pose where the last one stopped (e.g. the arm's noise carried it to
    low w near a singularity, where only motions that raise w pass): the capsule went home on
    reset's gated way, and what is unseen is planned from there."""


@dataclass(frozen=True)
class ExamSettings:
    """How the exam runs (SI units).

    Attributes:
        coverage_hz: Coverage updates per simulated second (the camera node's rate).
        off_path_m: Estimate-to-reference distance that counts as off the path [m].
        off_path_s: ... when it lasts this long [s].
        total_goal: The exam is done when this fraction of the mucosa is seen ...
        landmark_goal: ... and each landmark reaches this fraction.
        max_replans: Re-plans of unseen faces after a tour ends (pauses do not count).
        check_tours: Re-judge every tour with the operator's gate limits before it plays
            (:meth:`ExamSession.check_tour`); a tour plays only up to its first refused sample.
    """

    coverage_hz: float = 12.5
    off_path_m: float = 0.012
    off_path_s: float = 1.0
    total_goal: float = 0.985
    landmark_goal: float = 0.97
    max_replans: int = 3
    check_tours: bool = True

    def __post_init__(self) -> None:
        if not 0.1 <= self.coverage_hz <= 100.0:
            raise OutOfRangeError("coverage_hz", self.coverage_hz, "[0.1, 100] Hz")
        if not 0.0 < self.off_path_m <= 0.1:
            raise OutOfRangeError("off_path_m", self.off_path_m, "(0, 0.1] m")
        for name in ("total_goal", "landmark_goal"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise OutOfRangeError(name, v, "a fraction in (0, 1]")
        if self.max_replans < 0:
            raise OutOfRangeError("max_replans", self.max_replans, ">= 0")


class ExamSession:
    """One exam of one lumen (module docstring)."""

    def __init__(self, planner: ExamPlanner, settings: ExamSettings = ExamSettings()) -> None:
        self.planner = planner
        self.settings = settings
        self.viewer: ViewComputer = planner.views
        self.coverage = Coverage(planner.lumen.scene)
        self.phase = ExamPhase.IDLE
        self.reason: ReplanReason | None = None
        self.plan: ExamPlan | None = None
        self.plans: list[ExamPlan] = []
        self.replan_reasons: list[ReplanReason | None] = []
        self.replans_unseen = 0
        self.gate_refusals = 0
        self._next_coverage_s = -math.inf
        self._off_since: float | None = None
        self.paused_why: str | None = None
        self.homings = 0
        self._homed = False  # went home since the last plan with views

    # -- what the operator does ------------------------------------------------------------

    def start(self) -> None:
        """A new exam: coverage cleared, a plan wanted."""
        self.coverage.reset()
        self.plans.clear()
        self.replan_reasons.clear()
        self.replans_unseen = 0
        self.homings = 0
        self._homed = False
        self._request(ReplanReason.START)

    def pause(self, sim, why: str = "operator") -> None:
        """Hold the tour (an operator's pause, a jog taking over)."""
        if sim.preset is not None:
            sim.preset.pause(sim.t_s)
        if self.phase in (ExamPhase.TOURING, ExamPhase.REPLAN):
            self.phase = ExamPhase.PAUSED
            self.paused_why = why

    def resume(self) -> None:
        """Go on from wherever the capsule is now: a plan of what is still unseen is wanted."""
        if self.phase is ExamPhase.PAUSED:
            self._request(ReplanReason.RESUMED)

    # -- the loop --------------------------------------------------------------------------

    def goals_met(self) -> bool:
        lm = self.coverage.landmarks()
        return self.coverage.total >= self.settings.total_goal and (
            min(lm.values(), default=1.0) >= self.settings.landmark_goal
        )

    def observe(self, t_s: float, position_m: np.ndarray, orientation_wxyz: np.ndarray) -> int:
        """Add what the camera sees from the capsule's pose, at ``coverage_hz``; new faces."""
        if t_s + 1e-9 < self._next_coverage_s:
            return 0
        self._next_coverage_s = t_s + 1.0 / self.settings.coverage_hz
        return self.coverage.add(self.viewer.seen_by_capsule(position_m, orientation_wxyz))

    def tick(self, sim) -> ExamPhase:
        """Watch one control tick of ``sim`` (after :meth:`Simulation.step_control`)."""
        snap = sim.snapshot()
        if self.phase is not ExamPhase.IDLE:
            self.observe(snap.t_s, snap.capsule_position_m, snap.capsule_orientation_wxyz)
        if self.phase is ExamPhase.TOURING:
            if self.goals_met():
                self._finish(sim)
            elif snap.localization is LocalizationStatus.LOST:
                self.pause(sim, LOCALIZATION_LOST)
                self._off_since = None
            elif self._off_path(snap):
                self.pause(sim, OFF_PATH)
            elif sim.preset is not None and sim.preset.state is PresetState.PAUSED:
                # Only the gate pauses a touring preset (an operator's pause pauses the exam).
                self._gate_stopped(sim)
            elif sim.preset is None or sim.preset.state is PresetState.DONE:
                if self.replans_unseen >= self.settings.max_replans:
                    self._finish(sim)
                else:
                    self.replans_unseen += 1
                    self._request(ReplanReason.UNSEEN_LEFT)
        elif (
            self.phase is ExamPhase.PAUSED
            and self.paused_why in (LOCALIZATION_LOST, OFF_PATH)
            and snap.localization is LocalizationStatus.OK
        ):
            self._request(ReplanReason.OFF_PATH)
        elif self.phase is ExamPhase.PAUSED and self.paused_why == GOING_HOME and sim.route_done:
            self._request(ReplanReason.HOME)
        return self.phase

    def _gate_stopped(self, sim) -> None:
        """The gate refused the tour or a step of it: plan again from here, or finish when the
        re-plans are spent."""
        self.gate_refusals += 1
        sim.stop_preset()
        if self.replans_unseen >= self.settings.max_replans:
            self._finish(sim)
        else:
            self.replans_unseen += 1
            self._request(ReplanReason.GATE)

    def replan(self, sim) -> ExamPlan | None:
        """Plan what is unseen from the loop's present state and start it as the preset
        (:meth:`propose` then :meth:`adopt`, inline)."""
        if self.phase is not ExamPhase.REPLAN:
            return None
        snap = sim.snapshot()
        plan, refused = self.propose(
            snap.q_rad, snap.capsule_position_estimate_m, snap.capsule_heading_estimate
        )
        self.adopt(sim, plan, refused)
        return plan

    def propose(
        self, q_rad: np.ndarray, position_m: np.ndarray, heading: np.ndarray
    ) -> tuple[ExamPlan, int]:
        """A plan of what is unseen from this configuration and capsule pose, and how many of
        its tour's samples the gate refuses (:meth:`check_tour`). Uses the planner's own arm
        model only: it may run off the simulation's lock (the backend does so)."""
        plan = self.planner.plan(q_rad, position_m, heading, seen=self.coverage.seen)
        if not self.settings.check_tours:
            return plan, 0
        refused, first = self.check_tour(q_rad, plan.tour)
        if refused:  # play the tour up to the sample before the first refused one
            cut = plan.tour.until(max(0.0, first - TOUR_CHECK_STEP_S))
            plan = replace(plan, tour=cut, views=plan.views[: len(cut.view_ids)])
        return plan, refused

    def adopt(self, sim, plan: ExamPlan, refused: int = 0) -> None:
        """Play ``plan`` as the simulation's preset, or end the exam if it has nothing left.
        ``refused``: samples the gate refused in the tour as planned (:meth:`propose` cut it
        before the first: what the gate refuses is never played); such cuts count against
        :attr:`ExamSettings.max_replans`."""
        self.plan = plan
        self.plans.append(plan)
        self.replan_reasons.append(self.reason)
        self.gate_refusals += refused
        if refused:
            self.replans_unseen += 1
        if len(plan.views) == 0 or plan.tour.duration_s < 1.0:
            self._go_home_or_finish(sim)
            return
        self._homed = False
        self.phase = ExamPhase.TOURING
        self.paused_why = None
        self._off_since = None
        if not sim.start_preset(plan.tour).accepted:
            self._gate_stopped(sim)

    def check_tour(
        self, q_rad: np.ndarray, tour, step_s: float = TOUR_CHECK_STEP_S
    ) -> tuple[int, float]:
        """Samples of ``tour`` (every ≤ ``step_s``) the gate refuses, and the time of the
        first (inf if none), judged as the backend judges a preset's reference: by
        continuation from ``q_rad`` (the arm's configuration), with the operator's gate
        limits (the planner plans with a margin above them)."""
        gate = self.planner.gate
        q, refused, first = np.asarray(q_rad, dtype=float).copy(), 0, math.inf
        for t in tour.sample_times(step_s):
            ref = tour.reference(float(t))
            d = gate.judge(q, ref.position_m, ref.heading)
            if not d.accepted:
                refused += 1
                first = min(first, float(t))
            elif d.q_predicted_rad is not None:
                q = d.q_predicted_rad
        return refused, first

    def progress(self) -> float:
        """0..1: the mean, over the total and the six landmarks, of each one's coverage
        relative to its goal (each capped at 1): 1 when every goal is met."""
        lm = self.coverage.landmarks()
        parts = [self.coverage.total / self.settings.total_goal]
        parts += [v / self.settings.landmark_goal for v in lm.values()]
        return float(np.mean(np.minimum(1.0, parts)))

    def checklist(self) -> dict[str, bool]:
        """Each landmark complete (≥ :data:`sim.camera.LANDMARK_COMPLETE_FRACTION`)?"""
        return {k: v >= LANDMARK_COMPLETE_FRACTION for k, v in self.coverage.landmarks().items()}

    # -- internals -------------------------------------------------------------------------

    def _request(self, reason: ReplanReason) -> None:
        self.phase = ExamPhase.REPLAN
        self.reason = reason

    def _go_home_or_finish(self, sim) -> None:
        """Nothing to play from here: go home on the gated way and plan from there, once per
        plan that played (from home, or when no way home passes, the exam ends)."""
        snap = sim.snapshot()
        away = float(np.linalg.norm(snap.capsule_position_estimate_m - sim.home_position_m))
        if self._homed or away < HOME_TOLERANCE_M or self.goals_met():
            self._finish(sim)
            return
        self._homed = True
        if not sim.go_home().accepted:
            self._finish(sim)
            return
        self.homings += 1
        self.phase = ExamPhase.PAUSED
        self.paused_why = GOING_HOME

    def _finish(self, sim) -> None:
        self.phase = ExamPhase.DONE
        if sim.preset is not None:
            sim.stop_preset()

    def _off_path(self, snap) -> bool:
        err = float(np.linalg.norm(snap.capsule_position_estimate_m - snap.target_position_m))
        if err <= self.settings.off_path_m:
            self._off_since = None
            return False
        if self._off_since is None:
            self._off_since = snap.t_s
        return snap.t_s - self._off_since >= self.settings.off_path_s
