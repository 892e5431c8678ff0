"""The answer to ``magcap/training/attempts`` on a real records file: the latest attempts of
one trainee (an id that is SQL matched as a name), none without a file (none created), a
flood refused, a bad query refused with its reason, a file of a newer schema refused."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from server import protocol as proto
from server.training_query import answer
from sim.training.records import SCHEMA_VERSION, TrainingStore

INJECTION = "x' OR '1'='1"


def query(**fields: object) -> bytes:
    return json.dumps({"client": "c1", **fields}).encode()


def test_the_latest_attempts_of_one_trainee_oldest_first(tmp_path: Path) -> None:
    db = tmp_path / "t.sqlite"
    with TrainingStore(db) as store:
        for k in range(5):
            a = store.start_attempt(INJECTION, "compass", k)
            if k < 4:
                status = "passed" if k % 2 else "failed"
                metrics = {"found": 4, "total": 4}
                store.finish_attempt(
                    a, status, completed=bool(k % 2), time_s=40.0 + k, score=60.0, metrics=metrics
                )
        store.start_attempt("bob", "compass", 9)
    reply = answer(query(trainee=INJECTION, limit=3), db, lambda c: True)
    assert reply.accepted and reply.total == 5 and [a.seed for a in reply.attempts] == [2, 3, 4]
    assert [a.status for a in reply.attempts] == ["failed", "passed", "started"]
    assert reply.attempts[0].found == 4 and reply.attempts[2].time_s is None
    assert answer(query(trainee=INJECTION, drill="numbers"), db, lambda c: True).total == 0


def test_no_file_bad_queries_floods_and_newer_files(tmp_path: Path) -> None:
    missing = tmp_path / "none.sqlite"
    assert answer(query(trainee="a"), missing, lambda c: True).accepted
    assert not missing.exists(), "a read creates no file"
    bad = answer(query(trainee="a", limit=0), missing, lambda c: True)
    assert (bad.accepted, bad.code) == (False, proto.RejectCode.OUT_OF_RANGE)
    assert answer(b"{", missing, lambda c: True).code is proto.RejectCode.MALFORMED
    flood = answer(query(trainee="a"), missing, lambda c: False)
    assert flood.code is proto.RejectCode.RATE_LIMITED
    newer = tmp_path / "newer.sqlite"
    TrainingStore(newer).close()
    with sqlite3.connect(newer) as db:
        db.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 1,))
    reply = answer(query(trainee="a"), newer, lambda c: True)
    assert reply.code is proto.RejectCode.RECORDS_UNAVAILABLE and "newer" in reply.reason
