"""The backend's drill runner on a real simulation (no process): the attempt starts with the
lease, is written at once, advances every tick, counts the gate's refusals of the trainee's
commands only, ends as aborted when the backend stops, and travels in ``magcap/state``."""

from __future__ import annotations

from pathlib import Path

import pytest

from server import protocol as proto
from server.drill_runner import DrillRunner
from server.state import build_state
from sim.errors import InvalidInputError
from sim.simulation import Simulation
from sim.training.records import AttemptStatus, TrainingStore


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


def refusal(client: str, code: proto.RejectCode) -> proto.Event:
    reply = proto.Reply.reject(1, code, "no")
    return proto.Event.of(0.0, proto.CommandName.JOG, client, reply)


def test_the_attempt_starts_with_the_lease_and_ends_aborted_when_the_backend_stops(
    sim: Simulation, tmp_path: Path
) -> None:
    db = tmp_path / "t.sqlite"
    runner = DrillRunner(sim, "compass", "alice", 2, db, settings={"speed": 1.0})
    for _ in range(3):
        runner.tick(None)
        sim.step_control()
    status = runner.status()
    assert not status.started and status.attempt is None and status.elapsed_s == 0.0
    with TrainingStore(db) as store:
        assert store.attempts() == []
    t0 = sim.t_s
    for _ in range(10):
        runner.tick("console-1")
        sim.step_control()
    status = runner.status()
    assert status.started and status.elapsed_s == pytest.approx(sim.t_s - t0 - 0.04)
    with TrainingStore(db) as store:
        (row,) = store.attempts()
        assert row.status is AttemptStatus.STARTED and row.settings["speed"] == 1.0
        assert row.settings["scene"] == "tank" and row.settings["client"] == "console-1"
    runner.note_events([refusal("console-1", proto.RejectCode.GATE)] * 2)
    runner.note_events([refusal("intruder", proto.RejectCode.GATE)])
    runner.note_events([refusal("console-1", proto.RejectCode.RATE_LIMITED)])
    runner.close()
    with TrainingStore(db) as store:
        (row,) = store.attempts()
    assert row.status is AttemptStatus.ABORTED and not row.completed and row.ended_at
    assert row.metrics["refusals"] == 2, "the trainee's gate refusals only"
    assert row.metrics["found"] == 0 and row.time_s == pytest.approx(status.elapsed_s)


def test_the_drill_travels_in_state_and_is_null_without_one(sim: Simulation, tmp_path: Path):
    plain = build_state(sim, sim.snapshot(), seq=1, sim_speed=1.0, lease=None)
    assert proto.decode_state(proto.encode(plain)).drill is None
    runner = DrillRunner(sim, "compass", "Robert'); DROP TABLE attempts;--", 0, tmp_path / "d")
    state = build_state(sim, sim.snapshot(), seq=2, sim_speed=1.0, lease=None,
                        drill=runner.status())  # fmt: skip
    back = proto.decode_state(proto.encode(state)).drill
    assert back == runner.status()
    assert back.trainee == "Robert'); DROP TABLE attempts;--" and back.target_position is not None
    runner.close()


def test_a_drill_in_the_wrong_scene_or_a_bad_trainee_is_refused(
    sim: Simulation, tmp_path: Path
) -> None:
    with pytest.raises(InvalidInputError, match="stomach"):
        DrillRunner(sim, "numbers", "alice", 0, tmp_path / "t.sqlite")
    with pytest.raises(InvalidInputError, match="trainee"):
        DrillRunner(sim, "compass", "", 0, tmp_path / "t.sqlite")


def test_a_records_file_that_cannot_be_written_never_stops_the_drill(
    sim: Simulation, tmp_path: Path
) -> None:
    runner = DrillRunner(sim, "compass", "alice", 0, tmp_path / "t.sqlite")
    runner.store.close()  # any write now fails (as a locked or full file would)
    for _ in range(5):
        runner.tick("console-1")
        sim.step_control()
    status = runner.status()
    assert status.started and status.elapsed_s > 0.1 and status.attempt is None
    assert "could not be recorded" in status.records_error
    runner.close()  # the end is not written either, and nothing raises
