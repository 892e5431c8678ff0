"""The answer to ``magcap/training/attempts``: a trainee's attempts, read from the backend's
records file, so that a console on another machine than the backend lists them and draws the
learning curve (the console never opens the file itself).

Each query opens the file read-only for its own duration (SQLite's ``mode=ro``, WAL: it never
waits for the drill's writes nor blocks them, and it creates nothing: a missing file is an
empty history). Queries are rate-limited per client with the commands' limiter; they need no
lease (they move nothing). A deployment that keeps the records private restricts the key in
its access control (docs/deployment.md).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server import protocol as proto
from sim.errors import MagcapError
from sim.training.records import Attempt, TrainingStore


def record(a: Attempt) -> proto.AttemptRecord:
    """The wire's summary of one attempt."""
    metrics = a.metrics or {}
    found, total = metrics.get("found"), metrics.get("total")
    return proto.AttemptRecord(
        id=a.id,
        drill=proto.DrillName(a.drill),
        seed=a.seed,
        status=a.status,
        completed=a.completed,
        time_s=a.time_s,
        score=a.score,
        found=found if isinstance(found, int) else None,
        total=total if isinstance(total, int) else None,
        started_at=a.started_at,
        ended_at=a.ended_at,
    )


def answer(payload: Any, db_path: Path, allow: Callable[[str], bool]) -> proto.AttemptsReply:
    """The reply to one query's ``payload`` (never raises): ``allow(client)`` is the flood
    limiter."""
    try:
        query = proto.decode_attempts_query(payload)
    except proto.ProtocolError as error:
        return proto.AttemptsReply(
            accepted=False, trainee=None, reason=error.reason, code=error.code
        )
    if not allow(query.client):
        return proto.AttemptsReply(
            accepted=False, trainee=query.trainee, code=proto.RejectCode.RATE_LIMITED,
            reason="too many queries from this client",
        )  # fmt: skip
    if not db_path.is_file():
        return proto.AttemptsReply(accepted=True, trainee=query.trainee)
    try:
        with TrainingStore(db_path, readonly=True) as store:
            drill = None if query.drill is None else query.drill.value
            rows = store.attempts(query.trainee, drill, last=query.limit)
            total = store.count(query.trainee, drill)
    except (MagcapError, OSError, sqlite3.Error) as error:
        return proto.AttemptsReply(
            accepted=False, trainee=query.trainee, code=proto.RejectCode.RECORDS_UNAVAILABLE,
            reason=f"the trainee records: {error}"[: proto.MAX_REASON_CHARS],
        )  # fmt: skip
    return proto.AttemptsReply(
        accepted=True, trainee=query.trainee, attempts=[record(a) for a in rows], total=total
    )
