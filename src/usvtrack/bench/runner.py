"""``usvtrack bench`` and ``usvtrack tune``: the drivers.

``run_bench`` validates the suite and the filters, connects to Dask if asked (before anything is
written), tunes every controller with the same budget if asked (each tuning written as a set into
``DIR/tune/<controller>/<condition>/`` and reused when the same problem is asked again), runs the
suite as a sweep into the store ``DIR/runs.sqlite`` (crash-safe and resumable exactly like
``usvtrack sweep``), then writes the leaderboard (``DIR/leaderboard/``).

``run_tune`` tunes one controller over a scenario or a suite and writes ``best.toml``,
``history.csv``, ``convergence.png``, ``validation.md``/``.csv`` and ``tuning.json`` as a set.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..errors import ConfigError, StoreError, UsvtrackError, one_line
from ..io import OutputSet, atomic_path, dumps_toml, write_json, write_text
from ..scenario import Scenario, read_toml
from . import leaderboard as lb
from .score import Cell, TITLES, run_metrics, score_cells
from .suite import Entry, Suite, import_sources, load_suite, user_entries
from .tune import Evaluator, Param, Problem, apply, best, optimise, parameters

TUNE_DIR = "tune"
TUNE_FILES = ("best.toml", "history.csv", "convergence.png", "validation.md", "validation.csv", "tuning.json")
#: Rows of a logged path for the figures.
PATH_ROWS = 600


def _split_names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    return [s.strip() for s in text.split(",") if s.strip()]


def load_source(source: str | Path, *, what: str = "SUITE") -> Suite:
    """A suite file, or a scenario file as a suite of one task under one condition (the scenario as
    it is), its seeds drawn around the scenario's own initial state."""
    data = read_toml(source)
    if "task" in data or "condition" in data or "controller" in data and isinstance(data.get("controller"), list):
        return load_suite(source)
    try:
        sc = Scenario.from_dict(data)
    except ConfigError as err:
        raise type(err)(err.field, err.value, f"{err.allowed} [{source}]") from None
    d = sc.to_dict()
    suite = {"name": Path(source).stem, "description": f"the scenario {source}", "seed": 0,
             "base": {k: v for k, v in d.items() if k not in ("controller", "observer")},
             "task": [{"name": Path(source).stem, "t_end": sc.simulation.t_end, "transient": sc.metrics.after,
                       "initial": d["initial"]}],
             "condition": [{"name": "scenario"}],
             "controller": [{"name": sc.controller.kind, "controller": d["controller"], "observer": d["observer"]}]}
    return load_suite(suite)


# ---------------------------------------------------------------------------------------------
# Tuning


def make_problem(suite: Suite, entry: Entry, params: list[str] | None, bounds: dict | None,
                 conditions: list[tuple[str, dict]] | None = None, seeds: int | None = None) -> Problem:
    ps = parameters(entry, params, bounds if bounds else entry.bounds and {
        k: tuple(v) for k, v in entry.bounds.items()})
    n = seeds if seeds is not None else suite.tune.seeds
    return Problem(suite, entry, ps, list(conditions if conditions is not None else suite.conditions), range(n))


def tune_problem(problem: Problem, out: Path, *, budget: int, seed: int = 0, validation_seeds: int | None = None,
                 threads: int | None = None, client=None, quiet: bool = False, overwrite: bool = True,
                 label: str | None = None, shown: str | None = None) -> dict:
    """Tune, validate and write the outputs of one problem into ``out`` (as a set); return the
    summary (also ``tuning.json``)."""
    from ..progress import Progress

    entry, params = problem.entry, problem.params
    fingerprint = problem.fingerprint(budget, seed)
    n_val = problem.suite.tune.validation_seeds if validation_seeds is None else validation_seeds
    with OutputSet(out, owned=_tune_file, marker="tuning.json", overwrite=overwrite,
                   label=label or f"--out {out}", what="a tuning") as outputs:
        evaluator = Evaluator(problem, threads=threads, client=client, budget=budget)
        start = time.perf_counter()
        with Progress(budget, one_line(shown or f"tune {entry.name}"), "eval", quiet=quiet) as bar:
            history = optimise(evaluator, params, budget, seed=seed, sigma0=problem.suite.tune.sigma0,
                               progress=bar.to)
        wall = time.perf_counter() - start
        top = best(history)
        default = history[0]
        val_seeds = range(problem.seeds.stop, problem.seeds.stop + n_val)
        validation = []
        if n_val:
            runs = problem.runs(val_seeds)
            per = evaluator.metrics([None, top.values], runs)
            validation = [(r, d, t) for r, d, t in zip(runs, per[0], per[1])]
        summary = _summary(problem, history, top, default, validation, wall, budget, seed, fingerprint, val_seeds)
        write_text(outputs.path / "best.toml", _best_toml(problem, top, default, summary))
        write_text(outputs.path / "history.csv", _history_csv(params, history))
        with atomic_path(outputs.path / "convergence.png") as tmp:
            tmp.write_bytes(_convergence_png(history, entry.name))
        text, rows = _validation(problem, validation, default, top)
        write_text(outputs.path / "validation.md", text)
        write_text(outputs.path / "validation.csv", rows)
        write_json(outputs.path / "tuning.json", summary)
    return summary


def _tune_file(name: str) -> bool:
    return name in TUNE_FILES or name.endswith(".tmp")


def _summary(problem, history, top, default, validation, wall, budget, seed, fingerprint, val_seeds) -> dict:
    mean = lambda runs: float(np.mean([r["cost"] for r in runs])) if runs else math.nan  # noqa: E731
    val_default = mean([d for _, d, _ in validation])
    val_tuned = mean([t for _, _, t in validation])
    return {"fingerprint": fingerprint, "controller": problem.entry.name, "kind": problem.entry.kind,
            "params": {p.label: v for p, v in zip(problem.params, top.values)},
            "defaults": {p.label: v for p, v in zip(problem.params, default.values)},
            "changes": apply(problem.entry, problem.params, top.values),
            "bounds": {p.label: [p.low, p.high, "log" if p.log else "lin"] for p in problem.params},
            "cost_default": default.cost, "cost_tuned": top.cost, "best_evaluation": top.index,
            "evaluations": len(history), "budget": budget, "seed": seed, "wall_time_s": wall,
            "runs_per_evaluation": len(history[0].runs),
            "tasks": [t.name for t in problem.suite.tasks], "conditions": [c for c, _ in problem.conditions],
            "training_seeds": [problem.seeds.start, problem.seeds.stop],
            "validation_seeds": [val_seeds.start, val_seeds.stop],
            "validation_cost_default": val_default, "validation_cost_tuned": val_tuned}


def _best_toml(problem: Problem, top, default, summary) -> str:
    e = problem.entry
    changes = apply(e, problem.params, top.values)
    tables = {"controller": dict(e.controller), "observer": dict(e.observer)}
    for path, value in changes.items():
        section, option = path.split(".")
        tables[section][option] = value
    head = (f"# usvtrack tune: {e.name} ({', '.join(p.label for p in problem.params)}) over "
            f"{', '.join(summary['tasks'])} under {', '.join(summary['conditions'])}, "
            f"seeds {summary['training_seeds'][0]}-{summary['training_seeds'][1] - 1}, "
            f"{summary['evaluations']} evaluations.\n"
            f"# Cost J (docs/benchmark.md J1-J2): default {default.cost:.6g} m, tuned {top.cost:.6g} m; "
            f"held-out seeds: default {summary['validation_cost_default']:.6g} m, tuned "
            f"{summary['validation_cost_tuned']:.6g} m.\n"
            "# Paste the tables into a scenario file (a condition's controller.rate is not included).\n")
    if tables["observer"].get("kind", "none") == "none" and not any(p.section == "observer" for p in problem.params):
        tables.pop("observer")
    return head + dumps_toml(tables)


def _history_csv(params: list[Param], history) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["evaluation", "generation", "cost", "best_cost", *[p.label for p in params], "failed_runs",
                "mean_rms_error", "mean_saturated_fraction"])
    best_so_far = math.inf
    for h in history:
        best_so_far = min(best_so_far, h.cost)
        ok = [r for r in h.runs if r["ok"]]
        w.writerow([h.index, h.generation, repr(h.cost), repr(best_so_far), *[repr(v) for v in h.values],
                    sum(not r["ok"] for r in h.runs),
                    repr(float(np.mean([r["rms_error"] for r in ok]))) if ok else "",
                    repr(float(np.mean([r["saturated_fraction"] for r in ok]))) if ok else ""])
    return buf.getvalue()


def _convergence_png(history, name: str) -> bytes:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_axes([0.13, 0.14, 0.83, 0.76])
    costs = np.array([h.cost for h in history])
    ax.plot(np.arange(len(costs)), costs, ".", color="#1f77b4", ms=3, label="evaluation")
    ax.plot(np.arange(len(costs)), np.minimum.accumulate(costs), "-", color="#d62728", lw=1.6, label="best so far")
    ax.axhline(costs[0], color="k", ls=":", lw=1, label="default")
    if np.all(costs > 0):
        ax.set_yscale("log")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("cost J (m)")
    ax.set_title(f"tuning {name}", fontsize=10)
    ax.legend(fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    return buf.getvalue()


def _validation(problem: Problem, validation, default, top) -> tuple[str, str]:
    """validation.md and validation.csv: default vs tuned per condition and task, on the training
    seeds and on the held-out seeds."""
    def group(triples):
        out: dict = {}
        for key, d, t in triples:
            out.setdefault(key, ([], []))
            out[key][0].append(d)
            out[key][1].append(t)
        return out

    train = [((c, t.name), d, tu) for (c, t, j, _), d, tu in zip(problem.runs(), default.runs, top.runs)]
    held = [((c, t.name), d, tu) for (c, t, j, _), d, tu in validation]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["set", "condition", "task", "runs", "cost_default", "cost_tuned", "rms_error_default",
                "rms_error_tuned", "failed_default", "failed_tuned"])
    lines = [f"# Validation of the tuned {problem.entry.name}", "",
             "Cost J (m) and RMS pose error (m) of the default and the tuned parameters, per condition and "
             "task; training seeds and held-out seeds (initial states, noise and sea not used in tuning).", "",
             "| set | condition | task | cost default | cost tuned | RMS default | RMS tuned |",
             "|:---|:---|:---|---:|---:|---:|---:|"]
    mean = lambda runs, k: float(np.mean([r[k] for r in runs])) if runs and all(r["ok"] for r in runs) or k == "cost" else math.nan  # noqa: E731
    for name, triples in (("training", train), ("held-out", held)):
        for (c, t), (ds, ts) in group(triples).items():
            row = [name, c, t, len(ds), mean(ds, "cost"), mean(ts, "cost"), mean(ds, "rms_error"),
                   mean(ts, "rms_error"), sum(not r["ok"] for r in ds), sum(not r["ok"] for r in ts)]
            w.writerow([repr(v) if isinstance(v, float) else v for v in row])
            lines.append(f"| {name} | {c} | {t} | {row[4]:.4g} | {row[5]:.4g} | {row[6]:.4g} | {row[7]:.4g} |")
    for name, triples in (("training", train), ("held-out", held)):
        if triples:
            d = float(np.mean([x[1]["cost"] for x in triples]))
            t = float(np.mean([x[2]["cost"] for x in triples]))
            lines.append(f"\n**{name}**: mean cost {d:.4g} m (default) -> {t:.4g} m (tuned)")
    return "\n".join(lines) + "\n", buf.getvalue()


def run_tune(source, out: Path, *, controller: str, params: list[str] | None = None, bounds: dict | None = None,
             budget: int = 200, seeds: int | None = None, validation_seeds: int | None = None,
             tasks: list[str] | None = None, conditions: list[str] | None = None, seed: int = 0,
             workers: int | None = None, scheduler: str | None = None, scheduler_timeout: float = 10.0,
             overwrite: bool = False, quiet: bool = False) -> str:
    """``usvtrack tune``: validate everything, then tune and write the set; return a summary."""
    suite = load_source(source)
    suite = suite.select(tasks=tasks, conditions=conditions)
    entry = _tune_entry(suite, controller)
    problem = make_problem(suite, entry, params, bounds, seeds=seeds)
    if budget < 1:
        raise ConfigError("--budget", budget, "must be >= 1")
    OutputSet(out, owned=_tune_file, marker="tuning.json", overwrite=overwrite, label=f"--out {out}",
              what="a tuning").discard()          # check the directory before connecting or computing
    client = _client(scheduler, scheduler_timeout, [entry.source] if entry.source else [])
    try:
        s = tune_problem(problem, out, budget=budget, seed=seed, validation_seeds=validation_seeds,
                         threads=workers, client=client, quiet=quiet, overwrite=overwrite)
    finally:
        if client is not None:
            client.close()
    values = ", ".join(f"{k} = {v:.4g}" for k, v in s["params"].items())
    return (f"tuned {entry.name}: {values}\n  cost J: default {s['cost_default']:.4g} m -> tuned "
            f"{s['cost_tuned']:.4g} m ({s['evaluations']} evaluations of {s['runs_per_evaluation']} runs in "
            f"{s['wall_time_s']:.1f} s); held-out seeds: {s['validation_cost_default']:.4g} m -> "
            f"{s['validation_cost_tuned']:.4g} m\n  written to {out}/ (best.toml, history.csv, convergence.png, "
            "validation.md)")


def _tune_entry(suite: Suite, controller: str) -> Entry:
    if not isinstance(controller, str) or not controller.strip():
        raise ConfigError("--controller", controller, "names no controller")
    return user_entries([controller.strip()], suite)[0]


def _client(scheduler, timeout, sources: Sequence[str]):
    if scheduler is None:
        return None
    from ..sweep.runner import _connect

    client = _connect(scheduler, timeout)
    if sources:
        client.run(import_sources, list(sources))
    return client


# ---------------------------------------------------------------------------------------------
# The benchmark


def run_bench(source, out: Path, *, controllers: list[str] | None = None, tasks: list[str] | None = None,
              conditions: list[str] | None = None, seeds: int | None = None, tune: int | None = None,
              workers: int | None = None, scheduler: str | None = None, scheduler_timeout: float = 10.0,
              batch: int | None = None, quiet: bool = False) -> str:
    """``usvtrack bench``; return a summary."""
    from ..sweep.runner import run_spec
    from ..sweep.spec import load_sweep
    from ..sweep.store import StoreMismatchError

    suite = load_suite(source)
    entries = user_entries(controllers, suite) if controllers is not None else None
    suite = suite.select(tasks=tasks, conditions=conditions, seeds=seeds, controllers=entries)
    if tune is not None and tune < 1:
        raise ConfigError("--tune", tune, "must be >= 1 (evaluations per controller)")
    problems = _tuning_problems(suite) if tune else []
    out = Path(out)
    client = _client(scheduler, scheduler_timeout, [e.source for e in suite.entries if e.source])
    try:
        tuned, tuned_values = {}, {}
        for (entry_name, cond), problem in problems:
            target = out / TUNE_DIR / _safe(entry_name) / _safe(cond if cond else "all")
            summary = _reuse(target, problem.fingerprint(tune, 0))
            if summary is None:
                summary = tune_problem(problem, target, budget=tune, threads=workers, client=client,
                                       quiet=quiet, label=str(target), shown=f"tune {entry_name} | {cond or 'all'}")
            for c in ([cond] if cond else [c for c, _ in suite.conditions]):
                tuned[(entry_name, c)] = summary["changes"]
                tuned_values[(entry_name, c)] = summary["params"]
        sweep, names = suite.sweep_dict(tuned)
        spec = load_sweep(sweep)          # the loop policy ("auto") chooses per batch and structure
        try:
            text = run_spec(spec, out, client=client, workers=workers, quiet=quiet, batch=batch)
        except StoreMismatchError:
            raise StoreError(f"{out} holds the results of another benchmark (the suite, its selection with "
                             "--tasks/--conditions/--seeds/--controllers, or the tuned gains differ); the store "
                             "is left as it is: use a new --out directory, or rerun the command that made it") from None
        write_text(out / "suite.toml", "# The suite of this benchmark, as read.\n" + dumps_toml(suite.to_dict()))
        board = board_from_store(suite, out, names, tuned, tuned_values, threads=workers)
        files = lb.write(board, out)
    finally:
        if client is not None:
            client.close()
    top = ", ".join(f"{s.place}. {s.entry}" for s in board.overall[:5])
    return (f"{text}\n  leaderboard ({TITLES[suite.ranking.primary]}): {top}\n  written to "
            f"{files[0].parent}/ (leaderboard.md, leaderboard.html, leaderboard.csv, standings.csv)")


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _reuse(target: Path, fingerprint: str) -> dict | None:
    try:
        summary = json.loads((target / "tuning.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) and summary.get("fingerprint") == fingerprint else None


def _tuning_problems(suite: Suite) -> list[tuple[tuple[str, str], Problem]]:
    out = []
    for e in suite.entries:
        if suite.tune.per_condition:
            out += [((e.name, c), make_problem(suite, e, None, None, conditions=[(c, ch)])) for c, ch in suite.conditions]
        else:
            out.append(((e.name, ""), make_problem(suite, e, None, None)))
    return out


def board_from_store(suite: Suite, out: Path, names: dict, tuned: dict, tuned_values: dict, *,
                     threads: int | None = None):
    """Cells, standings and paths of a finished benchmark."""
    from ..sweep.store import Store

    tasks = {t.name: t for t in suite.tasks}
    weight = suite.heading_weight()
    o = suite.tune
    cells: dict = {}
    with Store(out) as store:
        for r in store.records():
            key = names.get(r.variant)
            if key is None:
                continue
            entry, cond, task, j = key
            t = tasks[task]
            dt = float(suite.compose(t, None, {})["simulation"]["dt"])
            m = run_metrics(r.metrics, r.status, after=t.transient, t_end=t.t_end, dt=dt, weight=weight,
                            threshold=suite.ranking.settling_threshold, effort_weight=o.effort_weight,
                            saturation_weight=o.saturation_weight, divergence_cost=o.divergence_cost)
            cells.setdefault((entry, cond, task), Cell(entry, cond, task)).runs.append(m)
    cell_list = list(cells.values())
    score_cells(cell_list, suite.ranking.primary)
    paths = trajectory_paths(suite, names, tuned, threads)
    setup = [[t.name, _describe(t), f"{t.t_end:g} s", f"{t.transient:g} s", str(suite.n_seeds)] for t in suite.tasks]
    notes = [f"{len(suite.entries)} controllers × {len(suite.conditions)} conditions × {len(suite.tasks)} tasks × "
             f"{suite.n_seeds} seeds = {sum(c.n for c in cell_list)} runs; "
             + ("every controller tuned with the same budget before ranking" if tuned else "default parameters")]
    return lb.build(f"Benchmark: {suite.name}", suite.description, suite.ranking.primary,
                    [e.name for e in suite.entries], [c for c, _ in suite.conditions], list(tasks), cell_list,
                    notes=notes, paths=paths, setup=setup, tuned=tuned_values)


def _describe(task) -> str:
    ref = task.changes.get("reference", {})
    return ", ".join(f"{k} = {v}" for k, v in ref.items()) if isinstance(ref, dict) else str(ref)


def trajectory_paths(suite: Suite, names: dict, tuned: dict, threads: int | None) -> dict:
    """(x, y) of seed 0 of every (controller, condition, task) that did not diverge, and of each
    task's reference."""
    from ..sim import simulate

    jobs = [(entry, cond, task) for entry, cond, task, j in names.values() if j == 0]
    entries = {e.name: e for e in suite.entries}
    tasks = {t.name: t for t in suite.tasks}
    conds = dict(suite.conditions)

    def one(job):
        entry, cond, task = job
        t = tasks[task]
        draw = suite.draw(t, 0, suite.nominal(t))
        data = suite.compose(t, entries[entry], conds[cond], tuned.get((entry, cond), {}), draw)
        sc = Scenario.from_dict(data)
        every = max(1, sc.simulation.n_steps // PATH_ROWS)
        sc = sc.updated({"simulation.log_every": every})
        try:
            res = simulate(sc)
        except UsvtrackError:
            return job, None, None
        ref = (res["x_d"], res["y_d"])
        return job, None if res.diverged else (res["x"], res["y"]), ref

    out = {}
    with ThreadPoolExecutor(max_workers=max(1, threads or 2)) as pool:
        for (entry, cond, task), path, ref in pool.map(one, jobs):
            if path is not None:
                out[(entry, cond, task)] = path
            if ref is not None:
                out[("reference", cond, task)] = ref
    return out


__all__ = ["run_bench", "run_tune", "load_source", "make_problem", "tune_problem", "board_from_store",
           "TUNE_FILES"]
