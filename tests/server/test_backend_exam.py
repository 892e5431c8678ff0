"""The auto-exam preset through the real backend (``--scene stomach``, free-running): it starts,
covers the stomach live, a jog takes over (and is judged as any jog), resume re-plans, pause
holds, stop ends it; in the tank it is refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from server import protocol as proto
from server.exam_driver import ExamDriver
from sim.simulation import Simulation
from tests.server.harness import Client, backend, levitating, wait_for

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def op(tmp_path_factory: pytest.TempPathFactory):
    args = ("--free-run", "--scene", "stomach", "--no-camera")
    with backend(tmp_path_factory.mktemp("exam"), *args) as proc:
        with Client(proc.port, "operator") as c:
            c.take_lease()
            c.wait_state(levitating, 60.0)
            yield c
        assert proc.alive(), proc.log()


def _start(op: Client) -> proto.Reply:
    def started():
        reply = op.cmd("preset", action="start", name="auto-exam")
        if not reply.accepted:
            assert "still being built" in (reply.reason or ""), reply.reason
        return reply.accepted and reply

    return wait_for(started, "the exam planner (built at start-up)", 200.0)


def test_the_exam_runs_takes_over_resumes_pauses_and_stops(op: Client) -> None:
    _start(op)
    touring = op.wait_state(
        lambda s: s.exam is not None and s.exam.phase == "touring" and s.preset == "auto-exam",
        60.0,
    )
    assert touring.exam.plans == 1 and touring.exam.gate_refusals == 0
    later = op.wait_state(lambda s: s.exam is not None and s.exam.total > 0.15, 120.0)
    assert later.exam.progress > 0.0

    # a jog takes over: the tour stops, the jog is judged (accepted here) and applied
    before = np.asarray(op.latest().target_position)
    reply = op.jog("position", (0.0, 0.0, 0.002))
    assert reply.accepted, reply.reason
    held = op.wait_state(lambda s: s.exam is not None and s.exam.phase == "paused", 10.0)
    assert held.exam.paused_why == "operator took over" and held.preset is None
    op.wait_state(lambda s: s.target_position[2] != pytest.approx(before[2], abs=1e-9), 5.0)

    # resume: a plan of what is still unseen, from where the operator left the capsule
    assert op.cmd("preset", action="resume").accepted
    again = op.wait_state(
        lambda s: s.exam is not None and s.exam.plans >= 2 and s.exam.phase == "touring", 60.0
    )
    assert again.exam.total >= later.exam.total

    # pause holds the tour; resume re-plans; stop ends the exam
    assert op.cmd("preset", action="pause").accepted
    paused = op.wait_state(lambda s: s.exam is not None and s.exam.phase == "paused", 10.0)
    assert paused.preset_state is proto.PresetState.PAUSED and paused.exam.paused_why == "operator"
    assert op.cmd("preset", action="stop").accepted
    op.wait_state(lambda s: s.exam is None and s.preset is None, 10.0)


def test_the_tank_refuses_the_exam_with_its_reason(params) -> None:
    driver = ExamDriver(Simulation(params))
    assert driver.warm_up_in_background() is None
    assert "stomach scene" in driver.unavailable()
