"""Tables of sweep results: ``runs.csv`` and ``runs.parquet``, one row per run.

Columns: ``index, sample, variant, grid, status, message, wall_time_s``, then each sampled or
gridded field under its dotted path (vectors as ``initial.eta[0]``, ...), then every metric with
nested keys joined by ``_`` (``settling_time_0.01``).
"""

from __future__ import annotations

from pathlib import Path

from ..io import atomic_path, jsonable
from ..metrics import flatten
from .spec import expand_value_columns
from .store import Store

FIXED = ("index", "sample", "variant", "grid", "status", "message", "wall_time_s")


def rows(store: Store) -> tuple[list[str], list[dict]]:
    """(column names, rows) of every recorded run, in index order."""
    out, value_cols, metric_cols = [], [], []
    for r in store.records():
        values = expand_value_columns(r.values)
        metrics = {k: v for k, v in flatten(r.metrics).items() if k != "wall_time_s"}
        row = {"index": r.index, "sample": r.sample, "variant": r.variant, "grid": r.grid,
               "status": r.status, "message": r.message, "wall_time_s": r.wall_time,
               **values, **metrics}
        value_cols += [k for k in values if k not in value_cols]
        metric_cols += [k for k in metrics if k not in metric_cols]
        out.append(jsonable(row))
    fields = store.meta().get("fields", [])
    value_cols.sort(key=lambda c: (next((i for i, f in enumerate(fields) if c.startswith(f)), 99), c))
    return [*FIXED, *value_cols, *metric_cols], out


def write_exports(store: Store, directory: Path) -> list[Path]:
    import csv

    import pyarrow as pa
    import pyarrow.parquet as pq

    columns, data = rows(store)
    csv_path, pq_path = Path(directory) / "runs.csv", Path(directory) / "runs.parquet"
    with atomic_path(csv_path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns)
            writer.writeheader()
            for row in data:
                writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    arrays = {}
    for c in columns:
        col = [row.get(c) for row in data]
        if c in ("index", "sample", "grid"):
            arrays[c] = pa.array(col, type=pa.int64())
        elif c in ("variant", "status", "message"):
            arrays[c] = pa.array(["" if v is None else str(v) for v in col], type=pa.string())
        elif all(isinstance(v, bool) or v is None for v in col):
            arrays[c] = pa.array(col, type=pa.bool_())
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) or v is None for v in col):
            arrays[c] = pa.array([None if v is None else float(v) for v in col], type=pa.float64())
        else:
            arrays[c] = pa.array(["" if v is None else str(v) for v in col], type=pa.string())
    with atomic_path(pq_path) as tmp:
        pq.write_table(pa.table(arrays), tmp)
    return [csv_path, pq_path]
