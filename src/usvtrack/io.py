"""Output files: time series (CSV, MATLAB .mat, Parquet), metrics (JSON), resolved scenarios (TOML).

Every file is written atomically: to a temporary file in the target directory, then renamed over
the target, so an interrupted or failed run never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

FORMATS = ("csv", "mat", "parquet")
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``, on error delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)   # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def jsonable(value):
    """``value`` with NaN/inf replaced by ``None`` and NumPy scalars by Python ones."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: str | Path, data) -> Path:
    return write_text(path, json.dumps(jsonable(data), indent=2) + "\n")


def write_csv(path: str | Path, columns: Mapping[str, np.ndarray]) -> Path:
    """CSV with a header row, full double precision (fast: written by Arrow)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    table = pa.table({name: np.asarray(v) for name, v in columns.items()})
    try:
        options = pacsv.WriteOptions(quoting_style="needed", quoting_header="none")
    except TypeError:  # pyarrow < 17 quotes the header
        options = pacsv.WriteOptions()
    with atomic_path(path) as tmp:
        pacsv.write_csv(table, tmp, write_options=options)
    return Path(path)


def write_parquet(path: str | Path, columns: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({name: np.asarray(v) for name, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def matlab_name(key: str) -> str:
    """A valid MATLAB identifier for ``key`` (``"settling_time_0.01"`` -> ``"settling_time_0p01"``)."""
    name = re.sub(r"\W", "_", key.replace(".", "p"))
    return name if name[:1].isalpha() else f"m_{name}"


def write_mat(path: str | Path, columns: Mapping[str, np.ndarray], *, metrics: Mapping | None = None,
              scenario: str | None = None) -> Path:
    """MATLAB file: one variable per column (``t``, ``x``, ...), ``metrics`` as a struct of scalars
    and ``scenario`` as the resolved TOML text."""
    from scipy.io import savemat

    from .metrics import flatten

    data = {matlab_name(k): np.asarray(v) for k, v in columns.items()}
    if metrics is not None:
        flat = flatten(dict(metrics))
        data["metrics"] = {matlab_name(k): (np.nan if v is None else v) for k, v in flat.items()
                           if isinstance(v, (int, float, bool, str, type(None)))}
    if scenario is not None:
        data["scenario"] = scenario
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            savemat(fh, data, do_compression=True, oned_as="column")
    return Path(path)


def dumps_toml(data: Mapping) -> str:
    """TOML text for nested tables of scalars, arrays of scalars and arrays of tables (the shape of
    scenario and sweep files), with short arrays kept on one line."""
    lines: list[str] = []
    _toml_table(lines, [], data)
    return "\n".join(lines).lstrip("\n") + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_TOML_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F
                                                      else c) for c in v) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _toml_table(lines: list[str], path: list[str], table: Mapping):
    simple = {k: v for k, v in table.items() if not isinstance(v, Mapping) and not _is_table_array(v)}
    for k, v in simple.items():
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in table.items():
        if isinstance(v, Mapping):
            sub = [*path, _toml_key(k)]
            lines += ["", f"[{'.'.join(sub)}]"]
            _toml_table(lines, sub, v)
        elif _is_table_array(v):
            sub = [*path, _toml_key(k)]
            for item in v:
                lines += ["", f"[[{'.'.join(sub)}]]"]
                _toml_table(lines, sub, item)


def save_timeseries(directory: str | Path, columns: Mapping[str, np.ndarray], formats=("csv", "mat"), *,
                    stem: str = "timeseries", metrics=None, scenario: str | None = None) -> list[Path]:
    """Write the time series in each of ``formats`` (``csv``, ``mat``, ``parquet``)."""
    directory = Path(directory)
    written = []
    for fmt in formats:
        target = directory / f"{stem}.{fmt}"
        if fmt == "csv":
            written.append(write_csv(target, columns))
        elif fmt == "mat":
            written.append(write_mat(target, columns, metrics=metrics, scenario=scenario))
        elif fmt == "parquet":
            written.append(write_parquet(target, columns))
        else:
            raise ValueError(f"unknown format {fmt!r}; formats: {', '.join(FORMATS)}")
    return written
