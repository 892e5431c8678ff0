"""The ``auto-exam`` preset in the backend: the library's exam session, planned off the lock.

The exam (:class:`sim.scenario.exam.session.ExamSession`) needs the stomach scene and a planner
built from its phantom (candidate views, heading atlas, travel graph: seconds, cached on disk
after the first build), so the driver builds one in a background thread at start-up, with an
arm model of its own (the simulation's is not thread-safe). Starting the exam before it is
ready is refused with a reason.

Under the simulation lock, once per control tick (:meth:`ExamDriver.tick`, from the command
handler's ``before_tick``): a finished plan is adopted (its tour becomes the simulation's
preset), then the session watches the tick (coverage from the true pose, off path, tour done).
When the session wants a plan, the loop's state is read under the lock and the planning runs in
a worker thread; the tour it gives is judged by the gate before it plays
(:meth:`ExamSession.check_tour`).

The operator: ``pause`` holds the tour, ``resume`` re-plans what is still unseen from where the
capsule is; a jog **takes over** (the tour stops, the target holds where it was, the jog is
judged as any jog; ``resume`` re-plans from where the operator left the capsule); ``stop`` and
``reset`` end the exam.
"""

from __future__ import annotations

import logging
import threading

from sim.scenario.exam.session import ExamPhase, ExamSession
from sim.scene import Scene

log = logging.getLogger(__name__)

#: The reason a take-over pause carries.
TAKEN_OVER = "operator took over"


class ExamUnavailableError(RuntimeError):
    """The exam cannot start (the tank scene, or the planner still being built)."""


class ExamDriver:
    """One exam at a time for one simulation (module docstring). Methods that touch the
    simulation are called under its lock."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.session: ExamSession | None = None
        self._planner = None
        self._build_error: str | None = None
        self._builder: threading.Thread | None = None
        self._worker: threading.Thread | None = None
        self._result: tuple | None = None
        self._result_lock = threading.Lock()

    # -- the planner ---------------------------------------------------------------------------

    def warm_up_in_background(self) -> threading.Thread | None:
        """Build the planner in a thread (stomach scene only)."""
        if self.sim.config.scene is not Scene.STOMACH:
            return None
        self._builder = threading.Thread(target=self._build, name="exam-planner", daemon=True)
        self._builder.start()
        return self._builder

    def _build(self) -> None:
        from sim.arm.model import ArmMagnet
        from sim.scenario.exam.planner import ExamPlanner, PlannerSettings
        from sim.scenario.exam.scenes import lumen_of, view_cache_path
        from sim.scenario.presets import hover_configuration

        try:
            sim = self.sim
            setup = sim.setup
            lumen = lumen_of(setup.stomach, setup.workspace.grid, sim.params)
            arm = ArmMagnet(sim.params)
            q_home = hover_configuration(arm, sim.params)  # where the simulation starts
            settings = PlannerSettings()
            self._planner = ExamPlanner(
                lumen, arm, sim.params, sim.config.gate, q_home, settings,
                view_cache=view_cache_path(lumen, settings, tuple(float(x) for x in q_home)),
            )  # fmt: skip
            log.info("exam planner ready: %d candidate views", len(self._planner.candidates))
        except Exception as exc:  # the exam is then unavailable, with the reason
            self._build_error = f"{type(exc).__name__}: {exc}"
            log.exception("building the exam planner failed")

    def unavailable(self) -> str | None:
        """Why the exam cannot start now, or None."""
        if self.sim.config.scene is not Scene.STOMACH:
            return "the auto-exam needs the stomach scene (python -m server --scene stomach)"
        if self._build_error is not None:
            return f"the exam planner could not be built: {self._build_error}"
        if self._planner is None:
            return "the exam planner is still being built (a few seconds after start-up)"
        return None

    # -- commands (under the lock) -------------------------------------------------------------

    def start(self) -> None:
        """A new exam; raises :class:`ExamUnavailableError` with the reason if it cannot."""
        if (why := self.unavailable()) is not None:
            raise ExamUnavailableError(why)
        self.session = ExamSession(self._planner)
        self.session.start()
        with self._result_lock:
            self._result = None

    @property
    def active(self) -> bool:
        return self.session is not None and self.session.phase is not ExamPhase.DONE

    def pause(self) -> bool:
        if not self.active:
            return False
        self.session.pause(self.sim)
        return True

    def resume(self) -> bool:
        if self.session is None or self.session.phase is not ExamPhase.PAUSED:
            return False
        self.session.resume()
        return True

    def take_over(self) -> None:
        """A jog while the exam runs: the tour stops, the target holds (module docstring)."""
        if self.active:
            self.session.pause(self.sim, TAKEN_OVER)
            self.session.phase = ExamPhase.PAUSED
            self.sim.stop_preset()

    def stop(self) -> None:
        if self.session is not None and self.sim.preset is not None:
            self.sim.stop_preset()
        self.session = None

    # -- the loop (under the lock) -------------------------------------------------------------

    def tick(self) -> None:
        session, sim = self.session, self.sim
        if session is None:
            return
        with self._result_lock:
            result, self._result = self._result, None
        if result is not None and session.phase is ExamPhase.REPLAN and result[0] is session:
            session.adopt(sim, result[1], result[2])
        session.tick(sim)
        idle = self._worker is None or not self._worker.is_alive()
        if session.phase is ExamPhase.REPLAN and idle:
            snap = sim.snapshot()
            args = (session, snap.q_rad, snap.capsule_position_estimate_m,
                    snap.capsule_heading_estimate)  # fmt: skip
            self._worker = threading.Thread(target=self._plan, args=args, daemon=True)
            self._worker.start()

    def _plan(self, session: ExamSession, q, position, heading) -> None:
        try:
            plan, refused = session.propose(q, position, heading)
        except Exception:
            log.exception("exam planning failed; the exam ends")
            plan, refused = None, 0
        with self._result_lock:
            if plan is not None:
                self._result = (session, plan, refused)
            elif self.session is session:
                session.phase = ExamPhase.DONE

    def wait_idle(self, timeout_s: float) -> None:
        """Wait for a running plan (tests and shutdown)."""
        worker = self._worker
        if worker is not None:
            worker.join(timeout_s)

    # -- status --------------------------------------------------------------------------------

    def status(self):
        """The exam's status for :class:`server.protocol.State`, or None without an exam."""
        from server import protocol as proto

        s = self.session
        if s is None:
            return None
        return proto.ExamStatus(
            phase=s.phase,
            progress=s.progress(),
            total=s.coverage.total,
            landmarks_complete=s.checklist(),
            plans=len(s.plans),
            paused_why=s.paused_why,
            gate_refusals=s.gate_refusals,
        )
