"""The gate's guarantee through the real backend over Zenoh (hypothesis, --free-run)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server import protocol as proto
from tests.server.harness import Client, backend, levitating, wait_for

pytestmark = pytest.mark.timeout(600)
C = proto.RejectCode
MAX = {"position": 0.02, "heading": math.radians(30.0)}


@pytest.fixture(scope="module")
def op(tmp_path_factory: pytest.TempPathFactory):
    with backend(tmp_path_factory.mktemp("gate"), "--free-run") as proc:
        with Client(proc.port, "gate-op") as c:
            c.take_lease()
            c.wait_state(levitating, 30.0)
            yield c
        assert proc.alive(), proc.log()


jogs = st.lists(
    st.tuples(
        st.sampled_from(["position", "heading"]),
        st.sampled_from(["world", "capsule"]),
        st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
        st.sampled_from([0.0, 0.2, 1.0]),  # pause [s of simulated time]
    ),
    min_size=2,
    max_size=6,
)


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    field=st.sampled_from(["dipole", "distorted"]),
    fraction=st.sampled_from([0.7, 0.8, 0.9]),
    sequence=jogs,
)
def test_accepted_jogs_keep_the_rule_and_the_realized_w(op: Client, field, fraction, sequence):
    """Every accepted jog's predicted w (end and way) is above the threshold or raised w over
    the current target's prediction; the realized w never stays below 0.9 × threshold for more
    than 0.5 s of simulated time."""
    s = op.wait_sim_time(10.0)  # the previous target's predicted way has ended
    home_w = s.w_threshold_max / 0.9  # the ceiling is the home pose's w with a 10 % margin
    threshold = fraction * home_w
    assert op.cmd("config", field_model=field, w_threshold=threshold).accepted
    t0 = op.wait_sim_time(0.1).t
    try:
        first = op.jog("position", (0.0, 0.0, 0.0005))
        # Near the home hover the prediction is above every threshold tried; only the
        # watchdog (the realized w below the threshold, e.g. at 0.9 x on the distorted field)
        # may refuse it, and then the gate's last notice before the decision is a violation.
        # The events say so, not the states: a free run publishes states throttled, and the
        # flag may set and clear between two published samples.
        if not first.accepted:
            assert first.code == C.GATE_VIOLATION, first
            assert first.w_now < threshold, first
            decided = wait_for(
                lambda: next(
                    (e for e in op.events if e.client == op.id and e.seq == first.seq), None
                ),
                "the event of the refused jog",
                5.0,
            )
            op.wait_sim_time(0.1)  # notices are published at the next period's start
            watch = (proto.NoticeKind.GATE_VIOLATION, proto.NoticeKind.GATE_CLEARED)
            notices = [e for e in op.events if e.notice in watch and e.t <= decided.t]
            assert notices and notices[-1].notice is proto.NoticeKind.GATE_VIOLATION, notices
        for kind, frame, raw, pause in sequence:
            norm = math.sqrt(sum(x * x for x in raw))
            scale = MAX[kind] / max(1.0, norm)
            r = op.jog(kind, tuple(x * scale for x in raw), frame=frame)
            if r.accepted:
                w_gate = min(r.w_predicted, r.w_along)
                assert w_gate >= threshold or r.w_predicted > r.w_hold, r
            else:
                assert r.code is not None and r.reason, r
            if pause:
                op.wait_sim_time(pause)
        op.wait_sim_time(1.0)
        below_since, longest = None, 0.0
        for _, st_ in [x for x in list(op.states) if x[1].t >= t0]:
            if st_.w < 0.9 * threshold:
                below_since = st_.t if below_since is None else below_since
                longest = max(longest, st_.t - below_since)
            else:
                below_since = None
        assert longest <= 0.5, longest
    finally:
        assert op.cmd("config", w_threshold=2.0, field_model="distorted").accepted
        assert op.cmd("reset").accepted
        op.wait_state(lambda st_: st_.target_heading[2] < -0.9999 and levitating(st_), 60.0)
        op.wait_sim_time(10.0)  # reset's predicted way home has ended too: the basis is home
