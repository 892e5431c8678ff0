"""A training drill through the real backend (``python -m server --drill``): a scripted trainee
that drives only through the public protocol completes ``compass`` and ``numbers`` on seed 0
within their limits, the same trainee slowed down fails them, each attempt lands in the records
file; a backend killed with -9 mid-attempt leaves that attempt incomplete and the earlier ones
intact."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest

from server import protocol as proto
from server.__main__ import parse_args
from sim.training.records import AttemptStatus, TrainingStore
from tests.server.drill_trainee import drive_drill
from tests.server.harness import Client, backend

#: The trainee's speed [m/s], and the slowed-down trainee's: the compass's four points 75 mm
#: apart take it 150 s at least, 2.5× the drill's 60 s.
BRISK_M_S = 0.03
SLOW_M_S = 0.002
#: The numbers drill's slowed-down trainee: speed [m/s] and turn rate [rad/s]. At twice these
#: (3 mm/s, 0.1 rad/s) it found all 8 markers in 232.7 s of the 240 on one run: half of them
#: keeps it well outside the limit.
SLOW_NUMBERS_M_S = 0.0015
SLOW_TURN_RAD_S = 0.05


#: The drill backends run paced at this many simulated seconds per wall second, not free: the
#: scripted trainee looks at state every 50 ms of the wall, so against a free-running backend its
#: looks per simulated second (and so how briskly it may steer) followed the machine's speed,
#: and the outcome with it (a quiet machine ran 10× and the brisk numbers trainee failed at its
#: limit; a loaded one, the reverse). Paced, a busy machine can only slow the backend, which gives
#: the brisk trainee more looks; the slow trainees are held back by the backend's speed limit, in
#: simulated time, whatever the pace.
DRILL_SPEED = "4"


#: The brisk numbers trainee's pace: it steers the view onto each marker and holds it there for
#: the dwell, which takes more looks per simulated second than the compass's points. At 4× it
#: passed on one quiet run (180 s of the 240) and failed at its limit on the next; at 2× it
#: passed twice and found 3 of 8 once (those runs steered by the camera's heading); in real
#: time, as an operator drives, steering the heading target: 8/8 in 154.8 s.
NUMBERS_SPEED = "1"


def drill_backend(
    tmp_path: Path, db: Path, *extra: str, drill: str = "compass", speed: str = DRILL_SPEED
):
    return backend(tmp_path, "--drill", drill, "--trainee", "trainee-1", "--seed", "0",
                   "--training-db", str(db), "--speed", speed, "--no-camera",
                   *extra)  # fmt: skip


#: The scripted trainees drive for minutes of the wall: on their own, in the realtime phase.
TRAINEE_PACED = pytest.mark.realtime


@TRAINEE_PACED
def test_a_scripted_trainee_completes_compass_on_seed_0_within_its_limit(tmp_path: Path) -> None:
    db = tmp_path / "training.sqlite"
    with drill_backend(tmp_path, db) as proc, Client(proc.port, "console-1") as c:
        before = c.wait_state(lambda s: s.drill is not None)
        d = before.drill
        assert (d.name, d.trainee, d.seed, d.limit_s, d.total) == ("compass", "trainee-1", 0, 60, 4)
        assert not d.started and d.elapsed_s == 0.0 and d.passed is None
        start = np.array(before.target_position)
        assert np.linalg.norm(np.array(d.target_position) - start) == pytest.approx(0.075, abs=1e-9)
        end = drive_drill(c, BRISK_M_S)
    d = end.drill
    assert d.done and d.passed and d.found == 4 and d.elapsed_s < 60.0
    assert len(d.found_at_s) == 4 and d.found_at_s[-1] == pytest.approx(d.elapsed_s)
    with TrainingStore(db) as store:
        (row,) = store.attempts("trainee-1")
    assert row.id == d.attempt and row.status is AttemptStatus.PASSED and row.completed
    assert (row.drill, row.seed) == ("compass", 0)
    assert row.time_s == pytest.approx(d.elapsed_s) and 0.0 < row.score <= 100.0
    m = row.metrics
    assert m["found"] == 4 and m["path_length_m"] > 0.3 and m["min_w_margin"] > 0.0
    assert m["target_times_s"] == pytest.approx(np.diff([0.0, *d.found_at_s]))
    assert row.settings["client"] == "console-1" and row.settings["max_linear_speed"] == 0.01
    assert m["settings_at_end"]["max_linear_speed"] == BRISK_M_S, "the trainee's own speed"
    assert row.ended_at is not None


@TRAINEE_PACED
def test_the_same_trainee_slowed_down_fails_compass(tmp_path: Path) -> None:
    db = tmp_path / "training.sqlite"
    with drill_backend(tmp_path, db) as proc, Client(proc.port, "console-1") as c:
        end = drive_drill(c, SLOW_M_S)
    d = end.drill
    assert d.done and d.passed is False and d.found < 4
    assert d.elapsed_s == pytest.approx(60.0, abs=0.05)
    with TrainingStore(db) as store:
        (row,) = store.attempts("trainee-1")
    assert row.status is AttemptStatus.FAILED and not row.completed
    assert row.time_s == pytest.approx(60.0, abs=0.05) and row.metrics["found"] == d.found


@TRAINEE_PACED
def test_a_scripted_trainee_completes_numbers_on_seed_0_within_its_limit(tmp_path: Path) -> None:
    """Through the protocol only: each marker's place and wall normal from state, the
    heading target turned onto each marker (seed 0: 167 s of the 240 in process, 155 s
    through this backend)."""
    db = tmp_path / "training.sqlite"
    with (
        drill_backend(tmp_path, db, drill="numbers", speed=NUMBERS_SPEED) as proc,
        Client(proc.port, "console-1") as c,
    ):
        first = c.wait_state(lambda s: s.drill is not None).drill
        assert (first.name, first.total, first.limit_s) == ("numbers", 8, 240)
        assert first.target_label == "1" and first.waiting_for == "lease"
        assert np.linalg.norm(first.target_normal) == pytest.approx(1.0, abs=1e-9)
        end = drive_drill(c, BRISK_M_S, timeout_s=300.0)
    d = end.drill
    print(f"numbers: {d.found}/8 in {d.elapsed_s:.1f} s")
    assert d.done and d.passed and d.found == 8 and d.elapsed_s < 240.0, d
    assert d.target_normal is None and d.target_label is None
    with TrainingStore(db) as store:
        (row,) = store.attempts("trainee-1")
    assert row.status is AttemptStatus.PASSED and row.metrics["found"] == 8


@TRAINEE_PACED
def test_the_same_trainee_slowed_down_fails_numbers(tmp_path: Path) -> None:
    db = tmp_path / "training.sqlite"
    with drill_backend(tmp_path, db, drill="numbers") as proc, Client(proc.port, "console-1") as c:
        end = drive_drill(c, SLOW_NUMBERS_M_S, timeout_s=300.0, turn_rad_s=SLOW_TURN_RAD_S)
    d = end.drill
    assert d.done and d.passed is False and d.found < 8
    assert d.elapsed_s == pytest.approx(240.0, abs=0.05)
    with TrainingStore(db) as store:
        (row,) = store.attempts("trainee-1")
    assert row.status is AttemptStatus.FAILED and row.metrics["found"] == d.found


def test_a_backend_killed_mid_attempt_leaves_it_incomplete_and_earlier_ones_intact(
    tmp_path: Path,
) -> None:
    db = tmp_path / "training.sqlite"
    with TrainingStore(db) as store:
        for k in range(3):
            a = store.start_attempt("trainee-1", "compass", k, settings={"k": k})
            store.finish_attempt(a, "passed", completed=True, time_s=40.0 + k, score=70.0 + k,
                                 metrics={"found": 4})  # fmt: skip
        earlier = store.attempts()
    with drill_backend(tmp_path, db) as proc, Client(proc.port, "console-1") as c:
        c.take_lease()
        c.wait_state(lambda s: s.drill.started and s.drill.elapsed_s > 1.0)
        proc.kill()
        assert proc.proc.returncode == -signal.SIGKILL
    with TrainingStore(db) as store:
        assert store.integrity() == "ok"
        rows = store.attempts()
    assert rows[:3] == earlier, "earlier attempts untouched"
    (killed,) = rows[3:]
    assert killed.status is AttemptStatus.STARTED and not killed.completed
    assert killed.ended_at is None and killed.time_s is None and killed.score is None


def attempts(c: Client, **query: object) -> proto.AttemptsReply:
    """The backend's answer on ``magcap/training/attempts``."""
    payload = json.dumps({"client": c.id, **query}).encode()
    (reply,) = c.session.get(proto.KEY_TRAINING_ATTEMPTS, payload=payload, timeout=5.0)
    return proto.decode_attempts_reply(reply.ok.payload)


def test_a_drill_is_started_and_aborted_by_command_and_its_attempts_are_answered(
    tmp_path: Path,
) -> None:
    """``magcap/cmd/drill`` on a backend launched without ``--drill``: refusals typed with
    their reasons, a start from home (the capsule jogged away first goes back), an abort, and
    the attempts read back over Zenoh; an id that is SQL is stored verbatim."""
    db = tmp_path / "training.sqlite"
    injection = "Robert'); DROP TABLE attempts;--"
    args = ("--training-db", str(db), "--free-run", "--no-camera")
    with backend(tmp_path, *args) as proc, Client(proc.port, "console-1") as c:
        assert c.wait_state(lambda s: True).drill is None
        assert attempts(c, trainee=injection) == proto.AttemptsReply(
            accepted=True, trainee=injection
        ), "no file yet: an empty history, no file created"
        assert not db.exists()
        start = {"action": "start", "name": "compass", "trainee": injection, "seed": 1}
        refused = c.cmd("drill", **start)
        assert refused.code == "not_lease_holder", "lease-gated"
        c.take_lease()
        home = np.array(c.latest().target_position)
        assert c.jog("position", (0.0, 0.0, 0.005)).accepted
        for fields, code, why in [
            ({**start, "name": "maze"}, "unknown_drill", "compass"),
            ({**start, "name": "numbers"}, "wrong_scene", "stomach"),
            ({**start, "trainee": ""}, "invalid_trainee", "non-empty"),
            ({**start, "trainee": "x" * 10_240}, "invalid_trainee", "at most 128"),
            ({**start, "trainee": "a\nb"}, "invalid_trainee", "printable"),
            ({**start, "seed": -1}, "out_of_range", "seed"),
            ({"action": "start", "name": "compass"}, "malformed", "trainee"),
            ({"action": "abort"}, "no_drill", "no drill"),
        ]:
            reply = c.cmd("drill", **fields)
            assert not reply.accepted and reply.code == code and why in reply.reason, fields
        assert c.cmd("estop").accepted
        assert c.cmd("drill", **start).code == "estop_active", "the preset's and reset's gate"
        assert c.cmd("reset").accepted
        assert c.cmd("drill", **start).accepted
        s = c.wait_state(lambda s: s.drill is not None and s.drill.started, 30.0)
        assert np.linalg.norm(np.array(s.target_position) - home) < 1e-3, "started at home"
        d = s.drill
        assert (d.name, d.trainee, d.seed, d.waiting_for) == ("compass", injection, 1, None)
        assert np.linalg.norm(np.array(d.target_position) - home) == pytest.approx(0.075, abs=1e-6)
        assert d.target_label in ("N", "E", "S", "W") and d.target_normal is None
        assert c.cmd("drill", **start).code == "drill_active"
        assert c.cmd("drill", action="abort").accepted
        d = c.wait_state(lambda s: s.drill.aborted).drill
        assert not d.done and d.passed is None and d.target_position is None
        answer = attempts(c, trainee=injection, drill="compass")
    assert answer.accepted and answer.total == 1
    (row,) = answer.attempts
    assert (row.id, row.drill, row.seed, row.status) == (d.attempt, "compass", 1, "aborted")
    assert row.time_s == pytest.approx(d.elapsed_s, abs=0.05) and row.found == 0
    with TrainingStore(db) as store:
        (stored,) = store.attempts()
        assert store.integrity() == "ok"
    assert stored.trainee == injection and stored.settings["started_by"] == "command"


@pytest.mark.parametrize(
    ("args", "why"),
    [
        (["--drill", "compass"], "--drill needs --trainee"),
        (["--drill", "compass", "--trainee", ""], "non-empty"),
        (["--drill", "compass", "--trainee", "x" * 10_240], "at most 128"),
        (["--drill", "numbers", "--trainee", "a", "--scene", "tank"], "runs in the stomach"),
        (["--trainee", "a"], "goes with --drill"),
    ],
)
def test_bad_drill_options_are_refused_with_a_reason(
    args: list[str], why: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        parse_args(args)
    assert exit_.value.code == 2 and why in capsys.readouterr().err


def test_the_drill_sets_the_scene() -> None:
    assert parse_args(["--drill", "numbers", "--trainee", "a"]).scene == "stomach"
    assert parse_args(["--drill", "compass", "--trainee", "a"]).scene == "tank"
    assert parse_args([]).scene == "tank" and parse_args(["--scene", "stomach"]).scene == "stomach"
    injection = "Robert'); DROP TABLE attempts;--"
    assert parse_args(["--drill", "compass", "--trainee", injection]).trainee == injection
