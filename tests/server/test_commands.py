"""The command handler in process (no Zenoh): policies the wire tests do not reach easily."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server import protocol as proto
from server.commands import CommandHandler
from server.deadman import DeadMan
from server.lease import LeaseManager
from server.preset_factory import PresetFactory
from server.ratelimit import ClientRateLimiter, RateLimits
from server.simlock import SimLock
from sim.simulation import LocalizationStatus, Simulation

C = proto.RejectCode


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def sim() -> Simulation:
    sim = Simulation()
    for _ in range(150):  # levitating at the centre
        sim.step_control()
    return sim


@pytest.fixture
def parts(sim: Simulation):
    clock = Clock()
    lease = LeaseManager(clock=clock)
    deadman = DeadMan(clock=clock)
    handler = CommandHandler(
        sim, SimLock(), lease, deadman, ClientRateLimiter(RateLimits(burst=5.0), clock=clock),
        PresetFactory(sim.params), w_now=lambda: 12.5,
    )  # fmt: skip
    lease.token_appeared("op")
    taken = lease.take("op")
    assert taken.accepted
    handler.test_token = taken.token
    yield handler, clock
    sim.reset()
    sim.target_position_m = np.asarray(sim.params.scene.tank_center_m, dtype=float)


def send(handler: CommandHandler, command: str, /, **fields) -> proto.Reply:
    body = {"client": "op", "seq": 9, "token": handler.test_token, **fields}
    if body["token"] is None:
        del body["token"]
    outcome = handler.handle(f"magcap/cmd/{command}", json.dumps(body).encode())
    assert (
        outcome.event.seq == outcome.reply.seq and outcome.event.accepted == outcome.reply.accepted
    )
    return outcome.reply


def jog(handler: CommandHandler, **fields) -> proto.Reply:
    return send(handler, "jog", kind="position", frame="world", delta=[0.0, 0.0, 0.0005], **fields)


def test_an_unexpected_error_is_an_internal_rejection_not_a_crash(parts, sim, monkeypatch) -> None:
    handler, _ = parts

    def broken(*args):
        raise ZeroDivisionError("synthetic")

    monkeypatch.setattr(sim, "gate_jog", broken)
    reply = jog(handler)
    assert not reply.accepted and reply.code == C.INTERNAL and "ZeroDivisionError" in reply.reason
    assert reply.seq == 9
    monkeypatch.undo()
    assert jog(handler).accepted


def test_floods_are_rejected_before_the_gate(parts, sim, monkeypatch) -> None:
    handler, clock = parts
    calls = {"n": 0}
    real = sim.gate_jog

    def counting(*args):
        calls["n"] += 1
        return real(*args)

    monkeypatch.setattr(sim, "gate_jog", counting)
    replies = [jog(handler) for _ in range(20)]
    assert [r.accepted for r in replies[:5]] == [True] * 5
    assert all(r.code == C.RATE_LIMITED and "rate limited" in r.reason for r in replies[5:])
    assert calls["n"] == 5  # the refused ones never reached the gate
    clock.t += 1.0
    assert jog(handler).accepted


def test_motion_is_refused_while_localization_is_lost(parts, sim) -> None:
    handler, _ = parts
    t = sim.t_s
    sim.reconfigure(sensor=replace(sim.config.sensor, outages=((t, t + 1.0),)))
    try:
        for _ in range(12):
            sim.step_control()
        assert sim.localization is LocalizationStatus.LOST
        q = sim.q_rad.copy()
        sim.step_control()
        np.testing.assert_array_equal(sim.q_rad, q)  # the arm holds
        reply = jog(handler)
        assert not reply.accepted and reply.code == C.LOCALIZATION_LOST and reply.w_now == 12.5
        for _ in range(25):
            sim.step_control()
        assert sim.localization is LocalizationStatus.OK
        assert jog(handler).accepted
    finally:
        sim.reconfigure(sensor=replace(sim.config.sensor, outages=()))


def test_held_jog_repeats_each_tick_until_the_dead_man(parts, sim) -> None:
    handler, clock = parts
    z0 = sim.target_position_m[2]
    assert jog(handler, hold=True).accepted
    for _ in range(3):
        assert handler.before_tick() == []
    assert sim.target_position_m[2] == pytest.approx(z0 + 4 * 0.0005)
    refresh = jog(handler, hold=True)  # a refresh: no new step, the figures of the last one
    assert refresh.accepted and refresh.w_now is not None
    assert sim.target_position_m[2] == pytest.approx(z0 + 4 * 0.0005)
    clock.t += 0.3  # silence: the dead-man stops it
    handler.before_tick()
    assert handler.deadman.active is None
    assert sim.target_position_m[2] == pytest.approx(z0 + 4 * 0.0005)


def test_a_held_jog_ends_with_its_holder(parts, sim) -> None:
    handler, _ = parts
    assert jog(handler, hold=True).accepted
    event = handler.token_disappeared("op")
    assert event is not None and event.command == proto.CommandName.LEASE and event.accepted
    assert handler.deadman.active is None and handler.lease.holder is None
    assert handler.before_tick() == []


def test_an_orphan_lease_is_freed_with_an_event(parts) -> None:
    handler, clock = parts
    assert handler.lease.release("op", handler.test_token).accepted
    assert handler.lease.take("ghost").accepted  # no liveliness token for it
    clock.t += 10.0
    events = handler.before_tick()
    assert handler.lease.holder is None
    assert [e.client for e in events] == ["ghost"] and "no liveliness token" in events[0].reason


def test_estop_is_open_to_anyone_and_cancels_a_hold(parts, sim) -> None:
    handler, _ = parts
    assert jog(handler, hold=True).accepted
    out = handler.handle("magcap/cmd/estop", b'{"client": "passer-by", "seq": 4}')
    assert out.reply.accepted and out.event.client == "passer-by"
    assert sim.estop and handler.deadman.active is None
    assert send(handler, "reset").accepted and not sim.estop


def test_the_holder_id_without_its_token_is_refused(parts) -> None:
    """Impersonation: the holder's id is public, so a command in its name without the token,
    or with a wrong one, is refused, and so is releasing or re-taking its lease."""
    handler, clock = parts
    for token in (None, "x" * 32, handler.test_token[:-2]):
        for name, fields in (
            ("jog", {"kind": "position", "frame": "world", "delta": [0, 0, 0.0005]}),
            ("target", {"position": [0, 0, 0.2], "heading": [0, 0, -1]}),
            ("preset", {"action": "start", "name": "raster"}),
            ("reset", {}),
            ("config", {"w_threshold": 3.0}),
        ):
            clock.t += 1.0  # a fresh bucket: this test is not about floods
            reply = send(handler, name, token=token, **fields)
            assert not reply.accepted and reply.code == C.NOT_LEASE_HOLDER, (name, reply)
            assert "token" in reply.reason
    release = send(handler, "lease", action="release", token=None)
    assert not release.accepted and release.code == C.NOT_LEASE_HOLDER
    take = send(handler, "lease", action="take", token=None)
    assert not take.accepted and take.code == C.LEASE_HELD and take.token is None
    assert handler.lease.holder == "op" and jog(handler).accepted


def test_a_token_from_a_released_lease_is_refused(parts) -> None:
    handler, _ = parts
    old = handler.test_token
    assert send(handler, "lease", action="release").accepted
    taken = send(handler, "lease", action="take", token=None)
    assert taken.accepted and taken.token and taken.token != old
    stale = jog(handler, token=old)
    assert not stale.accepted and stale.code == C.NOT_LEASE_HOLDER
    handler.test_token = taken.token
    assert jog(handler).accepted


def test_the_token_is_in_the_take_reply_only(parts) -> None:
    handler, _ = parts
    assert send(handler, "lease", action="release").accepted
    outcome = handler.handle(
        "magcap/cmd/lease", json.dumps({"client": "op", "action": "take"}).encode()
    )
    token = outcome.reply.token
    assert outcome.reply.accepted and token and len(token) >= 22
    assert token not in proto.encode(outcome.event).decode()
    handler.test_token = token
    assert jog(handler).token is None


def test_a_flood_in_the_holder_name_does_not_spend_its_budget(parts) -> None:
    """Buckets count per sender that cannot be forged: the holder's token."""
    handler, _ = parts
    flood = [jog(handler, token=None) for _ in range(20)]
    assert all(not r.accepted for r in flood)
    assert {r.code for r in flood[5:]} == {C.RATE_LIMITED}  # the flood's own bucket ran dry
    assert all(jog(handler).accepted for _ in range(5))  # the holder's is untouched


def test_duplicate_keys_are_refused(parts) -> None:
    handler, _ = parts
    body = (
        f'{{"client": "op", "seq": 3, "token": "{handler.test_token}", "kind": "position",'
        ' "frame": "world", "delta": [0, 0, 0.0005], "delta": [0, 0, 0.02]}'
    )
    reply = handler.handle("magcap/cmd/jog", body.encode()).reply
    assert not reply.accepted and reply.code == C.MALFORMED
    assert "duplicate key `delta`" in reply.reason
    assert reply.seq == 3


def test_an_operators_heading_damping_holds_while_the_target_turns_too(parts, sim) -> None:
    handler, _ = parts
    original = sim.config
    sim.reconfigure(sensor=replace(sim.config.sensor, heading_sensing=True))
    try:
        cfg = sim.controller.config
        assert cfg.heading_damping_moving is not None  # the closed-loop profile's
        assert cfg.heading_damping_moving != cfg.heading_damping
        assert send(handler, "config", heading_damping=0.6).accepted
        cfg = sim.controller.config
        assert cfg.heading_damping == cfg.heading_damping_moving == 0.6
    finally:
        sim.reconfigure(sensor=original.sensor, controller=original.controller)
    assert sim.controller.config == original.controller


def test_the_gate_is_switched_off_only_from_the_backend_command_line(parts, sim) -> None:
    handler, clock = parts
    off = send(handler, "config", w_threshold=0.0)
    assert not off.accepted and off.code == C.OUT_OF_RANGE and "--allow-gate-off" in off.reason
    gate = sim.config.gate
    sim.reconfigure(gate=replace(gate, w_threshold_min=0.0))  # what --allow-gate-off does
    try:
        assert send(handler, "config", w_threshold=0.0).accepted
        assert sim.config.gate.w_threshold == 0.0
    finally:
        sim.reconfigure(gate=gate)


in_range = st.fixed_dictionaries(
    {},
    optional={
        "localization_hz": st.floats(1.0, 500.0),
        "noise_std_m": st.floats(0.0, 0.01),
        "weights": st.lists(st.floats(1e-3, 1e3), min_size=6, max_size=6),
        "r": st.floats(math.radians(1.0), math.radians(180.0)),
        "heading_damping": st.floats(0.0, 10.0),
        "field_model": st.sampled_from(["dipole", "cylinder", "distorted"]),
    },
).filter(bool)


@settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(changes=in_range)
def test_every_in_range_setting_keeps_the_loop_running(parts, sim, changes) -> None:
    """Random settings inside the documented ranges are accepted, and the loop then runs for
    2 s without an exception (which would engage the e-stop)."""
    handler, clock = parts
    clock.t += 10.0  # a fresh flood bucket
    original = sim.config
    try:
        reply = send(handler, "config", **changes)
        assert reply.accepted, (changes, reply)
        for _ in range(50):
            sim.step_control()  # raises on a setting the controller cannot run with
            assert not sim.estop
        assert all(math.isfinite(x) for x in sim.q_rad)
    finally:
        sim.reconfigure(
            sensor=original.sensor, controller=original.controller, field_model=original.field_model
        )
        sim.controller.reconfigure(weights=original.controller.weights)


def test_a_preview_follows_the_arrival_and_the_next_click_reuses_it() -> None:
    sim = Simulation()  # its own: the module's has been pushed around by the tests above
    for _ in range(50):
        sim.step_control()
    clock = Clock()
    lease = LeaseManager(clock=clock)
    handler = CommandHandler(
        sim, SimLock(), lease, DeadMan(clock=clock), ClientRateLimiter(RateLimits(), clock=clock),
        PresetFactory(sim.params), w_now=lambda: 12.5,
    )  # fmt: skip
    lease.token_appeared("op")
    handler.test_token = lease.take("op").token
    previews: list[proto.GatePreview] = []
    handler.publish_preview = previews.append
    handler.preview_period_s = 1e9  # only the arrival may trigger a preview after the first
    step = 0.0005
    body = {"frame": "world", "position_step": step, "heading_step": math.radians(5.0)}
    assert send(handler, "preview", **body).accepted
    handler.before_tick()
    assert len(previews) == 1
    up = {"kind": "position", "frame": "world", "delta": [0.0, 0.0, step]}
    assert send(handler, "jog", **up).accepted  # a new target: the arm sets off
    ticks = 0
    while not sim.hold_settled:
        sim.step_control()
        handler.before_tick()
        ticks += 1
        assert ticks < 100, "the predicted way never ended"
    assert ticks >= 1 and len(previews) == 2  # previewed when it arrived, not a period later
    assert previews[-1].t >= sim.t_s - sim.config.controller.period_s
    down = next(b for b in previews[-1].buttons if b.label == "-Z")
    hits = sim.jog_memo.hits
    reply = send(handler, "jog", **dict(up, delta=list(down.delta)))
    assert sim.jog_memo.hits == hits + 1  # the click was judged by the preview
    assert reply.accepted == down.accepted  # the preview shows the gate's w: way and end
    assert min(reply.w_predicted, reply.w_along) == down.w_predicted


def test_weights_of_another_arms_length_are_refused_with_the_arms_count(parts, sim) -> None:
    """The wire takes any number of weights (one per joint of the backend's arm); the UR5's
    backend refuses seven, naming the six it needs, and keeps its W."""
    handler, _ = parts
    before = sim.controller.joint_weights.copy()
    reply = send(handler, "config", weights=[1.0] * 7)
    assert not reply.accepted and "6 weights" in reply.reason
    np.testing.assert_array_equal(sim.controller.joint_weights, before)
    assert send(handler, "config", weights=[1.0, 1.0, 1.0, 2.0, 1.0, 1.0]).accepted
    np.testing.assert_array_equal(sim.controller.joint_weights, [1, 1, 1, 2, 1, 1])
    assert send(handler, "config", weights=[1.0] * 6).accepted
