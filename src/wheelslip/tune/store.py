"""The SQLite file of a tuning session: schema, opening, reading, creating, appending answers."""

from __future__ import annotations

import datetime as _dt
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np

from wheelslip.errors import SessionError
from wheelslip.version import __version__

#: ``PRAGMA application_id`` of a wheelslip tuning session ("WSTU").
APPLICATION_ID = 0x57535455
#: ``PRAGMA user_version``: layout of the tables below.
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE answers (
    sample       INTEGER PRIMARY KEY,   -- 0, 1, ... in the order shown
    x            TEXT NOT NULL,         -- JSON list, user units
    best         INTEGER,               -- sample it was compared with (NULL for sample 0)
    pref         INTEGER CHECK (pref IN (-1, 0, 1)),  -- -1 sample preferred, +1 best preferred
    feasible     INTEGER NOT NULL CHECK (feasible IN (0, 1)),
    satisfactory INTEGER NOT NULL CHECK (satisfactory IN (0, 1)),
    source       TEXT NOT NULL,         -- 'person', 'oracle:<name>'
    created_utc  TEXT NOT NULL,
    metrics      TEXT                   -- JSON metrics of the sample's run, if known
);
"""


def now() -> str:
    """The time stamp stored with an answer: UTC, ISO 8601 to the millisecond."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def open_sqlite(path: Path) -> sqlite3.Connection:
    """A connection to ``path`` (autocommit, synchronous writes); SessionError if it cannot be
    opened."""
    try:
        con = sqlite3.connect(path, timeout=10.0, isolation_level=None, check_same_thread=False)
        con.execute("PRAGMA synchronous = FULL")
        con.execute("PRAGMA foreign_keys = ON")
        return con
    except sqlite3.OperationalError as err:
        raise SessionError(f"session {path}: cannot open ({err})") from None
    except sqlite3.Error as err:
        raise SessionError(f"session {path}: not a SQLite database or damaged ({err})") from None


    # ------------------------------------------------------------------ reports
def _sql_row(r: dict[str, Any]) -> dict[str, Any]:
    m = r["metrics"]
    return {**r, "x": json.dumps(r["x"]), "feasible": int(r["feasible"]),
            "satisfactory": int(r["satisfactory"]),
            "metrics": None if m is None else json.dumps(jsonable(m))}


def jsonable(v: Any) -> Any:
    """Plain JSON values (numpy scalars to Python, non-finite floats to None)."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    return v



def create(path: Path, con: sqlite3.Connection, meta: dict[str, Any]) -> None:
    """Write the tables, ``meta`` and the file's id and version into the empty file of ``con``
    (one committed transaction); SessionError if the file has other tables or SQLite fails."""
    try:
        if con.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]:
            raise SessionError(f"session {path}: SQLite file of another application (has "
                               f"tables but no wheelslip application id)")
        con.execute("BEGIN IMMEDIATE")
        for stmt in _SCHEMA.split(";"):
            if stmt.strip():
                con.execute(stmt)
        con.executemany("INSERT INTO meta VALUES (?, ?)",
                        [(k, json.dumps(v)) for k, v in meta.items()])
        con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        con.execute("COMMIT")
    except sqlite3.Error as err:
        raise SessionError(f"session {path}: cannot create ({err})") from None


def read(path: Path, con: sqlite3.Connection) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The meta table and the answers (``x`` and ``metrics`` decoded) of the session file of
    ``con``; SessionError if it is not a wheelslip session of this schema, or damaged."""
    try:
        app_id = con.execute("PRAGMA application_id").fetchone()[0]
        version = con.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as err:
        raise SessionError(f"session {path}: not a SQLite database or damaged "
                           f"({err})") from None
    if app_id != APPLICATION_ID:
        raise SessionError(f"session {path}: not a wheelslip tuning session (SQLite "
                           f"application_id {app_id:#x}, expected {APPLICATION_ID:#x})")
    if version != SCHEMA_VERSION:
        raise SessionError(f"session {path}: schema version {version}, this wheelslip "
                           f"{__version__} reads version {SCHEMA_VERSION}")
    try:
        if con.execute("PRAGMA quick_check").fetchone()[0] != "ok":
            raise SessionError(f"session {path}: damaged (SQLite quick_check failed)")
        meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
        cur = con.execute(
            "SELECT sample, x, best, pref, feasible, satisfactory, source, created_utc, "
            "metrics FROM answers ORDER BY sample"
        )
        cols = [c[0] for c in cur.description]
        rows = [dict(zip(cols, r, strict=True)) for r in cur]
        for i, r in enumerate(rows):
            if r["sample"] != i:
                raise SessionError(f"session {path}: answers table damaged (sample {i} "
                                   f"missing, found {r['sample']})")
            r["x"] = json.loads(r["x"])
            r["metrics"] = json.loads(r["metrics"]) if r["metrics"] else None
    except sqlite3.DatabaseError as err:
        raise SessionError(f"session {path}: damaged ({err})") from None
    except (json.JSONDecodeError, TypeError) as err:
        raise SessionError(f"session {path}: damaged (unreadable value: {err})") from None
    return meta, rows


def insert_answers(con: sqlite3.Connection, path: Path, rows: list[dict[str, Any]]) -> None:
    """Append answer rows (one committed transaction); SessionError (nothing stored) if the file
    was changed by another process or SQLite fails."""
    try:
        con.execute("BEGIN IMMEDIATE")
        con.executemany(
            "INSERT INTO answers VALUES (:sample, :x, :best, :pref, :feasible, "
            ":satisfactory, :source, :created_utc, :metrics)",
            [_sql_row(r) for r in rows],
        )
        con.execute("COMMIT")
    except sqlite3.IntegrityError as err:
        con.execute("ROLLBACK")
        raise SessionError(f"session {path}: answer not stored, the file was changed "
                           f"by another process ({err}); reopen it") from None
    except sqlite3.Error as err:
        if con.in_transaction:
            con.execute("ROLLBACK")
        raise SessionError(f"session {path}: answer not stored ({err})") from None
