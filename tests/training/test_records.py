"""The trainee records: a round trip, the schema's version and migrations, refused and verbatim
trainee ids (never executed), and two writers at once corrupting nothing."""

from __future__ import annotations

import multiprocessing
import sqlite3
from pathlib import Path

import pytest

from sim.errors import InvalidInputError
from sim.training import records
from sim.training.records import (
    SCHEMA_VERSION,
    AttemptStatus,
    TrainingStore,
    TrainingStoreError,
    check_trainee,
    default_db_path,
)

INJECTION = "Robert'); DROP TABLE attempts;--"


def test_an_attempt_is_inserted_as_started_and_updated_when_it_ends(tmp_path: Path) -> None:
    with TrainingStore(tmp_path / "t.sqlite") as store:
        first = store.start_attempt("alice", "compass", 0, settings={"speed": 1.0},
                                    recording="/tmp/a.mcap")  # fmt: skip
        (row,) = store.attempts("alice")
        assert row.status is AttemptStatus.STARTED and not row.completed
        assert row.time_s is None and row.score is None and row.ended_at is None
        assert row.settings == {"speed": 1.0} and row.recording == "/tmp/a.mcap"
        store.finish_attempt(first, "passed", completed=True, time_s=41.5, score=77.0,
                             metrics={"path_length_m": 0.4})  # fmt: skip
        second = store.start_attempt("alice", "numbers", 3)
        store.finish_attempt(second, "failed", completed=False, time_s=240.0, score=10.0)
        store.start_attempt("bob", "compass", 1)
    with TrainingStore(tmp_path / "t.sqlite") as store:  # reopened: nothing lost
        rows = store.attempts("alice")
        assert [(r.drill, r.seed, r.status, r.completed) for r in rows] == [
            ("compass", 0, AttemptStatus.PASSED, True),
            ("numbers", 3, AttemptStatus.FAILED, False),
        ]
        assert rows[0].time_s == 41.5 and rows[0].score == 77.0 and rows[0].passed
        assert rows[0].metrics == {"path_length_m": 0.4} and rows[0].ended_at is not None
        assert [r.trainee for r in store.attempts(drill="compass")] == ["alice", "bob"]
        assert store.trainees() == ["alice", "bob"]
        with pytest.raises(InvalidInputError, match="attempt_id"):
            store.finish_attempt(99, "passed", completed=True, time_s=1.0, score=1.0)
        with pytest.raises(InvalidInputError, match="status"):
            store.finish_attempt(first, "started", completed=True, time_s=1.0, score=1.0)
        with pytest.raises(InvalidInputError, match="drill"):
            store.start_attempt("alice", "juggling", 0)


def test_the_file_is_in_wal_mode_with_the_documented_columns(tmp_path: Path) -> None:
    path = tmp_path / "t.sqlite"
    TrainingStore(path).close()
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    columns = {r[1] for r in db.execute("PRAGMA table_info(attempts)")}
    assert {"trainee", "drill", "seed", "completed", "time_s", "score", "metrics", "settings",
            "recording", "started_at", "ended_at"} <= columns  # fmt: skip
    assert db.execute("SELECT version FROM schema_version").fetchall() == [(SCHEMA_VERSION,)]


def test_a_new_migration_is_applied_once_and_keeps_the_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "t.sqlite"
    with TrainingStore(path) as store:
        store.start_attempt("alice", "compass", 0)
    added = (*records.MIGRATIONS, ("ALTER TABLE attempts ADD COLUMN notes TEXT",))
    monkeypatch.setattr(records, "MIGRATIONS", added)
    monkeypatch.setattr(records, "SCHEMA_VERSION", len(added))
    with TrainingStore(path) as store:
        assert store.version == len(added)
        assert [r.trainee for r in store.attempts()] == ["alice"]
    TrainingStore(path).close()  # opened again: nothing to apply (ALTER twice would fail)
    monkeypatch.undo()
    with pytest.raises(TrainingStoreError, match="newer"):
        TrainingStore(path)


def test_a_file_that_is_not_a_records_file_is_refused(tmp_path: Path) -> None:
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(TrainingStoreError, match="junk.sqlite"):
        TrainingStore(junk)


@pytest.mark.parametrize(
    ("trainee", "why"),
    [
        ("", "non-empty"),
        ("   ", "non-empty"),
        ("x" * 10_240, "at most 128"),
        ("tab\there", "printable"),
        (None, "a string"),
    ],  # fmt: skip
)
def test_bad_trainee_ids_are_refused_with_a_reason(tmp_path: Path, trainee, why: str) -> None:
    with pytest.raises(InvalidInputError, match=why) as info:
        check_trainee(trainee)
    assert info.value.argument == "trainee"
    with TrainingStore(tmp_path / "t.sqlite") as store:
        with pytest.raises(InvalidInputError):
            store.start_attempt(trainee, "compass", 0)
        assert store.attempts() == []


@pytest.mark.parametrize("trainee", [INJECTION, "x'; DELETE FROM attempts; --", "Zoë Ünal 王"])
def test_odd_trainee_ids_are_stored_verbatim_never_executed(tmp_path: Path, trainee: str) -> None:
    with TrainingStore(tmp_path / "t.sqlite") as store:
        store.start_attempt("before", "compass", 0)
        store.start_attempt(trainee, "compass", 1)
        assert [r.trainee for r in store.attempts()] == ["before", trainee]
        assert [r.seed for r in store.attempts(trainee)] == [1]
        assert store.integrity() == "ok"


def test_the_default_path_is_under_the_users_data_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MAGCAP_TRAINING_DB", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", "/data/home")
    assert default_db_path() == Path("/data/home/magcap/training.sqlite")
    monkeypatch.setenv("MAGCAP_TRAINING_DB", "/x/y.sqlite")
    assert default_db_path() == Path("/x/y.sqlite")


WRITES = 150


def _writer(path: str, name: str, start) -> None:
    start.wait()
    with TrainingStore(path) as store:  # both open (and migrate) the new file at once
        for k in range(WRITES):
            attempt = store.start_attempt(name, "compass", k, settings={"k": k})
            store.finish_attempt(attempt, "passed", completed=True, time_s=float(k), score=50.0)


def test_two_writers_at_once_corrupt_nothing(tmp_path: Path) -> None:
    path = str(tmp_path / "shared.sqlite")
    ctx = multiprocessing.get_context("spawn")
    start = ctx.Event()
    procs = [ctx.Process(target=_writer, args=(path, name, start)) for name in ("one", "two")]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    with TrainingStore(path) as store:
        assert store.integrity() == "ok" and store.version == SCHEMA_VERSION
        for name in ("one", "two"):
            rows = store.attempts(name)
            assert [r.seed for r in rows] == list(range(WRITES))
            assert all(r.completed and r.time_s == r.seed and r.settings == {"k": r.seed}
                       for r in rows)  # fmt: skip
