"""A scripted trainee that drives only through the public protocol: it takes the lease, sets
its speeds, and sends ``twist`` commands that move the target toward the drill's
``target_position`` read from ``magcap/state``, until the drill is done.

On the wall (the numbers drill: ``target_normal`` in state) it looks at the marker squarely:
the lens :data:`sim.training.markers.VIEW_STANDOFF_M` out along the wall's normal, the heading
target (the console's crosshair) turned onto the marker. It steers the target, not the camera:
turning by what the camera shows (the true heading; heading is open loop) integrates the
capsule's lag into the target, which then swings far past it (in process on seed 0's markers:
2 of 5 noise seeds passed that way, 5 of 5 steering the target). It goes there by way of the
home hover it started from (the lumen's roomiest point), as a trainee backs out into the body
before looking for the next number. It knows its capsule (the lens ahead of the centre, from
the shipped parameters) and nothing of the simulation."""

from __future__ import annotations

import time

import numpy as np

from server import protocol as proto
from sim.params import load_params
from sim.scenario.exam.lumen import CapsuleShape
from sim.training.markers import VIEW_STANDOFF_M
from tests.server.harness import Client

#: Proportional gain of the trainee's hand: speed = gain × distance, up to its speed [1/s].
GAIN_PER_S = 3.0
#: Closer than this the trainee lets go of the stick [m].
STOP_WITHIN_M = 0.0003
#: The heading's gain [1/s].
HEADING_GAIN_PER_S = 2.0
#: The target this close to the home hover has passed it [m].
HUB_M = 0.002
#: At most this share of what is left is covered between two looks at state (a trainee's
#: reaction on a fast simulated clock: no overshoot).
STEP_SHARE = 0.5


def _toward(error: np.ndarray, speed: float, dt_s: float, gain: float) -> list[float]:
    """A rate along ``error`` (a distance or a rotation vector): ``gain`` × its size up to
    ``speed``, and no more than :data:`STEP_SHARE` of it by the next look, ``dt_s`` later."""
    size = float(np.linalg.norm(error))
    rate = min(speed, gain * size, STEP_SHARE * size / max(dt_s, 1e-3))
    return list(error / size * rate) if size > 0.0 else [0.0, 0.0, 0.0]


def drive_drill(
    c: Client,
    speed_m_s: float,
    timeout_s: float = 120.0,
    *,
    turn_rad_s: float = 0.5,
) -> proto.State:
    """Drive the drill to its end at ``speed_m_s`` and ``turn_rad_s`` at most; the last state
    (its drill done).

    The trainee sets ``max_linear_speed`` and ``max_angular_speed`` to its own: the backend's
    speed limits are what slow it down, as a hesitant operator's would."""
    c.take_lease()
    assert c.cmd("config", max_linear_speed=speed_m_s, max_angular_speed=turn_rad_s).accepted
    lens_m = CapsuleShape.from_params(load_params()).lens_offset_m
    home = np.array(c.latest().target_position)
    route: list[tuple[np.ndarray, np.ndarray | None]] = []
    route_for: int | None = None
    last_t = c.latest().t
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        s = c.latest()
        drill = s.drill
        assert drill is not None, "no drill in state"
        if drill.done:
            return s
        dt, last_t = s.t - last_t, s.t
        if drill.target_position is None:
            time.sleep(proto.TWIST_REFRESH_S)
            continue
        target = np.array(drill.target_position)
        if drill.target_normal is None:
            goal, heading = target, None
        else:
            if route_for != drill.found:
                normal = np.array(drill.target_normal)
                view = target + (VIEW_STANDOFF_M + lens_m) * normal
                route, route_for = [(home, None), (view, -normal)], drill.found
            if len(route) > 1 and np.linalg.norm(np.array(s.target_position) - home) < HUB_M:
                route.pop(0)
            goal, heading = route[0]
        error = goal - np.array(s.target_position)
        if np.linalg.norm(error) < STOP_WITHIN_M:
            error = np.zeros(3)
        linear = _toward(error, speed_m_s, dt, GAIN_PER_S)
        angular = [0.0, 0.0, 0.0]
        if heading is not None:
            turn = np.cross(np.array(s.target_heading), heading)
            angular = _toward(turn, turn_rad_s, dt, HEADING_GAIN_PER_S)
        c.cmd("twist", frame="world", linear=linear, angular=angular)
        time.sleep(proto.TWIST_REFRESH_S)
    raise AssertionError(f"the drill did not end within {timeout_s} s: {c.latest().drill}")
