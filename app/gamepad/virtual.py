"""A virtual game controller: SDL's virtual joystick (SDL ≥ 2.24), for tests and the bench.

SDL reads it through the same calls as a real controller (``SDL_GameControllerOpen``, its axes
and buttons), so :class:`~app.gamepad.device.GamepadDevice` cannot tell the difference. It lives
in the process that attached it: drive it from the thread that reads the device.
"""

from __future__ import annotations

import ctypes

from app.gamepad.device import SdlError, _error, _import_sdl
from app.gamepad.mapping import Axis, Button

_TRIGGERS = (Axis.LEFTTRIGGER, Axis.RIGHTTRIGGER)


class VirtualPad:
    """An attached virtual game controller with SDL's standard layout (all axes, all buttons).

    Args:
        name: The name SDL reports for it.
    """

    def __init__(self, name: str = "magcap virtual pad") -> None:
        self.sdl = sdl = _import_sdl()
        if sdl.SDL_InitSubSystem(sdl.SDL_INIT_GAMECONTROLLER) != 0:
            raise SdlError("cannot initialise SDL's game controllers", _error(sdl))
        desc = sdl.SDL_VirtualJoystickDesc()
        desc.version = sdl.SDL_VIRTUAL_JOYSTICK_DESC_VERSION
        desc.type = sdl.SDL_JOYSTICK_TYPE_GAMECONTROLLER
        desc.naxes = sdl.SDL_CONTROLLER_AXIS_MAX
        desc.nbuttons = sdl.SDL_CONTROLLER_BUTTON_MAX
        self._name = name.encode()  # SDL keeps the pointer: keep the bytes alive
        desc.name = self._name
        self.index = sdl.SDL_JoystickAttachVirtualEx(ctypes.byref(desc))
        if self.index < 0:
            raise SdlError("cannot attach a virtual joystick", _error(sdl))
        self.joystick = sdl.SDL_JoystickOpen(self.index)
        if not self.joystick:
            raise SdlError("cannot open the virtual joystick", _error(sdl))
        # SDL's virtual game controller maps its axes and buttons in SDL's enum order.
        self._axes = {a: sdl.SDL_GameControllerGetAxisFromString(a.value.encode()) for a in Axis}
        self._buttons = {
            b: sdl.SDL_GameControllerGetButtonFromString(b.value.encode()) for b in Button
        }
        for trigger in _TRIGGERS:
            self.set_axis(trigger, 0.0)

    def set_axis(self, axis: Axis, value: float) -> None:
        """A stick in [-1, 1], a trigger in [0, 1] (the controller's reading)."""
        # The virtual trigger spans the full raw range: raw -32768 reads 0, +32767 reads 1.
        trigger = axis in _TRIGGERS
        raw = round(value * 65535.0 - 32768.0) if trigger else round(value * 32767.0)
        raw = max(-32768, min(32767, raw))
        if self.sdl.SDL_JoystickSetVirtualAxis(self.joystick, self._axes[axis], raw) != 0:
            raise SdlError(f"cannot set virtual axis {axis}", _error(self.sdl))

    def set_button(self, button: Button, held: bool) -> None:
        state = 1 if held else 0
        if self.sdl.SDL_JoystickSetVirtualButton(self.joystick, self._buttons[button], state):
            raise SdlError(f"cannot set virtual button {button}", _error(self.sdl))

    def centre(self) -> None:
        """Every stick centred, triggers and buttons released."""
        for axis in Axis:
            self.set_axis(axis, 0.0)
        for button in Button:
            self.set_button(button, False)

    def detach(self) -> None:
        """Unplug it (idempotent)."""
        if self.joystick:
            self.sdl.SDL_JoystickClose(self.joystick)
            self.joystick = None
            self.sdl.SDL_JoystickDetachVirtual(self.index)
            self.sdl.SDL_QuitSubSystem(self.sdl.SDL_INIT_GAMECONTROLLER)

    def __enter__(self) -> VirtualPad:
        return self

    def __exit__(self, *exc: object) -> None:
        self.detach()
