"""The gamepad's mapping file and input shaping (app.gamepad.mapping, node.twist_from_inputs)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from app.gamepad.device import Inputs
from app.gamepad.mapping import (
    DEFAULT_MAPPING,
    DEFAULT_MAPPING_FILE,
    Action,
    Axis,
    AxisBinding,
    Button,
    MappingError,
    Motion,
    Shaping,
    load_mapping,
)
from app.gamepad.node import twist_from_inputs


def test_the_documented_file_is_the_default() -> None:
    assert load_mapping(DEFAULT_MAPPING_FILE) == DEFAULT_MAPPING


def test_an_empty_file_means_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert load_mapping(path) == DEFAULT_MAPPING


def test_a_file_overrides_what_it_names(tmp_path: Path) -> None:
    path = tmp_path / "pad.toml"
    path.write_text(
        '[axes]\nforward = "righty"\n[buttons]\nenable = "rightshoulder"\n'
        "[shaping]\ndead_zone = 0.05\n[node]\nrate_hz = 25\n"
    )
    m = load_mapping(path)
    assert m.axes[Motion.FORWARD] == AxisBinding(Axis.RIGHTY, inverted=False)
    assert m.axes[Motion.RIGHT] == DEFAULT_MAPPING.axes[Motion.RIGHT]
    assert m.buttons[Action.ENABLE] is Button.RIGHTSHOULDER
    assert m.shaping.dead_zone == 0.05 and m.shaping.expo == DEFAULT_MAPPING.shaping.expo
    assert m.rate_hz == 25.0


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ('[axes]\nforward = "leftz"\n', "axes.forward", "leftz"),
        ('[axes]\nsideways = "leftx"\n', "axes.sideways", "sideways"),
        ("[axes]\nforward = 3\n", "axes.forward", 3),
        ('[buttons]\nenable = "l1"\n', "buttons.enable", "l1"),
        ('[buttons]\nestop = "leftshoulder"\n', "buttons.estop", Button.LEFTSHOULDER),
        ("[shaping]\ndead_zone = 0.95\n", "shaping.dead_zone", 0.95),
        ("[shaping]\nexpo = -0.1\n", "shaping.expo", -0.1),
        ('[shaping]\nexpo = "high"\n', "shaping.expo", "high"),
        ("[shaping]\nlinear_fraction = true\n", "shaping.linear_fraction", True),
        ("[shaping]\ndeadzone = 0.1\n", "shaping.deadzone", 0.1),
        ("[node]\nrate_hz = 5\n", "node.rate_hz", 5),
        ("[node]\nrate_hz = 100\n", "node.rate_hz", 100),
        ("[stuff]\na = 1\n", "stuff", {"a": 1}),
        ("shaping = 1\n", "shaping", 1),
    ],
)
def test_bad_keys_are_named_with_their_value(
    tmp_path: Path, text: str, key: str, value: object
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MappingError) as info:
        load_mapping(path)
    assert info.value.key == key and info.value.value == value
    assert str(path) in str(info.value) and key in str(info.value)


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(MappingError, match="readable file"):
        load_mapping(tmp_path / "missing.toml")
    path = tmp_path / "broken.toml"
    path.write_text("[axes\n")
    with pytest.raises(MappingError, match="valid TOML") as info:
        load_mapping(path)
    assert info.value.key is None


def test_dead_zone_and_expo() -> None:
    s = Shaping(dead_zone=0.2, expo=0.5)
    assert s.shape(0.0) == s.shape(0.2) == s.shape(-0.19) == 0.0
    assert s.shape(1.0) == 1.0 and s.shape(-1.0) == -1.0 and s.shape(1.5) == 1.0
    assert s.shape(0.21) == pytest.approx(0.5 * 0.0125 + 0.5 * 0.0125**3)  # continuous at 0.2
    xs = [0.2 + 0.01 * i for i in range(81)]
    ys = [s.shape(x) for x in xs]
    assert all(b > a for a, b in zip(ys[1:], ys[2:], strict=False))  # increasing past the zone
    # Expo softens the middle: half the travel past the zone gives less than half the speed.
    assert s.shape(0.6) < 0.5 < Shaping(dead_zone=0.2, expo=0.0).shape(0.61)
    assert s.shape(-0.6) == -s.shape(0.6)


def _inputs(**axes: float) -> Inputs:
    return Inputs({Axis(k): v for k, v in axes.items()}, frozenset())


def test_twist_scaled_to_the_limits_and_clipped() -> None:
    m = DEFAULT_MAPPING
    t = twist_from_inputs(_inputs(lefty=-1.0), m, 0.01, 0.5)
    assert t.linear == pytest.approx((0.01, 0.0, 0.0)) and t.angular == (0.0, 0.0, 0.0)
    t = twist_from_inputs(_inputs(righttrigger=1.0, lefttrigger=0.0), m, 0.01, 0.5)
    assert t.linear == pytest.approx((0.0, 0.0, 0.01))
    t = twist_from_inputs(_inputs(lefttrigger=1.0), m, 0.01, 0.5)
    assert t.linear == pytest.approx((0.0, 0.0, -0.01))
    t = twist_from_inputs(_inputs(righty=-1.0, rightx=1.0), m, 0.01, 0.5)
    assert t.angular[0] == 0.0 and t.angular[1] > 0 and t.angular[2] > 0  # up and right
    assert math.hypot(*t.angular) == pytest.approx(0.5)  # a diagonal is no faster
    t = twist_from_inputs(_inputs(lefty=-1.0, leftx=1.0, righttrigger=1.0), m, 0.05, 0.5)
    assert math.hypot(*t.linear) == pytest.approx(0.05)
    assert twist_from_inputs(_inputs(leftx=0.1, righty=-0.14), m, 0.01, 0.5).is_zero
