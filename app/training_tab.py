"""The *Training* tab of one browser tab: the trainee's id, a drill to start, its live timer
and targets, the trainee's last attempts, the CUSUM learning curve and the expert's reference.

- Start asks the backend (``magcap/cmd/drill``: the lease holder only; the backend checks the
  id, the drill's scene and the gate, and sends the capsule home first); Abort ends the
  running attempt.
- The timer, what was found and the next target come from ``State.drill`` alone.
- The attempts come from the backend (``magcap/training/attempts``), which reads its records
  file: the console may run on another machine than the backend and never opens the file.
  They are asked for again when the trainee id or the drill's attempt changes (started, ended).
- The CUSUM curve (:mod:`sim.training.cusum`) is drawn from the selected drill's trials (the
  attempts that ended passed or failed), with its limits h0 (proficient below) and h1.
- The expert's reference (:mod:`app.drill_reference`) is shown beside the trainee's best time.
"""

from __future__ import annotations

import html
import threading
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import viser
import viser.uplot as uplot

from app.drill_reference import DrillReference
from server import protocol as proto
from sim.errors import MagcapError
from sim.training.cusum import CusumParameters, cusum
from sim.training.drills import DrillName
from sim.training.records import TRIAL_STATUSES, check_trainee

ATTEMPTS_SHOWN = 10
"""The list shows this many of the latest attempts."""
ATTEMPTS_ASKED = 500
"""Attempts asked for (the learning curve counts all of these)."""

STATUS_COLORS = {
    proto.AttemptStatus.PASSED: "#2f9e44",
    proto.AttemptStatus.FAILED: "#e03131",
    proto.AttemptStatus.ABORTED: "#868e96",
    proto.AttemptStatus.STARTED: "#1c7ed6",
}

AttemptsCallback = Callable[[proto.AttemptsReply | None, str | None], None]
"""Called with the backend's answer, or None and why there is none."""


class TrainingActions(Protocol):
    """What the tab's controls do; implemented by :class:`app.console.Console`."""

    def drill(
        self,
        tab_id: str,
        action: proto.DrillAction,
        name: str | None,
        trainee: str | None,
        seed: int,
    ) -> None: ...
    def query_attempts(self, tab_id: str, trainee: str, on_reply: AttemptsCallback) -> None: ...


def clock_text(seconds: float) -> str:
    """``m:ss.s``."""
    minutes, rest = divmod(max(0.0, float(seconds)), 60.0)
    return f"{int(minutes)}:{rest:04.1f}"


def drill_phase(d: proto.DrillStatus | None) -> str:
    """``none``, ``waiting``, ``running``, ``passed``, ``failed`` or ``aborted``."""
    if d is None:
        return "none"
    if d.aborted:
        return "aborted"
    if d.done:
        return "passed" if d.passed else "failed"
    return "running" if d.started else "waiting"


def drill_status_html(d: proto.DrillStatus | None) -> str:
    """The live line: the drill, its timer against the limit, found of total, the next
    target (``magcap-drill``, its phase and numbers in data attributes)."""
    phase = drill_phase(d)
    if d is None:
        body = "no drill: enter a trainee id, pick a drill and start it (take control first)"
        return f'<div id="magcap-drill" data-phase="none" style="padding:2px 12px">{body}</div>'
    waiting = {
        "lease": "the clock starts when the trainee takes control",
        "home": "the capsule goes home first; the clock starts there",
    }
    if phase == "waiting":
        what = waiting.get(d.waiting_for or "", "waiting")
    elif phase == "running":
        label = html.escape(d.target_label or "?")
        what = f'next target: <b id="magcap-drill-target">{label}</b>'
    elif phase == "aborted":
        what = "aborted"
    else:
        what = f"<b>{phase}</b> in {d.elapsed_s:.1f} s"
    error = (
        f'<br><span style="color:#e03131">{html.escape(d.records_error)}</span>'
        if d.records_error
        else ""
    )
    return (
        f'<div id="magcap-drill" data-phase="{phase}" data-elapsed="{d.elapsed_s:.2f}" '
        f'data-found="{d.found}" data-attempt="{d.attempt or ""}" style="padding:2px 12px">'
        f"<b>{html.escape(d.name.value)}</b> · trainee <code>{html.escape(d.trainee)}</code> · "
        f'seed {d.seed}<br><span id="magcap-drill-timer" style="font-size:1.4em;'
        f'font-family:monospace">{clock_text(d.elapsed_s)}</span> / {clock_text(d.limit_s)} · '
        f'found <b id="magcap-drill-found">{d.found}/{d.total}</b><br>{what}{error}</div>'
    )


def attempts_html(attempts: Sequence[proto.AttemptRecord], total: int) -> str:
    """The latest :data:`ATTEMPTS_SHOWN` attempts, newest first (``magcap-attempts``)."""
    shown = list(reversed(attempts[-ATTEMPTS_SHOWN:]))
    if not shown:
        return '<div id="magcap-attempts" data-count="0" style="padding:2px 12px">no attempts</div>'
    rows = []
    for a in shown:
        time_s = "—" if a.time_s is None else f"{a.time_s:.1f} s"
        score = "—" if a.score is None else f"{a.score:.0f}"
        found = "—" if a.found is None else f"{a.found}/{a.total}"
        color = STATUS_COLORS[a.status]
        rows.append(
            f'<tr data-id="{a.id}" data-status="{a.status.value}"><td>#{a.id}</td>'
            f"<td>{a.drill.value}</td><td>{a.seed}</td>"
            f'<td style="color:{color}">{a.status.value}</td><td>{time_s}</td><td>{found}</td>'
            f"<td>{score}</td></tr>"
        )
    head = "".join(
        f"<th>{h}</th>" for h in ("#", "drill", "seed", "status", "time", "found", "score")
    )
    return (
        f'<div style="padding:2px 12px;font-size:0.85em">{len(attempts)} of {total} attempts'
        f'<table id="magcap-attempts" data-count="{len(attempts)}" style="width:100%">'
        f"<tr>{head}</tr>{''.join(rows)}</table></div>"
    )


def trials(attempts: Sequence[proto.AttemptRecord], drill: DrillName) -> list[proto.AttemptRecord]:
    """The attempts at ``drill`` that are trials of its learning curve."""
    return [a for a in attempts if a.drill is drill and a.status in TRIAL_STATUSES]


def reference_html(
    drill: DrillName, seed: int, reference: DrillReference, mine: Sequence[proto.AttemptRecord]
) -> str:
    """The expert's time beside the trainee's best and last (``magcap-drill-reference``)."""
    run = reference.of(drill, seed)
    if run is None:
        expert = "expert's reference: none (python -m sim.experiments drills)"
    else:
        verdict = "" if run.passed else " (failed)"
        expert = (
            f'expert\'s reference <b id="magcap-reference-time">{run.time_s:.1f} s</b>{verdict}'
            f" · score {run.score:.0f} (seed {run.seed})"
        )
    passed = [a.time_s for a in mine if a.status is proto.AttemptStatus.PASSED and a.time_s]
    yours = "yours: no pass yet"
    if passed:
        yours = f"yours: best {min(passed):.1f} s · last pass {passed[-1]:.1f} s"
    return (
        f'<div id="magcap-drill-reference" style="padding:2px 12px;font-size:0.9em">'
        f"<b>{drill.value}</b>: {expert}<br>{yours}</div>"
    )


def cusum_data(
    mine: Sequence[proto.AttemptRecord], params: CusumParameters
) -> tuple[np.ndarray, ...]:
    """The plot's columns: attempt number (0 = before the first), CUSUM, h0, h1."""
    curve = cusum([a.status is proto.AttemptStatus.FAILED for a in mine], params)
    x = np.arange(len(curve.values) + 1, dtype=float)
    y = np.array([0.0, *curve.values])
    return x, y, np.full_like(x, params.h0), np.full_like(x, params.h1)


class TrainingTab:
    """The tab's GUI in one browser tab (module docstring).

    Args:
        gui: The tab's GUI (elements are added where this is called).
        tab_id: The tab's client id.
        actions: What the controls do.
        reference: The expert's reference.
        notify: Shows a message in this browser tab (title, body).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        tab_id: str,
        actions: TrainingActions,
        reference: DrillReference,
        notify: Callable[[str, str], None],
    ) -> None:
        self.tab_id = tab_id
        self.actions = actions
        self.reference = reference
        self.params = CusumParameters()
        self._notify = notify
        self._lock = threading.Lock()
        self._attempts: list[proto.AttemptRecord] = []
        self._total = 0
        self._asked_for: str | None = None
        self._seen_key: tuple | None = None
        self._seed = 0
        self.trainee = gui.add_text(
            "Trainee id", "", hint="1–128 printable characters, stored verbatim"
        )
        self.drill_name = gui.add_dropdown("Drill", [d.value for d in DrillName])
        self.seed = gui.add_number(
            "Drill seed", 0, min=0, max=proto.DRILL_SEED_MAX, step=1, hint="the compass's order, "
            "the markers' places",
        )  # fmt: skip
        self.start = gui.add_button(
            "Start drill", icon=viser.Icon.PLAYER_PLAY, hint="Send the capsule home and start"
        )
        self.abort = gui.add_button("Abort drill", icon=viser.Icon.PLAYER_STOP)
        self.status_html = gui.add_html(drill_status_html(None))
        self.reference_html = gui.add_html("")
        self.attempts_html = gui.add_html(attempts_html([], 0))
        self.refresh = gui.add_button("Refresh attempts", icon=viser.Icon.REFRESH)
        p = self.params
        self.cusum_plot = gui.add_uplot(
            data=cusum_data([], p),
            series=(
                uplot.Series(label="attempt"),
                uplot.Series(label="CUSUM", stroke="#1c7ed6", width=2),
                uplot.Series(label="h0 (proficient)", stroke="#2f9e44", width=1.5, dash=[6, 4]),
                uplot.Series(label="h1 (unacceptable)", stroke="#e03131", width=1.5, dash=[6, 4]),
            ),
            scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
            title=f"CUSUM (p0 {p.p0:g}, p1 {p.p1:g}, α {p.alpha:g}, β {p.beta:g})",
            aspect=1.6,
        )
        self.controls = [self.start, self.abort]
        self.start.on_click(lambda e: self._start())
        self.abort.on_click(
            lambda e: self.actions.drill(self.tab_id, proto.DrillAction.ABORT, None, None, 0)
        )
        self.refresh.on_click(lambda e: self.ask())
        self.trainee.on_update(lambda e: self.ask() if e.client is not None else None)
        self.drill_name.on_update(lambda e: self._redraw())
        self._redraw()

    # -- controls ------------------------------------------------------------------------------

    def _start(self) -> None:
        trainee = self.trainee.value
        try:
            check_trainee(trainee)
        except MagcapError as error:
            self._notify("Trainee id refused", str(error))
            return
        seed = int(self.seed.value)
        self.actions.drill(
            self.tab_id, proto.DrillAction.START, self.drill_name.value, trainee, seed
        )

    def ask(self) -> None:
        """Ask the backend for the trainee's attempts (the answer redraws the tab)."""
        trainee = self.trainee.value
        try:
            check_trainee(trainee)
        except MagcapError:
            return
        self._asked_for = trainee
        self.actions.query_attempts(self.tab_id, trainee, self._on_attempts)

    def _on_attempts(self, reply: proto.AttemptsReply | None, error: str | None) -> None:
        """The backend's answer (the bus's thread)."""
        if reply is None or not reply.accepted:
            why = error if reply is None else reply.reason or "refused"
            self.attempts_html.content = (
                f'<div id="magcap-attempts" data-count="-1" style="padding:2px 12px">attempts '
                f"unavailable: {html.escape(why)}</div>"
            )
            return
        if reply.trainee != self.trainee.value:
            return  # an answer about an id typed over since
        with self._lock:
            self._attempts, self._total = list(reply.attempts), reply.total
        self._redraw()

    # -- updates -------------------------------------------------------------------------------

    def update(self, s: proto.State | None) -> None:
        """The live line from state (about 10 Hz); the attempts asked again when the drill's
        attempt starts or ends."""
        d = None if s is None else s.drill
        content = drill_status_html(d)
        if content != self.status_html.content:
            self.status_html.content = content
        if d is None:
            return
        if not self.trainee.value:  # a drill started elsewhere (--drill): show its trainee
            self.trainee.value = d.trainee
        self._seed = d.seed
        key = (d.attempt, d.started, d.done, d.aborted)
        if key != self._seen_key:
            self._seen_key = key
            if d.trainee == self.trainee.value:
                self.ask()

    def _redraw(self) -> None:
        with self._lock:
            attempts, total = list(self._attempts), self._total
        drill = DrillName(self.drill_name.value)
        mine = trials(attempts, drill)
        self.attempts_html.content = attempts_html(attempts, total)
        self.reference_html.content = reference_html(drill, self._seed, self.reference, mine)
        self.cusum_plot.data = cusum_data(mine, self.params)


__all__ = [
    "ATTEMPTS_SHOWN",
    "TrainingActions",
    "TrainingTab",
    "attempts_html",
    "clock_text",
    "cusum_data",
    "drill_phase",
    "drill_status_html",
    "reference_html",
    "trials",
]
