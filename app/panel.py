"""The control panel of one browser tab: status, lease, e-stop, jogs, gate, presets, readouts.

Each tab gets its own panel (built on ``client.gui``), because each tab is its own operator
identity: it holds the lease or it is an observer, and its buttons are enabled accordingly.
The panel only shows messages and turns clicks into calls on a :class:`PanelActions`; it never
talks to Zenoh itself.

Update rates: :meth:`Panel.update_fast` (status line, applied-state line) runs at the UI rate,
:meth:`Panel.update_slow` (readouts, enabling) at about 10 Hz, :meth:`Panel.update_plots` at a
few Hz: each plot update sends its whole 30 s window to the browser.
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np
import viser
import viser.uplot as uplot

from app import jog
from app.bus import ConnectionStatus
from app.camera_view import CameraPanel
from app.drill_reference import DrillReference
from app.drive_pad import DrivePad, bind
from app.drive_view import Layout
from app.gate_zone import ZONE_COLORS, gate_zone
from app.history import History
from app.scene import FORCE_SCALE_M_PER_N, Colors, hex_color
from app.training_tab import TrainingActions, TrainingTab
from server import protocol as proto
from sim.arm.registry import ArmName
from sim.scenario.maneuvers import ManeuverName

REFUSAL_LOG_LENGTH = 8
"""The panel lists this many of the latest refusals."""
UR_JOINT_LABELS = ("shoulder pan", "shoulder lift", "elbow", "wrist 1", "wrist 2", "wrist 3")
"""The joint readouts' labels for a Universal Robots arm (its URDF's names are terse)."""
UR_ARMS = (None, ArmName.UR3, ArmName.UR5, ArmName.UR10)
"""The arms those labels are for (None: a state that does not name its arm, the UR5's)."""


def joint_labels(s: proto.State) -> tuple[str, ...]:
    """A label per joint of ``s``: the UR arms' usual names, else the URDF's joint names, else
    ``joint 1`` …"""
    n = len(s.q)
    if s.arm in UR_ARMS and n == len(UR_JOINT_LABELS):
        return UR_JOINT_LABELS
    if len(s.joint_names) == n:
        return tuple(s.joint_names)
    return tuple(f"joint {i + 1}" for i in range(n))


def format_weights(weights) -> str:
    """W's diagonal as the panel's text field shows it."""
    return ", ".join(f"{w:g}" for w in (round(float(x), 4) for x in weights))


def parse_weights(text: str) -> tuple[float, ...] | None:
    """The weights typed in the panel (commas or spaces between them), or None when they are
    not all finite numbers. How many and how large is the backend's to judge (it says why)."""
    try:
        values = tuple(float(x) for x in text.replace(",", " ").split())
    except ValueError:
        return None
    return values if values and all(map(math.isfinite, values)) else None


LOCALIZATION_RATES_HZ = ("30", "60", "90")
"""The paper's localization rates, offered in the settings."""


PREVIEW_COLORS = {
    proto.PreviewCode.ALLOWED: "green",
    proto.PreviewCode.NEAR: "orange",
    proto.PreviewCode.REFUSED: "red",
}
"""Jog button colours for the gate preview's verdicts."""


class Role(StrEnum):
    """This tab's part in operating the backend."""

    OPERATOR = "operator"
    """This tab holds the lease."""
    OBSERVER = "observer"
    """Another client holds the lease, or nobody does."""


@dataclass(frozen=True)
class Refusal:
    """One refused command, as the log shows it.

    Attributes:
        wall_time: ``time.time()`` when it was seen.
        client: Sender's client id.
        what: What was commanded (``jog +Z``, ``target``, ...).
        reason: The backend's reason (or why no reply came).
        w_now, w_predicted: The gate's numbers, when the backend gave them.
        code: Machine-readable reason, when given.
    """

    wall_time: float
    client: str | None
    what: str
    reason: str
    w_now: float | None = None
    w_predicted: float | None = None
    code: proto.RejectCode | None = None

    def w_text(self) -> str:
        """``w now 0.83 → predicted 0.41`` (empty when the backend sent neither)."""
        parts = []
        if self.w_now is not None:
            parts.append(f"w now {self.w_now:.3g}")
        if self.w_predicted is not None:
            parts.append(f"predicted {self.w_predicted:.3g}")
        return " → ".join(parts)


class PanelActions(TrainingActions, Protocol):
    """What the panel's controls do; implemented by :class:`app.console.Console`."""

    def take_lease(self, tab_id: str) -> None: ...
    def release_lease(self, tab_id: str) -> None: ...
    def estop(self, tab_id: str) -> None: ...
    def reset(self, tab_id: str) -> None: ...
    def jog(
        self, tab_id: str, button: jog.JogButton, step: float, frame: proto.JogFrame
    ) -> None: ...
    def drive_tick(
        self, tab_id: str, button: jog.JogButton, frame: proto.JogFrame, fraction: float
    ) -> None: ...
    def end_drive(self, tab_id: str) -> None: ...
    def preset(self, tab_id: str, action: proto.PresetAction, name: str | None) -> None: ...
    def config(self, tab_id: str, **settings: object) -> None: ...
    def preview(
        self, tab_id: str, frame: proto.JogFrame, position_step: float, heading_step: float
    ) -> None: ...
    def set_display(self, field_lines: bool, forces: bool) -> None: ...
    def set_jfa_map(self, visible: bool) -> None: ...


def _fmt_vec_mm(v: Sequence[float]) -> str:
    return " ".join(f"{1e3 * x:7.1f}" for x in v)


def heading_angles_deg(h: Sequence[float]) -> tuple[float, float]:
    """Elevation (−90° = pointing down) and azimuth (from +x toward +y) of a heading [deg]."""
    x, y, z = (float(c) for c in h)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, z))))
    azimuth = math.degrees(math.atan2(y, x)) if math.hypot(x, y) > 1e-9 else 0.0
    return elevation, azimuth


def _angle_deg(a: Sequence[float], b: Sequence[float]) -> float:
    dot = float(np.clip(np.dot(a, b), -1.0, 1.0))
    return math.degrees(math.acos(dot))


def _badge(text: str, color: str) -> str:
    return (
        f'<span style="display:inline-block;padding:1px 8px;border-radius:9px;'
        f'background:{color};color:white;font-weight:600">{html.escape(text)}</span>'
    )


def preset_status_html(s: proto.State) -> str:
    """The preset line: name, state and progress; for the auto-exam its phase, coverage,
    checklist count, plans and why it paused; why a preset paused by itself (the gate)."""
    exam = s.exam
    if exam is not None:
        done = sum(exam.landmarks_complete.values())
        why = f" ({html.escape(exam.paused_why)})" if exam.paused_why else ""
        line = (
            f'<span id="magcap-exam-status" data-phase="{exam.phase.value}" '
            f'data-progress="{exam.progress:.4f}">exam <b>{exam.phase.value}</b>{why} · '
            f"coverage {100.0 * exam.total:.1f}% · landmarks {done}/{len(exam.landmarks_complete)}"
            f" · plan {exam.plans} · gate refusals {exam.gate_refusals} · "
            f'<span id="magcap-preset-progress">{100.0 * exam.progress:.0f}%</span></span>'
        )
    else:
        name = html.escape(s.preset or "none")
        line = (
            f"preset <b>{name}</b>: {s.preset_state.value} · "
            f'<span id="magcap-preset-progress">{100.0 * s.preset_progress:.0f}%</span>'
        )
    if s.preset_reason:
        line += f'<br><span id="magcap-preset-reason">{html.escape(s.preset_reason)}</span>'
    return f'<div style="padding:2px 12px">{line}</div>'


def preset_paused(s: proto.State) -> bool:
    """Whether the pause button should resume: the preset, or the auto-exam, is paused."""
    if s.exam is not None and s.exam.phase is proto.ExamPhase.PAUSED:
        return True
    return s.preset_state is proto.PresetState.PAUSED


class Panel:
    """The GUI of one tab (see the module docstring).

    Args:
        client: The browser tab.
        tab_id: The tab's client id on the bus (lease holder id when it operates).
        actions: What the controls do.
        w_history, error_history: Shared plot histories (w and threshold; tracking error).
        reference: The expert's reference on the drills (the Training tab).
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        tab_id: str,
        actions: PanelActions,
        w_history: History,
        error_history: History,
        *,
        reference: DrillReference | None = None,
    ) -> None:
        self.client = client
        self.tab_id = tab_id
        self.actions = actions
        self.w_history = w_history
        self.error_history = error_history
        self.role = Role.OBSERVER
        self._marks: dict[str, tuple[str | None, str]] = {}
        self._dirty_settings: set[str] = set()
        self._threshold_dirty_until = 0.0
        self._settings_synced = False
        gui = client.gui
        gui.set_panel_label("magcap console")

        # Connection status and the latest applied state, in one element (one DOM update per
        # UI tick): operators see that the view is live, and the browser tests and the UI
        # bench read both from the page.
        self.status = gui.add_html(self._status_html(ConnectionStatus.DISCONNECTED, None, 0))
        self.lease_html = gui.add_html("")
        self.take_button = gui.add_button(
            "Take control", icon=viser.Icon.STEERING_WHEEL, hint="Take the operator lease"
        )
        self.release_button = gui.add_button(
            "Release", icon=viser.Icon.HAND_STOP, visible=False, hint="Give the lease back"
        )
        self.estop_button = gui.add_button(
            "E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON, hint="Freeze the arm until Reset"
        )
        self.reset_button = gui.add_button(
            "Reset", icon=viser.Icon.REFRESH, hint="Clear the e-stop and return home"
        )
        self.take_button.on_click(lambda e: self._act(e, self.actions.take_lease))
        self.release_button.on_click(lambda e: self._act(e, self.actions.release_lease))
        self.estop_button.on_click(lambda e: self._act(e, self.actions.estop))
        self.reset_button.on_click(lambda e: self._act(e, self.actions.reset))
        self.pad = DrivePad(
            gui,
            self._on_layout,
            lambda b, frame: self.actions.jog(self.tab_id, b, self._step(b), frame),
            lambda b, frame: self.actions.drive_tick(self.tab_id, b, frame, self.pad.fraction()),
            lambda: self.actions.end_drive(self.tab_id),
        )
        with gui.add_folder("Capsule camera"):
            self.camera = CameraPanel(gui)

        tabs = gui.add_tab_group()
        with tabs.add_tab("Drive"):
            self._build_drive(gui)
        with tabs.add_tab("Gate"):
            self._build_gate(gui)
        with tabs.add_tab("Presets"):
            self._build_presets(gui)
        with tabs.add_tab("Readouts"):
            self._build_readouts(gui)
        with tabs.add_tab("Settings"):
            self._build_settings(gui)
        with tabs.add_tab("Training"):
            self.training = TrainingTab(
                gui, tab_id, actions, reference or DrillReference({}, "none"),
                lambda title, body: self.notify(title, body, color="yellow"),
            )  # fmt: skip

        self._command_controls = [
            self.reset_button,
            *self.jog_buttons.values(),
            *self.pad.buttons.values(),
            self.preset_start,
            self.preset_pause,
            self.preset_stop,
            self.threshold,
            self.apply_settings,
            *self.training.controls,
        ]

    # ---------------------------------------------------------------------------------------
    # Construction
    # ---------------------------------------------------------------------------------------

    def _build_drive(self, gui: viser.GuiApi) -> None:
        self.jog_frame = gui.add_dropdown(
            "Jog frame",
            [f.value for f in proto.JogFrame],
            initial_value=proto.JogFrame.WORLD.value,
            hint="Axes of the jogs: world (arm base, z up) or capsule (z = heading)",
        )
        self.jog_buttons: dict[str, viser.GuiButtonHandle] = {}
        with gui.add_folder("Position"):
            self.position_step = gui.add_dropdown(
                "Step (mm)", jog.POSITION_STEPS_MM, initial_value=jog.DEFAULT_POSITION_STEP_MM
            )
            for button in jog.POSITION_BUTTONS:
                self._add_jog_button(gui, button)
        with gui.add_folder("Heading"):
            self.heading_step = gui.add_dropdown(
                "Step (°)", jog.HEADING_STEPS_DEG, initial_value=jog.DEFAULT_HEADING_STEP_DEG
            )
            for button in jog.HEADING_BUTTONS:
                self._add_jog_button(gui, button)
        gui.add_markdown(
            "Click to jog one step; hold to drive at the pad's speed (release stops). Drag the "
            "green gizmo to set a target. Button colours are the gate's verdict before you "
            "click: green allowed, orange near the gate, red would be refused (the predicted "
            "w is in each hint)."
        )
        self.preview_html = gui.add_html('<span id="magcap-preview">preview: none</span>')
        for handle in (self.jog_frame, self.position_step, self.heading_step):
            handle.on_update(self._on_jog_settings)
        with gui.add_folder("Refused commands"):
            self.refusal_log = gui.add_markdown("none")

    def _on_jog_settings(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.request_preview()

    def request_preview(self) -> None:
        """Tell the backend this tab's jog frame and steps, for its gate preview."""
        self.actions.preview(
            self.tab_id,
            proto.JogFrame(self.jog_frame.value),
            jog.step_si(proto.JogKind.POSITION, self.position_step.value),
            jog.step_si(proto.JogKind.HEADING, self.heading_step.value),
        )

    def show_preview(self, preview: proto.GatePreview | None, s: proto.State | None) -> None:
        """Mark each jog button with the gate's verdict on it (colour, and the predicted w in
        its hint) when the preview is for this tab's frame and steps; plain otherwise."""
        pos = jog.step_si(proto.JogKind.POSITION, self.position_step.value)
        head = jog.step_si(proto.JogKind.HEADING, self.heading_step.value)
        current = (
            preview is not None
            and preview.frame.value == self.jog_frame.value
            and math.isclose(preview.position_step, pos, rel_tol=1e-9)
            and math.isclose(preview.heading_step, head, rel_tol=1e-9)
            and (s is None or s.preset is None)
        )
        verdicts = {b.label: b for b in preview.buttons} if current and preview else {}
        spans = []
        for button in (*jog.POSITION_BUTTONS, *jog.HEADING_BUTTONS):
            handle = self.jog_buttons[button.label]
            v = verdicts.get(button.label)
            if v is None:
                self._mark(handle, None, button.hint)
                spans.append(f'<span data-label="{html.escape(button.label)}" data-code="none">')
                continue
            w = "" if v.w_predicted is None else f", predicted w {v.w_predicted:.3g}"
            text = {
                proto.PreviewCode.ALLOWED: f"allowed{w}",
                proto.PreviewCode.NEAR: f"near the gate{w}",
                proto.PreviewCode.REFUSED: f"would be refused ({v.reject}){w}",
            }[v.code]
            self._mark(handle, PREVIEW_COLORS[v.code], f"{button.hint} · {text}")
            spans.append(
                f'<span data-label="{html.escape(button.label)}" data-code="{v.code.value}" '
                f'title="{html.escape(text)}">{html.escape(button.label)}: {html.escape(text)}'
            )
        refused = sum(1 for v in verdicts.values() if v.code is proto.PreviewCode.REFUSED)
        head_text = (
            f"preview: {len(verdicts) - refused} allowed, {refused} would be refused"
            if verdicts
            else "preview: none"
        )
        body = "".join(f"{x}</span><br>" for x in spans if verdicts)
        content = (
            f'<div id="magcap-preview" style="font-size:0.8em;padding:2px 12px">{head_text}'
            f'<div style="display:none">{body}</div></div>'
        )
        if content != self.preview_html.content:
            self.preview_html.content = content

    def _mark(self, handle: viser.GuiButtonHandle, color: str | None, hint: str) -> None:
        """Set a button's colour and hint, sending nothing when they are unchanged."""
        if self._marks.get(handle.label) != (color, hint):
            self._marks[handle.label] = (color, hint)
            handle.color = color
            handle.hint = hint

    def _add_jog_button(self, gui: viser.GuiApi, button: jog.JogButton) -> None:
        handle = gui.add_button(button.label, hint=button.hint)
        bind(
            handle,
            lambda: self.actions.jog(self.tab_id, button, self._step(button), self._frame()),
            lambda: self.actions.drive_tick(
                self.tab_id, button, self._frame(), self.pad.fraction()
            ),
            lambda: self.actions.end_drive(self.tab_id),
        )
        self.jog_buttons[button.label] = handle

    def _step(self, button: jog.JogButton) -> float:
        choice = (
            self.position_step.value
            if button.kind is proto.JogKind.POSITION
            else self.heading_step.value
        )
        return jog.step_si(button.kind, choice)

    def _frame(self) -> proto.JogFrame:
        return proto.JogFrame(self.jog_frame.value)

    def _on_layout(self, layout: Layout) -> None:
        # The panel's own small camera view would repeat the large one.
        self.camera.view.visible = layout is not Layout.CAMERA

    def _build_gate(self, gui: viser.GuiApi) -> None:
        self.gate_html = gui.add_html("")
        self.threshold = gui.add_number(
            "Threshold w",
            0.0,
            min=0.0,
            step=0.1,
            hint="The gate refuses commands whose holding configuration has w below this",
        )
        self.threshold.on_update(self._on_threshold)
        self.show_jfa_map = gui.add_checkbox(
            "Show J̃_FA map",
            False,
            hint="The paper's Fig. 3–4 slice for the target heading: σ of J̃_FA⁺ at every magnet "
            "position on the y–z plane through the capsule (bright = near a singularity)",
        )
        self.show_jfa_map.on_update(self._on_jfa_map)
        self.jfa_html = gui.add_html('<span id="magcap-jfa">map off</span>')
        self.w_plot = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(
                uplot.Series(label="t [s]"),
                uplot.Series(label="w", stroke="#1c7ed6", width=2),
                uplot.Series(label="threshold", stroke="#e03131", width=1.5, dash=[6, 4]),
            ),
            scales={
                "x": uplot.Scale(time=False, auto=False, range=(-30.0, 0.0)),
                "y": uplot.Scale(auto=True),
            },
            title="w, last 30 s",
            aspect=1.6,
        )

    def _on_jfa_map(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.actions.set_jfa_map(self.show_jfa_map.value)

    def show_jfa_status(self, status: str, detail: str) -> None:
        """The map's state under its checkbox (``magcap-jfa``: off / computing / shown)."""
        text = f"map {status}" + (f": {detail}" if detail else "")
        self.jfa_html.content = f'<span id="magcap-jfa" style="font-size:0.85em">{text}</span>'

    def _on_threshold(self, event: viser.GuiEvent) -> None:
        if event.client is None:  # our own sync from the state, not the operator
            return
        self._threshold_dirty_until = time.monotonic() + 2.0
        self.actions.config(self.tab_id, w_threshold=float(self.threshold.value))

    def _build_presets(self, gui: viser.GuiApi) -> None:
        self.preset_name = gui.add_dropdown("Maneuver", [m.value for m in ManeuverName])
        self.preset_start = gui.add_button("Start preset", icon=viser.Icon.PLAYER_PLAY)
        self.preset_pause = gui.add_button("Pause preset", icon=viser.Icon.PLAYER_PAUSE)
        self.preset_stop = gui.add_button("Stop preset", icon=viser.Icon.PLAYER_STOP)
        self.preset_progress = gui.add_progress_bar(0.0, animated=False)
        self.preset_html = gui.add_html("")
        self.preset_start.on_click(
            lambda e: self._act(
                e,
                lambda tab: self.actions.preset(
                    tab, proto.PresetAction.START, self.preset_name.value
                ),
            )
        )
        self.preset_pause.on_click(lambda e: self._act(e, self._pause_or_resume))
        self.preset_stop.on_click(
            lambda e: self._act(
                e, lambda tab: self.actions.preset(tab, proto.PresetAction.STOP, None)
            )
        )
        self._preset_paused = False

    def _pause_or_resume(self, tab_id: str) -> None:
        action = proto.PresetAction.RESUME if self._preset_paused else proto.PresetAction.PAUSE
        self.actions.preset(tab_id, action, None)

    def _build_readouts(self, gui: viser.GuiApi) -> None:
        self.readout = gui.add_html("")
        self.error_plot = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1)),
            series=(
                uplot.Series(label="t [s]"),
                uplot.Series(label="tracking error [mm]", stroke="#7048e8", width=2),
            ),
            scales={
                "x": uplot.Scale(time=False, auto=False, range=(-30.0, 0.0)),
                "y": uplot.Scale(auto=True),
            },
            title="Tracking error, last 30 s",
            aspect=1.8,
        )
        self.joints_html = gui.add_html("")
        gui.add_html(self._legend_html())

    def _build_settings(self, gui: viser.GuiApi) -> None:
        self.loc_rate = gui.add_dropdown(
            "Localization (Hz)", LOCALIZATION_RATES_HZ, initial_value="90"
        )
        self.loc_noise = gui.add_number("Noise σ (mm)", 0.0, min=0.0, step=0.1)
        self.heading_sensing = gui.add_checkbox(
            "Heading sensing", False, hint="5-DOF localizer: closed-loop heading"
        )
        self.heading_noise = gui.add_number(
            "Heading σ (°)",
            1.0,
            min=0.0,
            max=math.degrees(proto.HEADING_NOISE_RANGE_RAD[1]),
            step=0.1,
            hint="heading measurement noise per axis",
        )
        self.field_model = gui.add_dropdown(
            "Truth field",
            [m.value for m in proto.FieldModel],
            initial_value=proto.FieldModel.DIPOLE.value,
        )
        self.weights = gui.add_text(
            "W per joint", format_weights((1.0,) * 6),
            hint="the diagonal of W, one weight per joint, base first (the backend checks them)",
        )  # fmt: skip
        self.r_bound = gui.add_number("Step bound r", 1.0, min=1e-3, step=0.05)
        self.heading_damping = gui.add_number(
            "Heading damping λ", 0.3, min=0.0, step=0.05, hint="0 = the paper's exact step"
        )
        for name, handle in (
            ("localization_hz", self.loc_rate),
            ("noise_std_m", self.loc_noise),
            ("heading_sensing", self.heading_sensing),
            ("heading_noise_std_rad", self.heading_noise),
            ("field_model", self.field_model),
            ("weights", self.weights),
            ("r", self.r_bound),
            ("heading_damping", self.heading_damping),
        ):
            handle.on_update(self._marker(name))
        self.apply_settings = gui.add_button("Apply settings", icon=viser.Icon.CHECK)
        self.apply_settings.on_click(lambda e: self._act(e, self._send_settings))
        gui.add_divider()
        self.show_field_lines = gui.add_checkbox("Show field lines", True)
        self.show_forces = gui.add_checkbox("Show force arrows", True)
        for handle in (self.show_field_lines, self.show_forces):
            handle.on_update(self._on_display)

    def _marker(self, name: str):
        def mark(event: viser.GuiEvent) -> None:
            if event.client is not None:  # an edit by the operator: keep it until applied
                self._dirty_settings.add(name)

        return mark

    def _on_display(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.actions.set_display(self.show_field_lines.value, self.show_forces.value)

    def _send_settings(self, tab_id: str) -> None:
        settings: dict[str, object] = {}
        if "localization_hz" in self._dirty_settings:
            settings["localization_hz"] = float(self.loc_rate.value)
        if "noise_std_m" in self._dirty_settings:
            settings["noise_std_m"] = float(self.loc_noise.value) * 1e-3
        if "heading_sensing" in self._dirty_settings:
            settings["heading_sensing"] = bool(self.heading_sensing.value)
        if "heading_noise_std_rad" in self._dirty_settings:
            settings["heading_noise_std_rad"] = math.radians(float(self.heading_noise.value))
        if "field_model" in self._dirty_settings:
            settings["field_model"] = proto.FieldModel(self.field_model.value)
        if "weights" in self._dirty_settings:
            weights = parse_weights(self.weights.value)
            if weights is None:
                self.notify("W per joint", f"Not numbers: {self.weights.value!r}", color="red")
                return
            settings["weights"] = weights
        if "r" in self._dirty_settings:
            settings["r"] = float(self.r_bound.value)
        if "heading_damping" in self._dirty_settings:
            settings["heading_damping"] = float(self.heading_damping.value)
        self._dirty_settings.clear()
        if settings:
            self.actions.config(tab_id, **settings)
        else:
            self.notify("Nothing to apply", "No setting was changed.", color="gray")

    def _act(self, event: viser.GuiEvent, action) -> None:
        action(self.tab_id)

    @staticmethod
    def _legend_html() -> str:
        rows = [
            ("magnetic force", Colors.FORCE_MAGNETIC),
            ("apparent weight", Colors.FORCE_WEIGHT),
            ("total force", Colors.FORCE_TOTAL),
            ("capsule estimate", Colors.ESTIMATE),
            ("target (drag the gizmo)", Colors.TARGET),
            ("magnet north", Colors.NORTH),
            ("magnet south", Colors.SOUTH),
        ]
        items = "".join(
            f'<div><span style="display:inline-block;width:12px;height:12px;'
            f'background:{hex_color(c)};margin-right:6px;border-radius:2px"></span>{t}</div>'
            for t, c in rows
        )
        mm_per_mn = 1e-3 * FORCE_SCALE_M_PER_N * 1e3
        return (
            f'<div style="font-size:0.85em;padding:4px 12px"><b>Legend</b> · force arrows: '
            f"1 mN = {mm_per_mn:.0f} mm (the dark bar by the tank){items}</div>"
        )

    # ---------------------------------------------------------------------------------------
    # Notifications
    # ---------------------------------------------------------------------------------------

    def notify(self, title: str, body: str, color: str = "red", seconds: float = 6.0) -> None:
        """A notification in this tab only (viser's notifications are per client)."""
        self.client.add_notification(title, body, color=color, auto_close_seconds=seconds)

    def notify_refusal(self, refusal: Refusal) -> None:
        """Tell this tab one of its commands was refused, with the reason and the gate's w."""
        body = refusal.reason
        if w := refusal.w_text():
            body = f"{body} ({w})"
        self.notify(f"Refused: {refusal.what}", body)

    # ---------------------------------------------------------------------------------------
    # Updates
    # ---------------------------------------------------------------------------------------

    @staticmethod
    def _status_html(status: ConnectionStatus, s: proto.State | None, consoles: int) -> str:
        color = {
            ConnectionStatus.CONNECTED: "#2f9e44",
            ConnectionStatus.SILENT: "#f08c00",
            ConnectionStatus.STARTING: "#1c7ed6",
            ConnectionStatus.DISCONNECTED: "#e03131",
        }[status]
        detail = ""
        if s is not None and status.serving:
            detail = f" · t = {s.t:.1f} s · speed ×{s.sim_speed:g}"
        applied = (
            "applied state: none"
            if s is None
            else f"applied state #{s.seq} · target [mm] {_fmt_vec_mm(s.target_position)}"
        )
        return (
            f'<div style="padding:2px 12px"><span style="color:{color};font-size:1.2em">●</span> '
            f'<b id="magcap-status">{status.value}</b>'
            f'<span style="color:#868e96">{detail} · {consoles} console tab(s)</span>'
            f'<div id="magcap-applied" style="font-size:0.85em">{applied}</div></div>'
        )

    def update_fast(self, status: ConnectionStatus, s: proto.State | None, consoles: int) -> None:
        """Status and applied-state lines (every UI tick)."""
        self.status.content = self._status_html(status, s, consoles)

    def update_slow(self, status: ConnectionStatus, s: proto.State | None) -> None:
        """Lease, enabling, gate, preset and readouts (about 10 Hz)."""
        connected = status.serving
        lease = s.lease if s is not None else None
        self.role = Role.OPERATOR if (connected and lease == self.tab_id) else Role.OBSERVER
        operator = self.role is Role.OPERATOR
        self.lease_html.content = self._lease_html(connected, s)
        self.take_button.visible = not operator
        self.release_button.visible = operator
        self.take_button.disabled = not connected
        # The e-stop stays usable by anyone watching (the backend decides whether to honour it).
        self.estop_button.disabled = not connected
        for handle in self._command_controls:
            handle.disabled = not operator
        self.training.update(s)
        if s is None:
            return
        self._update_gate(s)
        self._update_preset(s)
        self._update_readouts(s)
        self._sync_settings(s)

    def _lease_html(self, connected: bool, s: proto.State | None) -> str:
        if not connected or s is None:
            text = "<b>observer</b> · no backend"
        elif s.lease == self.tab_id:
            text = (
                "<b>operator</b> (you hold the lease as "
                f'<code id="magcap-lease-id">{html.escape(self.tab_id)}</code>)'
            )
        elif s.lease is None:
            text = "<b>observer</b> · lease free: Take control to command"
        else:
            text = f"<b>observer</b> · lease held by <code>{html.escape(s.lease)}</code>"
        estop = ""
        if s is not None and s.estop:
            estop = (
                '<div style="margin-top:4px;padding:4px 8px;background:#e03131;color:white;'
                'font-weight:700;border-radius:4px">E-STOP engaged: the arm is frozen. '
                "Reset to resume.</div>"
            )
        return f'<div style="padding:2px 12px">{text}{estop}</div>'

    def _update_gate(self, s: proto.State) -> None:
        zone = gate_zone(s.w, s.w_threshold)
        sacrificed = (
            _badge("heading sacrificed to keep force control", "#f08c00")
            if s.heading_sacrificed
            else _badge("heading controlled", "#868e96")
        )
        self.gate_html.content = (
            f'<div style="padding:2px 12px;line-height:1.9">w = <b>{s.w:.3g}</b> · '
            f"threshold {s.w_threshold:.3g} · {_badge(zone.value, ZONE_COLORS[zone])}"
            f"<br>{sacrificed}</div>"
        )
        if s.w_threshold_min is not None and s.w_threshold_max is not None:
            lo, hi = float(s.w_threshold_min), float(s.w_threshold_max)
            if (self.threshold.min, self.threshold.max) != (lo, hi):
                self.threshold.min, self.threshold.max = lo, hi
                self.threshold.hint = (
                    f"The gate refuses motions whose predicted w falls below this; between "
                    f"{lo:.3g} (the backend's floor) and {hi:.3g} (the home pose's w with a "
                    "margin)"
                )
        if s.gate_violation:
            self.gate_html.content += _badge(
                "gate violation: realized w below the threshold, target frozen", "#e03131"
            )
        if time.monotonic() > self._threshold_dirty_until:
            self.threshold.value = round(float(s.w_threshold), 6)

    def _update_preset(self, s: proto.State) -> None:
        self._preset_paused = preset_paused(s)
        progress = s.preset_progress if s.exam is None else s.exam.progress
        self.preset_progress.value = float(np.clip(100.0 * progress, 0.0, 100.0))
        self.preset_progress.animated = s.preset_state is proto.PresetState.RUNNING
        self.preset_pause.label = "Resume preset" if self._preset_paused else "Pause preset"
        content = preset_status_html(s)
        if self.preset_html.content != content:
            self.preset_html.content = content

    def _update_readouts(self, s: proto.State) -> None:
        el, az = heading_angles_deg(s.capsule_heading)
        tel, taz = heading_angles_deg(s.target_heading)
        p = np.asarray(s.capsule_position) - np.asarray(s.magnet_position)
        loc = s.localization
        loc_color = "#2f9e44" if loc.status is proto.LocalizationStatus.OK else "#e03131"
        rows = [
            ("capsule [mm]", _fmt_vec_mm(s.capsule_position)),
            ("estimate [mm]", _fmt_vec_mm(s.capsule_position_estimate)),
            ("target [mm]", _fmt_vec_mm(s.target_position)),
            ("heading", f"elev {el:6.1f}° · az {az:6.1f}°"),
            ("target heading", f"elev {tel:6.1f}° · az {taz:6.1f}°"),
            ("heading error", f"{_angle_deg(s.capsule_heading, s.target_heading):.1f}°"),
            ("tracking error", f"{1e3 * s.tracking_error_m:.2f} mm"),
            ("‖p‖ magnet–capsule", f"{1e3 * float(np.linalg.norm(p)):.1f} mm"),
            (
                "localization",
                f"{loc.rate_hz:g} Hz · σ {1e3 * loc.noise_std_m:.2f} mm · "
                + (
                    f"heading σ {math.degrees(loc.heading_noise_std_rad or 0.0):.2f}° · "
                    if loc.heading_sensing
                    else ""
                )
                + f'<span style="color:{loc_color}">{loc.status.value}</span>'
                f" · age {1e3 * loc.age_s:.0f} ms",
            ),
            ("truth field", s.field_model.value),
        ]
        body = "".join(
            f'<tr><td style="color:#495057;padding-right:8px">{k}</td>'
            f'<td style="font-family:monospace;white-space:pre">{v}</td></tr>'
            for k, v in rows
        )
        self.readout.content = f'<table style="font-size:0.85em;margin:2px 12px">{body}</table>'
        self.joints_html.content = self._joints_html(s)

    @staticmethod
    def _joints_html(s: proto.State) -> str:
        n = len(s.q)
        lower = s.q_lower if s.q_lower and len(s.q_lower) == n else (-2 * math.pi,) * n
        upper = s.q_upper if s.q_upper and len(s.q_upper) == n else (2 * math.pi,) * n
        rows = []
        for name, q, lo, hi in zip(joint_labels(s), s.q, lower, upper, strict=True):
            frac = (q - lo) / (hi - lo) if hi > lo else 0.5
            margin = min(frac, 1.0 - frac)
            color = "#e03131" if margin < 0.05 else "#f08c00" if margin < 0.15 else "#1c7ed6"
            left = 100.0 * float(np.clip(frac, 0.0, 1.0))
            rows.append(
                f'<tr><td style="padding-right:6px">{name}</td>'
                f'<td style="font-family:monospace;text-align:right;padding-right:6px">'
                f"{math.degrees(q):7.1f}°</td>"
                '<td style="width:45%"><div style="position:relative;height:8px;'
                'background:#e9ecef;border-radius:4px">'
                f'<div style="position:absolute;left:calc({left:.1f}% - 3px);'
                f'width:6px;height:8px;background:{color};border-radius:3px"></div></div></td>'
                f'<td style="font-size:0.8em;color:#868e96;padding-left:6px">'
                f"{math.degrees(lo):.0f}…{math.degrees(hi):.0f}</td></tr>"
            )
        return (
            '<div style="padding:2px 12px;font-size:0.85em"><b>Joints</b> (angle, position '
            f'within limits)<table style="width:100%">{"".join(rows)}</table></div>'
        )

    def _sync_settings(self, s: proto.State) -> None:
        """Show the backend's current settings in the fields the operator has not edited."""
        dirty = self._dirty_settings
        if "localization_hz" not in dirty:
            rate = f"{s.localization.rate_hz:g}"
            if rate not in self.loc_rate.options:
                self.loc_rate.options = tuple(sorted({*self.loc_rate.options, rate}, key=float))
            self.loc_rate.value = rate
        if "noise_std_m" not in dirty:
            self.loc_noise.value = round(1e3 * s.localization.noise_std_m, 4)
        if "heading_sensing" not in dirty:
            self.heading_sensing.value = bool(s.localization.heading_sensing)
        if (
            s.localization.heading_noise_std_rad is not None
            and "heading_noise_std_rad" not in dirty
        ):
            self.heading_noise.value = round(math.degrees(s.localization.heading_noise_std_rad), 4)
        if "field_model" not in dirty:
            self.field_model.value = s.field_model.value
        if s.weights is not None and "weights" not in dirty:
            self.weights.value = format_weights(s.weights)
        if s.r is not None and "r" not in dirty:
            self.r_bound.value = round(float(s.r), 4)
        if s.heading_damping is not None and "heading_damping" not in dirty:
            self.heading_damping.value = round(float(s.heading_damping), 4)

    def update_plots(self) -> None:
        """Send the 30 s histories to the plots (a few Hz)."""
        t, w, threshold = self.w_history.arrays()
        if len(t) >= 2:
            self.w_plot.data = (t, w, threshold)
        t, error = self.error_history.arrays()
        if len(t) >= 2:
            self.error_plot.data = (t, 1e3 * error)

    def show_refusals(self, refusals: Sequence[Refusal]) -> None:
        """The refusal log: newest first."""
        if not refusals:
            self.refusal_log.content = "none"
            return
        lines = []
        for r in reversed(refusals):
            stamp = time.strftime("%H:%M:%S", time.localtime(r.wall_time))
            who = "you" if r.client == self.tab_id else (r.client or "?")
            w = f" ({r.w_text()})" if r.w_text() else ""
            code = f"`{r.code.value}` " if r.code is not None else ""
            lines.append(f"- {stamp} **{r.what}** by {who}: {code}{r.reason}{w}")
        self.refusal_log.content = "\n".join(lines)


__all__ = [
    "REFUSAL_LOG_LENGTH",
    "Panel",
    "PanelActions",
    "Refusal",
    "Role",
    "heading_angles_deg",
]
