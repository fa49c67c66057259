"""The results store of a sweep: one SQLite file per output directory.

Each finished batch of runs is written in one transaction, so a process killed at any moment
(even by SIGKILL) loses at most the batch in flight; rerunning the same command resumes with the
runs that are missing and ends with every run recorded exactly once (``idx`` is the primary key).
The store remembers the sweep's fingerprint and refuses to mix in results of a changed sweep.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from ..errors import UsvtrackError
from ..io import jsonable

DB_NAME = "runs.sqlite"
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    idx INTEGER PRIMARY KEY,
    sample INTEGER NOT NULL,
    variant TEXT NOT NULL,
    grid INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'diverged', 'error')),
    message TEXT NOT NULL,
    "values" TEXT NOT NULL,
    metrics TEXT NOT NULL,
    wall_time REAL NOT NULL,
    finished REAL NOT NULL
);
"""


class StoreMismatchError(UsvtrackError):
    """The directory holds results of a different sweep."""


@dataclass
class Record:
    """One finished run."""

    index: int
    sample: int
    variant: str
    grid: int
    status: str
    message: str
    values: dict
    metrics: dict
    wall_time: float


class Store:
    """Open (or create) the store in ``directory`` for the sweep with ``fingerprint``."""

    def __init__(self, directory: str | Path, fingerprint: str | None = None, *, info: dict | None = None):
        self.directory = Path(directory)
        self.path = self.directory / DB_NAME
        if fingerprint is None and not self.path.exists():
            raise UsvtrackError(f"{self.directory}: no sweep results here (no {DB_NAME})")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.writable = fingerprint is not None
        try:
            if fingerprint is None:   # reading only
                self.db = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
            else:
                self.db = sqlite3.connect(self.path, timeout=30.0)
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")
                self.db.executescript(SCHEMA)
            stored = self.meta().get("fingerprint")
        except sqlite3.DatabaseError as err:
            raise UsvtrackError(f"{self.path}: not a usvtrack results store ({err}); use another "
                                f"--out directory or delete the file") from None
        if fingerprint is not None:
            if stored is None:
                with self.db:
                    self._set_meta({"fingerprint": fingerprint, "created": time.time(), **(info or {})})
            elif stored != fingerprint:
                self.db.close()
                raise StoreMismatchError(
                    f"{self.directory} holds the results of a different sweep (the sweep file or its base "
                    f"scenario changed since they were computed); use a new --out directory, or delete "
                    f"{self.path} to start over")

    # -- meta ----------------------------------------------------------------------------------

    def _set_meta(self, values: dict):
        self.db.executemany("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                            [(k, json.dumps(jsonable(v))) for k, v in values.items()])

    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    # -- runs ----------------------------------------------------------------------------------

    def done(self) -> set[int]:
        """Indices of the runs already recorded."""
        return {row[0] for row in self.db.execute("SELECT idx FROM runs")}

    def add(self, records: Iterable[Record]) -> int:
        """Record finished runs in one transaction (already recorded indices are left alone)."""
        rows = [(r.index, r.sample, r.variant, r.grid, r.status, r.message,
                 json.dumps(jsonable(r.values)), json.dumps(jsonable(r.metrics)), float(r.wall_time),
                 time.time()) for r in records]
        with self.db:
            cur = self.db.executemany(
                'INSERT OR IGNORE INTO runs (idx, sample, variant, grid, status, message, "values", '
                "metrics, wall_time, finished) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
        return cur.rowcount

    def records(self) -> Iterator[Record]:
        for row in self.db.execute('SELECT idx, sample, variant, grid, status, message, "values", '
                                   "metrics, wall_time FROM runs ORDER BY idx"):
            yield Record(row[0], row[1], row[2], row[3], row[4], row[5], json.loads(row[6]),
                         json.loads(row[7]), row[8])

    def count(self) -> dict[str, int]:
        return dict(self.db.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"))

    def close(self):
        """Close; a writer also folds the write-ahead log back in, leaving one file."""
        if self.writable:
            try:
                self.db.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.Error:  # another process still has it open: keep WAL
                pass
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
