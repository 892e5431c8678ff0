"""The training drill's current target in the 3D view: a sphere where ``State.drill`` says the
target is, with its label (``N``, ``"3"``, ``fundus``), hidden when no drill runs or it is done.

The sphere's radius is what counts as reaching it: the compass's reach tolerance (5 mm), a
number's disc, a landmark's marker. Its node changes only when the target does, so that a drill
in progress costs the software-rendered page no re-render between targets.
"""

from __future__ import annotations

import numpy as np
import viser

from server import protocol as proto
from sim.camera.beacons import BEACON_RGB
from sim.camera.decals import DISC_RADIUS_M
from sim.training.drills import COMPASS_TOLERANCE_M, DrillName

#: The sphere's colour: the camera's beacon's (:data:`sim.camera.beacons.BEACON_RGB`).
COLOR = tuple(int(round(255 * c)) for c in BEACON_RGB)
#: Its radius per drill [m]; a landmark's centroid is marked by a sphere this size.
RADIUS_M = {
    DrillName.COMPASS: COMPASS_TOLERANCE_M,
    DrillName.NUMBERS: DISC_RADIUS_M,
    DrillName.LANDMARKS: 0.006,
}
#: The label sits this far above the sphere's centre [m].
LABEL_RISE_M = 0.012


class DrillTargetView:
    """The target's sphere and label under ``/drill`` in ``server``'s scene."""

    def __init__(self, server: viser.ViserServer) -> None:
        scene = server.scene
        self._spheres = {
            name: scene.add_icosphere(
                f"/drill/{name.value}", radius=r, color=COLOR, subdivisions=2,
                opacity=0.8, cast_shadow=False, receive_shadow=False, visible=False,
            )
            for name, r in RADIUS_M.items()
        }  # fmt: skip
        self.label = scene.add_label("/drill/label", "", visible=False, anchor="bottom-center")
        self._shown: tuple | None = None

    @property
    def sphere(self) -> viser.IcosphereHandle | None:
        """The sphere shown now, or None."""
        return next((s for s in self._spheres.values() if s.visible), None)

    def update(self, drill: proto.DrillStatus | None) -> None:
        """Show ``drill``'s current target, or nothing."""
        target = None if drill is None else drill.target_position
        key = None if target is None else (drill.name, drill.target_label, tuple(target))
        if key == self._shown:
            return
        self._shown = key
        for name, sphere in self._spheres.items():
            sphere.visible = key is not None and name == drill.name
        self.label.visible = key is not None
        if key is None:
            return
        position = np.asarray(target, dtype=float)
        self._spheres[DrillName(drill.name)].position = position
        self.label.position = position + np.array([0.0, 0.0, LABEL_RISE_M])
        self.label.text = drill.target_label or ""


__all__ = ["COLOR", "LABEL_RISE_M", "RADIUS_M", "DrillTargetView"]
