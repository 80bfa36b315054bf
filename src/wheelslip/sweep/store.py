"""SQLite store of finished runs: one row per run key, written in its own transaction.

SQLite (standard library) rather than Parquet because rows arrive one at a time, in any order,
from a process that may be killed at any moment: each insert is an atomic, durable transaction
(WAL journal), a killed sweep leaves every row it committed and nothing half-written, and a
re-run reads the stored keys to skip them. ``key`` is the primary key, so a run can never be
stored twice (a second insert is an error, not a silent duplicate).
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    scenario TEXT NOT NULL,
    controller TEXT NOT NULL,
    seed INTEGER NOT NULL,
    params TEXT NOT NULL,
    status TEXT NOT NULL,
    error TEXT,
    metrics TEXT NOT NULL,
    elapsed_s REAL,
    finished_at REAL NOT NULL
)
"""


class RunStore:
    """Finished runs of a sweep in ``path`` (an SQLite file; created if missing)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")  # durable against a killed process
        self._db.execute(SCHEMA)
        self._db.commit()

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def keys(self) -> set[str]:
        """Keys of every stored run."""
        return {k for (k,) in self._db.execute("SELECT key FROM runs")}

    def add(self, run: Any, row: dict[str, Any]) -> None:
        """Store the result ``row`` of ``run`` (a :class:`~wheelslip.sweep.runs.Run`) atomically."""
        with self._db:  # one transaction: committed whole or not at all
            self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    run.key, run.scenario, run.controller, run.seed,
                    json.dumps(run.params, sort_keys=True), row["status"], row.get("error"),
                    json.dumps(row.get("metrics") or {}, sort_keys=True), row.get("elapsed_s"),
                    time.time(),
                ),
            )

    def delete(self, keys: list[str]) -> None:
        """Forget runs (e.g. failed ones before a retry)."""
        with self._db:
            self._db.executemany("DELETE FROM runs WHERE key = ?", [(k,) for k in keys])

    def rows(self, keys: set[str] | None = None) -> list[dict[str, Any]]:
        """Stored runs as dicts (``params`` and ``metrics`` decoded), optionally only ``keys``."""
        cur = self._db.execute(
            "SELECT key, scenario, controller, seed, params, status, error, metrics, elapsed_s, "
            "finished_at FROM runs ORDER BY finished_at, key"
        )
        out = []
        for k, sc, c, seed, params, status, error, metrics, el, fin in cur:
            if keys is not None and k not in keys:
                continue
            out.append({
                "key": k, "scenario": sc, "controller": c, "seed": seed,
                "params": json.loads(params), "status": status, "error": error,
                "metrics": json.loads(metrics), "elapsed_s": el, "finished_at": fin,
            })
        return out
