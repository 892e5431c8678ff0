"""The drive pad of one tab: the layout switch, the speed, the pad buttons, the camera view.

Sits at the top of the panel under the e-stop, so that at 1280 × 720 the pad is on screen
with the camera beside it (:mod:`app.drive_view`). Its buttons, like the Drive tab's jog
buttons (:func:`bind`), jog one step on a click and drive a twist while held
(:mod:`app.drive`); the keyboard presses them (:mod:`app.hotkeys`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import viser

from app import drive, hotkeys, jog
from app.drive_view import Layout, image_html, layout_css, overlay_html
from server import protocol as proto

LAYOUT_LABELS = {Layout.SCENE: "Drive by camera", Layout.CAMERA: "Show 3D view"}
"""The layout button's label in each layout: what a click switches to."""


def bind(
    handle: viser.GuiButtonHandle,
    on_click: Callable[[], None],
    on_tick: Callable[[], None],
    on_release: Callable[[], None],
) -> None:
    """Click → ``on_click`` (one step); a press that lasts → ``on_tick`` at each hold tick,
    and its end (the click the browser fires on release) → ``on_release``."""
    tracker = jog.HoldTracker()

    # Async callbacks run on viser's event loop in message order, so a press's hold ticks
    # and its click are seen in the order the browser sent them.
    async def clicked(event: viser.GuiEvent) -> None:
        if tracker.click(time.monotonic()):
            on_click()
        else:
            on_release()

    async def held(event: viser.GuiEvent) -> None:
        if tracker.tick(time.monotonic()):
            on_tick()

    handle.on_click(clicked)
    handle.on_hold(held, callback_hz=1.0 / jog.HOLD_TICK_S)


class DrivePad:
    """The pad's GUI in one tab (module docstring).

    Args:
        gui: The tab's GUI (elements are added where this is called).
        on_layout: Called with the new layout when the operator switches.
        jog_fn: ``jog_fn(button, frame)``: one step.
        tick_fn: ``tick_fn(button, frame)``: a hold tick.
        release_fn: ``release_fn()``: the hold ended.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        on_layout: Callable[[Layout], None],
        jog_fn: Callable[[jog.JogButton, proto.JogFrame], None],
        tick_fn: Callable[[jog.JogButton, proto.JogFrame], None],
        release_fn: Callable[[], None],
    ) -> None:
        self.layout = Layout.SCENE
        self._on_layout = on_layout
        gui.add_html(hotkeys.script_html())
        self.style = gui.add_html("")
        self.layout_button = gui.add_button(
            LAYOUT_LABELS[self.layout],
            icon=viser.Icon.CAMERA,
            hint="Switch between the capsule camera and the 3D view",
        )
        self.layout_button.on_click(lambda e: self.set_layout(self._other()))
        self.view = gui.add_html(image_html(None, None), visible=False)
        self.overlay = gui.add_html(overlay_html(None, None), visible=False)
        with gui.add_folder("Drive (camera frame)"):
            self.speed = gui.add_dropdown(
                "Speed (%)",
                drive.SPEED_PERCENT_CHOICES,
                initial_value=drive.DEFAULT_SPEED_PERCENT,
                hint="Held buttons and keys drive at this fraction of the backend's speed limits",
            )
            self.buttons: dict[str, viser.GuiButtonHandle] = {}
            for button in drive.PAD_BUTTONS:
                handle = gui.add_button(button.label, hint=button.hint)
                bind(
                    handle,
                    lambda b=button: jog_fn(b, drive.PAD_FRAME),
                    lambda b=button: tick_fn(b, drive.PAD_FRAME),
                    release_fn,
                )
                self.buttons[button.label] = handle
            gui.add_markdown(hotkeys.key_map_markdown())
        self._pad_ids = [h._impl.uuid for h in self.buttons.values()]  # their DOM ids
        self.style.content = layout_css(self.layout, self._pad_ids)
        self._frame_seq: int | None = None
        self._fov_deg: float | None = None

    def _other(self) -> Layout:
        return Layout.SCENE if self.layout is Layout.CAMERA else Layout.CAMERA

    def set_layout(self, layout: Layout) -> None:
        """Show ``layout`` in this tab."""
        self.layout = layout
        camera = layout is Layout.CAMERA
        self.style.content = layout_css(layout, self._pad_ids)
        self.view.visible = self.overlay.visible = camera
        self.layout_button.label = LAYOUT_LABELS[layout]
        self._frame_seq = None  # redraw at once
        self._on_layout(layout)

    def fraction(self) -> float:
        """The operator's speed fraction of the limits."""
        return drive.speed_fraction(self.speed.value)

    def update_image(self, camera: tuple[bytes, proto.CameraFrame] | None) -> None:
        """The latest frame in the large view (camera layout only; once per frame)."""
        if camera is None:
            return
        self._fov_deg = camera[1].fov_deg
        if self.layout is not Layout.CAMERA or camera[1].seq == self._frame_seq:
            return
        self._frame_seq = camera[1].seq
        self.view.content = image_html(*camera)

    def update_overlay(self, state: proto.State | None) -> None:
        """Crosshair, motion and gate over the view (camera layout only)."""
        if self.layout is not Layout.CAMERA:
            return
        content = overlay_html(state, self._fov_deg)
        if content != self.overlay.content:
            self.overlay.content = content

    def set_disabled(self, disabled: bool) -> None:
        for handle in self.buttons.values():
            handle.disabled = disabled


__all__ = ["LAYOUT_LABELS", "DrivePad", "bind"]
