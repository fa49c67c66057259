"""Helpers shared by the sweep tests: reading the exports and the store for comparisons."""

from __future__ import annotations

import csv
import sqlite3
from pathlib import Path

#: Columns that legitimately differ between identical sweeps.
TIMING = ("wall_time_s", "steps_per_second")


def read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def comparable(path: Path) -> tuple[list[str], list[dict]]:
    """Header and rows of a runs.csv without the timing columns."""
    header, rows = read_csv(path)
    return ([c for c in header if c not in TIMING],
            [{k: v for k, v in r.items() if k not in TIMING} for r in rows])


def store_rows(out: Path) -> list[tuple]:
    """Every row of ``out/runs.sqlite``, opened read-only."""
    con = sqlite3.connect(f"file:{out / 'runs.sqlite'}?mode=ro", uri=True)
    try:
        return con.execute("SELECT * FROM runs ORDER BY idx").fetchall()
    finally:
        con.close()
