"""The console: glue between the bus (Zenoh), the shared 3D scene and one panel per browser tab.

- Each browser tab is its own client on the bus, ``<console-id>.<n>``, with its own liveliness
  token: it takes the lease or watches, independently of the other tabs. A tab that takes the
  lease keeps the lease token of the reply (per tab, in this process only) and sends it with
  each of its lease-gated commands.
- One UI thread applies the latest state to the scene and the panels at ``ui_hz`` (it wakes
  on each new state, so a change reaches the page within one state period plus one tick),
  with slower readouts (``slow_hz``) and plots (``plot_hz``).
- Commands go through :class:`app.bus.Bus` (a worker thread); their results come back here,
  where refusals become a notification in the commanding tab and a line in every tab's log.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from app import drive, jog
from app.bus import Bus, CommandResult, ConnectionStatus
from app.camera_view import CoverageTint
from app.drill_reference import DrillReference
from app.history import History
from app.jfa_overlay import JfaOverlay
from app.panel import REFUSAL_LOG_LENGTH, Panel, Refusal
from app.scene import ConsoleScene
from app.training_tab import ATTEMPTS_ASKED
from server import protocol as proto
from sim.params import Params

log = logging.getLogger(__name__)

UI_HZ = 30.0
"""Rate at which state is applied to the scene and the fast panel lines [Hz]."""
SLOW_HZ = 10.0
"""Rate of the readouts and control enabling [Hz]."""
PLOT_HZ = 4.0
"""Rate of the plot updates [Hz] (each sends a 30 s window)."""
DROPPED_HOLDER_NOTICE_S = 60.0
"""A tab that opens this long after the holding tab disconnected is told so [s]: a dropped
websocket comes back as a new tab (viser gives it a new client), without the lease."""


@dataclass(frozen=True)
class DroppedHolder:
    """The tab that held the lease when it disconnected, and when (its lease was released)."""

    tab_id: str
    monotonic_s: float
    wall_clock: str


@dataclass
class Tab:
    """One browser tab: its bus identity and its panel."""

    client: viser.ClientHandle
    tab_id: str
    panel: Panel
    pending: dict[int, str] = field(default_factory=dict)
    """What each of its commands in flight was (seq → description), for the refusal text."""
    token: str | None = None
    """The lease token this tab's ``take`` returned (one per tab, never shown or shared):
    every lease-gated command of the tab carries it."""


class Console:
    """Serves the viser page for the backend reached through ``bus``.

    Args:
        server: The viser server (already bound; see :mod:`app.__main__`).
        bus: The started bus.
        params: Geometry for the scene.
        ui_hz, slow_hz, plot_hz: Update rates (see the module docstring).
        reference: The expert's reference on the drills (the shipped one by default).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        bus: Bus,
        params: Params,
        *,
        ui_hz: float = UI_HZ,
        slow_hz: float = SLOW_HZ,
        plot_hz: float = PLOT_HZ,
        reference: DrillReference | None = None,
    ) -> None:
        self.server = server
        self.reference = reference or DrillReference.load()
        self.bus = bus
        self.params = params
        self.ui_period_s = 1.0 / ui_hz
        self.slow_period_s = 1.0 / slow_hz
        self.plot_period_s = 1.0 / plot_hz
        server.gui.configure_theme(control_width="large", show_logo=False, show_share_button=False)
        # The panel docked beside the 3D view rather than floating over it: the browser then
        # renders only the visible part of the scene (in software rendering every pixel
        # counts), and nothing of the scene hides under the panel.
        server.gui.main_panel.dock_right()
        self.scene = ConsoleScene(server, params)
        self.scene.on_target_drag(self._on_target_drag)
        self.jfa_overlay = JfaOverlay(server, params)
        self._arm_missing_said: str | None = None
        self.coverage_tint = CoverageTint(server, params)
        self.w_history = History(("w", "threshold"))
        self.error_history = History(("tracking_error_m",))
        self.refusals: deque[Refusal] = deque(maxlen=REFUSAL_LOG_LENGTH)
        self._refusals_changed = threading.Event()
        self._last_refusal_key: tuple[str, str, str] | None = None
        self._last_refusal_t = 0.0
        self._tabs: dict[int, Tab] = {}
        self._tabs_lock = threading.Lock()
        self._dropped_holder: DroppedHolder | None = None
        self.driver = drive.TwistDriver(
            lambda: self.bus.state, bus.next_seq, self.token_of, self._send
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        bus.on_event(self._on_event)
        bus.on_alive(self._on_alive)

    # ---------------------------------------------------------------------------------------
    # Tabs
    # ---------------------------------------------------------------------------------------

    def tab_id_of(self, client: viser.ClientHandle) -> str:
        """The bus client id of a browser tab."""
        return f"{self.bus.console_id}.{client.client_id}"

    def _on_connect(self, client: viser.ClientHandle) -> None:
        tab_id = self.tab_id_of(client)
        self.bus.declare_client(tab_id)
        panel = Panel(
            client, tab_id, self, self.w_history, self.error_history, reference=self.reference
        )
        panel.show_refusals(list(self.refusals))
        self.scene.frame_camera(client)
        with self._tabs_lock:
            self._tabs[client.client_id] = Tab(client, tab_id, panel)
            dropped = self._dropped_holder
        log.info("tab %s connected", tab_id)
        state = self.bus.state
        if (
            dropped is not None
            and time.monotonic() - dropped.monotonic_s < DROPPED_HOLDER_NOTICE_S
            and state is not None
            and state.lease in (None, dropped.tab_id)  # its release may still be on its way
        ):
            # Most often this very browser tab, back after its websocket dropped: say why it
            # no longer has control rather than leave the operator to guess (unless another
            # tab has taken control since).
            panel.notify(
                "Control was released",
                f"The tab that held control ({dropped.tab_id}) disconnected at "
                f"{dropped.wall_clock}: its connection to the console dropped, or it was closed. "
                "Its control was released; take control again to continue.",
                color="yellow",
                seconds=20.0,
            )

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._tabs_lock:
            tab = self._tabs.pop(client.client_id, None)
        if tab is None:
            return
        self.driver.release(tab.tab_id)  # a tab gone mid-drive stops its drive at once
        state = self.bus.state
        if state is not None and state.lease == tab.tab_id:
            with self._tabs_lock:
                self._dropped_holder = DroppedHolder(
                    tab.tab_id, time.monotonic(), time.strftime("%H:%M:%S")
                )
        if tab.token is not None:
            # Hand the lease back at once rather than leaving it to the token's disappearance.
            self.bus.send(
                proto.LeaseCommand(
                    client=tab.tab_id, action=proto.LeaseAction.RELEASE, token=tab.token
                )
            )
        self.bus.undeclare_client(tab.tab_id)
        log.info("tab %s disconnected", tab.tab_id)

    def tabs(self) -> list[Tab]:
        """A snapshot of the connected tabs."""
        with self._tabs_lock:
            return list(self._tabs.values())

    def _tab(self, tab_id: str) -> Tab | None:
        for tab in self.tabs():
            if tab.tab_id == tab_id:
                return tab
        return None

    # ---------------------------------------------------------------------------------------
    # PanelActions (called from viser's callbacks: never block)
    # ---------------------------------------------------------------------------------------

    def _send(
        self, tab_id: str, command: Any, what: str, *, expires_s: float | None = None
    ) -> None:
        tab = self._tab(tab_id)
        seq = getattr(command, "seq", None)
        if tab is not None and seq is not None:
            tab.pending[seq] = what
        self.bus.send(command, lambda r: self._on_result(tab_id, what, r), expires_s=expires_s)

    def token_of(self, tab_id: str) -> str | None:
        """The lease token of a tab (None when it holds no lease)."""
        tab = self._tab(tab_id)
        return None if tab is None else tab.token

    def take_lease(self, tab_id: str) -> None:
        cmd = proto.LeaseCommand(
            client=tab_id,
            action=proto.LeaseAction.TAKE,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
        )
        self._send(tab_id, cmd, "take control")

    def release_lease(self, tab_id: str) -> None:
        cmd = proto.LeaseCommand(
            client=tab_id,
            action=proto.LeaseAction.RELEASE,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
        )
        self._send(tab_id, cmd, "release")

    def estop(self, tab_id: str) -> None:
        self._send(tab_id, proto.EstopCommand(client=tab_id, seq=self.bus.next_seq()), "E-STOP")

    def reset(self, tab_id: str) -> None:
        cmd = proto.ResetCommand(
            client=tab_id, seq=self.bus.next_seq(), token=self.token_of(tab_id)
        )
        self._send(tab_id, cmd, "reset")

    def jog(self, tab_id: str, button: jog.JogButton, step: float, frame: proto.JogFrame) -> None:
        cmd = proto.JogCommand(
            client=tab_id,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
            kind=button.kind,
            frame=frame,
            delta=button.delta(step),
        )
        self._send(tab_id, cmd, f"jog {button.label}")

    def drive_tick(
        self, tab_id: str, button: jog.JogButton, frame: proto.JogFrame, fraction: float
    ) -> None:
        self.driver.tick(tab_id, button, frame, fraction)

    def end_drive(self, tab_id: str) -> None:
        self.driver.release(tab_id)

    def preset(self, tab_id: str, action: proto.PresetAction, name: str | None) -> None:
        cmd = proto.PresetCommand(
            client=tab_id,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
            action=action,
            name=name,
        )
        self._send(tab_id, cmd, f"preset {action.value}" + (f" {name}" if name else ""))

    def drill(
        self,
        tab_id: str,
        action: proto.DrillAction,
        name: str | None,
        trainee: str | None,
        seed: int,
    ) -> None:
        cmd = proto.DrillCommand(
            client=tab_id,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
            action=action,
            name=name,
            trainee=trainee,
            seed=seed,
        )
        self._send(tab_id, cmd, f"drill {action.value}" + (f" {name}" if name else ""))

    def query_attempts(self, tab_id: str, trainee: str, on_reply) -> None:
        """Ask the backend for ``trainee``'s attempts (the Training tab's list and curve)."""
        query = proto.AttemptsQuery(client=tab_id, trainee=trainee, limit=ATTEMPTS_ASKED)
        self.bus.query_attempts(query, on_reply)

    def preview(
        self, tab_id: str, frame: proto.JogFrame, position_step: float, heading_step: float
    ) -> None:
        """Ask the backend to preview the jog buttons at these steps (the holder's tab)."""
        token = self.token_of(tab_id)
        if token is None:
            return
        cmd = proto.PreviewCommand(
            client=tab_id,
            seq=self.bus.next_seq(),
            token=token,
            frame=frame,
            position_step=position_step,
            heading_step=heading_step,
        )
        self._send(tab_id, cmd, "gate preview")

    def config(self, tab_id: str, **settings: object) -> None:
        cmd = proto.ConfigCommand(
            client=tab_id, seq=self.bus.next_seq(), token=self.token_of(tab_id), **settings
        )
        self._send(tab_id, cmd, "settings " + ", ".join(settings))

    def set_display(self, field_lines: bool, forces: bool) -> None:
        self.scene.show_field_lines = field_lines
        self.scene.show_forces = forces
        # The scene is shared: mirror the choice in the other tabs' checkboxes.
        for tab in self.tabs():
            tab.panel.show_field_lines.value = field_lines
            tab.panel.show_forces.value = forces

    def set_jfa_map(self, visible: bool) -> None:
        """Show or hide the jfa-map slice (shared scene: every tab's checkbox follows)."""
        self.jfa_overlay.set_visible(visible)
        for tab in self.tabs():
            tab.panel.show_jfa_map.value = visible

    def _on_target_drag(
        self, client: viser.ClientHandle | None, position: np.ndarray, heading: np.ndarray
    ) -> None:
        if client is None:
            self.scene.release_target(False)
            return
        tab_id = self.tab_id_of(client)
        cmd = proto.TargetCommand(
            client=tab_id,
            seq=self.bus.next_seq(),
            token=self.token_of(tab_id),
            position=proto.vec3(position),
            heading=proto.vec3(heading / np.linalg.norm(heading)),
        )
        self._send(tab_id, cmd, "target (gizmo)")

    # ---------------------------------------------------------------------------------------
    # Results, events, liveliness (from the bus threads)
    # ---------------------------------------------------------------------------------------

    def _on_result(self, tab_id: str, what: str, result: CommandResult) -> None:
        tab = self._tab(tab_id)
        seq = getattr(result.command, "seq", None)
        if tab is not None and seq is not None:
            tab.pending.pop(seq, None)
        if result.name is proto.CommandName.TARGET:
            self.scene.release_target(result.accepted)
        if result.name is proto.CommandName.LEASE and tab is not None and result.accepted:
            take = result.command.action is proto.LeaseAction.TAKE
            tab.token = result.reply.token if take else None
            if take:
                tab.panel.request_preview()  # the backend previews this tab's steps
        if result.accepted:
            return  # accepted commands do not nag
        if isinstance(result.command, proto.TwistCommand) and result.reply is None:
            return  # a dropped twist refresh: the next one (or the dead-man) takes over
        reply = result.reply
        refusal = Refusal(
            wall_time=time.time(),
            client=tab_id,
            what=what,
            reason=result.reason,
            w_now=reply.w_now if reply else None,
            w_predicted=reply.w_predicted if reply else None,
            code=reply.code if reply else None,
        )
        key = (tab_id, what, refusal.reason)
        repeated = key == self._last_refusal_key and refusal.wall_time - self._last_refusal_t < 1.0
        self._last_refusal_key, self._last_refusal_t = key, refusal.wall_time
        if repeated:
            return  # the same refusal again (a held jog's refreshes): once is enough
        self._log_refusal(refusal)
        if tab is not None:
            try:
                tab.panel.notify_refusal(refusal)
            except Exception:  # the tab closed meanwhile
                log.debug("could not notify %s", tab_id, exc_info=True)

    def _on_event(self, event: proto.Event) -> None:
        """Other clients' refusals go into the log too (ours are logged from their replies)."""
        if event.accepted or event.client is None:
            return
        if (
            event.client.startswith(self.bus.console_id + ".")
            or event.client == self.bus.console_id
        ):
            return
        what = event.command.value if event.command is not None else "command"
        self._log_refusal(
            Refusal(
                time.time(),
                event.client,
                what,
                event.reason or "refused",
                event.w_now,
                event.w_predicted,
                event.code,
            )
        )

    def _log_refusal(self, refusal: Refusal) -> None:
        self.refusals.append(refusal)
        self._refusals_changed.set()

    def _on_alive(self, alive: bool) -> None:
        title, body, color = (
            ("Backend connected", "State is arriving again.", "green")
            if alive
            else (
                "Backend disconnected",
                "Its liveliness token is gone; waiting for it to return.",
                "yellow",
            )
        )
        for tab in self.tabs():
            try:
                tab.panel.notify(title, body, color=color, seconds=4.0)
            except Exception:
                log.debug("could not notify %s", tab.tab_id, exc_info=True)

    # ---------------------------------------------------------------------------------------
    # UI loop
    # ---------------------------------------------------------------------------------------

    def start(self) -> None:
        """Start the UI thread."""
        self._thread = threading.Thread(target=self._loop, name="console-ui", daemon=True)
        self._thread.start()
        self.driver.start()

    def stop(self) -> None:
        """Stop the UI thread and the map's worker process."""
        self._stop.set()
        self.driver.stop()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.jfa_overlay.close()

    def _loop(self) -> None:
        last_applied: proto.State | None = None
        last_state: proto.State | None = None
        last_tick = last_slow = last_plot = 0.0
        while not self._stop.is_set():
            self.bus.state_arrived.wait(timeout=self.slow_period_s)
            now = time.monotonic()
            # Throttle to ui_hz: a state arriving sooner waits for the next tick.
            if now - last_tick < self.ui_period_s:
                time.sleep(self.ui_period_s - (now - last_tick))
                now = time.monotonic()
            self.bus.state_arrived.clear()
            last_tick = now
            state = self.bus.state
            status = self.bus.status
            try:
                if state is not None and state is not last_state:
                    last_state = state
                    # Only new content moves the scene (and counts as an applied state).
                    if proto.is_new_content(last_applied, state):
                        last_applied = state
                        self._apply(state)
                consoles = len(self.bus.alive_clients - {self.bus.console_id})
                slow = now - last_slow >= self.slow_period_s
                plot = now - last_plot >= self.plot_period_s
                last_slow = now if slow else last_slow
                last_plot = now if plot else last_plot
                refusals = list(self.refusals) if self._refusals_changed.is_set() else None
                self._refusals_changed.clear()
                camera, coverage = self.bus.camera, self.bus.coverage
                for tab in self.tabs():
                    self._update_tab(
                        tab, status, state, last_applied, consoles, slow, plot, refusals
                    )
                    self._update_camera(tab, camera, coverage, state if slow else None)
                if slow:
                    self.coverage_tint.update(coverage)
            except Exception:
                log.exception("UI update failed")

    def _apply(self, state: proto.State) -> None:
        self.scene.update(state)
        missing = self.scene.arm.missing
        if missing is not None and missing != self._arm_missing_said:
            for tab in self.tabs():
                try:
                    tab.panel.notify("Arm not drawn", missing, color="yellow", seconds=10.0)
                except Exception:
                    log.debug("could not notify %s", tab.tab_id, exc_info=True)
        self._arm_missing_said = missing
        self.jfa_overlay.update(state)
        self.w_history.append(state.t, (state.w, state.w_threshold))
        self.error_history.append(state.t, (state.tracking_error_m,))

    def _update_camera(
        self,
        tab: Tab,
        camera: tuple[bytes, proto.CameraFrame] | None,
        coverage: proto.CoverageReport | None,
        state: proto.State | None,
    ) -> None:
        """The panel's camera and checklist, the large view's frame and (given ``state``, at
        the slow rate) its overlay."""
        try:
            tab.panel.camera.update(camera, coverage)
            tab.panel.pad.update_image(camera)
            if state is not None:
                tab.panel.pad.update_overlay(state)
        except RuntimeError:
            log.debug("tab %s gone during update", tab.tab_id, exc_info=True)

    def _update_tab(
        self,
        tab: Tab,
        status: ConnectionStatus,
        state: proto.State | None,
        applied: proto.State | None,
        consoles: int,
        slow: bool,
        plot: bool,
        refusals: list[Refusal] | None,
    ) -> None:
        """``state``: the latest received (readouts, lease); ``applied``: the latest applied
        to the scene (the applied-state line)."""
        try:
            tab.panel.update_fast(status, applied, consoles)
            if slow:
                tab.panel.update_slow(status, state)
                tab.panel.show_preview(self.bus.preview, state)
                tab.panel.show_jfa_status(self.jfa_overlay.status.value, self.jfa_overlay.detail)
            if plot:
                tab.panel.update_plots()
            if refusals is not None:
                tab.panel.show_refusals(refusals)
        except RuntimeError:
            # Handles of a tab that closed during the update: its disconnect callback follows.
            log.debug("tab %s gone during update", tab.tab_id, exc_info=True)


__all__ = [
    "DROPPED_HOLDER_NOTICE_S",
    "PLOT_HZ",
    "SLOW_HZ",
    "UI_HZ",
    "Console",
    "DroppedHolder",
    "Tab",
]
