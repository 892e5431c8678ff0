"""Bad input over the wire: every kind of bad command is refused with a reason, fuzzed too.

The backend runs in real time with the flood limiter opened wide, so that each payload reaches
the validation it is aimed at (floods are the subject of test_backend_realtime.py). Afterwards
the backend must be alive, publishing at rate, with the target and everything else unchanged.
"""

from __future__ import annotations

import json
import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server import protocol as proto
from server.preset_factory import PRESET_NAMES
from tests.server.harness import Client, backend, levitating

pytestmark = pytest.mark.timeout(300)
C = proto.RejectCode
HOLDER = "operator"


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory):
    with (
        backend(
            tmp_path_factory.mktemp("bad"), "--rate-limit", "1000000", "--burst", "1000000"
        ) as proc,
        Client(proc.port, HOLDER) as op,
        Client(proc.port, "fuzzer", token=False) as fz,
    ):
        op.take_lease()
        op.wait_state(levitating, 30.0)
        before = op.latest()
        yield op, fz
        # Alive, publishing at rate, nothing moved or changed.
        assert proc.alive(), proc.log()
        n0 = op.received
        time.sleep(1.0)
        assert op.received - n0 >= 50
        after = op.latest()
        assert after.target_position == before.target_position
        assert after.target_heading == before.target_heading
        assert (after.lease, after.estop, after.preset) == (HOLDER, False, None)
        assert after.w_threshold == before.w_threshold
        assert after.localization.rate_hz == before.localization.rate_hz
        assert "Traceback" not in proc.log()


def with_token(op: Client, payload: bytes | None) -> bytes | None:
    """The holder's payloads carry its lease token (the defect under test is another one)."""
    head = b'{"client": "%s"' % HOLDER.encode()
    if payload is None or not payload.startswith(head) or op.lease_token is None:
        return payload
    return b'{"token": "%s", ' % op.lease_token.encode() + payload[1:]


def refused(reply: proto.Reply, code: proto.RejectCode | None = None) -> None:
    assert not reply.accepted, reply
    assert isinstance(reply.reason, str) and reply.reason, reply
    assert isinstance(reply.code, proto.RejectCode), reply
    if code is not None:
        assert reply.code == code, reply


JOG = {"client": HOLDER, "seq": 1, "kind": "position", "frame": "world", "delta": [0, 0, 0.001]}
TARGET = {"client": HOLDER, "seq": 1, "position": [0.45, 0, -0.2], "heading": [0, 0, -1]}


def raw(obj: dict, **changes: object) -> bytes:
    return json.dumps({**obj, **changes}).encode()


BAD = [
    # (command key, payload, code, text in the reason)
    ("jog", b"\x00\x01\x02\xff", C.MALFORMED, "JSON"),
    ("jog", b"", C.MALFORMED, ""),
    ("jog", None, C.MALFORMED, "empty"),
    ("jog", b"[]", C.MALFORMED, "object"),
    ("jog", raw(JOG, kind=3), C.MALFORMED, "kind"),
    ("jog", raw(JOG, delta="up"), C.MALFORMED, "delta"),
    ("jog", raw(JOG, seq="1"), C.MALFORMED, "seq"),
    ("jog", raw(JOG, hold="yes"), C.MALFORMED, "hold"),
    ("jog", json.dumps({k: v for k, v in JOG.items() if k != "frame"}).encode(), C.MALFORMED,
     "frame"),
    ("jog", raw(JOG, colour="red"), C.MALFORMED, "colour"),
    ("jog", raw(JOG)[:-1] + b', "delta": [NaN, 0, 0]}', C.MALFORMED, "JSON"),
    ("jog", raw(JOG).replace(b"0.001", b"1e400"), C.NON_FINITE, "finite"),
    ("jog", raw(JOG).replace(b"0.001", b"-1e999"), C.NON_FINITE, "finite"),
    ("jog", raw(JOG, delta=[0.5, 0, 0]), C.OVERSIZED, "exceeds"),
    ("jog", raw(JOG, kind="heading", delta=[3.0, 0, 0]), C.OVERSIZED, "exceeds"),
    ("jog", raw(JOG, client="intruder"), C.NOT_LEASE_HOLDER, "lease"),
    ("jog", raw({"seq": 1, **JOG}), C.NOT_LEASE_HOLDER, "token"),  # the holder's id, no token
    ("jog", raw(JOG)[:-1] + b', "client": "x"}', C.MALFORMED, "duplicate key"),
    ("config", raw({"client": HOLDER, "seq": 1, "r": 1e-300}), C.OUT_OF_RANGE, "range"),
    ("config", raw({"client": HOLDER, "seq": 1, "weights": [1e308] * 6}), C.OUT_OF_RANGE, "range"),
    ("jog", raw(JOG, client="a/b"), C.MALFORMED, "client"),
    ("jog", b"{" + b" " * (proto.MAX_PAYLOAD_BYTES + 1) + b"}", C.PAYLOAD_TOO_LARGE, "exceeds"),
    ("target", raw(TARGET, heading=[0, 0, -2]), C.OUT_OF_RANGE, "unit"),
    ("target", raw(TARGET, position=[5, 0, 0]), C.OUT_OF_TANK, "tank"),
    ("target", raw(TARGET, position=[0.45, 0, 1e308]), C.OUT_OF_TANK, "tank"),
    ("preset", raw({"client": HOLDER, "seq": 1, "action": "start", "name": "moonwalk"}),
     C.UNKNOWN_PRESET, "moonwalk"),
    ("preset", raw({"client": HOLDER, "seq": 1, "action": "start"}), C.MALFORMED, "name"),
    ("preset", raw({"client": HOLDER, "seq": 1, "action": "dance"}), C.MALFORMED, "action"),
    ("preset", raw({"client": "intruder", "seq": 1, "action": "start", "name": "raster"}),
     C.NOT_LEASE_HOLDER, "lease"),
    ("config", raw({"client": HOLDER, "seq": 1, "gain": 2}), C.MALFORMED, "gain"),
    ("config", raw({"client": HOLDER, "seq": 1, "w_threshold": -1}), C.OUT_OF_RANGE, ""),
    ("config", raw({"client": HOLDER, "seq": 1, "localization_hz": 1e6}), C.OUT_OF_RANGE,
     "[1, 500] Hz"),
    ("config", raw({"client": HOLDER, "seq": 1, "noise_std_m": 3.0}), C.OUT_OF_RANGE,
     "noise_std_m"),
    ("config", raw({"client": HOLDER, "seq": 1, "field_model": "ether"}), C.MALFORMED, ""),
    ("config", raw({"client": HOLDER, "seq": 1, "weights": [1, 1, 1, 0, 1, 1]}), C.OUT_OF_RANGE,
     "weights"),
    ("config", raw({"client": "intruder", "seq": 1, "w_threshold": 0}), C.NOT_LEASE_HOLDER, ""),
    ("reset", raw({"client": "intruder", "seq": 1}), C.NOT_LEASE_HOLDER, ""),
    ("lease", raw({"client": "intruder", "action": "take"}), C.LEASE_HELD, HOLDER),
    ("lease", raw({"client": "intruder", "action": "release"}), C.NOT_LEASE_HOLDER, HOLDER),
    ("estop", raw({"client": "x", "seq": 1, "now": True}), C.MALFORMED, "now"),
    ("teleport", raw(JOG), C.UNKNOWN_COMMAND, "teleport"),
    ("jog/extra", raw(JOG), C.UNKNOWN_COMMAND, ""),
]  # fmt: skip


@pytest.mark.parametrize(("key", "payload", "code", "text"), BAD)
def test_each_bad_input_is_refused_with_its_reason(env, key, payload, code, text) -> None:
    op, _ = env
    replies = op.ask_raw(key, with_token(op, payload))
    assert len(replies) == 1 and replies[0].ok is not None, replies
    reply = proto.decode_reply(replies[0].ok.payload)
    refused(reply, code)
    assert text.lower() in reply.reason.lower(), reply.reason
    if b'"seq": 1' in (payload or b"") and code not in (C.MALFORMED, C.PAYLOAD_TOO_LARGE):
        assert reply.seq == 1


def test_a_query_on_a_wildcard_key_gets_a_rejection(env) -> None:
    op, _ = env
    replies = list(op.session.get("magcap/cmd/*", payload=raw(JOG), timeout=5.0))
    assert len(replies) == 1 and replies[0].ok is not None
    refused(proto.decode_reply(replies[0].ok.payload), C.UNKNOWN_COMMAND)


# -- fuzzing ----------------------------------------------------------------------------------

KEYS = st.sampled_from([n.value for n in proto.CommandName] + ["nope", "jog/x", "JOG"])
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner,
                                                                max_size=5),
    max_leaves=20,
)  # fmt: skip


@settings(
    max_examples=1500,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    key=KEYS, payload=st.binary(max_size=300) | json_values.map(lambda v: json.dumps(v).encode())
)
def test_fuzzed_garbage_is_refused(env, key: str, payload: bytes) -> None:
    _, fz = env
    refused(fz.ask(key, payload))


# Values that are wrong for a field whatever the rest of the command: never a valid command.
NUMBER_TOKENS = ["NaN", "Infinity", "-Infinity", "1e400", "-1e400", '"1"', "null", "[]", "{}"]
BAD_SCALARS = {
    "seq": ["-1", str(2**63), "1.5", '"7"', "null", "true"],
    "client": ['""', '"' + "x" * 65 + '"', '"a b"', '"a/b"', "3", "null", '"intruder"'],
    "kind": ['"sideways"', "1", "null", '"POSITION"'],
    "frame": ['"tool"', "0", "null"],
    "hold": ['"true"', "1", "null"],
    "action": ['"dance"', "2", "null"],
    "name": ['"moonwalk"', "5", '""'],
    "w_threshold": ["-1", "-1e-9", *NUMBER_TOKENS],
    "localization_hz": ["0", "-5", "1e6", *NUMBER_TOKENS],
    "noise_std_m": ["-0.1", "1.0", *NUMBER_TOKENS],
    "r": ["0", "-1", *NUMBER_TOKENS],
    "field_model": ['"ether"', "1"],
}
BASES = {
    "jog": JOG,
    "target": TARGET,
    "preset": {"client": HOLDER, "seq": 1, "action": "start", "name": "raster"},
    "config": {"client": HOLDER, "seq": 1, "w_threshold": 2.0},
    "reset": {"client": HOLDER, "seq": 1},
    "lease": {"client": "intruder", "action": "take"},
}


def vector_tokens(n_ok: int) -> st.SearchStrategy[str]:
    """JSON for a vector field that can never be valid: wrong length, or a bad element."""
    num = st.floats(-0.01, 0.01).map(repr)
    bad_len = (
        st.integers(0, 8)
        .filter(lambda k: k != n_ok)
        .flatmap(lambda k: st.lists(num, min_size=k, max_size=k))
    )
    bad_elem = st.tuples(
        st.lists(num, min_size=n_ok - 1, max_size=n_ok - 1), st.sampled_from(NUMBER_TOKENS),
        st.integers(0, n_ok - 1),
    ).map(lambda t: t[0][: t[2]] + [t[1]] + t[0][t[2]:])  # fmt: skip
    return (bad_len | bad_elem).map(lambda xs: "[" + ", ".join(xs) + "]") | st.sampled_from(
        ['"0,0,1"', "null", "{}", "3"]
    )


def oversized_delta(kind: str) -> st.SearchStrategy[str]:
    limit = 0.02 if kind == "position" else math.radians(30.0)
    return st.tuples(
        st.floats(limit * 1.2, 1e300), st.integers(0, 2), st.sampled_from([1.0, -1.0])
    ).map(lambda t: json.dumps([t[0] * t[2] if i == t[1] else 0.0 for i in range(3)]))


@st.composite
def mutated_command(draw) -> tuple[str, bytes]:
    """A valid command from the holder with exactly one fatal defect (text-level surgery)."""
    key = draw(st.sampled_from(sorted(BASES)))
    fields = {k: json.dumps(v) for k, v in BASES[key].items()}
    if key == "jog":
        fields["kind"] = json.dumps(kind := draw(st.sampled_from(["position", "heading"])))
    mutation = draw(st.sampled_from(["drop", "extra", "value", "vector", "oversized", "outside"]))
    required = [k for k in fields if k not in ("hold", "seq") or key != "lease"]
    if mutation == "drop" and key not in ("reset", "config"):
        fields.pop(draw(st.sampled_from(required)))
    elif mutation == "extra":
        name = draw(st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10))
        if name in fields or name in proto.ConfigCommand.__struct_fields__:
            name = name + "_x"
        fields[name] = json.dumps(draw(json_values))
    elif mutation == "vector" and key in ("jog", "target"):
        field = draw(st.sampled_from(["delta"] if key == "jog" else ["position", "heading"]))
        fields[field] = draw(vector_tokens(3))
    elif mutation == "oversized" and key == "jog":
        fields["delta"] = draw(oversized_delta(kind))
    elif mutation == "outside" and key == "target":
        axis, offset = draw(st.integers(0, 2)), draw(st.floats(0.11, 1e300))
        pos = [0.45, 0.0, -0.2]
        pos[axis] += offset * draw(st.sampled_from([1.0, -1.0]))
        fields["position"] = json.dumps(pos)
    else:
        candidates = [k for k in fields if k in BAD_SCALARS]
        if key == "lease":
            candidates = [k for k in candidates if k != "client"]
        if key == "config":
            setting = draw(st.sampled_from(
                ["w_threshold", "localization_hz", "noise_std_m", "r", "field_model"]
            ))  # fmt: skip
            fields = {"client": fields["client"], "seq": fields["seq"], setting: "1"}
            candidates = [setting]
        field = draw(st.sampled_from(candidates))
        fields[field] = draw(st.sampled_from(BAD_SCALARS[field]))
    body = "{" + ", ".join(f"{json.dumps(k)}: {v}" for k, v in fields.items()) + "}"
    return key, body.encode()


@settings(
    max_examples=1500,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(command=mutated_command())
def test_fuzzed_commands_with_one_defect_are_refused(env, command: tuple[str, bytes]) -> None:
    op, _ = env
    key, payload = command
    refused(op.ask(key, with_token(op, payload)))


def test_presets_named_in_the_fuzzer_are_not_real() -> None:
    assert "moonwalk" not in PRESET_NAMES
