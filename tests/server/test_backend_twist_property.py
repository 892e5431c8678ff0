"""The fixture's guarantee through the real backend over Zenoh (hypothesis): random twist
streams in the tank and in the stomach, on the distorted field, at thresholds of 0.7–0.9 × the
home hover's w.

Checked on every state sample (the backend runs paced, at real time, so that it publishes
every control period and its dead-man, which is about the operator's hand and so counts wall
time, stops a drive within the same span of simulated time; every figure below is of
simulated time, ``State.t``). In the realtime phase, on a quiet machine: after a hiccup the
paced loop runs its ticks back to back to catch up (up to ``Pacing.catch_up_s``), and the
ticks of one wall-clock dead-man span then cover more simulated time than it.

- every increment applied (``State.teleop``) is predicted to hold at or above the threshold,
  on the way and at its end, or raised w over the target before it;
- the realized w never stays below 0.9 × the threshold for more than 0.5 s;
- the target never leaves the scene's workspace (the stomach's lumen with room for the
  capsule: the distance field; the tank's box);
- a zero twist, or refreshes that stop coming, stop the target within 0.3 s of the last
  refresh the backend received (its event's time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from server import protocol as proto
from server.loop import Pacing
from sim.params import load_params
from sim.scene import Scene, scene_setup
from sim.workspace import StomachWorkspace, TankWorkspace
from tests.server.harness import Client, backend, levitating

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(600)]

STOP_S = 0.3
"""A zero twist or a missing refresh stops the target within this [s of simulated time]."""
LOW_W_S = 0.5
"""The realized w stays below 0.9 × the threshold at most this long [s]."""
PAUSE_S = 0.45
"""Simulated time watched after a stop [s] (longer than :data:`STOP_S`)."""
LINEAR_M_S = 0.01
ANGULAR_RAD_S = math.radians(30.0)
START_OFFSET_M = {Scene.TANK: (0.0, 0.0, 0.0), Scene.STOMACH: (0.035, 0.0, 0.0)}
"""Where the streams start, from the home hover [m]: in the stomach 3 mm inside the lumen's
room for the capsule (its wall 38 mm along +x), so that the streams meet the wall."""
WANDER_M = 0.012
"""A stream starts where the last one left the target when within this of the start [m]."""


@dataclass
class Op:
    """An operator holding the lease on one scene's backend, and that scene's workspace."""

    c: Client
    workspace: TankWorkspace | StomachWorkspace
    home_w: float
    home_m: np.ndarray
    home_heading: tuple[float, float, float]
    start_m: np.ndarray

    def go_to_start(self) -> None:
        """The target back at the start, by a gated target command (home first if the gate
        refuses it), and the capsule there."""
        c = self.c
        body = {"position": list(self.start_m), "heading": list(self.home_heading)}
        if not c.cmd("target", **body).accepted:
            assert c.cmd("reset").accepted
            c.wait_state(lambda s: _at(s, self.home_m) and levitating(s), 60.0)
            assert c.cmd("target", **body).accepted
        c.wait_state(lambda s: _at(s, self.start_m) and levitating(s), 60.0)


def _at(s: proto.State, p: np.ndarray) -> bool:
    return bool(np.allclose(s.target_position, p, atol=1e-6))


@pytest.fixture(scope="module", params=[Scene.TANK, Scene.STOMACH], ids=str)
def op(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Op]:
    scene = request.param
    tmp = tmp_path_factory.mktemp(f"twist-{scene}")
    with (
        backend(tmp, "--scene", str(scene), "--field", "distorted", "--no-camera") as proc,
        Client(proc.port, f"stick-{scene}") as c,
    ):
        c.take_lease()
        s = c.wait_state(levitating, 60.0)
        home_w = s.w_threshold_max / 0.9  # the ceiling is the home pose's w with a 10 % margin
        workspace = scene_setup(scene, load_params()).workspace
        home = np.array(s.target_position)
        o = Op(c, workspace, home_w, home, s.target_heading, home + START_OFFSET_M[scene])
        o.go_to_start()
        yield o
        assert proc.alive(), proc.log()


def _vec(scale: float) -> st.SearchStrategy[list[float]]:
    """Three components in [−1.2, 1.2] × a speed limit (past it too), not all near zero."""
    parts = st.lists(st.floats(-1.2, 1.2), min_size=3, max_size=3)
    return parts.filter(lambda v: max(map(abs, v)) > 0.1).map(lambda v: [scale * x for x in v])


segment = st.tuples(
    st.sampled_from(["world", "capsule"]),
    _vec(LINEAR_M_S),
    st.one_of(st.just([0.0, 0.0, 0.0]), _vec(ANGULAR_RAD_S)),
    st.integers(2, 14),  # refreshes sent
    st.sampled_from([0, 0, 2, 6]),  # refreshes dropped in the middle (6: past the dead-man)
    st.sampled_from(["zero", "drop", "next"]),  # how it ends
)


@dataclass
class Stop:
    """A stop the stream asked for: the seq of the twist it counts from, and how."""

    seq: int
    how: str


def _drive(c: Client, streams) -> list[Stop]:
    stops: list[Stop] = []
    for frame, lin, ang, sends, dropped, end in streams:
        body = {"frame": frame, "linear": lin, "angular": ang}
        last = None
        for i in range(sends):
            if dropped and i == sends // 2:
                time.sleep(dropped * proto.TWIST_REFRESH_S)
            reply = c.cmd("twist", **body)
            assert reply.accepted or reply.code in (proto.RejectCode.RATE_LIMITED,), reply
            last = reply.seq
            time.sleep(proto.TWIST_REFRESH_S)
        if end == "zero":
            reply = c.cmd("twist", frame="world", linear=[0.0] * 3, angular=[0.0] * 3)
            assert reply.accepted, reply
            stops.append(Stop(reply.seq, end))
        elif end == "drop":
            stops.append(Stop(last, end))
        if end != "next":
            c.wait_sim_time(PAUSE_S)
    reply = c.cmd("twist", frame="world", linear=[0.0] * 3, angular=[0.0] * 3)
    assert reply.accepted, reply
    stops.append(Stop(reply.seq, "zero"))
    c.wait_sim_time(PAUSE_S)
    return stops


def _event_t(c: Client, seq: int) -> float:
    found = [e for e in c.events if e.client == c.id and e.seq == seq]
    assert found, f"no event for twist seq {seq}"
    return found[-1].t


def _check_stops(c: Client, states: list[proto.State], stops: list[Stop]) -> None:
    """After each stop the target changes no more than :data:`STOP_S` after the last twist
    the backend received, in simulated time, plus the loop's catch-up window: the dead-man
    counts the wall (the operator's 0.3 s is timed on the wall in test_backend_twist.py), and
    after a hiccup the paced loop runs up to ``Pacing.catch_up_s`` of ticks back to back, while
    the last twist is still valid. The next twist is the end of the watch."""
    bound_s = STOP_S + Pacing().catch_up_s
    twist_ts = sorted(e.t for e in c.events if e.client == c.id and e.command == "twist")
    for stop in stops:
        t_ref = _event_t(c, stop.seq)
        t_end = next((t for t in twist_ts if t > t_ref), math.inf)
        window = [s for s in states if t_ref <= s.t < t_end]
        assert window and window[-1].t >= t_ref + STOP_S, (stop, t_ref, t_end)
        final = window[-1].target_position
        moving = [s.t for s in window if s.target_position != final]
        last_change = moving[-1] if moving else t_ref
        assert last_change <= t_ref + bound_s, (stop, t_ref, last_change)


def _check_samples(op: Op, states: list[proto.State]) -> None:
    below_since, longest = None, 0.0
    for s in states:
        tp = s.teleop
        if tp is not None and (any(tp.applied_linear) or any(tp.applied_angular)):
            assert tp.w_predicted is not None and tp.w_hold is not None, tp
            w_gate = min(tp.w_predicted, tp.w_along if tp.w_along is not None else math.inf)
            assert w_gate >= s.w_threshold or tp.w_predicted > tp.w_hold, (s.t, tp)
        assert op.workspace.check_target(np.array(s.target_position)) is None, s.target_position
        if s.w < 0.9 * s.w_threshold:
            below_since = s.t if below_since is None else below_since
            longest = max(longest, s.t - below_since)
        else:
            below_since = None
    assert longest <= LOW_W_S, longest


DIAGONAL = LINEAR_M_S / math.sqrt(2.0)
INTO_THE_BOUNDARIES = [
    # At 45° between −x (where w falls in the tank) and +y, on and straight into it.
    ("world", [-DIAGONAL, DIAGONAL, 0.0], [0.0, 0.0, 0.0], 14, 0, "next"),
    ("world", [-LINEAR_M_S, 0.0, 0.0], [0.0, 0.0, 0.0], 10, 6, "drop"),
]
INTO_THE_WALL = [
    # At 45° between +x (the stomach's wall, 3 mm off) and +y, then forward while turning.
    ("world", [DIAGONAL, DIAGONAL, 0.0], [0.0, 0.0, 0.0], 14, 2, "zero"),
    ("capsule", [LINEAR_M_S, 0.0, 0.0], [0.0, 0.3, 0.2], 8, 0, "drop"),
]


@settings(
    max_examples=2,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(fraction=st.floats(0.7, 0.9), streams=st.lists(segment, min_size=1, max_size=3))
@example(fraction=0.8, streams=INTO_THE_WALL)  # first: it starts at the start
@example(fraction=0.9, streams=INTO_THE_BOUNDARIES)
def test_random_twist_streams_keep_the_gate_the_lumen_and_the_dead_man(
    op: Op, fraction: float, streams
) -> None:
    c = op.c
    threshold = fraction * op.home_w
    s = c.latest()
    far = np.linalg.norm(np.array(s.target_position) - op.start_m) > WANDER_M
    if far or (s.w_hold is not None and s.w_hold < threshold):
        # A stream starts where the last one left the capsule, unless it wandered off or is
        # below the new threshold (where no motion of the fixture's raises w by itself).
        op.go_to_start()
    assert c.cmd("config", w_threshold=threshold).accepted
    t0 = c.wait_sim_time(0.05).t
    stops = _drive(c, streams)
    states = [s for _, s in c.states if s.t >= t0]
    _check_samples(op, states)
    _check_stops(c, states, stops)
