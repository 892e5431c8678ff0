"""Typed errors of the whole project.

Every input check raises one of these, never ``assert``. Each carries the offending argument's
name, the bad value and what was expected, so that a caller (or the backend, replying to a
command) can say exactly what was wrong. Errors of the backend's own concerns derive from the
same base, :class:`MagcapError`, where those concerns live: ``server.protocol.ProtocolError``
(the wire), ``server.recorder.RecordingError`` (recordings),
``sim.experiments.executor.ExecutorError`` (sweep executors).
"""

from __future__ import annotations

from typing import Any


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


def _summary(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


class ArmModelError(MagcapError):
    """An arm cannot be built: an unknown arm name, a URDF that does not parse, a tip frame not
    in it, joints the kinematics cannot use, or an arm that cannot reach the hover.

    Attributes:
        arm: The arm asked for (a registry name or a URDF path).
        problem: What is wrong, in words an operator can act on.
    """

    def __init__(self, arm: str, problem: str) -> None:
        self.arm = arm
        self.problem = problem
        super().__init__(f"arm {arm}: {problem}")


class UnknownArmError(ArmModelError):
    """An arm name that the registry (:mod:`sim.arm.registry`) does not know.

    Attributes:
        name: The name received; known: the registry's names.
    """

    def __init__(self, name: object, known: list[str]) -> None:
        self.name, self.known = name, known
        super().__init__(repr(name), f"unknown arm name; expected one of {', '.join(known)}")


class ArmUnreachableError(ArmModelError):
    """No base placement over the patient lets the arm hold the magnet at the hover."""
