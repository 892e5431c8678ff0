"""Where an exam is: the one definition (``server.protocol`` carries it; light to import)."""

from __future__ import annotations

from enum import StrEnum


class ExamPhase(StrEnum):
    """Where the exam is."""

    IDLE = "idle"
    """Not started."""
    TOURING = "touring"
    """A tour is playing."""
    PAUSED = "paused"
    """The tour is held (operator, take-over, off path or localization lost)."""
    REPLAN = "replan"
    """A new plan is wanted (after a pause, a detour, or a tour that left faces unseen)."""
    DONE = "done"
    """The goals are met, or nothing more can be planned."""
