"""The game controller, read through SDL2 (pysdl2 with the SDL library of pysdl2-dll).

SDL's game-controller API gives every controller it knows the same names (sticks, triggers,
face buttons), so one mapping fits any of them. :class:`GamepadDevice` opens the first game
controller present, follows it being unplugged and another plugged in, and reads a snapshot of
its axes and buttons (:class:`Inputs`). Joysticks SDL has no game-controller mapping for are
reported, not driven: their axes mean nothing known.

SDL is initialised for the game controllers only (no window, no video): the hint
``SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS`` keeps the controller read without a focused window.
Every call must come from one thread (SDL's event queue belongs to the thread that pumps it).
"""

from __future__ import annotations

import ctypes
import warnings
from dataclasses import dataclass

from app.gamepad.mapping import Axis, Button
from sim.errors import MagcapError

AXIS_FULL_SCALE = 32767.0
"""SDL's axis reading at full deflection."""


class SdlError(MagcapError, RuntimeError):
    """SDL could not be loaded or initialised.

    Attributes:
        what: What failed.
        detail: SDL's own message (``SDL_GetError``), or the import error.
    """

    def __init__(self, what: str, detail: str) -> None:
        self.what = what
        self.detail = detail
        super().__init__(f"{what}: {detail}")


def _import_sdl():  # noqa: ANN202 - the pysdl2 module
    # pysdl2 warns on import that it uses pysdl2-dll's library: that is the intent here.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            import sdl2
        except ImportError as exc:  # pysdl2 imports its library at once
            raise SdlError("cannot load SDL2 (pip install pysdl2 pysdl2-dll)", str(exc)) from None
    return sdl2


@dataclass(frozen=True)
class Inputs:
    """One snapshot of the controller: axes in [-1, 1] (triggers in [0, 1]), buttons held."""

    axes: dict[Axis, float]
    buttons: frozenset[Button]

    def axis(self, axis: Axis) -> float:
        return self.axes.get(axis, 0.0)

    def held(self, button: Button) -> bool:
        return button in self.buttons


class GamepadDevice:
    """The first SDL game controller present (see the module docstring)."""

    def __init__(self) -> None:
        self.sdl = sdl = _import_sdl()
        sdl.SDL_SetHint(sdl.SDL_HINT_JOYSTICK_ALLOW_BACKGROUND_EVENTS, b"1")
        if sdl.SDL_InitSubSystem(sdl.SDL_INIT_GAMECONTROLLER) != 0:
            raise SdlError("cannot initialise SDL's game controllers", _error(sdl))
        self._event = sdl.SDL_Event()
        self._controller = None
        self._instance: int | None = None
        self._axes = {a: sdl.SDL_GameControllerGetAxisFromString(a.value.encode()) for a in Axis}
        self._buttons = {
            b: sdl.SDL_GameControllerGetButtonFromString(b.value.encode()) for b in Button
        }
        self.name: str | None = None
        """The open controller's name (None when none is open)."""
        self.ignored: list[str] = []
        """Joysticks present that SDL has no game-controller mapping for (their names)."""
        self.changed = False
        """Whether the last :meth:`read` opened or lost a controller."""

    def read(self) -> Inputs | None:
        """Pump SDL's events, follow plugging and unplugging, and read the controller (None when
        no game controller is present)."""
        sdl = self.sdl
        self.changed = False
        while sdl.SDL_PollEvent(ctypes.byref(self._event)):
            event = self._event
            if event.type == sdl.SDL_CONTROLLERDEVICEREMOVED and event.cdevice.which == (
                self._instance
            ):
                self._close_controller()
        if self._controller is None:
            self._open_first()
        if self._controller is None:
            return None
        c = self._controller
        axes = {}
        for axis, index in self._axes.items():
            axes[axis] = max(-1.0, sdl.SDL_GameControllerGetAxis(c, index) / AXIS_FULL_SCALE)
        buttons = self._buttons.items()
        held = frozenset(b for b, i in buttons if sdl.SDL_GameControllerGetButton(c, i))
        return Inputs(axes, held)

    def _open_first(self) -> None:
        sdl = self.sdl
        ignored = []
        for index in range(sdl.SDL_NumJoysticks()):
            if not sdl.SDL_IsGameController(index):
                ignored.append(_text(sdl.SDL_JoystickNameForIndex(index)) or f"joystick {index}")
                continue
            controller = sdl.SDL_GameControllerOpen(index)
            if not controller:
                continue
            self._controller = controller
            joystick = sdl.SDL_GameControllerGetJoystick(controller)
            self._instance = sdl.SDL_JoystickInstanceID(joystick)
            self.name = _text(sdl.SDL_GameControllerName(controller)) or f"controller {index}"
            self.changed = True
            break
        self.ignored = ignored

    def _close_controller(self) -> None:
        if self._controller is not None:
            self.sdl.SDL_GameControllerClose(self._controller)
        self._controller = None
        self._instance = None
        self.name = None
        self.changed = True

    def close(self) -> None:
        """Close the controller and SDL's game-controller subsystem (idempotent)."""
        if self.sdl is None:
            return
        self._close_controller()
        self.sdl.SDL_QuitSubSystem(self.sdl.SDL_INIT_GAMECONTROLLER)
        self.sdl = None


def _text(raw: bytes | None) -> str:
    return raw.decode(errors="replace") if raw else ""


def _error(sdl) -> str:  # noqa: ANN001 - the pysdl2 module
    return _text(sdl.SDL_GetError()) or "unknown SDL error"
