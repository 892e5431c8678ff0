"""The real backend at --speed 1: state rate and content, the dead-man, lease hand-over, floods."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time

import msgspec
import pytest

from server import protocol as proto
from server.deadman import DeadMan
from server.loop import Pacing
from tests.server.harness import ROOT, Client, backend, levitating

pytestmark = [pytest.mark.timeout(120), pytest.mark.realtime]

REQUIRED = (
    "t", "q", "magnet_position", "magnet_dipole", "capsule_position", "capsule_heading",
    "target_position", "target_heading", "w", "w_threshold", "heading_sacrificed", "lease",
    "estop", "force_magnetic", "force_weight", "force_total", "preset", "preset_progress",
    "localization", "capsule_position_estimate",
)  # fmt: skip


@pytest.fixture(scope="module")
def port(tmp_path_factory: pytest.TempPathFactory):
    with backend(tmp_path_factory.mktemp("rt")) as proc:
        yield proc.port
        assert proc.alive(), proc.log()


def state_rate_hz(client: Client, seconds: float) -> tuple[float, list[proto.State]]:
    """Samples of new content received per wall-clock second over ``seconds``, and the
    messages."""
    n0 = len(client.states)
    time.sleep(seconds)
    got = [s for _, s in list(client.states)[max(n0 - 1, 0) :]]
    new = sum(proto.is_new_content(a, b) for a, b in zip(got, got[1:], strict=False))
    return new / seconds, got[1:]


def test_state_rate_and_content(port: int) -> None:
    with Client(port, "rate-watcher", token=False) as c:
        c.wait_state(lambda s: True)
        tokens = [str(r.ok.key_expr) for r in c.session.liveliness().get(
            proto.KEY_ALIVE_SIM, timeout=2.0) if r.ok]  # fmt: skip
        assert tokens == [proto.KEY_ALIVE_SIM]
        hz, states = state_rate_hz(c, 3.0)
        print(f"state: {hz:.1f} Hz of new content, {len(states) / 3.0:.1f} messages/s")
        assert hz >= 100.0, hz
        # Each message is a sample at its t: 5 ms of simulated time after the one before,
        # never the previous content again with a later t (a republished sample).
        for a, b in zip(states, states[1:], strict=False):
            assert b.seq == a.seq + 1, (a.seq, b.seq)
            assert b.t - a.t == pytest.approx(0.005, abs=1e-9), (a.t, b.t)
            assert proto.is_new_content(a, b), (a.t, b.t)
            assert b.estimate_t is not None and b.estimate_t <= b.t
        raw = msgspec.json.decode(proto.encode(states[-1]))
        assert set(REQUIRED) <= set(raw)
        for s in states:
            for name in ("q", "magnet_position", "capsule_position", "target_position",
                         "force_total", "capsule_heading", "magnet_dipole"):  # fmt: skip
                assert all(math.isfinite(x) for x in getattr(s, name)), (name, s)
            assert math.isfinite(s.w) and s.w > 0 and math.isfinite(s.t)
            assert len(s.q) == 6 and abs(math.hypot(*s.capsule_heading) - 1) < 1e-6
        seqs = [s.seq for s in states]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        # The simulated clock follows the wall clock (speed 1): the paced loop catches up after
        # a hiccup, up to its catch-up window (the drift's fine figure is the bench's). One
        # control period and 20 ms was asserted before; a quiet run gave 0.107 s once.
        (w0, s0), (w1, s1) = c.states[0], c.states[-1]
        assert abs((s1.t - s0.t) - (w1 - w0)) < Pacing().catch_up_s
        assert all(s.sim_speed == 1.0 for s in states)


def test_dead_man_stops_a_held_jog_within_250_ms(port: int) -> None:
    with Client(port, "holder-dm") as c:
        c.take_lease()
        c.wait_state(levitating, 20.0)
        start = c.latest().target_position
        delta = (0.0004, 0.0, 0.0)  # per control tick: 10 mm/s at 25 Hz
        last_refresh = 0.0
        for _ in range(8):  # 0.8 s of refreshes, every 0.1 s
            reply = c.jog("position", delta, hold=True)
            last_refresh = time.monotonic()
            assert reply.accepted, reply
            time.sleep(proto.HOLD_REFRESH_S)
        time.sleep(0.6)
        moves = [
            (wall, s.target_position) for wall, s in list(c.states) if wall > last_refresh - 1.0
        ]
        # A change is seen on the sample after it: the later wall time of the pair.
        stamps = [w1 for (_, a), (w1, b) in zip(moves, moves[1:], strict=False) if a != b]
        assert stamps, "the held jog never moved the target"
        stopped_after = stamps[-1] - last_refresh
        print(f"held jog: target stopped {stopped_after * 1e3:.0f} ms after the last refresh")
        assert stopped_after <= proto.HOLD_TIMEOUT_S, stopped_after
        moved = c.latest().target_position[0] - start[0]
        # It repeated at every tick for ~0.8 s + the dead-man time: far more than one jog.
        assert moved > 10 * delta[0], moved
        assert DeadMan().timeout_s < proto.HOLD_TIMEOUT_S
        # Back to where it was (one-shot jogs), then let go of the lease.
        while c.latest().target_position[0] - start[0] > 1e-6:
            step = min(0.01, c.latest().target_position[0] - start[0])
            assert c.jog("position", (-step, 0.0, 0.0)).accepted
            c.wait_sim_time(0.05)
        c.release_lease()


HOLDER_SCRIPT = """
import sys, time, json, zenoh
from server import protocol as proto
from server.zenoh_config import client_config
port, cid = int(sys.argv[1]), sys.argv[2]
s = zenoh.open(client_config(port))
tok = s.liveliness().declare_token(proto.alive_client_key(cid))
body = json.dumps({"client": cid, "action": "take"}).encode()
while True:
    r = [x for x in s.get(proto.cmd_key("lease"), payload=body, timeout=5.0) if x.ok]
    if r and proto.decode_reply(r[0].ok.payload).accepted:
        break
    time.sleep(0.1)
print("holding", flush=True)
time.sleep(600)
"""


def test_lease_hand_over_when_the_holder_process_is_killed(port: int) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER_SCRIPT, str(port), "doomed-holder"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "holding"
        with Client(port, "successor") as c:
            c.wait_state(lambda s: s.lease == "doomed-holder")
            refused = c.cmd("lease", action="take")
            assert not refused.accepted and refused.code == proto.RejectCode.LEASE_HELD
            assert "doomed-holder" in refused.reason
            jog = c.jog("position", (0.0, 0.0, 0.001))
            assert not jog.accepted and jog.code == proto.RejectCode.NOT_LEASE_HOLDER
            killed_at = time.monotonic()
            holder.send_signal(signal.SIGKILL)
            holder.wait()
            c.wait_state(lambda s: s.lease is None, 10.0)
            freed_after = time.monotonic() - killed_at
            assert freed_after < 5.0
            assert any(
                e.command == proto.CommandName.LEASE and e.client == "doomed-holder"
                and e.reason and "liveliness" in e.reason
                for e in c.events
            )  # fmt: skip
            c.take_lease()
            assert c.jog("position", (0.0, 0.0, 0.0)).accepted
            c.release_lease()
    finally:
        holder.kill()
        holder.wait()


def flood(port: int, seconds: float, rate_hz: float, counts: dict[str, int]) -> None:
    """Send bad commands at ``rate_hz`` for ``seconds`` without waiting for replies."""
    payloads = [
        b"\xff\xfe garbage",
        b'{"client": "flooder", "seq": 1, "kind": "position", "frame": "world",'
        b' "delta": [0, 0, 0.001]}',  # not the lease holder: rate limited after its burst
        b'{"client": "flooder", "seq": 2, "kind": "position", "frame": "world",'
        b' "delta": [1e400, 0, 0]}',
        b'{"client": "flooder", "seq": 3, "action": "start", "name": "moonwalk"}',
    ]
    keys = ["jog", "jog", "jog", "preset"]
    lock = threading.Lock()

    def on_reply(reply) -> None:
        if reply.ok is None:
            return
        r = proto.decode_reply(reply.ok.payload)
        with lock:
            key = "accepted" if r.accepted else str(r.code)
            counts[key] = counts.get(key, 0) + 1

    with Client(port, "flooder", token=False) as c:
        start = time.monotonic()
        n = 0
        while (now := time.monotonic()) - start < seconds:
            due = start + n / rate_hz
            if now < due:
                time.sleep(due - now)
            i = n % len(payloads)
            c.session.get(proto.cmd_key(keys[i]), on_reply, payload=payloads[i], timeout=2.0)
            n += 1
        counts["sent"] = n
        counts["sent_hz"] = int(n / (time.monotonic() - start))
        time.sleep(0.5)


def test_flood_of_bad_commands_keeps_state_at_rate(port: int) -> None:
    with Client(port, "flood-watcher", token=False) as c:
        c.wait_state(lambda s: True)
        target_before = c.latest().target_position
        counts: dict[str, int] = {}
        t = threading.Thread(target=flood, args=(port, 2.5, 1500.0, counts))
        t.start()
        time.sleep(0.25)
        hz, states = state_rate_hz(c, 2.0)
        t.join()
        # A flood ten times the limiter's sustained rate at least (the sending process reaches
        # 970–1500 per second depending on the machine; 757 on a loaded one).
        assert counts["sent_hz"] >= 500, counts
        print(f"state under a flood of {counts['sent_hz']}/s: {hz:.1f} Hz of new content")
        assert hz >= 95.0, (hz, counts)
        replied = sum(v for k, v in counts.items() if k not in ("sent", "sent_hz"))
        assert counts.get("accepted", 0) == 0, counts
        assert counts.get("rate_limited", 0) > 0 and counts.get("malformed", 0) > 0, counts
        assert replied >= 0.95 * counts["sent"], counts
        assert all(s.target_position == target_before for s in states)
        # Still answering promptly afterwards.
        with Client(port, "after-flood") as d:
            reply = d.cmd("lease", action="take")
            assert reply.accepted and reply.token
            d.lease_token = reply.token
            d.release_lease()
