"""Benchmark suites: tasks x conditions x seeds x controllers, expanded into a sweep.

A suite file (docs/benchmark.md, "Suite files") names a base scenario, **tasks** (a reference with
its horizon and transient window), **conditions** (scenario changes: actuators, control rate,
sensors, environment), **seeds** (initial states drawn per task around the reference's start, and
the seeds of the sensor noise and the sea) and **controllers** (a controller table, an observer
table, what ``bench --tune`` tunes). Every run is one scenario: the base, then the task, then the
controller, then the condition (which may set ``controller.rate``), then the tuned gains, then the
seed's initial state and noise seeds. The runs are the variants of one sweep
(:mod:`usvtrack.sweep`), so they share its store, resumption, batches and Dask execution.

Seed ``j`` of task ``T`` draws from ``default_rng(SeedSequence(seed, spawn_key=(key(T), j)))``,
``key(T)`` a hash of the task's name: it does not depend on which tasks, seeds, conditions or
controllers are selected, and every controller and condition sees the same initial state, noise and
sea (paired comparisons).
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import importlib.util
import math
import numbers
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import is_number
from ..errors import ConfigError, UsvtrackError, did_you_mean
from ..scenario import SECTIONS, Scenario, apply_changes, check_keys, load_validated, read_toml

TOP_KEYS = ("name", "description", "base", "seed", "seeds", "task", "condition", "controller",
            "ranking", "tune")
TASK_KEYS = ("name", "t_end", "transient", "spread", "initial")
ENTRY_KEYS = ("name", "controller", "observer", "class", "tune")
#: Metrics a suite can rank by (docs/benchmark.md K1-K4).
PRIMARY = ("rms_error", "max_error", "iae", "itae", "cost")
MAX_NAME = 64
_NAME = re.compile(r"[^/|\n\t\\]+")
#: Seeds are drawn below 2**63 (TOML integers).
SEED_BITS = 63


@dataclass(frozen=True)
class Spread:
    """Half-widths of the uniform offsets of the initial state from the nominal one."""

    eta: tuple[float, float, float] = (0.5, 0.5, 0.2)      # m, m, rad
    nu: tuple[float, float, float] = (0.05, 0.05, 0.02)    # m/s, m/s, rad/s


@dataclass(frozen=True)
class Task:
    """A tracking task: scenario changes (the reference, any table), horizon and transient window."""

    name: str
    changes: dict
    t_end: float
    transient: float
    spread: Spread
    initial: dict | None = None         # the nominal initial state, else the reference's start


@dataclass(frozen=True)
class Entry:
    """A controller of the suite: its tables and what ``bench --tune`` tunes."""

    name: str
    controller: dict
    observer: dict
    params: tuple[str, ...] = ()         # empty: the defaults of :mod:`usvtrack.bench.tune`
    bounds: dict = field(default_factory=dict)
    source: str = ""                    # a user class: "module:Class" or "path.py:Class"

    @property
    def kind(self) -> str:
        return str(self.controller.get("kind", ""))


@dataclass(frozen=True)
class Ranking:
    """How runs are scored and ranked (docs/benchmark.md K1-K7)."""

    primary: str = "rms_error"
    heading_weight: float | None = None   # m/rad; None: half the vessel's length overall
    settling_threshold: float = 0.1


@dataclass(frozen=True)
class TuneOptions:
    """The tuning cost (docs/benchmark.md J1-J3) and defaults of ``bench --tune``."""

    effort_weight: float = 0.01          # m/N²
    saturation_weight: float = 0.02      # m
    divergence_cost: float = 100.0       # m
    per_condition: bool = True
    seeds: int = 1                       # training seeds per task
    validation_seeds: int = 2
    sigma0: float = 0.3                  # CMA-ES initial step, in log-bounds units (fraction)


@dataclass
class Suite:
    """A validated suite (see the module docstring)."""

    path: Path | None
    name: str
    description: str
    seed: int
    base: dict
    tasks: tuple[Task, ...]
    conditions: tuple[tuple[str, dict], ...]
    entries: tuple[Entry, ...]
    n_seeds: int
    ranking: Ranking = field(default_factory=Ranking)
    tune: TuneOptions = field(default_factory=TuneOptions)
    data: dict = field(default_factory=dict, repr=False)   # the file as read

    # -- selection ------------------------------------------------------------------------

    def select(self, *, tasks: Sequence[str] | None = None, conditions: Sequence[str] | None = None,
               seeds: int | None = None, controllers: Sequence[Entry] | None = None) -> "Suite":
        """The part of the suite named by the filters (``--tasks``, ``--conditions``, ``--seeds``
        (the first N), ``--controllers``); unknown names are one-line errors."""
        out = copy.copy(self)
        if tasks is not None:
            out.tasks = tuple(_pick(self.tasks, tasks, "--tasks", "task", lambda t: t.name))
        if conditions is not None:
            out.conditions = tuple(_pick(self.conditions, conditions, "--conditions", "condition",
                                         lambda c: c[0]))
        if seeds is not None:
            if not isinstance(seeds, numbers.Integral) or isinstance(seeds, bool) or seeds < 1:
                raise ConfigError("--seeds", seeds, "must be an integer >= 1")
            out.n_seeds = int(seeds)
        if controllers is not None:
            out.entries = tuple(controllers)
        return out

    def entry(self, name: str) -> Entry:
        for e in self.entries:
            if e.name == name:
                return e
        raise ConfigError("--controller", name, f"is not a controller of the suite{did_you_mean(name, [e.name for e in self.entries])}"
                          f" (controllers: {', '.join(e.name for e in self.entries)})")

    # -- runs -----------------------------------------------------------------------------

    def heading_weight(self) -> float:
        """ℓ (m/rad) of the pose error (K1): the suite's, else half the vessel's length overall."""
        if self.ranking.heading_weight is not None:
            return self.ranking.heading_weight
        vessel = Scenario.from_dict({**self.base, "reference": {"kind": "constant"},
                                     "controller": {"kind": "pd"}}).vessel
        return 0.5 * vessel.geometry().length

    def draw(self, task: Task, j: int, nominal: tuple[np.ndarray, np.ndarray]) -> dict:
        """Initial state and noise seeds of seed ``j`` of ``task`` (see the module docstring)."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(task_key(task.name), j)))
        eta0, nu0 = nominal
        eta = eta0 + rng.uniform(-1.0, 1.0, 3) * np.asarray(task.spread.eta)
        nu = nu0 + rng.uniform(-1.0, 1.0, 3) * np.asarray(task.spread.nu)
        sensors, environment = (int(v) for v in rng.integers(0, 2**31, 2))
        return {"initial": {"eta": eta.tolist(), "nu": nu.tolist()}, "sensors": {"seed": sensors},
                "environment": {"seed": environment}}

    def nominal(self, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """(eta0, nu0): the task's ``initial`` table, else the reference's start eta_d(0) and
        nu_d(0) = R^T(psi_d(0)) eta_d_dot(0) (E13)."""
        from ..model import body_velocity

        sc = self.task_scenario(task)
        if task.initial is not None:
            return np.asarray(sc.initial.eta, float), np.asarray(sc.initial.nu, float)
        eta, deta, _ = sc.reference.evaluate([0.0])
        return eta[0], body_velocity(eta[0, 2], deta[0])

    def task_scenario(self, task: Task, condition: dict | None = None, entry: Entry | None = None) -> Scenario:
        return Scenario.from_dict(self.compose(task, entry, condition or {}))

    def compose(self, task: Task, entry: Entry | None, condition: dict, tuned: Mapping | None = None,
                seed: dict | None = None) -> dict:
        """The scenario dictionary of one run: base, task, controller, condition, tuned gains, seed."""
        data = copy.deepcopy(self.base)
        layers = [task.changes]
        if entry is not None:
            layers.append({"controller": entry.controller, "observer": entry.observer})
        layers += [condition, dict(tuned or {}), seed or {}]
        for layer in layers:
            data = apply_changes(data, layer)
        return data

    def runs(self, tuned: Mapping[tuple[str, str], Mapping] | None = None) -> list[tuple[str, str, str, int, dict]]:
        """Every run as (entry, condition, task, seed, changes), entry-major (runs of one controller
        and condition share their compiled structure and go into one batch)."""
        tuned = tuned or {}
        nominal = {t.name: self.nominal(t) for t in self.tasks}
        draws = {(t.name, j): self.draw(t, j, nominal[t.name]) for t in self.tasks for j in range(self.n_seeds)}
        out = []
        for e in self.entries:
            for cname, cchanges in self.conditions:
                gains = tuned.get((e.name, cname), {})
                for t in self.tasks:
                    for j in range(self.n_seeds):
                        data = self.compose(t, e, cchanges, gains, draws[(t.name, j)])
                        out.append((e.name, cname, t.name, j, changes_from(self.base, data)))
        return out

    def sweep_dict(self, tuned: Mapping | None = None) -> tuple[dict, dict[str, tuple[str, str, str, int]]]:
        """The suite as a sweep dictionary (every run a variant, no conditions of the sweep's own:
        tuned gains may differ per condition) and the map from variant name to (entry, condition,
        task, seed)."""
        variants, names = [], {}
        for entry, cond, task, j, changes in self.runs(tuned):
            name = variant_name(entry, cond, task, j)
            names[name] = (entry, cond, task, j)
            variants.append({"name": name, **changes})
        sweep = {"name": f"bench {self.name}", "description": self.description, "seed": self.seed,
                 "base": self.base, "seeds": "fixed", "variant": variants}
        return sweep, names

    def to_dict(self) -> dict:
        """The suite file as read (for DIR/suite.toml)."""
        return copy.deepcopy(self.data)


def variant_name(entry: str, condition: str, task: str, seed: int) -> str:
    return f"{entry}/{condition}/{task}/{seed}"


def task_key(name: str) -> int:
    """A stable 63-bit key of a task name (the spawn key of its seeds)."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "big") >> 1


def changes_from(base: dict, data: dict) -> dict:
    """Changes that turn scenario dictionary ``base`` into ``data`` under
    :func:`usvtrack.scenario.apply_changes`: a whole table where the component's kind changes, the
    dotted paths of the changed values elsewhere."""
    from ..config import Registry

    out: dict = {}
    for section, table in data.items():
        old = base.get(section)
        reg = SECTIONS.get(section)
        if (not isinstance(table, dict) or not isinstance(old, dict)
                or (isinstance(reg, Registry) and table.get(reg.kind_key) != old.get(reg.kind_key))):
            if table != old:
                out[section] = copy.deepcopy(table)
            continue
        _diff(old, table, section, out)
    return out


def _diff(old: dict, new: dict, prefix: str, out: dict):
    for key, value in new.items():
        path = f"{prefix}.{key}"
        if isinstance(value, dict) and isinstance(old.get(key), dict):
            _diff(old[key], value, path, out)
        elif key not in old or old[key] != value:
            out[path] = copy.deepcopy(value)


def _pick(items, names: Sequence[str], flag: str, what: str, key) -> list:
    known = {key(i): i for i in items}
    out = []
    if not names:
        raise ConfigError(flag, "", f"names no {what} (e.g. {flag} {next(iter(known), 'name')})")
    for n in names:
        if n not in known:
            raise ConfigError(flag, n, f"unknown {what}{did_you_mean(n, known)} ({what}s: {', '.join(known)})")
        if known[n] not in out:
            out.append(known[n])
    return out


# ---------------------------------------------------------------------------------------------
# Loading


def load_suite(source: str | Path | Mapping) -> Suite:
    """Read and validate a suite file (or dictionary); every mistake is a one-line ConfigError."""
    return load_validated(source, "load_suite", _load)


def _table(data: Mapping, key: str, where: str = "") -> dict:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}{key}", value, "must be a table")
    return dict(value)


def _number(where: str, value, *, gt: float | None = None, ge: float | None = None) -> float:
    if not is_number(value) or not math.isfinite(float(value)):
        raise ConfigError(where, value, "must be a finite number")
    value = float(value)
    if gt is not None and not value > gt:
        raise ConfigError(where, value, f"must be > {gt:g}")
    if ge is not None and not value >= ge:
        raise ConfigError(where, value, f"must be >= {ge:g}")
    return value


def _integer(where: str, value, low: int = 0, high: int | None = None) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < low or (high is not None and value >= high):
        bound = f" and < {high}" if high is not None else ""
        raise ConfigError(where, value, f"must be an integer >= {low}{bound}")
    return int(value)


def _vec3(where: str, value, *, ge: float = 0.0) -> tuple[float, float, float]:
    items = [value] * 3 if is_number(value) else value
    if not isinstance(items, (list, tuple)) or len(items) != 3:
        raise ConfigError(where, value, "must be a number or a list of 3 numbers")
    return tuple(_number(f"{where}[{i}]", v, ge=ge) for i, v in enumerate(items))  # type: ignore[return-value]


def _keys(table: Mapping, allowed: Sequence[str], where: str):
    for key in table:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}" if where else key, table[key],
                              f"unknown key{did_you_mean(key, allowed)} (keys: {', '.join(allowed)})")


def _name(where: str, value) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value) or len(value) > MAX_NAME or value != value.strip():
        raise ConfigError(where, value, f"must be a name of 1-{MAX_NAME} characters without '/', '|', "
                          "'\\\\', tabs, newlines or surrounding spaces")
    return value


def _named(data: Mapping, key: str) -> list[tuple[int, dict]]:
    table = data.get(key)
    if not isinstance(table, list) or not table or not all(isinstance(t, Mapping) for t in table):
        raise ConfigError(key, table, f"must be a non-empty array of [[{key}]] tables")
    return list(enumerate(dict(t) for t in table))


def _unique(names: list[str], key: str):
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            raise ConfigError(f"{key}[{i}].name", n, f"is used by another {key}")
        seen.add(n)


def _load(data: dict, path: Path | None) -> Suite:
    check_keys(data)
    _keys(data, TOP_KEYS, "")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ConfigError(key, data[key], "must be a string")
    seed = _integer("seed", data.get("seed", 0), 0, 2**SEED_BITS)
    base = _base(data.get("base", {}), path)
    seeds = _table(data, "seeds")
    _keys(seeds, ("n", "eta", "nu"), "seeds")
    n_seeds = _integer("seeds.n", seeds.get("n", 5), 1, 10**6)
    spread = Spread(_vec3("seeds.eta", seeds.get("eta", Spread.eta)), _vec3("seeds.nu", seeds.get("nu", Spread.nu)))
    tasks = tuple(_task(i, t, base, spread) for i, t in _named(data, "task"))
    _unique([t.name for t in tasks], "task")
    conditions = tuple(_condition(i, c, base, tasks[0]) for i, c in _named(data, "condition"))
    _unique([c[0] for c in conditions], "condition")
    entries = tuple(_entry(i, e, path) for i, e in _named(data, "controller"))
    _unique([e.name for e in entries], "controller")
    ranking = _ranking(_table(data, "ranking"))
    thresholds = list(base["metrics"]["settling_thresholds"])
    if f"{ranking.settling_threshold:g}" not in {f"{v:g}" for v in thresholds}:
        base["metrics"]["settling_thresholds"] = [*thresholds, ranking.settling_threshold]
    suite = Suite(path, data.get("name", path.stem if path else "suite"), data.get("description", ""), seed,
                  base, tasks, conditions, entries, n_seeds, ranking,
                  _tune_options(_table(data, "tune")), copy.deepcopy(data))
    for i, e in enumerate(entries):           # every controller works in every condition
        for name, changes in conditions:
            try:
                Scenario.from_dict(suite.compose(tasks[0], e, changes))
            except ConfigError as err:
                err = err.within(f"controller[{i}]")
                raise type(err)(err.field, err.value, f"{err.allowed} (under condition {name!r})") from None
    return suite


def _base(base, path: Path | None) -> dict:
    if isinstance(base, str):
        base_path = (path.parent if path else Path.cwd()) / base
        try:
            base = read_toml(base_path)
        except UsvtrackError as err:
            raise ConfigError("base", base, str(err)) from None
    if not isinstance(base, Mapping):
        raise ConfigError("base", base, "must be a scenario file path or a [base] table")
    base = dict(base)
    probe = {"reference": {"kind": "constant"}, "controller": {"kind": "pd"}, **base}
    try:
        return Scenario.from_dict(probe).to_dict()
    except ConfigError as err:
        raise err.within("base") from None


def _task(i: int, table: dict, base: dict, spread: Spread) -> Task:
    where = f"task[{i}]"
    name = _name(f"{where}.name", table.get("name", f"task{i}"))
    if "t_end" not in table:
        raise ConfigError(f"{where}.t_end", None, "is required: the task's horizon (s)")
    t_end = _number(f"{where}.t_end", table["t_end"], gt=0.0)
    transient = _number(f"{where}.transient", table.get("transient", 0.0), ge=0.0)
    if transient >= t_end:
        raise ConfigError(f"{where}.transient", transient, f"must be < t_end = {t_end:g} s")
    own = {k: v for k, v in table.items() if k not in TASK_KEYS}
    for key in own:
        if key not in SECTIONS:
            raise ConfigError(f"{where}.{key}", own[key], f"unknown key{did_you_mean(key, [*TASK_KEYS, *SECTIONS])} "
                              f"(keys: {', '.join(TASK_KEYS)}, or a scenario table)")
    if "reference" not in own and "reference" not in base:
        raise ConfigError(f"{where}.reference", None, "is required: the task's reference table")
    sp = table.get("spread", {})
    if not isinstance(sp, Mapping):
        raise ConfigError(f"{where}.spread", sp, "must be a table with eta, nu")
    _keys(sp, ("eta", "nu"), f"{where}.spread")
    spread = Spread(_vec3(f"{where}.spread.eta", sp.get("eta", spread.eta)),
                    _vec3(f"{where}.spread.nu", sp.get("nu", spread.nu)))
    initial = table.get("initial")
    if initial is not None and not isinstance(initial, Mapping):
        raise ConfigError(f"{where}.initial", initial, "must be a table with eta, nu")
    changes = {**own, "simulation": {**dict(own.get("simulation", {})), "t_end": t_end},
               "metrics": {**dict(own.get("metrics", {})), "after": transient}}
    if initial is not None:
        changes["initial"] = dict(initial)
    task = Task(name, changes, t_end, transient, spread, dict(initial) if initial is not None else None)
    try:
        Scenario.from_dict(apply_changes(apply_changes(base, {"controller": {"kind": "pd"}}), changes))
    except ConfigError as err:
        raise err.within(where) from None
    return task


def _condition(i: int, table: dict, base: dict, task: Task) -> tuple[str, dict]:
    where = f"condition[{i}]"
    name = _name(f"{where}.name", table.get("name", f"condition{i}"))
    changes = {k: v for k, v in table.items() if k != "name"}
    for key in changes:
        if key.split(".")[0] not in SECTIONS:
            raise ConfigError(f"{where}.{key}", changes[key], f"unknown key{did_you_mean(key, SECTIONS)} "
                              "(a condition holds scenario tables or dotted field paths)")
    return name, changes


def _entry(i: int, table: dict, path: Path | None) -> Entry:
    where = f"controller[{i}]"
    _keys(table, ENTRY_KEYS, where)
    source = table.get("class", "")
    if source:
        if not isinstance(source, str):
            raise ConfigError(f"{where}.class", source, "must be 'module:Class' or 'path.py:Class'")
        cls = load_class(source, base=path.parent if path else None, where=f"{where}.class")
        controller = dict(table.get("controller", {}))
        controller.setdefault("kind", cls.kind)
        if controller["kind"] != cls.kind:
            raise ConfigError(f"{where}.controller.kind", controller["kind"], f"must be {cls.kind!r}, the kind of {source}")
        default_name = cls.kind
    else:
        controller = table.get("controller")
        if not isinstance(controller, Mapping) or "kind" not in controller:
            raise ConfigError(f"{where}.controller", controller, "is required: a table with kind = ...")
        controller = dict(controller)
        default_name = str(controller["kind"])
    name = _name(f"{where}.name", table.get("name", default_name))
    observer = table.get("observer", {"kind": "none"})
    if not isinstance(observer, Mapping):
        raise ConfigError(f"{where}.observer", observer, "must be a table with kind = ...")
    tune = table.get("tune", {})
    if not isinstance(tune, Mapping):
        raise ConfigError(f"{where}.tune", tune, "must be a table with params, bounds")
    _keys(tune, ("params", "bounds"), f"{where}.tune")
    params = tune.get("params", [])
    if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
        raise ConfigError(f"{where}.tune.params", params, "must be a list of option names")
    bounds = tune.get("bounds", {})
    if not isinstance(bounds, Mapping):
        raise ConfigError(f"{where}.tune.bounds", bounds, "must be a table of name = [low, high]")
    entry = Entry(name, controller, dict(observer), tuple(params), dict(bounds),
                  str(_resolve_source(source, path)) if source else "")
    if params or bounds:
        from .tune import parameters

        try:
            parameters(entry, list(params) or None, {k: _bound_pair(f"{where}.tune.bounds.{k}", v) for k, v in bounds.items()})
        except ConfigError as err:
            raise err.within(f"{where}.tune") from None
    return entry


def _bound_pair(where: str, value):
    if isinstance(value, list) and len(value) in (2, 3):
        return value
    raise ConfigError(where, value, "must be [low, high] or [low, high, \"lin\"]")


def _ranking(table: dict) -> Ranking:
    _keys(table, ("primary", "heading_weight", "settling_threshold"), "ranking")
    primary = table.get("primary", Ranking.primary)
    if primary not in PRIMARY:
        raise ConfigError("ranking.primary", primary, f"must be one of {', '.join(PRIMARY)}{did_you_mean(primary, PRIMARY)}")
    weight = table.get("heading_weight", "auto")
    weight = None if weight == "auto" else _number("ranking.heading_weight", weight, ge=0.0)
    settle = _number("ranking.settling_threshold", table.get("settling_threshold", Ranking.settling_threshold), gt=0.0)
    return Ranking(primary, weight, settle)


def _tune_options(table: dict) -> TuneOptions:
    names = ("effort_weight", "saturation_weight", "divergence_cost", "per_condition", "seeds",
             "validation_seeds", "sigma0")
    _keys(table, names, "tune")
    d = TuneOptions()
    per = table.get("per_condition", d.per_condition)
    if not isinstance(per, bool):
        raise ConfigError("tune.per_condition", per, "must be true or false")
    return TuneOptions(
        _number("tune.effort_weight", table.get("effort_weight", d.effort_weight), ge=0.0),
        _number("tune.saturation_weight", table.get("saturation_weight", d.saturation_weight), ge=0.0),
        _number("tune.divergence_cost", table.get("divergence_cost", d.divergence_cost), gt=0.0),
        per, _integer("tune.seeds", table.get("seeds", d.seeds), 1, 10**6),
        _integer("tune.validation_seeds", table.get("validation_seeds", d.validation_seeds), 0, 10**6),
        _number("tune.sigma0", table.get("sigma0", d.sigma0), gt=0.0))


# ---------------------------------------------------------------------------------------------
# User controller classes


def _resolve_source(source: str, path: Path | None) -> str:
    """A ``path.py:Class`` source relative to the suite file made absolute."""
    file, sep, cls = source.rpartition(":")
    if sep and file.endswith(".py") and path is not None and not Path(file).is_absolute():
        return f"{(path.parent / file).resolve()}:{cls}"
    return source


def load_class(source: str, *, base: Path | None = None, where: str = "--controllers"):
    """The controller class named by ``module:Class`` or ``path/to/file.py:Class`` (imported, and
    registered as a controller kind if it is not yet); one-line errors otherwise."""
    from ..control import CONTROLLERS, Controller

    module_name, sep, cls_name = source.rpartition(":")
    if not sep or not module_name or not cls_name.isidentifier():
        raise ConfigError(where, source, "must be 'module:Class' or 'path/to/file.py:Class'")
    try:
        if module_name.endswith(".py"):
            file = Path(module_name)
            if base is not None and not file.is_absolute():
                file = base / file
            module = _import_file(file, where, source)
        else:
            module = importlib.import_module(module_name)
    except UsvtrackError:
        raise
    except Exception as err:  # noqa: BLE001 - any failure of the user's module is theirs: one line
        raise ConfigError(where, source, f"cannot be imported ({type(err).__name__}: {err})") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        names = [n for n in dir(module) if not n.startswith("_")]
        raise ConfigError(where, source, f"{module_name} has no {cls_name!r}{did_you_mean(cls_name, names)}")
    if not isinstance(cls, type) or not issubclass(cls, Controller) or not cls.kind or cls.law is None:
        raise ConfigError(where, source, "is not a controller class (a usvtrack.control.Controller "
                          "subclass with a kind and a law)")
    if cls.kind not in CONTROLLERS:
        CONTROLLERS.register(cls)
    elif CONTROLLERS.get(cls.kind) is not cls:
        raise ConfigError(where, source, f"its kind {cls.kind!r} is already the kind of "
                          f"{CONTROLLERS.get(cls.kind).__module__}.{CONTROLLERS.get(cls.kind).__name__}")
    return cls


def _import_file(file: Path, where: str, source: str):
    if not file.is_file():
        raise ConfigError(where, source, f"{file}: no such file")
    resolved = file.resolve()
    name = "usvtrack_user_" + hashlib.sha256(str(resolved).encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, resolved)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    _without_disk_cache(module)
    return module


def _without_disk_cache(module) -> None:
    """Compile the module's own Numba functions without the disk cache.

    Numba keys a cached function by its file and name, but the cached code names the module it
    was compiled in: an entry written under this loader's module name would make the file fail
    when it is later run as a script (``ModuleNotFoundError: usvtrack_user_...``), and an entry
    written by the script (``__main__``) would be read here under the wrong module. The law is
    compiled afresh in each process instead (a few seconds); the loops that call it are cached
    as usual."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    for value in vars(module).values():
        if isinstance(value, Dispatcher) and getattr(value.py_func, "__module__", None) == module.__name__:
            value._cache = NullCache()


def user_entries(items: Sequence[str], suite: Suite) -> list[Entry]:
    """The controllers named by ``--controllers``: entries of the suite (by name or kind) and user
    classes (``module:Class``, ``path.py:Class``) with the observer their law needs."""
    from ..control import CONTROLLERS

    out: list[Entry] = []
    for item in items:
        hits = [e for e in suite.entries if e.name == item] or [e for e in suite.entries if e.kind == item]
        if hits:
            out += [e for e in hits if e not in out]
            continue
        if ":" in item:                       # module:Class or path.py:Class
            cls = load_class(item)
            module, _, name = item.rpartition(":")
            source = f"{Path(module).resolve()}:{name}" if module.endswith(".py") else item
        elif item in CONTROLLERS:
            cls, source = CONTROLLERS.get(item), ""
        else:
            known = [e.name for e in suite.entries] + list(CONTROLLERS.kinds())
            raise ConfigError("--controllers", item, f"is not a controller of the suite, a kind, or "
                              f"module:Class / file.py:Class{did_you_mean(item, known)}")
        observer = {"kind": "ptc_smo"} if cls().needs_estimate() else {"kind": "none"}
        out.append(Entry(_name("--controllers", cls.kind), {"kind": cls.kind}, observer, source=source))
    if not out:
        raise ConfigError("--controllers", ",".join(items), "names no controller")
    names = [e.name for e in out]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError("--controllers", n, "is named twice")
    return out


def import_sources(sources: Sequence[str]) -> None:
    """Import user controller classes (on a Dask worker, before runs are unpickled)."""
    for s in sources:
        load_class(s)


__all__ = ["Suite", "Task", "Entry", "Spread", "Ranking", "TuneOptions", "load_suite", "load_class",
           "user_entries", "variant_name", "task_key", "import_sources", "replace"]
