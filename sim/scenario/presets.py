"""Named presets (the paper's maneuvers) and the runner that plays one: start, pause, resume, stop.

Presets are built around the tank centre. The singular cases need a heading that puts the UR5's
wrist into (or next to) its singularity q5 → 0 while force control is kept; it is found by
scanning (:func:`find_singular_heading`), not assumed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import pinocchio as pin

from sim.arm.ik import solve_magnet_ik
from sim.arm.model import ArmMagnet
from sim.arm.placement import hover_point_m
from sim.errors import InvalidInputError
from sim.gate import predict_holding_configuration
from sim.params import Params
from sim.scenario import maneuvers as mv
from sim.scenario.maneuvers import Maneuver, ManeuverName, Reference

DOWN = np.array([0.0, 0.0, -1.0])
#: The paper's weight on its joint 3 (for the UR5: joint index 3, wrist 1), Fig. 14.
SINGULAR_W3 = 20.0


class PresetState(StrEnum):
    """Where the active preset maneuver is (the one definition: ``server.protocol`` sends it)."""

    IDLE = "idle"
    """No maneuver."""
    RUNNING = "running"
    """The maneuver is driving the target."""
    PAUSED = "paused"
    """The maneuver holds its reference."""
    DONE = "done"
    """The maneuver has reached its end."""


@dataclass(frozen=True)
class SingularHeading:
    """A heading near the wrist singularity, found by scanning.

    Attributes:
        heading: The capsule heading (unit).
        q_rad: The holding configuration at the tank centre.
        q5_deg: Wrist-2 angle there (0 = singular) [deg].
        w: The force metric there.
        tilt_deg: Tilt from straight down toward the wrist-1 axis [deg].
    """

    heading: np.ndarray
    q_rad: np.ndarray
    q5_deg: float
    w: float
    tilt_deg: float


def hover_configuration(arm: ArmMagnet, params: Params, heading: np.ndarray = DOWN) -> np.ndarray:
    """Joint angles that levitate the capsule at the tank centre, pointing along ``heading``."""
    centre = np.asarray(params.scene.tank_center_m)
    q = solve_magnet_ik(arm, hover_point_m(params), DOWN).q_rad
    if np.allclose(heading, DOWN):
        return q
    return predict_holding_configuration(arm, params, q, centre, np.asarray(heading, float)).q_rad


def find_singular_heading(
    arm: ArmMagnet, params: Params, max_q5_deg: float = 6.5, min_w: float = 6.0
) -> SingularHeading:
    """Tilt the heading from down toward the wrist-1 axis until |q5| ≤ ``max_q5_deg``.

    q5 → 0 when the dipole (the wrist-3 axis) lines up with the wrist-1 axis, which is horizontal
    on the UR5. Tilting toward that axis approaches the singularity along the branch where the
    wrist-2 axis stays horizontal, so the lost rotation is a yaw of the dipole, which costs
    heading but not force (w stays up). Azimuths within ±30° of the wrist-1 axis (5° steps),
    tilts in 2.5° steps; among the headings with |q5| ≤ ``max_q5_deg`` and w ≥ ``min_w`` the one
    with the largest w wins, else the one with the smallest |q5|.
    """
    return _singular_heading_cached(arm, params, max_q5_deg, min_w)


@functools.lru_cache(maxsize=4)
def _singular_heading_cached(arm, params, max_q5_deg, min_w) -> SingularHeading:
    centre = np.asarray(params.scene.tank_center_m)
    q = hover_configuration(arm, params)
    pin.forwardKinematics(arm.model, arm.data, q)
    axis = arm.data.oMi[4].rotation[:, 1]  # wrist_1 turns about its y axis
    base_azimuth = math.atan2(axis[1], axis[0])
    best: SingularHeading | None = None
    # The wrist-1 axis moves as the arm follows the heading: scan azimuths around it too.
    for sign in (0.0, math.pi):
        for offset in np.radians(np.arange(-30.0, 30.1, 5.0)):
            az = base_azimuth + sign + offset
            toward = np.array([math.cos(az), math.sin(az), 0.0])
            qq = q.copy()
            for tilt in np.arange(5.0, 87.6, 2.5):
                t = math.radians(tilt)
                h = math.cos(t) * DOWN + math.sin(t) * toward
                pred = predict_holding_configuration(arm, params, qq, centre, h)
                qq = pred.q_rad
                if pred.w < min_w or not pred.converged:
                    break
                q5 = math.degrees(math.atan2(math.sin(qq[4]), math.cos(qq[4])))
                cand = SingularHeading(h, qq.copy(), q5, pred.w, float(tilt))
                ok = abs(q5) <= max_q5_deg
                if best is None or (ok, cand.w if ok else -abs(q5)) > (
                    abs(best.q5_deg) <= max_q5_deg,
                    best.w if abs(best.q5_deg) <= max_q5_deg else -abs(best.q5_deg),
                ):
                    best = cand
    if best is None:
        raise InvalidInputError("scene", params.scene, "a tank centre with a usable wrist scan")
    return best


def make_maneuver(name: ManeuverName | str, arm: ArmMagnet, params: Params, **kw) -> Maneuver:
    """The named preset around the tank centre; ``kw`` passes speeds or weights through."""
    try:
        kind = ManeuverName(name)
    except ValueError as exc:
        raise InvalidInputError("name", name, f"one of {[m.value for m in ManeuverName]}") from exc
    if kind is ManeuverName.AUTO_EXAM:
        raise InvalidInputError(
            "name", name, "a fixed maneuver (the exam's tour is planned: sim.scenario.exam)"
        )
    centre = np.asarray(params.scene.tank_center_m)
    if kind is ManeuverName.RASTER:
        return mv.raster(centre, **kw)
    if kind is ManeuverName.HEADING:
        return mv.heading_change(centre, **kw)
    if kind is ManeuverName.USHAPE:
        return mv.ushape(centre + [0, 0, 0.015], **kw)
    if kind is ManeuverName.RCM:
        return mv.rcm(centre + [0, 0, 0.01], **kw)
    sing = find_singular_heading(arm, params)
    w3 = kw.pop("w3", SINGULAR_W3)
    # W on this arm's joints: w3 on joint index 3 (the UR5's wrist 1), 1 elsewhere.
    weights = tuple(float(w3) if i == 3 else 1.0 for i in range(arm.n_joints))
    if kind is ManeuverName.SINGULAR_LEVITATE:
        return mv.hold(kind, centre, sing.heading, kw.get("duration_s", 30.0), weights=weights)
    if kind is ManeuverName.SINGULAR_TRANSITION:
        return mv.hold(
            kind,
            centre,
            sing.heading,
            kw.get("duration_s", 40.0),
            weights=weights,
            heading_end=DOWN,
        )
    return mv.ushape(centre + [0, 0, 0.015], heading=sing.heading, name=kind, weights=weights, **kw)


class PresetRunner:
    """Plays a maneuver against the simulation clock, with pause and resume."""

    def __init__(self, maneuver: Maneuver, t_start_s: float) -> None:
        self.maneuver = maneuver
        self._t0 = t_start_s
        self._paused_at: float | None = None
        self.state = PresetState.RUNNING

    @property
    def name(self) -> str:
        return self.maneuver.name.value

    def elapsed_s(self, t_s: float) -> float:
        now = self._paused_at if self._paused_at is not None else t_s
        return max(0.0, now - self._t0)

    def progress(self, t_s: float) -> float:
        if self.state is PresetState.DONE:
            return 1.0
        return min(1.0, self.elapsed_s(t_s) / max(self.maneuver.duration_s, 1e-9))

    def pause(self, t_s: float) -> None:
        if self.state is PresetState.RUNNING:
            self._paused_at = t_s
            self.state = PresetState.PAUSED

    def resume(self, t_s: float) -> None:
        if self.state is PresetState.PAUSED and self._paused_at is not None:
            self._t0 += t_s - self._paused_at
            self._paused_at = None
            self.state = PresetState.RUNNING

    def reference(self, t_s: float) -> Reference:
        """The reference now; marks the runner done past the maneuver's end."""
        elapsed = self.elapsed_s(t_s)
        if self.state is PresetState.RUNNING and elapsed >= self.maneuver.duration_s:
            self.state = PresetState.DONE
        return self.maneuver.reference(elapsed)
