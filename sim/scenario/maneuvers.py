"""The paper's maneuvers as data: time-parametrized capsule position and heading references.

Each maneuver is built around a start point (normally the tank centre) and returns, for a time
t ≥ 0 since its start, the wanted capsule position [m] and heading (unit vector). Paths move at
a constant speed along straight segments or arcs. References beyond ``duration_s`` hold the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from sim.errors import OutOfRangeError

DOWN = np.array([0.0, 0.0, -1.0])


class ManeuverName(StrEnum):
    RASTER = "raster"
    HEADING = "heading"
    USHAPE = "ushape"
    RCM = "rcm"
    SINGULAR_LEVITATE = "singular-levitate"
    SINGULAR_TRANSITION = "singular-transition"
    SINGULAR_USHAPE = "singular-ushape"
    AUTO_EXAM = "auto-exam"
    """The coverage exam of the stomach: a tour planned by :mod:`sim.scenario.exam`, not a
    fixed path (it is built from the scene and what has been seen)."""


#: The paper's maneuvers (sec. 3): every preset but the planned exam.
PAPER_MANEUVERS = tuple(m for m in ManeuverName if m is not ManeuverName.AUTO_EXAM)


@dataclass(frozen=True)
class Reference:
    position_m: np.ndarray
    heading: np.ndarray


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    cos = float(np.clip(a @ b, -1.0, 1.0))
    theta = math.acos(cos)
    if theta < 1e-9:
        return a.copy()
    out = (math.sin((1 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)
    return out / np.linalg.norm(out)


@dataclass(frozen=True)
class Maneuver:
    """A reference trajectory.

    Attributes:
        name: Which of the paper's maneuvers.
        duration_s: Length of the motion [s].
        waypoints_m: Polyline followed at ``speed_m_s`` (for path maneuvers), shape (k, 3).
        speed_m_s: Path speed [m/s].
        headings: Heading at the start and end (slerped over the duration), or a fixed point the
            capsule points at (``aim_point_m``).
        weights: W of eq. (22) the maneuver asks for (the singular cases), or None.
    """

    name: ManeuverName
    duration_s: float
    waypoints_m: np.ndarray
    speed_m_s: float
    heading_start: np.ndarray
    heading_end: np.ndarray
    aim_point_m: np.ndarray | None = None
    circle: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None
    weights: tuple[float, ...] | None = None
    _cumulative: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        seg = np.linalg.norm(np.diff(self.waypoints_m, axis=0), axis=1)
        object.__setattr__(self, "_cumulative", np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def path_length_m(self) -> float:
        return float(self._cumulative[-1])

    def reference(self, t_s: float) -> Reference:
        """Wanted position and heading at ``t_s`` seconds after the start."""
        t = min(max(t_s, 0.0), self.duration_s)
        s = t / self.duration_s if self.duration_s > 0 else 1.0
        if self.circle is not None:
            centre, u, v, radius = self.circle
            phi = 2.0 * math.pi * s
            pos = centre + radius * (math.cos(phi) * u + math.sin(phi) * v)
        else:
            pos = self._along(t * self.speed_m_s)
        if self.aim_point_m is not None:
            d = self.aim_point_m - pos
            heading = d / np.linalg.norm(d)
        else:
            heading = _slerp(self.heading_start, self.heading_end, s)
        return Reference(pos, heading)

    def _along(self, distance_m: float) -> np.ndarray:
        cum = self._cumulative
        if distance_m >= cum[-1]:
            return self.waypoints_m[-1].copy()
        k = int(np.searchsorted(cum, distance_m, side="right") - 1)
        frac = (distance_m - cum[k]) / (cum[k + 1] - cum[k])
        return self.waypoints_m[k] + frac * (self.waypoints_m[k + 1] - self.waypoints_m[k])


def _path(name, points, speed, heading, heading_end=None, weights=None) -> Maneuver:
    pts = np.asarray(points, dtype=float)
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    h0 = np.asarray(heading, dtype=float)
    h1 = h0 if heading_end is None else np.asarray(heading_end, dtype=float)
    return Maneuver(name, length / speed, pts, speed, h0, h1, weights=weights)


def raster(start_m, speed_m_s=0.004, amplitude_m=0.025, period_m=0.040, periods=3) -> Maneuver:
    """Fig. 10: a square wave in the y–z plane, moving toward −y, capsule pointing along +x.

    ``amplitude_m`` is the square wave's height (the paper: 25 mm), ``period_m`` its period
    (40 mm). Three periods (120 mm across) fit the tank with the capsule's length to spare.
    """
    start = np.asarray(start_m, dtype=float)
    y0 = start[1] + 0.5 * periods * period_m
    z_lo, z_hi = start[2] - 0.5 * amplitude_m, start[2] + 0.5 * amplitude_m
    pts, y = [[start[0], y0, z_lo]], y0
    for _ in range(periods):
        for z in (z_hi, z_lo):
            pts.append([start[0], y, z])
            y -= 0.5 * period_m
            pts.append([start[0], y, z])
    return _path(ManeuverName.RASTER, pts, check_speed(speed_m_s), [1.0, 0.0, 0.0])


def heading_change(start_m, to=(0.0, -1.0, 0.0), duration_s=20.0) -> Maneuver:
    """Fig. 11a: rotate the heading from down to sideways while holding position."""
    start = np.asarray(start_m, dtype=float)
    pts = np.array([start, start])
    return Maneuver(ManeuverName.HEADING, duration_s, pts, 0.0, DOWN.copy(), np.asarray(to, float))


def ushape(
    start_m, speed_m_s=0.002, depth_m=0.03, width_m=0.06, heading=DOWN, name=None, weights=None
):
    """Fig. 11b (and 15b): down, across along y, and up again at a constant heading."""
    s = np.asarray(start_m, dtype=float)
    half = 0.5 * width_m
    pts = [
        s + [0, half, 0],
        s + [0, half, -depth_m],
        s + [0, -half, -depth_m],
        s + [0, -half, 0],
    ]
    return _path(name or ManeuverName.USHAPE, pts, speed_m_s, heading, weights=weights)


def rcm(start_m, radius_m=0.04, cone_deg=30.0, speed_m_s=0.002) -> Maneuver:
    """Fig. 12: circle about a fixed point while pointing at it (remote centre of motion).

    The capsule stays ``radius_m`` from the fixed point below it, on a cone of half-angle
    ``cone_deg`` about the vertical; at 2 mm/s the paper's maneuver took 62 s.
    """
    s = np.asarray(start_m, dtype=float)
    aim = s + np.array([0.0, 0.0, -radius_m * math.cos(math.radians(cone_deg))])
    ring = radius_m * math.sin(math.radians(cone_deg))
    centre = s.copy()
    u, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    duration = 2.0 * math.pi * ring / speed_m_s
    first = centre + ring * u
    pts = np.array([first, first])
    h0 = (aim - first) / np.linalg.norm(aim - first)
    return Maneuver(ManeuverName.RCM, duration, pts, speed_m_s, h0, h0, aim, (centre, u, v, ring))


def hold(
    name: ManeuverName, start_m, heading, duration_s, weights=None, heading_end=None
) -> Maneuver:
    """Levitate at a point (Fig. 14), optionally turning the heading (Fig. 15a)."""
    s = np.asarray(start_m, dtype=float)
    h0 = np.asarray(heading, dtype=float)
    h1 = h0 if heading_end is None else np.asarray(heading_end, dtype=float)
    return Maneuver(name, duration_s, np.array([s, s]), 0.0, h0, h1, weights=weights)


def check_speed(speed_m_s: float) -> float:
    if not (math.isfinite(speed_m_s) and 0 < speed_m_s <= 0.05):
        raise OutOfRangeError("speed_m_s", speed_m_s, "a speed in (0, 0.05] m/s")
    return speed_m_s
