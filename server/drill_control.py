"""The backend's training drill over its life: the one of ``--drill``, then any a client starts
at run time (``magcap/cmd/drill``), one :class:`~server.drill_runner.DrillRunner` at a time.

:class:`DrillControl` holds the current runner (None before any drill), feeds it every tick
and publishes its status (``State.drill``, the latest attempt's until another starts). A start
is prepared outside the simulation lock (:meth:`DrillControl.prepare`: the name, the scene, the
trainee id checked, the drill built, the records file opened; building the numbers drill's
markers the first time takes seconds) and installed under it by the command handler once the
way home is accepted (:meth:`DrillControl.install`). The records file (``--training-db``, by
default :func:`sim.training.records.default_db_path`) is opened only when a drill starts or a
client asks for attempts (:mod:`server.training_query`): a backend nobody trains on creates
no file.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server import protocol as proto
from server.drill_runner import DrillRunner
from sim.errors import MagcapError
from sim.training.drills import DrillName, drill_spec, make_drill
from sim.training.records import TrainingStoreError, check_trainee

if TYPE_CHECKING:
    from sim.simulation import Simulation

log = logging.getLogger(__name__)


class DrillStartError(MagcapError):
    """A drill start that cannot be prepared: the wire's code and the reason."""

    def __init__(self, code: proto.RejectCode, reason: str) -> None:
        self.code = code
        self.reason = reason
        super().__init__(reason)


class DrillControl:
    """The current drill of a backend's simulation (module docstring).

    Args:
        sim: The simulation.
        db_path: The records file every attempt goes to.
        runner: The drill of ``--drill``, if any.
        settings: What each attempt's ``settings`` column records besides the simulation's
            own (the backend's speed).
        recording: The session's recording path, if any.
    """

    def __init__(
        self,
        sim: Simulation,
        db_path: str | Path,
        *,
        runner: DrillRunner | None = None,
        settings: dict[str, Any] | None = None,
        recording: str | None = None,
    ) -> None:
        self.sim = sim
        self.db_path = Path(db_path)
        self.settings = dict(settings or {})
        self.recording = recording
        self._runner = runner
        self._lock = threading.Lock()

    @property
    def runner(self) -> DrillRunner | None:
        return self._runner

    # -- the loop ------------------------------------------------------------------------------

    def tick(self, holder: str | None) -> None:
        """One control period (under the simulation lock)."""
        if self._runner is not None:
            self._runner.tick(holder)

    def status(self) -> proto.DrillStatus | None:
        runner = self._runner
        return None if runner is None else runner.status()

    def note_events(self, events: list[proto.Event]) -> None:
        runner = self._runner
        if runner is not None:
            runner.note_events(events)

    # -- commands ------------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        """An attempt has started and not ended."""
        runner = self._runner
        return runner is not None and runner.running

    def prepare(self, name: str, trainee: str, seed: int) -> DrillRunner:
        """A runner for drill ``name`` of ``seed`` for ``trainee``, starting from the home
        hover once the way there has ended (any thread; not yet installed).

        Raises:
            DrillStartError: an unknown drill, a drill of another scene, a bad trainee id, a
                records file that cannot be opened.
        """
        try:
            spec = drill_spec(name)
        except MagcapError:
            known = ", ".join(d.value for d in DrillName)
            raise DrillStartError(
                proto.RejectCode.UNKNOWN_DRILL, f"unknown drill {name[:40]!r} (known: {known})"
            ) from None
        scene = self.sim.config.scene
        if spec.scene is not scene:
            raise DrillStartError(
                proto.RejectCode.WRONG_SCENE,
                f"the {spec.name} drill runs in the {spec.scene}; this backend runs the {scene} "
                f"(python -m server --scene {spec.scene})",
            )
        try:
            check_trainee(trainee)
        except MagcapError as error:
            raise DrillStartError(proto.RejectCode.INVALID_TRAINEE, f"trainee: {error}") from None
        sim = self.sim
        try:
            return DrillRunner(
                sim, spec.name, trainee, seed, self.db_path,
                settings={**self.settings, "started_by": "command"}, recording=self.recording,
                start_m=sim.home_position_m.copy(), ready=lambda: sim.route_done,
            )  # fmt: skip
        except TrainingStoreError as error:
            raise DrillStartError(
                proto.RejectCode.RECORDS_UNAVAILABLE, f"the trainee records: {error}"
            ) from None

    def install(self, runner: DrillRunner) -> None:
        """Make ``runner`` the current drill (under the simulation lock; the caller checked
        that no attempt runs); the previous one's file is closed."""
        with self._lock:
            previous, self._runner = self._runner, runner
        if previous is not None:
            self._close(previous)
        log.info(
            "drill %s (seed %d) set up for trainee %r: its clock starts at home",
            runner.drill.spec.name, runner.drill.seed, runner.trainee,
        )  # fmt: skip

    def abort(self) -> bool:
        """Abort the running attempt (under the simulation lock); False when none runs."""
        runner = self._runner
        return runner is not None and runner.abort()

    def warm_up_in_background(self) -> None:
        """Build the scene's drills once in a thread (the stomach's markers take seconds the
        first time): a start command is then answered at once."""
        names = [d for d in DrillName if drill_spec(d).scene is self.sim.config.scene]

        def build() -> None:
            for name in names:
                try:
                    make_drill(name, 0, self.sim.params, self.sim.home_position_m.copy())
                except Exception:
                    log.warning("building the %s drill failed", name, exc_info=True)

        threading.Thread(target=build, name="drill-warm-up", daemon=True).start()

    def close(self) -> None:
        """The backend stops: a running attempt is ``aborted``, the file closed."""
        runner, self._runner = self._runner, None
        if runner is not None:
            runner.close()

    @staticmethod
    def _close(runner: DrillRunner) -> None:
        try:
            runner.close()
        except Exception:
            log.warning("closing a drill's records failed", exc_info=True)
