"""Tuning a controller's parameters over the tasks of a suite (or a scenario) with the batch kernel.

The cost of a parameter vector is the mean of the run costs J (docs/benchmark.md J1-J2) over the
training runs (tasks x conditions x the first seeds); the optimiser is CMA-ES (Hansen's ``cma``
package, docs/benchmark.md "Tuning") in the unit cube of the parameters' bounds, log-scaled unless
a bound says ``lin``; one parameter is tuned by bounded Brent (``scipy.optimize.minimize_scalar``),
which CMA-ES does not do. The default parameters are the first evaluation, so the best cost found
is never above the default's. Each generation is one batch of runs (threads of the compiled batch
kernel, or Dask tasks); every evaluation is deterministic, so the result does not depend on the
threads or workers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, UsvtrackError, did_you_mean
from ..scenario import Scenario
from .score import run_metrics
from .suite import Entry, Suite

#: The parameters ``bench --tune`` tunes per controller kind (gains and time constants; the
#: exponents and switching widths of the sliding-mode laws keep the paper's values).
DEFAULT_PARAMS = {
    "pd": ("kp", "kd"),
    "pid": ("kp", "ki", "kd"),
    "backstepping": ("Lambda", "kp", "kd"),
    "super_twisting": ("Lambda", "k1", "k2"),
    "ismc": ("lambda0", "epsilon", "k_f"),
    "fitsmc": ("lambda0", "epsilon", "k_f"),
    "ftc_fttcs": ("kappa1", "kappa2", "c1", "c3"),
    "ptc_fttcs": ("Td2", "xi_d"),
}
#: Bounds that differ from the rule [default / 10, default * 10] (log-scaled).
DEFAULT_BOUNDS = {
    ("ptc_fttcs", "Td2"): (0.02, 5.0, "log"),
    ("ptc_fttcs", "xi_d"): (0.001, 1.0, "log"),
    ("ismc", "lambda0"): (0.1, 10.0, "log"),
    ("fitsmc", "lambda0"): (0.1, 10.0, "log"),
}
_PARAM = re.compile(r"(?:(controller|observer)\.)?([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d)\])?")


@dataclass(frozen=True)
class Param:
    """One tuned parameter: a controller (or ``observer.``) option, or one element ``name[i]`` of a
    per-axis option (the other elements keep their value); a whole per-axis option takes one value
    on every axis."""

    label: str
    section: str
    option: str
    index: int | None
    low: float
    high: float
    log: bool
    default: float

    def value(self, u: float) -> float:
        """The parameter at ``u`` in [0, 1] (J3)."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def unit(self, x: float) -> float:
        """The inverse of :meth:`value`."""
        if self.log:
            return (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)


def _current(entry: Entry, section: str):
    """The component (resolved, with defaults) of the entry's controller or observer table."""
    from ..control import CONTROLLERS
    from ..observe import OBSERVERS

    reg = CONTROLLERS if section == "controller" else OBSERVERS
    return reg.build(dict(entry.controller if section == "controller" else entry.observer))


def default_params(entry: Entry) -> tuple[str, ...]:
    """What ``bench --tune`` tunes for an entry: its own ``tune.params``, a class's ``tuning``
    attribute (user controllers), or :data:`DEFAULT_PARAMS`."""
    from ..control import CONTROLLERS

    if entry.params:
        return entry.params
    cls = CONTROLLERS.get(entry.kind)
    own = getattr(cls, "tuning", None)
    if own:
        return tuple(own)
    if entry.kind in DEFAULT_PARAMS:
        return DEFAULT_PARAMS[entry.kind]
    raise ConfigError("--params", None, f"controller {entry.name!r} (kind {entry.kind!r}) has no default "
                      "parameters to tune: give --params (or tune.params in the suite)")


def parameters(entry: Entry, names: Sequence[str] | None = None, bounds: Mapping | None = None) -> list[Param]:
    """The tuned parameters of ``entry`` (``names``: ``--params``; ``bounds``: name -> (low, high[,
    "lin" | "log"])), validated: each an option of the controller (or ``observer.X``) with a positive
    number as value; bounds with 0 < low < high (log) or low < high (lin). One-line errors."""
    names = list(names) if names else list(default_params(entry))
    bounds = dict(bounds or {})
    out: list[Param] = []
    seen = set()
    for name in names:
        m = _PARAM.fullmatch(name.strip()) if isinstance(name, str) else None
        if m is None:
            raise ConfigError("--params", name, "must be an option name, name[i] (one axis) or observer.name")
        section, option, index = m.group(1) or "controller", m.group(2), m.group(3)
        component = _current(entry, section)
        fields = {f.name: f for f in dataclasses.fields(component)}
        tunable = [n for n, f in fields.items() if _numeric(getattr(component, n))]
        if option not in fields:
            raise ConfigError("--params", name, f"is not an option of {section} {component.kind!r}"
                              f"{did_you_mean(option, tunable)} (numeric options: {', '.join(tunable)})")
        value = getattr(component, option)
        if not _numeric(value):
            raise ConfigError("--params", name, f"is not a numeric option of {component.kind!r} (value {value!r}; "
                              f"numeric options: {', '.join(tunable)})")
        if isinstance(value, tuple):
            if index is not None and int(index) >= len(value):
                raise ConfigError("--params", name, f"index out of range ({option} has {len(value)} values)")
            default = float(value[int(index)] if index is not None else np.mean(value))
        else:
            if index is not None:
                raise ConfigError("--params", name, f"{option} is a single number: drop [{index}]")
            default = float(value)
        label = name.strip()
        key = (section, option, index)
        if key in seen or (section, option, None) in seen or (index is None and any(
                s == section and o == option for s, o, _ in seen)):
            raise ConfigError("--params", name, "is tuned twice (a whole option and one of its axes, or twice)")
        seen.add(key)
        spec = bounds.pop(label, None)
        if spec is None:
            spec = DEFAULT_BOUNDS.get((component.kind, option))
        low, high, log = _bounds(label, spec, default)
        meta = fields[option].metadata
        for k, op in (("gt", float.__gt__), ("ge", float.__ge__), ("lt", float.__lt__), ("le", float.__le__)):
            bound = meta.get(k)
            for v in (low, high):
                if bound is not None and not op(float(v), float(bound)):
                    raise ConfigError("--bounds", f"{label}={low:g}:{high:g}",
                                      f"{option} must be {dict(gt='>', ge='>=', lt='<', le='<=')[k]} {bound:g}")
        out.append(Param(label, section, option, int(index) if index is not None else None, low, high, log,
                         min(max(default, low), high)))
    if bounds:
        extra = next(iter(bounds))
        raise ConfigError("--bounds", extra, f"names no tuned parameter (tuned: {', '.join(p.label for p in out)})")
    if not out:
        raise ConfigError("--params", "", "names no parameter")
    return out


def _numeric(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, float):
        return True
    return isinstance(value, tuple) and bool(value) and all(isinstance(v, float) for v in value)


def _bounds(label: str, spec, default: float) -> tuple[float, float, bool]:
    if spec is None:
        if not default > 0 or not math.isfinite(default):
            raise ConfigError("--bounds", label, f"is required for {label} (its default {default:g} is not > 0, "
                              "so no default range [default/10, default*10] exists)")
        return default / 10.0, default * 10.0, True
    low, high, *scale = spec
    scale = scale[0] if scale else "log"
    if scale not in ("log", "lin"):
        raise ConfigError("--bounds", f"{label}={low}:{high}:{scale}", "the scale must be log or lin")
    try:
        low, high = float(low), float(high)
    except (TypeError, ValueError):
        raise ConfigError("--bounds", f"{label}={low}:{high}", "low and high must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise ConfigError("--bounds", f"{label}={low:g}:{high:g}", "must have finite low < high")
    if scale == "log" and low <= 0:
        raise ConfigError("--bounds", f"{label}={low:g}:{high:g}", "log-scaled bounds need low > 0 (or add :lin)")
    return low, high, scale == "log"


def parse_bounds(text: str | None) -> dict:
    """``--bounds kp=0.1:10,Td2=0.05:2:lin`` -> {"kp": (0.1, 10.0, "log"), ...}."""
    out = {}
    if text is None:
        return out
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        name, eq, rest = item.partition("=")
        parts = rest.split(":")
        if not eq or not name.strip() or len(parts) not in (2, 3):
            raise ConfigError("--bounds", item, "must be name=low:high or name=low:high:lin (comma-separated)")
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise ConfigError("--bounds", item, "low and high must be numbers") from None
        out[name.strip()] = (low, high, parts[2] if len(parts) == 3 else "log")
    return out


def apply(entry: Entry, params: Sequence[Param], values: Sequence[float]) -> dict:
    """Dotted-path changes setting ``values`` (one per parameter) on the entry's tables."""
    out: dict = {}
    for p, v in zip(params, values):
        path = f"{p.section}.{p.option}"
        if p.index is None:
            current = getattr(_current(entry, p.section), p.option)
            out[path] = [float(v)] * len(current) if isinstance(current, tuple) else float(v)
        else:
            current = list(out.get(path) or getattr(_current(entry, p.section), p.option))
            current[p.index] = float(v)
            out[path] = current
    return out


# ---------------------------------------------------------------------------------------------
# The tuning problem


@dataclass
class Problem:
    """The runs of one tuning: an entry on (condition, task, seed) triples of a suite."""

    suite: Suite
    entry: Entry
    params: list[Param]
    conditions: list[tuple[str, dict]]
    seeds: range

    def runs(self, seeds: range | None = None) -> list[tuple[str, object, int, dict]]:
        s = self.suite
        seeds = self.seeds if seeds is None else seeds
        out = []
        for cname, cchanges in self.conditions:
            for t in s.tasks:
                nominal = s.nominal(t)
                for j in seeds:
                    out.append((cname, t, j, {"condition": cchanges, "seed": s.draw(t, j, nominal)}))
        return out

    def scenario(self, run, values: Sequence[float] | None) -> dict:
        cname, task, j, parts = run
        tuned = apply(self.entry, self.params, values) if values is not None else {}
        return self.suite.compose(task, self.entry, parts["condition"], tuned, parts["seed"])

    def fingerprint(self, budget: int, seed: int) -> str:
        canon = {"suite": self.suite.data, "base": self.suite.base, "entry": dataclasses.asdict(self.entry),
                 "params": [dataclasses.asdict(p) for p in self.params],
                 "conditions": [list(c) for c in self.conditions], "tasks": [t.name for t in self.suite.tasks],
                 "seeds": [self.seeds.start, self.seeds.stop], "budget": budget, "seed": seed,
                 "options": dataclasses.asdict(self.suite.tune), "weight": self.suite.heading_weight()}
        return hashlib.sha256(json.dumps(canon, sort_keys=True, default=str).encode()).hexdigest()


def run_costs(problem: Problem, runs: list, results: list[dict]) -> list[dict]:
    """The benchmark metrics (with the cost J) of each run."""
    s = problem.suite
    o = s.tune
    out = []
    for (cname, task, j, parts), m in zip(runs, results):
        dt = float(s.compose(task, None, {})["simulation"]["dt"])
        out.append(run_metrics(m, m.get("status", "error"), after=task.transient, t_end=task.t_end, dt=dt,
                               weight=s.heading_weight(), threshold=s.ranking.settling_threshold,
                               effort_weight=o.effort_weight, saturation_weight=o.saturation_weight,
                               divergence_cost=o.divergence_cost))
    return out


class Evaluator:
    """Costs of parameter vectors, one batch of runs per call: local threads or Dask. ``budget``:
    the evaluations to come, so that the loop policy ("auto") compiles the specialised loop when
    the whole tuning repays it (:func:`usvtrack.sim.batch.simulate_many`'s ``repeats``)."""

    def __init__(self, problem: Problem, *, threads: int | None = None, client=None, budget: int = 1):
        self.problem, self.threads, self.client, self.budget = problem, threads, client, budget
        self.runs = problem.runs()

    def metrics(self, candidates: list[Sequence[float] | None], runs: list | None = None) -> list[list[dict]]:
        """Per candidate (values, or None for the defaults), the metrics of each run (of the
        tuning's runs: one of about ``budget / len(candidates)`` such batches; other ``runs``, as for
        validation: once)."""
        repeats = math.ceil(self.budget / max(1, len(candidates))) if runs is None else 1
        runs = self.runs if runs is None else runs
        dicts = [self.problem.scenario(r, c) for c in candidates for r in runs]
        results = simulate_dicts(dicts, threads=self.threads, client=self.client, repeats=repeats)
        n = len(runs)
        return [run_costs(self.problem, runs, results[i * n:(i + 1) * n]) for i in range(len(candidates))]

    def costs(self, candidates: list[Sequence[float] | None]) -> tuple[list[float], list[list[dict]]]:
        per = self.metrics(candidates)
        return [float(np.mean([r["cost"] for r in runs])) for runs in per], per


def simulate_dicts(dicts: list[dict], *, threads: int | None = None, client=None, repeats: int = 1) -> list[dict]:
    """Metrics of scenario dictionaries; an invalid one gives an ``error`` result (cost J_div · 2).
    ``repeats``: batches like this one still to come (:func:`usvtrack.sim.batch.simulate_many`)."""
    if client is not None:
        futures = client.map(_simulate_chunk, _split(dicts, max(1, sum(client.nthreads().values()))),
                             repeats=repeats, pure=False)
        return [m for chunk in client.gather(futures) for m in chunk]
    return _simulate_chunk(dicts, threads, repeats)


def _split(items: list, parts: int) -> list[list]:
    size = max(1, math.ceil(len(items) / parts))
    return [items[i:i + size] for i in range(0, len(items), size)]


def _simulate_chunk(dicts: list[dict], threads: int | None = None, repeats: int = 1) -> list[dict]:
    from .. import preflight
    from ..sim.batch import simulate_many

    out: list[dict | None] = [None] * len(dicts)
    good, scenarios = [], []
    for i, d in enumerate(dicts):
        try:
            sc = Scenario.from_dict(d)
            preflight.check_scenario(sc)
        except UsvtrackError as err:
            out[i] = {"status": "error", "message": str(err), "steps": 0}
            continue
        good.append(i)
        scenarios.append(sc)
    if scenarios:
        for i, m in zip(good, simulate_many(scenarios, threads=threads, repeats=repeats)):
            out[i] = m
    return out  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------
# The optimiser


@dataclass
class Evaluation:
    index: int
    generation: int
    values: list[float]
    cost: float
    runs: list[dict]


def optimise(evaluator: Evaluator, params: list[Param], budget: int, *, seed: int = 0, sigma0: float = 0.3,
             progress: Callable[[int], None] | None = None) -> list[Evaluation]:
    """Up to ``budget`` evaluations: the defaults first, then CMA-ES generations (Brent for one
    parameter) in the unit cube; returns every evaluation in order."""
    history: list[Evaluation] = []

    def evaluate(us: list[np.ndarray], generation: int, exact: list[list[float]] | None = None) -> list[float]:
        values = exact or [[p.value(u) for p, u in zip(params, x)] for x in us]
        costs, per = evaluator.costs(values)
        for v, c, runs in zip(values, costs, per):
            history.append(Evaluation(len(history), generation, v, c, runs))
        if progress is not None:
            progress(len(history))
        return costs

    x0 = np.array([p.unit(p.default) for p in params])
    evaluate([x0], 0, [[p.default for p in params]])     # the defaults exactly, not via the cube
    if budget <= 1:
        return history
    if len(params) == 1:
        _brent(evaluate, budget - 1)
        return history
    import cma

    opts = {"bounds": [0.0, 1.0], "seed": int(seed) % (2**32 - 1) + 1, "verbose": -9}
    es = cma.CMAEvolutionStrategy(x0.tolist(), sigma0, opts)
    generation = 1
    while len(history) < budget:
        xs = es.ask()
        room = budget - len(history)
        if room < len(xs):                 # the last, partial generation: evaluated, not told
            evaluate([np.asarray(x) for x in xs[:room]], generation)
            break
        es.tell(xs, evaluate([np.asarray(x) for x in xs], generation))
        generation += 1
    return history


def _brent(evaluate, budget: int):
    from scipy.optimize import minimize_scalar

    count = [0]

    def f(u):
        if count[0] >= budget:
            raise _Budget()
        count[0] += 1
        return evaluate([np.array([u])], count[0])[0]

    try:
        minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"maxiter": budget, "xatol": 1e-6})
    except _Budget:
        pass


class _Budget(Exception):
    pass


def best(history: list[Evaluation]) -> Evaluation:
    """The evaluation with the lowest cost (the first of equals)."""
    return min(history, key=lambda e: (e.cost, e.index))


__all__ = ["DEFAULT_PARAMS", "DEFAULT_BOUNDS", "Param", "parameters", "parse_bounds", "apply", "Problem",
           "Evaluator", "optimise", "best", "simulate_dicts", "default_params"]
