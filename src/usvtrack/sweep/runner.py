"""Execute a sweep: locally in parallel threads (the compiled batch kernel), or on a Dask cluster.

Work is cut into batches of runs; each batch is computed by :func:`compute_batch` (the same
function locally and on Dask workers) and written to the store in one transaction. Runs already
in the store are skipped, so rerunning an interrupted sweep resumes it.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..errors import UsvtrackError
from ..io import dumps_toml, write_text
from .export import write_exports
from .spec import SweepSpec, load_sweep
from .store import Record, Store

SWEEP_COPY_HEADER = ("# The sweep whose results are in this directory, self-contained (base scenario resolved\n"
                     "# inline). Written from {source}; `usvtrack sweep` with this file resumes it.\n")

#: Target wall time of one local batch (s): long enough to amortise the call, short enough for
#: Ctrl-C and checkpoints to be prompt.
BATCH_SECONDS = 3.0
#: Assumed per-thread speed used to size batches before anything is measured (run-steps/s).
NOMINAL_RATE = 1.5e6


def compute_batch(spec: SweepSpec, indices: list[int], threads: int | None = None) -> list[Record]:
    """Simulate the runs ``indices`` of ``spec``; invalid samples become ``error`` records."""
    from ..sim.batch import simulate_many

    records: list[Record | None] = []
    todo, scenarios = [], []
    for idx in indices:
        run = spec.runs[idx]
        try:
            sc = spec.scenario(run)
        except UsvtrackError as err:
            records.append(Record(run.index, run.sample, run.variant, run.grid, "error", str(err),
                                  run.values, {}, 0.0))
            continue
        todo.append(len(records))
        records.append(None)
        scenarios.append(sc)
    if scenarios:
        try:
            results = simulate_many(scenarios, threads=threads)
        except Exception as err:  # a failure of the whole batch is recorded, not fatal
            results = [{"status": "error", "message": f"{type(err).__name__}: {err}"}] * len(scenarios)
        for slot, sc, m in zip(todo, scenarios, results):
            run = spec.runs[indices[slot]]
            status = m.get("status", "error")
            metrics = {k: v for k, v in m.items() if k not in ("status", "message")}
            records[slot] = Record(run.index, run.sample, run.variant, run.grid, status,
                                   m.get("message", ""), run.values, metrics,
                                   float(m.get("wall_time_s", 0.0)))
    return records  # type: ignore[return-value]


def _batches(spec: SweepSpec, todo: list[int], threads: int, size: int | None) -> list[list[int]]:
    if size is None:
        steps = max(v.base.simulation.n_steps for v in spec.variants)
        size = int(BATCH_SECONDS * NOMINAL_RATE * threads / steps)
        size = max(threads, min(size, 512))
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def run_sweep(path, out: Path, *, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, batch: int | None = None) -> str:
    """Run (or resume) the sweep file ``path`` into directory ``out``; return a summary."""
    spec = load_sweep(path)
    out = Path(out)
    client = _connect(scheduler) if scheduler else None   # before anything is written
    try:
        return _run(spec, out, client, workers, quiet, batch)
    finally:
        if client is not None:
            client.close()


def _run(spec: SweepSpec, out: Path, client, workers, quiet, batch) -> str:
    from ..progress import Progress

    info = {"name": spec.name, "description": spec.description, "n_runs": len(spec.runs),
            "fields": list(spec.fields), "variants": [v.name for v in spec.variants],
            "seed": spec.seed, "n": spec.n,
            "sweep_file": str(Path(spec.path).resolve()) if spec.path else ""}
    with Store(out, spec.fingerprint(), info=info) as store:
        write_text(out / "sweep.toml", SWEEP_COPY_HEADER.format(source=spec.path or "a dictionary")
                   + dumps_toml(spec.to_dict()))
        done = store.done()
        todo = [r.index for r in spec.runs if r.index not in done]
        threads = workers or os.cpu_count() or 1
        start = time.perf_counter()
        steps = 0
        with Progress(len(spec.runs), spec.name, "run", quiet=quiet) as bar:
            bar.to(len(done))
            try:
                if client is not None:
                    steps = _run_dask(spec, todo, store, bar, client, workers, batch)
                else:
                    for chunk in _batches(spec, todo, threads, batch):
                        records = compute_batch(spec, chunk, threads)
                        store.add(records)
                        steps += sum(r.metrics.get("steps", 0) for r in records)
                        bar.add(len(chunk))
            except KeyboardInterrupt:
                n = len(store.done())
                print(f"usvtrack: sweep interrupted: {n} of {len(spec.runs)} runs are recorded in {out}; "
                      f"rerun the same command to resume", flush=True)
                raise
        wall = time.perf_counter() - start
        meta = store.meta()
        total_wall = float(meta.get("wall_time_s", 0.0)) + wall
        with store.db:
            store._set_meta({"wall_time_s": total_wall, "last_session_s": wall,
                             "last_session_run_steps_per_s": steps / wall if wall > 0 else None})
        paths = write_exports(store, out)
        counts = store.count()
    rate = f", {steps / wall:.3g} run-steps/s" if todo and wall > 0 else ""
    status = ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "diverged", "error"))
    return (f"{spec.name}: {sum(counts.values())} of {len(spec.runs)} runs recorded ({status}); "
            f"{len(todo)} computed in {wall:.1f} s{rate}\n  results: "
            + ", ".join(str(p) for p in paths) + f"\n  report: usvtrack report {out}")


def _connect(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise UsvtrackError("--scheduler needs Dask: pip install 'usvtrack[dask]'") from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as err:
        raise UsvtrackError(f"--scheduler {address}: cannot connect ({err})") from None


def _run_dask(spec, todo, store, bar, client, workers, batch) -> int:
    from distributed import as_completed

    steps = 0
    nthreads = sum(client.nthreads().values()) or 1
    size = batch or max(1, min(64, len(todo) // (4 * nthreads) or 1))
    queue = iter([todo[i:i + size] for i in range(0, len(todo), size)])
    spec_future = client.scatter(spec, broadcast=True)
    pending = as_completed()
    submit = lambda chunk: pending.add(client.submit(compute_batch, spec_future, chunk, 1, pure=False))  # noqa: E731
    for _ in range(workers or 2 * nthreads):
        chunk = next(queue, None)
        if chunk is not None:
            submit(chunk)
    try:
        for fut in pending:
            records = fut.result()
            store.add(records)
            steps += sum(r.metrics.get("steps", 0) for r in records)
            bar.add(len(records))
            chunk = next(queue, None)
            if chunk is not None:
                submit(chunk)
    except BaseException:
        client.cancel(list(pending.futures))
        raise
    return steps
