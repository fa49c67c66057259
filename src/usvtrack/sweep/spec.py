"""Sweep files: a base scenario, axes (random samples and a grid over dotted field paths) and
variants, expanded into a deterministic list of runs.

.. code-block:: toml

    base = "../paper/fig7a_ptc.toml"   # path relative to this file, or a [base] table
    seed = 1
    n = 1000                           # random samples; the grid multiplies them
    [sample."initial.eta"]
    kind = "uniform"                   # uniform (low, high), normal (mean, std),
    low = [-20.0, -20.0, -3.14159]     # loguniform (low, high > 0), choice (values)
    high = [20.0, 20.0, 3.14159]
    [grid]
    "controller.Td2" = [0.05, 0.1]
    [[variant]]
    name = "PTC-FTTCS"
    controller = { kind = "ptc_fttcs" }
    observer = { kind = "ptc_smo" }

Runs are enumerated sample by sample, then variant by variant, then grid point by grid point, so a
run's index never depends on how the work is split. Sample ``i`` draws its values from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))``: reproducible from the seed and
its index alone, and shared by every variant and grid point (paired comparisons). A grid or sample
field that a variant does not have (``controller.Td2`` for ISMC) is left out for that variant, and
its grid axis collapses there, so no run is duplicated.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, UnknownFieldError, UsvtrackError, did_you_mean
from ..scenario import Scenario, apply_changes, read_toml

KINDS = ("uniform", "normal", "loguniform", "choice")
TOP_KEYS = ("name", "description", "base", "seed", "n", "sample", "grid", "variant")


@dataclass(frozen=True)
class Distribution:
    """A random axis over one field: scalar or vector-valued (per-element parameters)."""

    path: str
    kind: str
    a: Any = None          # low / mean / values
    b: Any = None          # high / std

    def draw(self, rng: np.random.Generator):
        if self.kind == "choice":
            return copy.deepcopy(self.a[int(rng.integers(len(self.a)))])
        a, b = np.asarray(self.a, float), np.asarray(self.b, float)
        if self.kind == "uniform":
            x = rng.uniform(a, b)
        elif self.kind == "normal":
            x = rng.normal(a, b)
        else:  # loguniform
            x = np.exp(rng.uniform(np.log(a), np.log(b)))
        return np.asarray(x).tolist() if np.ndim(x) else float(x)


@dataclass(frozen=True)
class Variant:
    name: str
    changes: dict          # section -> table (replacing or merging, see Scenario.updated)
    base: Scenario         # the base scenario with the variant applied
    sample_paths: tuple[str, ...]
    grid_paths: tuple[str, ...]


@dataclass(frozen=True)
class Run:
    """One run of a sweep."""

    index: int
    sample: int
    variant: str
    grid: int
    values: dict           # dotted path -> value set on top of the variant's base


@dataclass
class SweepSpec:
    """A validated sweep file."""

    path: Path | None
    name: str
    description: str
    base: dict
    seed: int
    n: int
    samples: tuple[Distribution, ...]
    grid: dict[str, list]
    variants: tuple[Variant, ...]
    runs: list[Run] = field(default_factory=list)

    @property
    def fields(self) -> tuple[str, ...]:
        """Every sampled or gridded field path, in file order."""
        return tuple(d.path for d in self.samples) + tuple(self.grid)

    def fingerprint(self) -> str:
        """Hash of everything that determines the runs (not of comments or formatting)."""
        canon = {"base": self.base, "seed": self.seed, "n": self.n,
                 "samples": [[d.path, d.kind, d.a, d.b] for d in self.samples],
                 "grid": [[p, v] for p, v in self.grid.items()],   # order matters: it numbers the runs
                 "variants": [[v.name, v.changes] for v in self.variants]}
        text = json.dumps(canon, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict:
        """The sweep as a self-contained sweep-file dictionary (the base scenario resolved inline);
        loading it gives the same runs and fingerprint."""
        keys = {"uniform": ("low", "high"), "normal": ("mean", "std"), "loguniform": ("low", "high")}
        samples = {d.path: ({"kind": d.kind, "values": d.a} if d.kind == "choice" else
                            {"kind": d.kind, keys[d.kind][0]: d.a, keys[d.kind][1]: d.b})
                   for d in self.samples}
        out = {"name": self.name, "description": self.description, "seed": self.seed, "n": self.n,
               "base": self.base}
        if samples:
            out["sample"] = samples
        if self.grid:
            out["grid"] = self.grid
        out["variant"] = [{"name": v.name, **v.changes} for v in self.variants]
        return out

    def sample_values(self, i: int) -> dict:
        """Values of the random axes for sample ``i``."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,)))
        return {d.path: d.draw(rng) for d in self.samples}

    def scenario(self, run: Run) -> Scenario:
        """The scenario of ``run`` (raises ConfigError if its values are invalid)."""
        variant = next(v for v in self.variants if v.name == run.variant)
        return variant.base.updated(run.values)


def _grid_points(grid: dict[str, list], paths: tuple[str, ...]) -> list[dict]:
    return [dict(zip(paths, combo)) for combo in itertools.product(*(grid[p] for p in paths))]


def _check_path_applies(scenario: Scenario, path: str, value) -> bool:
    """Whether ``path`` is a field of ``scenario``: setting ``value`` there validates, or fails on
    the value rather than on the path."""
    try:
        scenario.updated({path: value})
        return True
    except UnknownFieldError:
        return False
    except ConfigError:
        return True


def _parse_distribution(path: str, table) -> Distribution:
    where = f"sample.{json.dumps(path)}"
    if not isinstance(table, Mapping):
        raise ConfigError(where, table, "must be a table with kind = " + " | ".join(KINDS))
    kind = table.get("kind")
    if kind not in KINDS:
        raise ConfigError(f"{where}.kind", kind, f"must be one of {', '.join(KINDS)}{did_you_mean(kind, KINDS)}")
    params = {"uniform": ("low", "high"), "normal": ("mean", "std"), "loguniform": ("low", "high"),
              "choice": ("values",)}[kind]
    extra = set(table) - {"kind", *params}
    if extra:
        key = sorted(extra)[0]
        raise ConfigError(f"{where}.{key}", table[key], f"unknown key for kind {kind!r} (keys: {', '.join(params)})")
    for p in params:
        if p not in table:
            raise ConfigError(f"{where}.{p}", None, f"is required for kind {kind!r}")
    if kind == "choice":
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.values", values, "must be a non-empty list")
        return Distribution(path, kind, values)
    a, b = table[params[0]], table[params[1]]
    for key, v in ((params[0], a), (params[1], b)):
        arr = np.asarray(v, dtype=object)
        if arr.ndim > 1 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                   for x in np.atleast_1d(arr)):
            raise ConfigError(f"{where}.{key}", v, "must be a number or a list of numbers")
    a_arr, b_arr = np.asarray(a, float), np.asarray(b, float)
    if a_arr.shape != b_arr.shape:
        raise ConfigError(f"{where}.{params[1]}", b, f"must have the shape of {params[0]} = {a!r}")
    if kind in ("uniform", "loguniform") and np.any(b_arr < a_arr):
        raise ConfigError(f"{where}.high", b, f"must be >= low = {a!r}")
    if kind == "normal" and np.any(b_arr < 0):
        raise ConfigError(f"{where}.std", b, "must be >= 0")
    if kind == "loguniform" and np.any(a_arr <= 0):
        raise ConfigError(f"{where}.low", a, "must be > 0 for loguniform")
    return Distribution(path, kind, a, b)


def load_sweep(source: str | Path | Mapping) -> SweepSpec:
    """Read and validate a sweep file (or dictionary) and enumerate its runs."""
    path = None
    if isinstance(source, Mapping):
        data = dict(source)
    else:
        path = Path(source)
        data = read_toml(path)
    try:
        return _load(data, path)
    except ConfigError as err:
        where = f" [{path}]" if path else ""
        raise type(err)(err.field, err.value, f"{err.allowed}{where}") from None


def _load(data: dict, path: Path | None) -> SweepSpec:
    for key in data:
        if key not in TOP_KEYS:
            raise ConfigError(key, data[key], f"unknown sweep key{did_you_mean(key, TOP_KEYS)} "
                              f"(keys: {', '.join(TOP_KEYS)})")
    base = data.get("base")
    if base is None:
        raise ConfigError("base", None, "is required: a scenario file path or a [base] table")
    if isinstance(base, str):
        base_path = (path.parent if path else Path.cwd()) / base
        try:
            base_dict = read_toml(base_path)
        except UsvtrackError as err:
            raise ConfigError("base", base, str(err)) from None
    elif isinstance(base, Mapping):
        base_dict = dict(base)
    else:
        raise ConfigError("base", base, "must be a scenario file path or a [base] table")
    try:
        base_scenario = Scenario.from_dict(base_dict)
    except ConfigError as err:
        raise err.within("base") from None
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed", seed, "must be an integer >= 0")
    samples_table = data.get("sample", {})
    if not isinstance(samples_table, Mapping):
        raise ConfigError("sample", samples_table, "must be a table of [sample.\"field.path\"] tables")
    samples = tuple(_parse_distribution(p, t) for p, t in samples_table.items())
    n = data.get("n", 1 if not samples else None)
    if n is None:
        raise ConfigError("n", None, "is required when there are [sample] axes")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError("n", n, "must be an integer >= 1")
    grid = data.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError("grid", grid, "must be a table of \"field.path\" = [values]")
    for p, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"grid.{json.dumps(p)}", values, "must be a non-empty list of values")
    both = set(grid) & {d.path for d in samples}
    if both:
        p = sorted(both)[0]
        raise ConfigError(f"grid.{json.dumps(p)}", grid[p], "is also a [sample] axis; use one or the other")
    variants = _variants(data.get("variant"), base_scenario, samples, dict(grid))
    spec = SweepSpec(path, str(data.get("name", path.stem if path else "sweep")),
                     str(data.get("description", "")), base_scenario.to_dict(), seed, n, samples,
                     dict(grid), variants)
    spec.runs = enumerate_runs(spec)
    return spec


def _variants(table, base: Scenario, samples, grid) -> tuple[Variant, ...]:
    raw = table if table is not None else [{"name": base.label()}]
    if not isinstance(raw, list) or not raw:
        raise ConfigError("variant", table, "must be a non-empty array of [[variant]] tables")
    names: set[str] = set()
    out = []
    probe = {d.path: _probe_value(d) for d in samples} | {p: v[0] for p, v in grid.items()}
    applies_somewhere = {p: False for p in probe}
    for i, v in enumerate(raw):
        where = f"variant[{i}]"
        if not isinstance(v, Mapping):
            raise ConfigError(where, v, "must be a table")
        name = v.get("name", f"variant{i}")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}.name", name, "must be a non-empty string")
        if name in names:
            raise ConfigError(f"{where}.name", name, "is used by another variant")
        names.add(name)
        changes = {k: val for k, val in v.items() if k != "name"}
        try:
            scenario = Scenario.from_dict(apply_changes(base.to_dict(), changes))
        except ConfigError as err:
            raise err.within(where) from None
        applicable = {p for p, value in probe.items() if _check_path_applies(scenario, p, value)}
        for p in applicable:
            applies_somewhere[p] = True
        out.append(Variant(name, changes, scenario,
                           tuple(d.path for d in samples if d.path in applicable),
                           tuple(p for p in grid if p in applicable)))
    for p, ok in applies_somewhere.items():
        if not ok:
            section = "grid" if p in grid else "sample"
            fields = ", ".join(sorted(_field_paths(base.to_dict())))
            raise ConfigError(f"{section}.{json.dumps(p)}", p,
                              f"is not a field of the scenario of any variant{did_you_mean(p, _field_paths(base.to_dict()))}"
                              f" (fields: {fields[:300]}...)")
    return tuple(out)


def _probe_value(d: Distribution):
    if d.kind == "choice":
        return d.a[0]
    return d.a


def _field_paths(data: Mapping, prefix: str = "") -> list[str]:
    out = []
    for k, v in data.items():
        p = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out += _field_paths(v, p + ".")
        else:
            out.append(p)
    return out


def enumerate_runs(spec: SweepSpec) -> list[Run]:
    """All runs, in index order: sample, then variant, then grid point."""
    runs = []
    index = 0
    for i in range(spec.n):
        sampled = spec.sample_values(i) if spec.samples else {}
        for v in spec.variants:
            for g, point in enumerate(_grid_points(spec.grid, v.grid_paths)):
                values = {p: sampled[p] for p in v.sample_paths} | point
                runs.append(Run(index, i, v.name, g, values))
                index += 1
    return runs


def expand_value_columns(values: Mapping[str, Any]) -> dict[str, Any]:
    """``{"initial.eta": [1, 2, 3]}`` -> ``{"initial.eta[0]": 1, ...}`` (scalars unchanged)."""
    out = {}
    for p, v in values.items():
        if isinstance(v, (list, tuple)):
            for j, x in enumerate(v):
                out[f"{p}[{j}]"] = x
        else:
            out[p] = v
    return out


__all__ = ["SweepSpec", "Run", "Variant", "Distribution", "load_sweep", "enumerate_runs",
           "expand_value_columns"]
