"""Builds preset maneuvers off the simulation lock, with an arm model of its own.

:func:`sim.scenario.presets.make_maneuver` scans the wrist singularity for the singular presets
(about
0.5 s the first time, cached after). Running that under the simulation lock would stall the
real-time loop, and the simulation's :class:`sim.arm.model.ArmMagnet` is not thread-safe (pinocchio
works in the model's shared ``data``), so this factory owns a second arm model and its own lock,
and warms the cache in a background thread at start-up.
"""

from __future__ import annotations

import logging
import threading

from sim.arm.model import ArmMagnet
from sim.errors import InvalidInputError
from sim.params import Params
from sim.scenario.maneuvers import Maneuver, ManeuverName
from sim.scenario.presets import find_singular_heading, make_maneuver

log = logging.getLogger(__name__)

PRESET_NAMES = tuple(name.value for name in ManeuverName)
"""The names a preset command may start."""


class UnknownPresetError(InvalidInputError):
    """No preset has that name."""

    def __init__(self, name: object) -> None:
        super().__init__("name", name, f"one of {', '.join(PRESET_NAMES)}")


class PresetFactory:
    """Named maneuvers around the tank centre (thread-safe)."""

    def __init__(self, params: Params) -> None:
        self.params = params
        self._arm = ArmMagnet(params)
        self._lock = threading.Lock()

    def warm_up_in_background(self) -> threading.Thread:
        """Start scanning for the singular heading now, so that the first start is quick."""
        thread = threading.Thread(target=self._warm, name="preset-warm-up", daemon=True)
        thread.start()
        return thread

    def _warm(self) -> None:
        try:
            with self._lock:
                find_singular_heading(self._arm, self.params)
        except Exception:  # a failed scan only makes the singular presets unavailable
            log.exception("scanning for the singular heading failed")

    def build(self, name: str) -> Maneuver:
        """The maneuver named ``name``.

        Raises:
            UnknownPresetError: ``name`` is not one of :data:`PRESET_NAMES`.
            InvalidInputError: The maneuver cannot be built in this scene.
        """
        try:
            kind = ManeuverName(name)
        except ValueError:
            raise UnknownPresetError(name) from None
        with self._lock:
            return make_maneuver(kind, self._arm, self.params)
