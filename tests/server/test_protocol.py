"""The wire protocol: round trips, the DESIGN.md payloads, strict command decoding, fuzzing."""

from __future__ import annotations

import gc
import json
import math
import weakref
from typing import Any

import msgspec
import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server import protocol as proto
from sim.errors import InvalidInputError, MagcapError, NonFiniteError, ShapeError
from sim.estimation.localization import LocalizationStatus
from sim.plant.field_model import FieldModel
from sim.scenario.presets import PresetState

# --------------------------------------------------------------------------------------------
# Example messages
# --------------------------------------------------------------------------------------------


def example_state(seq: int = 1) -> proto.State:
    return proto.State(
        seq=seq,
        t=12.34,
        sim_speed=1.0,
        q=(0.1, -1.2, 1.5, -1.9, -1.57, 0.3),
        magnet_position=(0.0, 0.0, 0.45),
        magnet_dipole=(0.0, 0.0, -1.0),
        capsule_position=(0.001, -0.002, 0.2),
        capsule_heading=(0.0, 0.0, -1.0),
        capsule_orientation=(0.0, 1.0, 0.0, 0.0),
        capsule_position_estimate=(0.0011, -0.0019, 0.2003),
        capsule_velocity_estimate=(1e-4, 0.0, -2e-4),
        capsule_heading_estimate=(0.0, 0.0, -1.0),
        target_position=(0.0, 0.0, 0.2),
        target_heading=(0.0, 0.0, -1.0),
        tracking_error_m=0.0022,
        w=15.2,
        w_threshold=0.5,
        heading_sacrificed=False,
        force_magnetic=(0.0, 0.0, 5e-4),
        force_weight=(0.0, 0.0, -5e-4),
        force_total=(0.0, 0.0, 0.0),
        preset="square",
        preset_state=proto.PresetState.RUNNING,
        preset_progress=0.25,
        localization=proto.Localization(
            rate_hz=90.0, noise_std_m=5e-4, status=proto.LocalizationStatus.OK, age_s=0.004
        ),
        field_model=proto.FieldModel.DIPOLE,
        estop=False,
        lease="console-1",
        q_lower=(-6.28,) * 6,
        q_upper=(6.28,) * 6,
        control_rate_hz=25.0,
    )


COMMANDS: list[Any] = [
    proto.JogCommand(
        client="a",
        seq=1,
        kind=proto.JogKind.POSITION,
        frame=proto.JogFrame.WORLD,
        delta=(0, 0, 0.001),
    ),
    proto.JogCommand(
        client="console-1",
        seq=2,
        kind=proto.JogKind.HEADING,
        frame=proto.JogFrame.CAPSULE,
        delta=(0.0, 0.05, 0.0),
        hold=True,
    ),
    proto.TargetCommand(client="a", seq=3, position=(0.01, 0.0, 0.2), heading=(0.6, 0.0, -0.8)),
    proto.PresetCommand(client="a", seq=4, action=proto.PresetAction.START, name="square"),
    proto.PresetCommand(client="a", seq=5, action=proto.PresetAction.PAUSE),
    proto.EstopCommand(client="a", seq=6),
    proto.ResetCommand(client="a", seq=7),
    proto.ConfigCommand(client="a", seq=8, w_threshold=0.5),
    proto.ConfigCommand(
        client="a",
        seq=9,
        w_threshold=1.0,
        localization_hz=30.0,
        noise_std_m=0.0,
        field_model=proto.FieldModel.CYLINDER,
        weights=(1.0, 1.0, 1.0, 0.1, 0.1, 0.1),
        r=0.05,
    ),
    proto.LeaseCommand(client="a", action=proto.LeaseAction.TAKE),
    proto.LeaseCommand(client="a", action=proto.LeaseAction.RELEASE, seq=10, token="t0k-en_1"),
    proto.PreviewCommand(
        client="a",
        seq=11,
        token="abc",
        frame=proto.JogFrame.CAPSULE,
        position_step=0.001,
        heading_step=0.05,
    ),
    proto.TwistCommand(
        client="a",
        seq=12,
        token="abc",
        frame=proto.JogFrame.CAPSULE,
        linear=(0.004, 0.0, -0.002),
        angular=(0.0, 0.2, -0.1),
    ),
    proto.DrillCommand(
        client="a",
        seq=13,
        token="abc",
        action=proto.DrillAction.START,
        name="compass",
        trainee="Robert'); DROP TABLE attempts;--",
        seed=3,
    ),
]


def valid_payload(name: proto.CommandName) -> dict[str, Any]:
    """A valid JSON object for each command (as plain data, to mutate)."""
    cmd = next(c for c in COMMANDS if proto.COMMAND_NAMES[type(c)] is name)
    return json.loads(proto.encode(cmd))


def dumps(obj: Any) -> bytes:
    return json.dumps(obj).encode()


# --------------------------------------------------------------------------------------------
# Keys
# --------------------------------------------------------------------------------------------


def test_key_expressions() -> None:
    assert proto.KEY_STATE == "magcap/state"
    assert proto.KEY_EVENTS == "magcap/events"
    assert proto.KEY_ALIVE_SIM == "magcap/alive/sim"
    assert {n.value for n in proto.CommandName} == {
        "jog", "target", "preset", "estop", "reset", "config", "lease", "preview", "twist",
        "drill",
    }  # fmt: skip
    for name in proto.CommandName:
        key = proto.cmd_key(name)
        assert (
            key == f"magcap/cmd/{name.value}" == proto.cmd_key(name.value) == proto.CMD_KEYS[name]
        )
        assert proto.command_from_key(key) is name
        zenoh.KeyExpr(key)  # a valid key expression
    assert proto.alive_client_key("console-1") == "magcap/alive/client/console-1"
    assert proto.client_from_alive_key("magcap/alive/client/console-1") == "console-1"
    assert proto.client_from_alive_key(proto.KEY_ALIVE_SIM) is None
    assert proto.client_from_alive_key("magcap/alive/client/") is None
    for key in (proto.KEY_CMD_ALL, proto.KEY_ALIVE_ALL, proto.KEY_ALIVE_CLIENTS):
        zenoh.KeyExpr(key)
    assert proto.KEY_TRAINING_ATTEMPTS == "magcap/training/attempts"
    assert not zenoh.KeyExpr(proto.KEY_CMD_ALL).intersects(
        zenoh.KeyExpr(proto.KEY_TRAINING_ATTEMPTS)
    ), "a read, not a command"


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "$x", "a b", "a\n", "x" * 65, 3])
def test_bad_client_id_for_a_key(bad: Any) -> None:
    with pytest.raises(InvalidInputError, match="client_id"):
        proto.alive_client_key(bad)


@pytest.mark.parametrize("key", ["magcap/cmd/fly", "magcap/state", "cmd/jog", ""])
def test_unknown_command_key(key: str) -> None:
    with pytest.raises(proto.ProtocolError) as info:
        proto.command_from_key(key)
    assert info.value.code is proto.RejectCode.UNKNOWN_COMMAND
    with pytest.raises(proto.ProtocolError):
        proto.decode_command("fly", dumps(valid_payload(proto.CommandName.JOG)))


# --------------------------------------------------------------------------------------------
# Round trips and the DESIGN.md payloads
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: type(c).__name__)
def test_command_round_trip(cmd: Any) -> None:
    name = proto.COMMAND_NAMES[type(cmd)]
    decoded = proto.decode_command(name, proto.encode(cmd))
    assert decoded == cmd and type(decoded) is type(cmd)
    assert proto.decode_command(name, bytearray(proto.encode(cmd))) == cmd
    assert proto.decode_command(name, memoryview(proto.encode(cmd))) == cmd
    assert proto.decode_command(name, zenoh.ZBytes(proto.encode(cmd))) == cmd


def test_state_reply_event_round_trip() -> None:
    state = example_state()
    assert proto.decode_state(proto.encode(state)) == state
    minimal = msgspec.structs.replace(state, q_lower=None, q_upper=None, preset=None, lease=None)
    assert proto.decode_state(proto.encode(minimal)) == minimal
    for reply in (
        proto.Reply.accept(3, w_now=15.0, w_predicted=14.2),
        proto.Reply.accept(None),
        proto.Reply.reject(
            4, proto.RejectCode.GATE, "w would fall to 0.3 < 0.5", w_now=1.0, w_predicted=0.3
        ),
    ):
        assert proto.decode_reply(proto.encode(reply)) == reply
        event = proto.Event.of(2.5, proto.CommandName.JOG, "a", reply)
        assert proto.decode_event(proto.encode(event)) == event
        assert (event.seq, event.accepted, event.code) == (reply.seq, reply.accepted, reply.code)


def test_wire_enums_decode_to_the_simulations_own() -> None:
    """A decoded state carries sim's enum members: one definition for both layers."""
    state = proto.decode_state(proto.encode(example_state()))
    assert type(state.preset_state) is PresetState
    assert type(state.localization.status) is LocalizationStatus
    assert type(state.field_model) is FieldModel
    cfg = proto.decode_command("config", b'{"client": "a", "seq": 1, "field_model": "cylinder"}')
    assert cfg.field_model is FieldModel.CYLINDER


def test_design_example_payloads_decode() -> None:
    jog = proto.decode_command(
        "jog",
        b'{"client": "a", "seq": 1, "kind": "position", "frame": "world", "delta": [0, 0, 0.001]}',
    )
    assert jog == proto.JogCommand(
        client="a",
        seq=1,
        kind=proto.JogKind.POSITION,
        frame=proto.JogFrame.WORLD,
        delta=(0, 0, 0.001),
    )
    assert jog.hold is False and all(type(x) is float for x in jog.delta)
    heading = proto.decode_command(
        "jog", b'{"client":"b","seq":2,"kind":"heading","frame":"capsule","delta":[0.1,0,0]}'
    )
    assert heading.kind is proto.JogKind.HEADING and heading.frame is proto.JogFrame.CAPSULE
    lease = proto.decode_command("lease", b'{"client": "a", "action": "take"}')
    assert (
        lease == proto.LeaseCommand(client="a", action=proto.LeaseAction.TAKE) and lease.seq is None
    )
    config = proto.decode_command("config", b'{"client": "a", "seq": 5, "w_threshold": 0.5}')
    assert config == proto.ConfigCommand(client="a", seq=5, w_threshold=0.5)


def test_state_json_has_the_design_fields() -> None:
    obj = json.loads(proto.encode(example_state()))
    vectors = [
        "magnet_position", "magnet_dipole", "capsule_position", "capsule_heading",
        "target_position", "target_heading",
    ]  # fmt: skip
    assert isinstance(obj["t"], float) and len(obj["q"]) == 6
    for key in vectors:
        assert len(obj[key]) == 3 and all(isinstance(x, float) for x in obj[key])
    for key in ("w", "w_threshold"):
        assert isinstance(obj[key], float)
    for key in ("heading_sacrificed", "estop"):
        assert isinstance(obj[key], bool)
    assert obj["lease"] == "console-1"
    assert obj["preset_state"] == "running" and obj["localization"]["status"] == "ok"
    assert obj["capsule_orientation"] == [0.0, 1.0, 0.0, 0.0]  # wxyz


def test_camera_frame_and_coverage_round_trip() -> None:
    info = proto.CameraFrame(
        t=1.5, position=(0.4, 0.0, -0.2), orientation=(1.0, 0.0, 0.0, 0.0), fov_deg=156.0,
        width=160, height=160, heading_sacrificed=True, w=3.2,
    )  # fmt: skip
    obj = json.loads(proto.encode(info))
    for key in ("t", "position", "orientation", "fov_deg", "width", "height"):  # DESIGN.md's
        assert key in obj
    assert proto.decode_camera_frame(proto.encode(info)) == info
    mask = np.random.default_rng(0).random(1001) < 0.3
    report = proto.CoverageReport(
        t=2.0, total=0.25, landmarks={"cardia": 0.5, "fundus": 0.0}, faces=1001,
        seen=proto.pack_face_mask(mask),
    )  # fmt: skip
    back = proto.decode_coverage(proto.encode(report))
    assert back == report
    np.testing.assert_array_equal(proto.unpack_face_mask(back.seen, 1001), mask)
    with pytest.raises(proto.ProtocolError):
        proto.unpack_face_mask(back.seen, 2000)  # another mesh
    with pytest.raises(proto.ProtocolError):
        proto.unpack_face_mask("not base64!", 8)
    with pytest.raises(proto.ProtocolError):
        proto.decode_coverage(b'{"t": 1.0}')


def test_reply_json_always_has_the_design_keys() -> None:
    accepted = json.loads(proto.encode(proto.Reply.accept(1)))
    assert accepted == {
        "seq": 1, "accepted": True, "reason": None, "w_now": None, "w_predicted": None,
        "code": None, "w_hold": None, "token": None, "w_along": None,
    }  # fmt: skip
    rejected = json.loads(
        proto.encode(proto.Reply.reject(None, proto.RejectCode.RATE_LIMITED, "flood"))
    )
    assert rejected["accepted"] is False and rejected["reason"] == "flood"
    assert rejected["code"] == "rate_limited" and rejected["seq"] is None


def test_readers_ignore_fields_added_later() -> None:
    obj = json.loads(proto.encode(example_state()))
    obj["some_new_field"] = {"x": [1, 2]}
    assert proto.decode_state(dumps(obj)) == example_state()
    reply = json.loads(proto.encode(proto.Reply.accept(2)))
    reply["extra"] = 1
    assert proto.decode_reply(dumps(reply)) == proto.Reply.accept(2)


def test_state_decode_errors_are_protocol_errors() -> None:
    obj = json.loads(proto.encode(example_state()))
    del obj["localization"]["age_s"]
    with pytest.raises(proto.ProtocolError, match="age_s") as info:
        proto.decode_state(dumps(obj))
    assert info.value.field == "localization.age_s"
    obj = json.loads(proto.encode(example_state()))
    obj["w"] = None  # what msgspec writes for a NaN
    with pytest.raises(proto.ProtocolError, match="`w`"):
        proto.decode_state(dumps(obj))
    for bad in (None, b"", b"\xff", b"[" * 100_000):
        with pytest.raises(proto.ProtocolError):
            proto.decode_state(bad)


# --------------------------------------------------------------------------------------------
# Strict command decoding: each bad input gets a typed rejection naming the field
# --------------------------------------------------------------------------------------------

JOG = valid_payload(proto.CommandName.JOG)


def with_(base: dict[str, Any], **changes: Any) -> bytes:
    return dumps({**base, **changes})


def without(base: dict[str, Any], key: str) -> bytes:
    return dumps({k: v for k, v in base.items() if k != key})


C = proto.RejectCode
BAD_INPUTS = [
    # (command, payload, code, text the reason must contain)
    ("jog", b"", C.MALFORMED, "not valid JSON"),
    ("jog", b"\xff\xfe{}", C.MALFORMED, "not valid JSON"),
    ("jog", b'{"client": "\xff", "seq": 1}', C.MALFORMED, "UTF-8"),
    ("jog", b"not json", C.MALFORMED, "not valid JSON"),
    ("jog", b"[1, 2, 3]", C.MALFORMED, "object"),
    ("jog", b"null", C.MALFORMED, "object"),
    ("jog", with_(JOG)[:-1], C.MALFORMED, "not valid JSON"),
    ("jog", with_(JOG) + b" {}", C.MALFORMED, "trailing"),
    ("jog", without(JOG, "kind"), C.MALFORMED, "`kind`"),
    ("jog", without(JOG, "client"), C.MALFORMED, "`client`"),
    ("jog", without(JOG, "seq"), C.MALFORMED, "`seq`"),
    ("jog", without(JOG, "delta"), C.MALFORMED, "`delta`"),
    ("jog", with_(JOG, extra=1), C.MALFORMED, "unknown field `extra`"),
    ("jog", with_(JOG, kind="sideways"), C.MALFORMED, "`kind`"),
    ("jog", with_(JOG, frame="tool"), C.MALFORMED, "`frame`"),
    ("jog", with_(JOG, kind=1), C.MALFORMED, "`kind`"),
    ("jog", with_(JOG, delta=[0, 0]), C.MALFORMED, "`delta`"),
    ("jog", with_(JOG, delta=[0, 0, 0, 0]), C.MALFORMED, "`delta`"),
    ("jog", with_(JOG, delta="0,0,1"), C.MALFORMED, "`delta`"),
    ("jog", with_(JOG, delta=[0, "1", 0]), C.MALFORMED, "`delta[1]`"),
    ("jog", with_(JOG, delta=[0, None, 0]), C.MALFORMED, "`delta[1]`"),
    ("jog", with_(JOG, delta=[0, 0, True]), C.MALFORMED, "`delta[2]`"),
    ("jog", with_(JOG, delta=[0, 0, float("nan")]), C.MALFORMED, "not valid JSON"),
    ("jog", with_(JOG, delta=[float("inf"), 0, 0]), C.MALFORMED, "not valid JSON"),
    ("jog", with_(JOG).replace(b"0.001", b"1e999"), C.NON_FINITE, "`delta[2]`"),
    ("jog", with_(JOG).replace(b"0.001", b"-" + b"9" * 400), C.NON_FINITE, "`delta[2]`"),
    ("jog", with_(JOG, seq=1.0), C.MALFORMED, "`seq`"),
    ("jog", with_(JOG, seq="1"), C.MALFORMED, "`seq`"),
    ("jog", with_(JOG, seq=-1), C.OUT_OF_RANGE, "`seq`"),
    ("jog", with_(JOG, seq=2**64), C.OUT_OF_RANGE, "`seq`"),
    ("jog", with_(JOG, client=""), C.MALFORMED, "`client`"),
    ("jog", with_(JOG, client="a/b"), C.MALFORMED, "`client`"),
    ("jog", with_(JOG, client="x" * 65), C.MALFORMED, "`client`"),
    ("jog", with_(JOG, client=None), C.MALFORMED, "`client`"),
    ("jog", with_(JOG, hold="yes"), C.MALFORMED, "`hold`"),
    ("jog", with_(JOG, hold=1), C.MALFORMED, "`hold`"),
    ("jog", None, C.MALFORMED, "empty payload"),
    ("jog", "a string", C.MALFORMED, "bytes"),
    ("jog", 12, C.MALFORMED, "bytes"),
    ("jog", b" " * (proto.MAX_PAYLOAD_BYTES + 1), C.PAYLOAD_TOO_LARGE, "exceeds"),
    ("jog", b'{"x":' + b"[" * 30_000 + b"]" * 30_000 + b"}", C.MALFORMED, "nested too deeply"),
    ("jog", with_(JOG)[:-1] + b', "client": "b"}', C.MALFORMED, "duplicate key `client`"),
    ("jog", with_(JOG)[:-1] + b', "delta": [0, 0, 0]}', C.MALFORMED, "duplicate key `delta`"),
    ("jog", with_(JOG, token=""), C.MALFORMED, "`token`"),
    ("jog", with_(JOG, token="a b"), C.MALFORMED, "`token`"),
    ("target", b'{"client":"a","seq":1,"position":[0,0,0.2],"heading":[0,0,2]}', C.OUT_OF_RANGE,
     "`heading`"),
    ("target", b'{"client":"a","seq":1,"position":[0,0,0.2],"heading":[0,0,0]}', C.OUT_OF_RANGE,
     "`heading`"),
    ("target", b'{"client":"a","seq":1,"position":[0,0],"heading":[0,0,1]}', C.MALFORMED,
     "`position`"),
    ("target", b'{"client":"a","seq":1,"position":[0,0,0.2]}', C.MALFORMED, "`heading`"),
    ("preset", b'{"client":"a","seq":1,"action":"start"}', C.MALFORMED, "`name`"),
    ("preset", b'{"client":"a","seq":1,"action":"start","name":""}', C.MALFORMED, "`name`"),
    ("preset", b'{"client":"a","seq":1,"action":"rewind"}', C.MALFORMED, "`action`"),
    ("preset", b'{"client":"a","seq":1,"action":"start","name":3}', C.MALFORMED, "`name`"),
    ("estop", b'{"client":"a","seq":1,"now":true}', C.MALFORMED, "`now`"),
    ("reset", b'{"client":"a"}', C.MALFORMED, "`seq`"),
    ("config", b'{"client":"a","seq":1}', C.MALFORMED, "at least one setting"),
    ("config", b'{"client":"a","seq":1,"w_threshold":-0.1}', C.OUT_OF_RANGE, "`w_threshold`"),
    ("config", b'{"client":"a","seq":1,"w_threshold":"high"}', C.MALFORMED, "`w_threshold`"),
    ("config", b'{"client":"a","seq":1,"localization_hz":0}', C.OUT_OF_RANGE, "`localization_hz`"),
    ("config", b'{"client":"a","seq":1,"noise_std_m":-1e-3}', C.OUT_OF_RANGE, "`noise_std_m`"),
    ("config", b'{"client":"a","seq":1,"r":0}', C.OUT_OF_RANGE, "`r`"),
    ("config", b'{"client":"a","seq":1,"r":1e400}', C.NON_FINITE, "`r`"),
    ("config", b'{"client":"a","seq":1,"field_model":"magic"}', C.MALFORMED, "`field_model`"),
    ("config", b'{"client":"a","seq":1,"weights":[1,1,1]}', C.MALFORMED, "`weights`"),
    ("config", b'{"client":"a","seq":1,"weights":[1,1,1,1,1,0]}', C.OUT_OF_RANGE, "`weights[5]`"),
    ("config", b'{"client":"a","seq":1,"weights":[1,1,1,1,-1,1]}', C.OUT_OF_RANGE, "`weights[4]`"),
    ("config", b'{"client":"a","seq":1,"gain":2}', C.MALFORMED, "`gain`"),
    ("config", b'{"client":"a","seq":1,"heading_sensing":"on"}', C.MALFORMED, "`heading_sensing`"),
    ("config", b'{"client":"a","seq":1,"heading_noise_std_rad":-0.01}', C.OUT_OF_RANGE,
     "`heading_noise_std_rad`"),
    ("config", b'{"client":"a","seq":1,"heading_noise_std_rad":0.6}', C.OUT_OF_RANGE,
     "`heading_noise_std_rad`"),
    # The documented ranges: r 1-180 deg/s, weights 1e-3..1e3, localization 1-500 Hz, noise 10 mm.
    ("config", b'{"client":"a","seq":1,"r":1e-300}', C.OUT_OF_RANGE, "[0.0174533, 3.14159]"),
    ("config", b'{"client":"a","seq":1,"r":3.2}', C.OUT_OF_RANGE, "`r`"),
    ("config", b'{"client":"a","seq":1,"weights":[1,1,1,1,1,5e-324]}', C.OUT_OF_RANGE,
     "`weights[5]`"),
    ("config", b'{"client":"a","seq":1,"weights":[1e308,1,1,1,1,1]}', C.OUT_OF_RANGE,
     "`weights[0]`"),
    ("config", b'{"client":"a","seq":1,"localization_hz":501}', C.OUT_OF_RANGE, "[1, 500] Hz"),
    ("config", b'{"client":"a","seq":1,"noise_std_m":0.011}', C.OUT_OF_RANGE, "`noise_std_m`"),
    ("config", b'{"client":"a","seq":1,"heading_damping":11}', C.OUT_OF_RANGE, "[0, 10]"),
    ("preview", b'{"client":"a","seq":1,"frame":"world","position_step":0,"heading_step":0.1}',
     C.OUT_OF_RANGE, "`position_step`"),
    ("lease", b'{"client":"a","action":"grab"}', C.MALFORMED, "`action`"),
    ("lease", b'{"action":"take"}', C.MALFORMED, "`client`"),
    ("lease", b'{"client":"a","action":"take","seq":-3}', C.OUT_OF_RANGE, "`seq`"),
    ("lease", b'{"client":"a","action":"take","until":5}', C.MALFORMED, "`until`"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "payload", "code", "text"), BAD_INPUTS)
def test_bad_input_is_rejected_with_a_reason(
    name: str, payload: Any, code: proto.RejectCode, text: str
):
    with pytest.raises(proto.ProtocolError) as info:
        proto.decode_command(name, payload)
    error = info.value
    assert isinstance(error, MagcapError)
    assert error.code is code, error.reason
    assert text in error.reason, error.reason
    assert error.reason.startswith(f"{name}: ") and str(error) == error.reason
    assert len(error.reason) <= proto.MAX_REASON_CHARS
    reply = proto.Reply.from_error(error)
    assert not reply.accepted and reply.code is code and reply.reason == error.reason


@pytest.mark.parametrize(("name", "payload"), [(b[0], b[1]) for b in BAD_INPUTS])
def test_rejection_leaves_no_reference_cycle(name: str, payload: Any) -> None:
    """A caught ProtocolError must not keep the caller's frame alive (a zenoh.Query in it would
    then be dropped, and its reply finalised, only when the garbage collector runs)."""

    class Query:
        pass

    def handle(query: Query) -> None:
        try:
            proto.decode_command(name, payload)
        except proto.ProtocolError as error:
            proto.Reply.from_error(error)

    query = Query()
    ref = weakref.ref(query)
    gc.disable()
    try:
        handle(query)
        del query
        assert ref() is None
    finally:
        gc.enable()


def test_rejection_echoes_seq_and_client_when_readable() -> None:
    with pytest.raises(proto.ProtocolError) as info:
        proto.decode_command("jog", with_(JOG, seq=41, delta=[0, 0]))
    assert (info.value.seq, info.value.client, info.value.field) == (41, "a", "delta")
    assert proto.Reply.from_error(info.value).seq == 41
    with pytest.raises(proto.ProtocolError) as info:
        proto.decode_command(
            "target", b'{"client":"b","seq":8,"position":[0,0,0],"heading":[1,1,0]}'
        )
    assert (info.value.seq, info.value.client) == (8, "b")
    for payload in (b"\xff", with_(JOG, seq="7"), with_(JOG, seq=-1), with_(JOG, client="a/b")):
        with pytest.raises(proto.ProtocolError) as info:
            proto.decode_command("jog", payload)
        assert info.value.seq is None or info.value.client is None


def test_long_unknown_field_names_are_clipped_in_the_reason() -> None:
    with pytest.raises(proto.ProtocolError) as info:
        proto.decode_command("jog", with_(JOG, **{"k" * 10_000: 1}))
    assert len(info.value.reason) <= proto.MAX_REASON_CHARS and len(info.value.field) <= 100


# --------------------------------------------------------------------------------------------
# Fuzz: decode_command returns a command or raises ProtocolError with a reason, nothing else
# --------------------------------------------------------------------------------------------

NAMES = st.sampled_from([n.value for n in proto.CommandName] + ["nope"])

json_scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.sampled_from(["position", "heading", "world", "capsule", "take", "start", "dipole", "a"])
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.lists(inner, max_size=7) | st.dictionaries(st.text(max_size=12), inner),
    max_leaves=20,
)
FIELD_NAMES = sorted(
    {f for cls in proto.COMMAND_TYPES.values() for f in cls.__struct_fields__} | {"extra"}
)


def check_outcome(name: str, payload: Any) -> None:
    try:
        cmd = proto.decode_command(name, payload)
    except proto.ProtocolError as error:
        assert isinstance(error.code, proto.RejectCode)
        assert isinstance(error.reason, str) and error.reason.strip()
        assert len(error.reason) <= proto.MAX_REASON_CHARS
        return
    assert type(cmd) is proto.COMMAND_TYPES[proto.CommandName(name)]
    for field in cmd.__struct_fields__:
        value = getattr(cmd, field)
        values = value if isinstance(value, tuple) else (value,)
        assert all(math.isfinite(x) for x in values if isinstance(x, float))
    assert proto.decode_command(name, proto.encode(cmd)) == cmd  # what is accepted round-trips


FUZZ = settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(NAMES, st.binary(max_size=300))
def test_fuzz_random_bytes(name: str, payload: bytes) -> None:
    check_outcome(name, payload)


@FUZZ
@given(NAMES, json_values)
def test_fuzz_random_json(name: str, value: Any) -> None:
    check_outcome(name, json.dumps(value).encode())


@FUZZ
@given(
    st.sampled_from(list(proto.CommandName)),
    st.lists(
        st.tuples(st.sampled_from(FIELD_NAMES), st.booleans(), json_values), min_size=1, max_size=4
    ),
)
def test_fuzz_mutated_valid_commands(
    name: proto.CommandName, mutations: list[tuple[str, bool, Any]]
) -> None:
    obj = valid_payload(name)
    for field, delete, value in mutations:
        if delete:
            obj.pop(field, None)
        else:
            obj[field] = value
    check_outcome(name.value, json.dumps(obj).encode())


# --------------------------------------------------------------------------------------------
# Helpers and speed
# --------------------------------------------------------------------------------------------


def test_vec_helpers() -> None:
    v = proto.vec3(np.array([1, 2, 3]))
    assert v == (1.0, 2.0, 3.0) and all(type(x) is float for x in v)
    assert proto.vec3([0.1, 0.2, 0.3]) == (0.1, 0.2, 0.3)
    assert proto.vec6(np.arange(6.0)) == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    for bad in (np.zeros(2), [1, 2, 3, 4], np.zeros((3, 2)), 5, ["a", "b", "c"]):
        with pytest.raises(ShapeError):
            proto.vec3(bad)
    with pytest.raises(ShapeError):
        proto.vec6(np.zeros(3))
    for bad in ([0, math.nan, 0], np.array([0, 0, np.inf])):
        with pytest.raises(NonFiniteError):
            proto.vec3(bad)
    assert proto.quat([2.0, 0.0, 0.0, 0.0]) == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(NonFiniteError):
        proto.quat(np.zeros(4))


def test_a_drill_start_needs_its_name_and_trainee_and_a_seed_in_range() -> None:
    start = {"client": "a", "seq": 1, "action": "start", "name": "compass", "trainee": "t"}
    assert proto.decode_command("drill", json.dumps(start).encode()).seed == 0
    abort = proto.decode_command("drill", b'{"client": "a", "seq": 2, "action": "abort"}')
    assert abort.action is proto.DrillAction.ABORT and abort.name is None
    for bad, code, field in [
        ({**start, "trainee": None}, proto.RejectCode.MALFORMED, "trainee"),
        ({**start, "name": None}, proto.RejectCode.MALFORMED, "name"),
        ({**start, "seed": -1}, proto.RejectCode.OUT_OF_RANGE, "seed"),
        ({**start, "seed": 2**32}, proto.RejectCode.OUT_OF_RANGE, "seed"),
        ({**start, "action": "pause"}, proto.RejectCode.MALFORMED, "action"),
    ]:
        with pytest.raises(proto.ProtocolError) as error:
            proto.decode_command("drill", json.dumps(bad).encode())
        assert (error.value.code, error.value.field, error.value.seq) == (code, field, 1)


def test_an_attempts_query_is_decoded_strictly_and_its_reply_round_trips() -> None:
    q = proto.decode_attempts_query(b'{"client": "c1", "trainee": "x", "drill": "numbers"}')
    assert (q.trainee, q.drill, q.limit) == ("x", proto.DrillName.NUMBERS, 200)
    for payload, code in [
        (b'{"client": "c1", "trainee": "x", "limit": 0}', proto.RejectCode.OUT_OF_RANGE),
        (b'{"client": "c1", "trainee": "x", "drill": "maze"}', proto.RejectCode.MALFORMED),
        (b'{"client": "c1", "trainee": "x", "sql": 1}', proto.RejectCode.MALFORMED),
        (b'{"client": "c1"}', proto.RejectCode.MALFORMED),
        (b"[]", proto.RejectCode.MALFORMED),
    ]:
        with pytest.raises(proto.ProtocolError) as error:
            proto.decode_attempts_query(payload)
        assert error.value.code is code, payload
    row = proto.AttemptRecord(
        id=3, drill=proto.DrillName.COMPASS, seed=0, status=proto.AttemptStatus.PASSED,
        completed=True, time_s=41.5, score=78.0, found=4, total=4,
        started_at="2026-12-22T10:00:00.000+00:00", ended_at="2026-12-22T10:01:00.000+00:00",
    )  # fmt: skip
    reply = proto.AttemptsReply(accepted=True, trainee="x", attempts=[row], total=7)
    assert proto.decode_attempts_reply(proto.encode(reply)) == reply
