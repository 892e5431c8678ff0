"""Trainee records: one SQLite file (the standard library's ``sqlite3``) of attempts at drills.

The file. One path, given by ``--training-db FILE`` (the backend) or ``--db FILE``
(``python -m app.training``); by default :func:`default_db_path`: ``$MAGCAP_TRAINING_DB`` if
set, else ``$XDG_DATA_HOME/magcap/training.sqlite`` (``~/.local/share/magcap/training.sqlite``).
It is opened in WAL mode (readers never block the writer, and a killed writer leaves the last
committed transaction intact), with a busy timeout so that two backends or a backend and a
report writing at once wait for each other instead of failing.

The schema. ``schema_version`` holds one row, the version; :data:`MIGRATIONS` lists the
statements that bring version k − 1 to k, applied in one ``BEGIN IMMEDIATE`` transaction when
the file is opened (so two processes opening a new file at once migrate it once). A file of a
newer version than this code knows is refused. ``attempts`` has one row per attempt:

- ``id``: the attempt's number (INTEGER PRIMARY KEY);
- ``trainee``: the trainee's id, stored verbatim (:func:`check_trainee`);
- ``drill``, ``seed``: the drill (:class:`sim.training.drills.DrillName`) and its seed;
- ``status``: ``started`` (inserted when the drill starts: a backend killed mid-attempt leaves
  it so), ``passed``, ``failed``, ``aborted`` (the backend stopped before the drill ended);
- ``completed``: 0/1, every target found (0 until the attempt ends);
- ``time_s``, ``score``: the drill's elapsed time [s] and the overall score
  (:mod:`sim.training.scores`), NULL until the attempt ends;
- ``metrics``: JSON, every score of :class:`sim.training.scores.Scores`;
- ``settings``: JSON, the backend's settings for the attempt (scene, speeds, threshold, …);
- ``recording``: the path of the attempt's recording (``--record``), or NULL;
- ``started_at``, ``ended_at``: UTC, ISO 8601 (``ended_at`` NULL until the attempt ends).

Every value goes in as a bound parameter, never into the SQL text.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import unicodedata
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum
from pathlib import Path
from typing import Any

from sim.errors import InvalidInputError, MagcapError
from sim.training.drills import DrillName, drill_spec

#: Longest trainee id [characters].
TRAINEE_MAX_CHARS = 128
#: How long a writer waits for another's lock [s].
BUSY_TIMEOUT_S = 30.0
#: The statements that bring the schema from version k − 1 to k (k = index + 1).
MIGRATIONS: tuple[tuple[str, ...], ...] = (
    (
        """CREATE TABLE attempts (
            id INTEGER PRIMARY KEY,
            trainee TEXT NOT NULL,
            drill TEXT NOT NULL,
            seed INTEGER NOT NULL,
            status TEXT NOT NULL DEFAULT 'started'
                CHECK (status IN ('started', 'passed', 'failed', 'aborted')),
            completed INTEGER NOT NULL DEFAULT 0 CHECK (completed IN (0, 1)),
            time_s REAL,
            score REAL,
            metrics TEXT,
            settings TEXT,
            recording TEXT,
            started_at TEXT NOT NULL,
            ended_at TEXT
        )""",
        "CREATE INDEX attempts_by_trainee ON attempts (trainee, drill, id)",
    ),
)
SCHEMA_VERSION = len(MIGRATIONS)


class TrainingStoreError(MagcapError):
    """The records file cannot be opened, is damaged, or is of a newer schema."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class AttemptStatus(StrEnum):
    """Where an attempt is (the ``status`` column)."""

    STARTED = "started"
    PASSED = "passed"
    FAILED = "failed"
    ABORTED = "aborted"


@dataclass(frozen=True)
class Attempt:
    """One row of ``attempts`` (module docstring); JSON columns decoded."""

    id: int
    trainee: str
    drill: str
    seed: int
    status: AttemptStatus
    completed: bool
    time_s: float | None
    score: float | None
    metrics: dict[str, Any] | None
    settings: dict[str, Any] | None
    recording: str | None
    started_at: str
    ended_at: str | None

    @property
    def passed(self) -> bool:
        return self.status is AttemptStatus.PASSED


COLUMNS = tuple(Attempt.__dataclass_fields__)
#: The attempts that are trials of a learning curve: those that ended with a verdict (a
#: started attempt is running or was killed, an aborted one was stopped).
TRIAL_STATUSES = frozenset({AttemptStatus.PASSED, AttemptStatus.FAILED})


def default_db_path() -> Path:
    """The records file when none is given (module docstring)."""
    if env := os.environ.get("MAGCAP_TRAINING_DB"):
        return Path(env)
    data = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(data) / "magcap" / "training.sqlite"


def check_trainee(trainee: object) -> str:
    """``trainee`` if it is a valid id, unchanged (stored verbatim): a string of 1 to
    :data:`TRAINEE_MAX_CHARS` characters, no control characters, not only spaces.

    Raises:
        InvalidInputError: with the reason.
    """
    if not isinstance(trainee, str):
        raise InvalidInputError("trainee", trainee, "a string")
    if not trainee.strip():
        raise InvalidInputError("trainee", trainee, "a non-empty id (not only spaces)")
    if len(trainee) > TRAINEE_MAX_CHARS:
        raise InvalidInputError(
            "trainee", f"{trainee[:20]}… ({len(trainee)} characters)",
            f"at most {TRAINEE_MAX_CHARS} characters",
        )  # fmt: skip
    if any(unicodedata.category(ch).startswith("C") for ch in trainee):
        raise InvalidInputError("trainee", trainee, "printable characters (no control codes)")
    return trainee


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _json(value: Any) -> str | None:
    if value is None:
        return None
    return json.dumps(value, allow_nan=False, default=str)


class TrainingStore:
    """The records file at ``path`` (created with its folder if missing), migrated on open.

    With ``readonly`` an existing file is opened for reading only (SQLite's ``mode=ro``):
    nothing is created or migrated, and a file of a newer schema is refused. The connection
    may be handed from the thread that opened it to another (the backend opens a drill's
    store in a command's thread and writes from the loop's), one thread at a time.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        try:
            if readonly:
                uri = f"{self.path.resolve().as_uri()}?mode=ro"
                self._db = sqlite3.connect(
                    uri, uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None,
                    check_same_thread=False,
                )  # fmt: skip
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._db = sqlite3.connect(
                    self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None,
                    check_same_thread=False,
                )  # fmt: skip
        except (OSError, sqlite3.Error) as error:
            raise TrainingStoreError(path, f"cannot open: {error}") from error
        try:
            self._db.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
            if readonly:
                self._check_readable()
                return
            mode = self._db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise TrainingStoreError(path, f"cannot use WAL (journal mode {mode})")
            self._db.execute("PRAGMA synchronous = NORMAL")
            self._migrate()
        except sqlite3.DatabaseError as error:
            self._db.close()
            raise TrainingStoreError(path, f"not a readable records file: {error}") from error
        except BaseException:
            self._db.close()
            raise

    def __enter__(self) -> TrainingStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    # -- schema -------------------------------------------------------------------------------

    @property
    def version(self) -> int:
        return int(self._db.execute("SELECT version FROM schema_version").fetchone()[0])

    def _check_readable(self) -> None:
        """A read-only file must be of a schema this code knows (nothing is migrated)."""
        version = self.version
        if version > SCHEMA_VERSION:
            raise TrainingStoreError(
                self.path, f"schema version {version} is newer than this code's {SCHEMA_VERSION}"
            )

    def _migrate(self) -> None:
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            db.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            row = db.execute("SELECT version FROM schema_version").fetchone()
            if row is None:
                db.execute("INSERT INTO schema_version (version) VALUES (0)")
                version = 0
            else:
                version = int(row[0])
            if version > SCHEMA_VERSION:
                raise TrainingStoreError(
                    self.path, f"schema version {version} is newer than this code's "
                    f"{SCHEMA_VERSION}: update magcap",
                )  # fmt: skip
            for statements in MIGRATIONS[version:]:
                for sql in statements:
                    db.execute(sql)
            db.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION,))
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    # -- attempts -----------------------------------------------------------------------------

    def start_attempt(
        self,
        trainee: str,
        drill: DrillName | str,
        seed: int,
        *,
        settings: dict[str, Any] | None = None,
        recording: str | None = None,
    ) -> int:
        """Insert an attempt as ``started`` (committed at once); its id.

        Raises:
            InvalidInputError: a bad trainee id, drill or seed.
        """
        check_trainee(trainee)
        drill = drill_spec(drill).name
        if isinstance(seed, bool) or not isinstance(seed, int) or not -(2**63) <= seed < 2**63:
            raise InvalidInputError("seed", seed, "a 64-bit integer")
        cur = self._db.execute(
            "INSERT INTO attempts (trainee, drill, seed, settings, recording, started_at) "
            "VALUES (?, ?, ?, ?, ?, ?)",
            (trainee, drill.value, seed, _json(settings), recording, _now()),
        )
        return int(cur.lastrowid)

    def finish_attempt(
        self,
        attempt_id: int,
        status: AttemptStatus | str,
        *,
        completed: bool,
        time_s: float,
        score: float,
        metrics: dict[str, Any] | None = None,
    ) -> None:
        """Record the end of attempt ``attempt_id`` (committed at once).

        Raises:
            InvalidInputError: an unknown attempt, a status other than an end, a bad number.
        """
        status = AttemptStatus(status)
        if status is AttemptStatus.STARTED:
            raise InvalidInputError("status", status, "passed, failed or aborted")
        for name, value in (("time_s", time_s), ("score", score)):
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise InvalidInputError(name, value, "a finite number")
        cur = self._db.execute(
            "UPDATE attempts SET status = ?, completed = ?, time_s = ?, score = ?, metrics = ?, "
            "ended_at = ? WHERE id = ?",
            (status.value, int(bool(completed)), float(time_s), float(score), _json(metrics),
             _now(), int(attempt_id)),
        )  # fmt: skip
        if cur.rowcount != 1:
            raise InvalidInputError("attempt_id", attempt_id, "the id of a recorded attempt")

    def attempts(
        self, trainee: str | None = None, drill: str | None = None, *, last: int | None = None
    ) -> list[Attempt]:
        """Attempts in the order they started, of one trainee and drill when given; with
        ``last``, only the latest ``last`` of them (still oldest first)."""
        where, args = self._where(trainee, drill)
        sql = f"SELECT {', '.join(COLUMNS)} FROM attempts{where} ORDER BY id"
        if last is not None:
            sql = f"SELECT * FROM ({sql} DESC LIMIT ?) ORDER BY id"
            args.append(int(last))
        return [_attempt(row) for row in self._db.execute(sql, args).fetchall()]

    def count(self, trainee: str | None = None, drill: str | None = None) -> int:
        """How many attempts :meth:`attempts` would list without ``last``."""
        where, args = self._where(trainee, drill)
        return int(self._db.execute(f"SELECT COUNT(*) FROM attempts{where}", args).fetchone()[0])

    @staticmethod
    def _where(trainee: str | None, drill: str | None) -> tuple[str, list]:
        """The WHERE clause (bound parameters only) of one trainee and drill when given."""
        where, args = [], []
        if trainee is not None:
            where.append("trainee = ?")
            args.append(trainee)
        if drill is not None:
            where.append("drill = ?")
            args.append(str(drill))
        return (" WHERE " + " AND ".join(where) if where else ""), args

    def trainees(self) -> list[str]:
        """Every trainee id with an attempt, sorted."""
        rows = self._db.execute("SELECT DISTINCT trainee FROM attempts ORDER BY trainee")
        return [r[0] for r in rows]

    def integrity(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` for a sound file."""
        return str(self._db.execute("PRAGMA integrity_check").fetchone()[0])


def _attempt(row: tuple) -> Attempt:
    d = dict(zip(COLUMNS, row, strict=True))
    d["status"] = AttemptStatus(d["status"])
    d["completed"] = bool(d["completed"])
    for key in ("metrics", "settings"):
        d[key] = None if d[key] is None else json.loads(d[key])
    return Attempt(**d)
