"""A training drill in the backend: the library's drill and scorer fed every control tick, the
attempt written to the records file at its start and at its end.

``python -m server --drill NAME --trainee ID [--training-db FILE]`` builds one
:class:`DrillRunner`. The drill (:mod:`sim.training.drills`) starts at the first control tick
at which a client holds the lease (the trainee took control): the attempt is then inserted as
``started`` and committed. Every tick after that (:meth:`DrillRunner.tick`, under the
simulation lock, at the period's start) the drill advances on the capsule's true pose and the
scorer (:mod:`sim.training.scores`) takes the period's sample. When the drill is done the
attempt is updated with its status, time, score and metrics; a backend stopped before that marks
it ``aborted``, as does an abort (``magcap/cmd/drill``, :meth:`DrillRunner.abort`); one killed
leaves it ``started`` (each write is its own committed transaction). A drill started at run time
(:mod:`server.drill_control`) also waits, before its clock starts, for the capsule's way to the
home hover it starts from (``ready``).

A records file that cannot be written (locked past the busy timeout, a full disk) is logged
and said in state (``records_error``): the drill runs on, and the arm never stops for it.

The gate's refusals of the trainee's commands are counted from the backend's events
(:meth:`DrillRunner.note_events`, any thread).
"""

from __future__ import annotations

import logging
import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from server import protocol as proto
from sim.training.drills import DrillName, DrillProgress, make_drill
from sim.training.records import AttemptStatus, TrainingStore, check_trainee
from sim.training.scores import AttemptScorer, observe

log = logging.getLogger(__name__)

#: Refusal codes that are the gate's interventions (not malformed input, floods or leases).
GATE_REFUSALS = frozenset(
    {
        proto.RejectCode.GATE,
        proto.RejectCode.GATE_VIOLATION,
        proto.RejectCode.OUT_OF_TANK,
        proto.RejectCode.TOO_CLOSE,
        proto.RejectCode.JOINT_LIMIT,
        proto.RejectCode.UNREACHABLE,
    }
)


class DrillRunner:
    """One attempt at a drill for the backend's simulation (module docstring).

    Args:
        sim: The simulation (its scene must be the drill's).
        name: The drill.
        trainee: The trainee's id (checked: :func:`sim.training.records.check_trainee`).
        seed: The drill's seed.
        db_path: The records file (opened here: a bad path fails before the loop starts).
        settings: What the attempt's ``settings`` column records besides the simulation's own.
        recording: The path of the session's recording, if any.
        start_m: Where the drill starts [m] (the compass's centre); the current target when
            None (at launch: the home hover).
        ready: Whether the clock may start, besides a lease holder (a drill started at run
            time waits for the capsule's way home: ``lambda: sim.route_done``).

    Raises:
        InvalidInputError: a bad trainee id, drill or seed, or a scene that is not the drill's.
        TrainingStoreError: the records file cannot be opened.
    """

    def __init__(
        self,
        sim,
        name: DrillName | str,
        trainee: str,
        seed: int,
        db_path: str | Path,
        *,
        settings: dict[str, Any] | None = None,
        recording: str | None = None,
        start_m: Any = None,
        ready: Callable[[], bool] = lambda: True,
    ) -> None:
        from sim.errors import InvalidInputError
        from sim.training.drills import drill_spec

        self.trainee = check_trainee(trainee)
        spec = drill_spec(name)
        if sim.config.scene is not spec.scene:
            raise InvalidInputError(
                "scene", str(sim.config.scene), f"{spec.scene} (the {spec.name} drill's)"
            )
        self.sim = sim
        start = sim.target_position_m.copy() if start_m is None else np.array(start_m, float)
        self.drill = make_drill(spec.name, seed, sim.params, start)
        self.scorer = AttemptScorer()
        self.store = TrainingStore(db_path)
        self._ready = ready
        self.aborted = False
        self.waiting_for: str | None = "lease"
        self.settings = dict(settings or {})
        self.recording = recording
        self.attempt_id: int | None = None
        self.client: str | None = None
        self.progress: DrillProgress = self.drill.progress()
        self.ended = False
        self.records_error: str | None = None
        """Why the records file could not be written (the drill runs on without it)."""
        self._lock = threading.Lock()

    # -- the loop (under the simulation lock) --------------------------------------------------

    def tick(self, holder: str | None) -> None:
        """One control period: start the attempt once ``holder`` holds the lease, then advance
        the drill and the scorer on the simulation's state; end the attempt when done."""
        if self.ended:
            return
        if self.attempt_id is None:
            if holder is None:
                self.waiting_for = "lease"
                return
            if not self._ready():
                self.waiting_for = "home"
                return
            self.waiting_for = None
            self._start(holder)
        progress = observe(self.sim, self.drill, self.scorer)
        with self._lock:
            self.progress = progress
        if progress.done:
            self._end(AttemptStatus.PASSED if progress.passed else AttemptStatus.FAILED)

    def _settings(self) -> dict[str, Any]:
        """The simulation's settings an attempt records (at its start, and at its end)."""
        cfg = self.sim.config
        return {
            "scene": str(cfg.scene),
            "field_model": str(cfg.field_model),
            "w_threshold": float(cfg.gate.w_threshold),
            "max_linear_speed": float(cfg.teleop.linear_m_s),
            "max_angular_speed": float(cfg.teleop.angular_rad_s),
            "localization_hz": float(cfg.sensor.rate_hz),
            "noise_std_m": float(cfg.sensor.noise_std_m),
            "heading_sensing": bool(cfg.sensor.heading_sensing),
        }

    def _start(self, holder: str) -> None:
        settings = {**self._settings(), "client": holder, **self.settings}
        self.client = holder
        try:
            self.attempt_id = self.store.start_attempt(
                self.trainee, self.drill.spec.name, self.drill.seed,
                settings=settings, recording=self.recording,
            )  # fmt: skip
        except sqlite3.Error as error:  # the drill runs on; the arm never stops for a file
            self.records_error = f"the attempt could not be recorded: {error}"
            self.attempt_id = 0
            log.error("%s", self.records_error)
            return
        log.info(
            "drill %s (seed %d) started for trainee %r: attempt %d",
            self.drill.spec.name, self.drill.seed, self.trainee, self.attempt_id,
        )  # fmt: skip

    def _end(self, status: AttemptStatus) -> None:
        with self._lock:
            scores = self.scorer.scores(self.progress)
        self.ended = True
        if self.records_error is None:
            try:
                self.store.finish_attempt(
                    self.attempt_id, status, completed=scores.completed, time_s=scores.time_s,
                    score=scores.score,
                    metrics={**scores.to_dict(), "settings_at_end": self._settings()},
                )  # fmt: skip
            except sqlite3.Error as error:
                self.records_error = f"the attempt's end could not be recorded: {error}"
                log.error("%s", self.records_error)
        log.info(
            "drill %s attempt %d %s: %d/%d in %.1f s, score %.1f",
            self.drill.spec.name, self.attempt_id, status, scores.found, scores.total,
            scores.time_s, scores.score,
        )  # fmt: skip

    @property
    def running(self) -> bool:
        """The attempt started and has not ended."""
        return self.attempt_id is not None and not self.ended

    def abort(self) -> bool:
        """End the running attempt as ``aborted`` (under the simulation lock); False when
        none runs."""
        if not self.running:
            return False
        self.aborted = True
        self._end(AttemptStatus.ABORTED)
        return True

    # -- any thread ----------------------------------------------------------------------------

    def note_events(self, events: list[proto.Event]) -> None:
        """Count the gate's refusals of the trainee's commands among ``events``."""
        for e in events:
            if (
                not e.accepted
                and e.code in GATE_REFUSALS
                and e.client is not None
                and e.client == self.client
                and not self.ended
            ):
                with self._lock:
                    self.scorer.refused()

    def status(self) -> proto.DrillStatus:
        """The drill's part of ``magcap/state``."""
        with self._lock:
            p = self.progress
        target, normal = p.target_position_m, p.target_normal
        return proto.DrillStatus(
            name=p.name,
            trainee=self.trainee,
            seed=p.seed,
            elapsed_s=float(p.elapsed_s),
            limit_s=float(p.limit_s),
            found=int(p.found),
            total=int(p.total),
            target_position=None if target is None or self.ended else proto.vec3(target),
            done=bool(p.done),
            passed=p.passed,
            started=self.attempt_id is not None,
            found_at_s=[float(x) for x in p.found_at_s],
            attempt=self.attempt_id or None,
            records_error=self.records_error,
            target_label=None if self.ended else p.target_label,
            target_normal=None if normal is None or self.ended else proto.vec3(normal),
            aborted=self.aborted,
            waiting_for=self.waiting_for if self.attempt_id is None else None,
        )

    def close(self) -> None:
        """The backend stops: an attempt still running is ``aborted``; the file is closed."""
        try:
            if self.attempt_id is not None and not self.ended:
                self._end(AttemptStatus.ABORTED)
        finally:
            self.store.close()
