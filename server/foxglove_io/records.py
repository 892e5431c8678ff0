"""The recording's own JSON messages (not on Zenoh): metrics per sample, commands received."""

from __future__ import annotations

import json
from typing import Any

import msgspec


class Metrics(msgspec.Struct, frozen=True, kw_only=True):
    """What a plot wants of one state sample, flat (SI units)."""

    t: float
    """Simulation time [s]."""
    seq: int
    """The state sample's number."""
    w: float
    """Force controllability w (the gate's measure)."""
    w_threshold: float
    """The gate's threshold, same scale as ``w``."""
    w_hold: float | None
    """Predicted w of the current target's holding configuration."""
    tracking_error_m: float
    """|capsule − target| [m]."""
    heading_error_rad: float
    """Angle between the capsule's heading and the target heading [rad]."""
    estimate_error_m: float
    """|estimated − true capsule position| [m]."""
    force_magnetic: tuple[float, float, float]
    """Magnetic force on the capsule [N]."""
    force_weight: tuple[float, float, float]
    """Apparent weight (weight − buoyancy) [N]."""
    force_total: tuple[float, float, float]
    """Their sum [N]."""
    force_total_n: float
    """|force_total| [N]."""
    gate_violation: bool
    heading_sacrificed: bool
    estop: bool


class ReceivedCommand(msgspec.Struct, frozen=True, kw_only=True):
    """One query received on ``magcap/cmd/**``, as it came, less its lease token."""

    key: str
    """The query's key expression."""
    size_bytes: int
    """Length of the payload received [bytes]."""
    body: Any = None
    """The payload's JSON object with ``token`` removed; None when it was not a JSON object."""
    problem: str | None = None
    """Why ``body`` is None (not JSON, not an object), else None."""
    had_token: bool = False
    """Whether the payload carried a ``token`` (its value is never written)."""


TOKEN_FIELD = "token"


def received_command(key: str, payload: bytes) -> ReceivedCommand:
    """The record of one command: its JSON less ``token``. A payload that is not a JSON object
    is not written at all (it could hold a token in any form), only its size."""
    try:
        body = json.loads(payload)
    except (ValueError, UnicodeDecodeError):
        return ReceivedCommand(key=key, size_bytes=len(payload), problem="not JSON")
    if not isinstance(body, dict):
        return ReceivedCommand(key=key, size_bytes=len(payload), problem="not a JSON object")
    return ReceivedCommand(
        key=key, size_bytes=len(payload), body=_without_tokens(body), had_token=TOKEN_FIELD in body
    )


def _without_tokens(value: Any) -> Any:
    """``value`` with every ``token`` field removed, at any depth (a client may nest one)."""
    if isinstance(value, dict):
        return {k: _without_tokens(v) for k, v in value.items() if k != TOKEN_FIELD}
    if isinstance(value, list):
        return [_without_tokens(v) for v in value]
    return value
