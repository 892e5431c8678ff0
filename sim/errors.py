"""Typed errors of the whole project.

Every input check raises one of these, never ``assert``. Each carries the offending argument's
name, the bad value and what was expected, so that a caller (or the backend, replying to a
command) can say exactly what was wrong.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

#: Longest human-readable reason carried by a :class:`ProtocolError` [characters].
MAX_REASON_CHARS = 300


class MagcapError(Exception):
    """Base class of every error this project raises on purpose."""


class InvalidInputError(MagcapError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of its valid range.

    Attributes:
        argument: Name of the offending argument.
        value: The value received (possibly summarised for large arrays).
        expected: Human-readable description of what is valid.
    """

    def __init__(self, argument: str, value: Any, expected: str) -> None:
        self.argument = argument
        self.value = value
        self.expected = expected
        super().__init__(f"{argument}: expected {expected}, got {_summary(value)}")


class ShapeError(InvalidInputError):
    """An array argument has the wrong shape."""


class NonFiniteError(InvalidInputError):
    """An argument contains NaN or infinity."""


class ZeroVectorError(InvalidInputError):
    """A vector that must have a direction (e.g. the relative position p) has zero length."""


class NotUnitVectorError(InvalidInputError):
    """A vector that must be a unit vector (e.g. the actuator heading m̂_a) is not."""


class OutOfRangeError(InvalidInputError):
    """A scalar or vector lies outside its valid interval (joint limits, rates, distances)."""


class ParameterFileError(MagcapError):
    """A parameter file is missing, malformed, or lacks a required key."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class ProtocolError(MagcapError, ValueError):
    """A payload or key is not a valid message: the only error the wire decoders raise.

    Attributes:
        code: The rejection code to reply with (``server.protocol.RejectCode``).
        reason: Human-readable explanation naming the bad field (also ``str(error)``).
        field: Path of the offending field (``"delta[2]"``), or None when not one field.
        seq: The command's ``seq`` when it could still be read from the payload, else None.
        client: The command's ``client`` when it could still be read, else None.
    """

    def __init__(
        self,
        code: Enum,
        reason: str,
        *,
        field: str | None = None,
        seq: int | None = None,
        client: str | None = None,
    ) -> None:
        self.code = code
        self.reason = _clip(reason, MAX_REASON_CHARS)
        self.field = None if field is None else _clip(field, 100)
        self.seq = seq
        self.client = client
        super().__init__(self.reason)


class RecordingError(ParameterFileError):
    """A ``--replay`` file is missing or a line of it is not a recorded message.

    Attributes:
        path: The file.
        problem: What is wrong, with the line number when one line is at fault.
    """


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _summary(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."
