"""--record then --replay: every state and event logged, then published again at its pace."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest

from server import protocol as proto
from server.recorder import Recorder, RecordingError, paced, read_recording
from tests.server.harness import Client, backend, watch_replay

pytestmark = pytest.mark.timeout(120)


def test_recorder_writes_payloads_byte_for_byte(tmp_path: Path) -> None:
    clock = iter([10.0, 10.5, 11.25]).__next__
    rec = Recorder(tmp_path / "r.jsonl", clock=clock)
    event = proto.Event.of(1.0, proto.CommandName.ESTOP, "c", proto.Reply.accept(3))
    rec.record(proto.KEY_EVENTS, proto.encode(event))
    rec.record(proto.KEY_EVENTS, proto.encode(event))
    rec.close()
    lines = (tmp_path / "r.jsonl").read_bytes().splitlines()
    assert [json.loads(x)["wall_s"] for x in lines] == [0.5, 1.25]
    items = read_recording(tmp_path / "r.jsonl")
    assert bytes(items[0].msg) == proto.encode(event) and items[0].key == proto.KEY_EVENTS


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("not json\n", "line 1"),
        ('{"wall_s": 0, "key": "magcap/elsewhere", "msg": {}}\n', "unknown key"),
        ('{"wall_s": 0, "key": "magcap/state", "msg": {"t": 1}}\n', "line 1"),
        ('{"wall_s": "0", "key": "magcap/state", "msg": {}}\n', "wall_s"),
    ],
)
def test_damaged_recordings_are_a_typed_error(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text(text)
    with pytest.raises(RecordingError, match=problem):
        read_recording(path)
    with pytest.raises(RecordingError, match="cannot read"):
        read_recording(tmp_path / "missing.jsonl")


def test_paced_keeps_the_recorded_gaps() -> None:
    """Each message is yielded when the clock reaches its recorded time over ``speed``: on a
    simulated clock that moves only while ``paced`` waits, exactly then."""
    from server.recorder import RecordedMessage

    class Clock(threading.Event):
        """The clock and the stop event in one: waiting moves the clock."""

        now_s = 100.0

        def __call__(self) -> float:
            return self.now_s

        def wait(self, timeout: float | None = None) -> bool:
            self.now_s += timeout or 0.0
            return self.is_set()

    clock = Clock()
    msgs = [RecordedMessage(t, proto.KEY_STATE, b"{}") for t in (5.0, 5.1, 5.3)]
    stamps = [clock() - 100.0 for _ in paced(msgs, 2.0, clock, clock)]
    assert stamps == pytest.approx([0.0, 0.05, 0.15], abs=1e-12)
    clock.set()
    assert list(paced(msgs, 2.0, clock, clock)) == []  # a stopped replay yields nothing more


def test_record_then_replay_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "session.jsonl"
    with backend(tmp_path, "--record", str(path)) as proc, Client(proc.port, "recorded") as c:
        c.take_lease()
        token = c.lease_token
        assert c.jog("position", (0.0, 0.0, 0.001)).accepted
        assert not c.jog("position", (0.5, 0.0, 0.0)).accepted
        c.wait_sim_time(1.0)
        c.release_lease()
        c.wait_sim_time(0.2)
    # The lease token was in the take reply only: never in a recorded state or event.
    assert token and len(token) >= 22 and token not in path.read_text()
    items = read_recording(path)
    states = [proto.decode_state(bytes(i.msg)) for i in items if i.key == proto.KEY_STATE]
    events = [proto.decode_event(bytes(i.msg)) for i in items if i.key == proto.KEY_EVENTS]
    assert len(states) > 50
    assert [e.command for e in events if e.client == "recorded"] == [
        proto.CommandName.LEASE, proto.CommandName.JOG, proto.CommandName.JOG,
        proto.CommandName.LEASE,
    ]  # fmt: skip
    assert [e.accepted for e in events if e.client == "recorded"] == [True, True, False, True]
    walls = [i.wall_s for i in items]
    assert walls == sorted(walls)
    state_walls = [i.wall_s for i in items if i.key == proto.KEY_STATE]
    span = state_walls[-1] - state_walls[0]

    # Commands are refused during a replay (watch_replay checks it).
    seen, seen_events = watch_replay(path, tmp_path, len(states), len(events))
    assert [s for _, s in seen] == states
    assert seen_events == events
    # Paced, not dumped: never faster than the recording (its exact pace is
    # test_paced_keeps_the_recorded_gaps'; a busy machine may only make it slower).
    played = seen[-1][0] - seen[0][0]
    assert played >= span - 0.25
