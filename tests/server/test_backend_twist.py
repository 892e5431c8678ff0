"""Rate control through the real backend over Zenoh: ``magcap/cmd/twist`` drives the target
continuously, its dead-man stops it, bad input is refused with a type and moves nothing."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from server import protocol as proto
from tests.server.harness import Client, backend, levitating

#: One backend for the module (each test takes the lease and leaves the capsule levitating).
pytestmark = [pytest.mark.xdist_group("twist"), pytest.mark.realtime]


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Client]:
    tmp = tmp_path_factory.mktemp("twist")
    with backend(tmp) as proc, Client(proc.port, "driver") as c:
        c.port = proc.port
        c.take_lease()
        c.wait_state(levitating, 30.0)
        yield c


@pytest.fixture(autouse=True)
def _stopped(driver: Client) -> Iterator[None]:
    """Each test starts with no twist driving (the previous one's last refresh expired)."""
    driver.wait_state(lambda s: s.teleop is None, 2.0)
    yield


def target(c: Client) -> np.ndarray:
    return np.array(c.latest().target_position)


class Stick:
    """A client's joystick: re-sends one twist every ``TWIST_REFRESH_S`` until stopped."""

    def __init__(self, c: Client, linear, angular=(0.0, 0.0, 0.0), frame: str = "world") -> None:
        self.c, self.body = c, {"frame": frame, "linear": list(linear), "angular": list(angular)}
        self.replies: list[proto.Reply] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.replies.append(self.c.cmd("twist", **self.body))
            self._stop.wait(proto.TWIST_REFRESH_S)

    def __enter__(self) -> Stick:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)


def still_since(c: Client, t_wall: float) -> float | None:
    """The wall time [s] of the last state received whose target differs from the latest's,
    among those received after ``t_wall``; None if the target never changed after it."""
    states = [(w, s) for w, s in c.states if w >= t_wall]
    last = states[-1][1].target_position
    moved = [w for w, s in states if s.target_position != last]
    return moved[-1] if moved else None


def test_a_held_twist_moves_the_target_continuously_and_a_missing_refresh_stops_it(
    driver: Client,
) -> None:
    c = driver
    start = target(c)
    with Stick(c, (0.0, 0.004, 0.0)) as stick:
        time.sleep(1.0)
        during = c.latest()
    assert all(r.accepted for r in stick.replies), stick.replies
    assert during.teleop is not None and during.teleop.active
    assert during.teleop.applied_linear == pytest.approx((0.0, 0.004, 0.0), abs=1e-9)
    # Continuous: the target advanced in many small increments, at the commanded speed in
    # simulated time (one increment per control period; a busy machine may run slower).
    driving = [s for _, s in c.states if s.teleop is not None and s.target_position[1] > start[1]]
    assert len({s.target_position for s in driving}) >= 10
    span_s = driving[-1].t - driving[0].t
    moved = np.array(driving[-1].target_position) - np.array(driving[0].target_position)
    assert moved[1] == pytest.approx(0.004 * span_s, abs=2 * 0.004 * 0.04)
    assert np.abs(target(c) - start)[[0, 2]].max() < 1e-9
    # The refreshes stopped: within 0.3 s of the last one the target holds, and teleop is off.
    released = time.monotonic()
    c.wait_state(lambda s: s.teleop is None, 2.0)
    time.sleep(0.5)
    last_move = still_since(c, released - 0.1)
    assert last_move is None or last_move - released <= 0.3
    held = target(c)
    time.sleep(0.3)
    assert np.array_equal(target(c), held)


def test_a_zero_twist_stops_at_once(driver: Client) -> None:
    c = driver
    body = {"frame": "world", "angular": [0.0, 0.0, 0.0]}
    for _ in range(10):
        assert c.cmd("twist", linear=[0.0, -0.004, 0.0], **body).accepted
        time.sleep(proto.TWIST_REFRESH_S)
    assert c.cmd("twist", linear=[0.0, 0.0, 0.0], **body).accepted
    stopped = time.monotonic()
    c.wait_state(lambda s: s.teleop is None, 1.0)
    time.sleep(0.4)
    last_move = still_since(c, stopped - 0.05)
    assert last_move is None or last_move - stopped <= 0.1


def test_the_capsule_frame_drives_forward_along_the_heading(driver: Client) -> None:
    """At the home pose the heading points down: forward (capsule frame) lowers the target."""
    c = driver
    heading = np.array(c.latest().target_heading)
    start = target(c)
    with Stick(c, (0.004, 0.0, 0.0), frame="capsule"):
        time.sleep(0.6)
    moved = target(c) - start
    driving = [s for _, s in c.states if s.teleop is not None and s.teleop.commanded_linear[2] < 0]
    span_s = driving[-1].t - driving[0].t
    assert float(moved @ heading) == pytest.approx(0.004 * span_s, abs=3 * 0.004 * 0.04)
    assert np.linalg.norm(moved - (moved @ heading) * heading) < 1e-6


def test_speeds_above_the_limit_are_scaled_down_and_the_limit_is_a_setting(
    driver: Client,
) -> None:
    c = driver
    assert c.cmd("config", max_linear_speed=0.002).accepted
    try:
        c.wait_state(lambda s: s.max_linear_speed == pytest.approx(0.002))
        with Stick(c, (0.0, 0.02, 0.0)):
            s = c.wait_state(lambda s: s.teleop and s.teleop.commanded_linear[1] > 0.01, 2.0)
            assert s.teleop.limited_by == proto.LimitedBy.SPEED
            assert np.linalg.norm(s.teleop.applied_linear) == pytest.approx(0.002, rel=1e-6)
            assert s.teleop.commanded_linear == pytest.approx((0.0, 0.02, 0.0))
        reply = c.cmd("config", max_linear_speed=0.5)
        assert not reply.accepted and reply.code == proto.RejectCode.OUT_OF_RANGE
    finally:
        assert c.cmd("config", max_linear_speed=0.01).accepted


@pytest.mark.parametrize(
    ("body", "code"),
    [
        ({"frame": "world", "linear": [1e999, 0, 0], "angular": [0, 0, 0]}, "non_finite"),
        ({"frame": "world", "linear": [0.2, 0, 0], "angular": [0, 0, 0]}, "out_of_range"),
        ({"frame": "world", "linear": [0, 0, 0], "angular": [0, 0, 9.0]}, "out_of_range"),
        ({"frame": "tool", "linear": [0.001, 0, 0], "angular": [0, 0, 0]}, "malformed"),
        ({"frame": "world", "linear": [0.001, 0], "angular": [0, 0, 0]}, "malformed"),
        ({"frame": "world", "linear": [0.001, 0, 0]}, "malformed"),
    ],
)
def test_bad_twists_are_refused_with_a_type_and_move_nothing(
    driver: Client, body: dict, code: str
) -> None:
    c = driver
    before = target(c)
    payload = {"client": c.id, "seq": c.next_seq(), "token": c.lease_token, **body}
    reply = c.ask("twist", json.dumps(payload).replace("Infinity", "1e999").encode())
    assert not reply.accepted and reply.code == code, reply
    assert reply.reason
    time.sleep(0.2)
    assert np.array_equal(target(c), before)


def test_a_twist_without_the_token_or_with_a_stale_seq_moves_nothing(driver: Client) -> None:
    c = driver
    before = target(c)
    body = {"frame": "world", "linear": [0.0, 0.004, 0.0], "angular": [0.0, 0.0, 0.0]}
    for token in (None, "x" * 32):
        reply = c.cmd("twist", token=token, **body)
        assert not reply.accepted and reply.code == proto.RejectCode.NOT_LEASE_HOLDER
    time.sleep(0.2)
    assert np.array_equal(target(c), before)
    # A driving twist, then one with an older seq: refused as stale; the drive goes on.
    assert c.cmd("twist", seq=10_000, **body).accepted
    stale = c.cmd("twist", seq=9_000, **body)
    assert not stale.accepted and stale.code == proto.RejectCode.STALE
    assert c.cmd("twist", seq=10_001, linear=[0, 0, 0], angular=[0, 0, 0], frame="world").accepted
    c._seq = 10_001


def test_a_flood_in_the_holders_name_spends_nothing_of_the_holders(driver: Client) -> None:
    """Another session sends twists as the holder's id (without its token) as fast as it can:
    each is refused, the holder's own twists all pass, and the loop keeps its rate."""
    c = driver
    body = {"frame": "world", "linear": [0.0, 0.003, 0.0], "angular": [0.0, 0.0, 0.0]}
    stop = threading.Event()
    flood_replies: list[proto.Reply] = []
    with Client(c.port, "flooder", token=False) as other:

        def flood() -> None:
            n = 0
            while not stop.is_set():
                n += 1
                payload = {"client": c.id, "seq": n, **body}
                flood_replies.append(other.ask("twist", payload))

        t = threading.Thread(target=flood, daemon=True)
        t.start()
        try:
            t0 = c.latest().t
            with Stick(c, body["linear"]) as stick:
                time.sleep(1.5)
            t1 = c.latest().t
        finally:
            stop.set()
            t.join(5.0)
    assert len(flood_replies) > 20
    assert not any(r.accepted for r in flood_replies)
    assert all(r.accepted for r in stick.replies), [r for r in stick.replies if not r.accepted]
    assert t1 - t0 > 1.0  # the simulation kept running in real time
