"""The gamepad's mapping file: which stick, trigger and button does what, and how inputs are shaped.

A TOML file (the defaults, documented, are ``assets/gamepad.toml``); every key is optional and
falls back to :data:`DEFAULT_MAPPING`. Names are SDL's game-controller names (the same on every
controller SDL knows: ``leftx``, ``righttrigger``, ``leftshoulder``, ``b``...), so one file fits
any controller. An axis name with a leading ``-`` is inverted (SDL's sticks read negative up).

Shaping, per axis: a dead zone (deflections below it read 0, the rest is rescaled so the output
still starts at 0 and reaches 1 at full deflection), then an expo curve
``y = (1 - expo)·u + expo·u³`` (fine control near the centre, full speed at the end).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

from sim.errors import MagcapError

DEFAULT_MAPPING_FILE = Path(__file__).resolve().parents[2] / "assets" / "gamepad.toml"
"""The documented defaults (``python -m app.gamepad --mapping`` replaces them)."""

DEAD_ZONE_RANGE = (0.0, 0.9)
"""Valid dead zones (fraction of full deflection)."""
EXPO_RANGE = (0.0, 1.0)
"""Valid expo factors (0 = linear, 1 = cubic)."""
FRACTION_RANGE = (0.0, 1.0)
"""Valid speed fractions (of the backend's published limits, at full deflection)."""
RATE_HZ_RANGE = (10.0, 40.0)
"""Valid twist refresh rates [Hz]: ≥ 10 Hz keeps the backend's 0.25 s dead-man fed with margin,
≤ 40 Hz stays under the backend's per-client command rate limit (50/s) with room for others."""


class Axis(StrEnum):
    """SDL game-controller axes (``SDL_GameControllerGetAxisFromString`` names)."""

    LEFTX = "leftx"
    LEFTY = "lefty"
    RIGHTX = "rightx"
    RIGHTY = "righty"
    LEFTTRIGGER = "lefttrigger"
    RIGHTTRIGGER = "righttrigger"


class Button(StrEnum):
    """SDL game-controller buttons (``SDL_GameControllerGetButtonFromString`` names)."""

    A = "a"
    B = "b"
    X = "x"
    Y = "y"
    BACK = "back"
    GUIDE = "guide"
    START = "start"
    LEFTSTICK = "leftstick"
    RIGHTSTICK = "rightstick"
    LEFTSHOULDER = "leftshoulder"
    RIGHTSHOULDER = "rightshoulder"
    DPUP = "dpup"
    DPDOWN = "dpdown"
    DPLEFT = "dpleft"
    DPRIGHT = "dpright"
    MISC1 = "misc1"
    PADDLE1 = "paddle1"
    PADDLE2 = "paddle2"
    PADDLE3 = "paddle3"
    PADDLE4 = "paddle4"
    TOUCHPAD = "touchpad"


class Motion(StrEnum):
    """What an axis drives (capsule frame: forward along the heading, right, up; pitch tips the
    heading up, yaw turns it right)."""

    FORWARD = "forward"
    RIGHT = "right"
    UP = "up"
    DOWN = "down"
    PITCH = "pitch"
    YAW = "yaw"


class Action(StrEnum):
    """What a button does."""

    ENABLE = "enable"
    """Held: driving is enabled (the teach-pendant's enabling switch); released: stop."""
    ESTOP = "estop"
    """Pressed: the emergency stop (``magcap/cmd/estop``)."""


class MappingError(MagcapError, ValueError):
    """The mapping file is unreadable, or a key in it is unknown or has a bad value.

    Attributes:
        path: The file.
        key: The offending key (``"shaping.dead_zone"``), None when the file itself is bad.
        value: The bad value (None when the file itself is bad).
        expected: What is valid.
    """

    def __init__(self, path: Path | str, key: str | None, value: Any, expected: str) -> None:
        self.path = str(path)
        self.key = key
        self.value = value
        self.expected = expected
        where = self.path if key is None else f"{self.path}: {key}"
        got = "" if key is None else f", got {value!r}"
        super().__init__(f"{where}: expected {expected}{got}")


@dataclass(frozen=True)
class AxisBinding:
    """One controller axis, possibly inverted."""

    axis: Axis
    inverted: bool = False

    @classmethod
    def parse(cls, text: str) -> AxisBinding:
        """``"lefty"`` or ``"-lefty"`` (inverted); ValueError when not an axis name."""
        inverted = text.startswith("-")
        return cls(Axis(text[1:] if inverted else text), inverted)

    def __str__(self) -> str:
        return f"{'-' if self.inverted else ''}{self.axis}"


@dataclass(frozen=True)
class Shaping:
    """Dead zone and expo (fractions of full deflection) and the speed at full deflection."""

    dead_zone: float = 0.15
    expo: float = 0.4
    linear_fraction: float = 1.0
    """Full deflection drives this fraction of the backend's ``max_linear_speed``."""
    angular_fraction: float = 1.0
    """Full deflection turns at this fraction of the backend's ``max_angular_speed``."""

    def shape(self, x: float) -> float:
        """A raw deflection in [-1, 1] → the shaped command in [-1, 1] (0 inside the dead zone)."""
        m = min(abs(x), 1.0)
        if m <= self.dead_zone:
            return 0.0
        u = (m - self.dead_zone) / (1.0 - self.dead_zone)
        return math.copysign((1.0 - self.expo) * u + self.expo * u**3, x)


def _default_axes() -> dict[Motion, AxisBinding]:
    return {
        Motion.FORWARD: AxisBinding(Axis.LEFTY, inverted=True),
        Motion.RIGHT: AxisBinding(Axis.LEFTX),
        Motion.UP: AxisBinding(Axis.RIGHTTRIGGER),
        Motion.DOWN: AxisBinding(Axis.LEFTTRIGGER),
        Motion.PITCH: AxisBinding(Axis.RIGHTY, inverted=True),
        Motion.YAW: AxisBinding(Axis.RIGHTX),
    }


def _default_buttons() -> dict[Action, Button]:
    return {Action.ENABLE: Button.LEFTSHOULDER, Action.ESTOP: Button.B}


@dataclass(frozen=True)
class Mapping:
    """The whole mapping (defaults: :data:`DEFAULT_MAPPING`)."""

    axes: dict[Motion, AxisBinding] = field(default_factory=_default_axes)
    buttons: dict[Action, Button] = field(default_factory=_default_buttons)
    shaping: Shaping = field(default_factory=Shaping)
    rate_hz: float = 20.0
    """Twist refresh rate while driving [Hz]."""


DEFAULT_MAPPING = Mapping()
"""What an empty mapping file means (the values ``assets/gamepad.toml`` documents)."""

_SHAPING_RANGES = {
    "dead_zone": DEAD_ZONE_RANGE,
    "expo": EXPO_RANGE,
    "linear_fraction": FRACTION_RANGE,
    "angular_fraction": FRACTION_RANGE,
}


def load_mapping(path: Path | str = DEFAULT_MAPPING_FILE) -> Mapping:
    """Read a mapping file; :class:`MappingError` names the bad key and value."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise MappingError(path, None, None, f"a readable file ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise MappingError(path, None, None, f"valid TOML ({exc})") from None
    return parse_mapping(data, path)


def parse_mapping(data: dict[str, Any], path: Path | str = "<mapping>") -> Mapping:
    """A mapping from the parsed TOML tables (see :func:`load_mapping`)."""
    _known(path, "", data, {"axes", "buttons", "shaping", "node"})
    for table in ("axes", "buttons", "shaping", "node"):
        if not isinstance(data.get(table, {}), dict):
            raise MappingError(path, table, data[table], "a table")
    axes = dict(DEFAULT_MAPPING.axes)
    for key, value in data.get("axes", {}).items():
        motion = _enum(path, f"axes.{key}", key, Motion, "a motion")
        axes[motion] = _axis(path, f"axes.{key}", value)
    buttons = dict(DEFAULT_MAPPING.buttons)
    for key, value in data.get("buttons", {}).items():
        action = _enum(path, f"buttons.{key}", key, Action, "an action")
        buttons[action] = _enum(path, f"buttons.{key}", value, Button, "a button name")
    if buttons[Action.ENABLE] == buttons[Action.ESTOP]:
        raise MappingError(
            path, "buttons.estop", buttons[Action.ESTOP], "a button other than the enabling one"
        )
    shaping = DEFAULT_MAPPING.shaping
    table = data.get("shaping", {})
    _known(path, "shaping.", table, set(_SHAPING_RANGES))
    for key, value in table.items():
        number = _number(path, f"shaping.{key}", value, _SHAPING_RANGES[key])
        shaping = replace(shaping, **{key: number})
    node = data.get("node", {})
    _known(path, "node.", node, {"rate_hz"})
    rate_hz = DEFAULT_MAPPING.rate_hz
    if "rate_hz" in node:
        rate_hz = _number(path, "node.rate_hz", node["rate_hz"], RATE_HZ_RANGE)
    return Mapping(axes=axes, buttons=buttons, shaping=shaping, rate_hz=rate_hz)


def _known(path: Path | str, prefix: str, table: dict[str, Any], keys: set[str]) -> None:
    for key in table:
        if key not in keys:
            raise MappingError(path, prefix + key, table[key], f"one of {sorted(keys)}")


def _enum(path: Path | str, key: str, value: Any, enum: type[StrEnum], what: str) -> Any:
    try:
        return enum(value)
    except ValueError:
        raise MappingError(path, key, value, f"{what}: one of {[e.value for e in enum]}") from None


def _axis(path: Path | str, key: str, value: Any) -> AxisBinding:
    try:
        return AxisBinding.parse(value)
    except (ValueError, AttributeError):
        names = [a.value for a in Axis]
        raise MappingError(path, key, value, f"an axis name, '-' to invert: {names}") from None


def _number(path: Path | str, key: str, value: Any, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
        raise MappingError(path, key, value, f"a number in [{lo:g}, {hi:g}]")
    return float(value)
