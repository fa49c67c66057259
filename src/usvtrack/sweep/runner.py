"""Execute a sweep: locally in parallel threads (the compiled batch kernel), or on a Dask cluster.

Work is cut into batches of runs; each batch is computed by :func:`compute_batch` (the same
function locally and on Dask workers) and written to the store in one transaction. Runs already
in the store are skipped, so rerunning an interrupted sweep resumes it.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from .. import preflight
from ..errors import OutputError, UsvtrackError, UsvtrackTypeError, one_line
from ..io import dumps_toml, is_disk_full, output_path, write_text
from .export import write_exports
from .spec import SweepSpec, load_sweep
from .store import DB_NAME, LOCK_NAME, Record, Store

SWEEP_COPY_HEADER = ("# The sweep whose results are in this directory, self-contained (base scenario resolved\n"
                     "# inline). Written from {source}; `usvtrack sweep` with this file resumes it.\n")
#: Files a sweep writes into its directory.
OUTPUTS = (DB_NAME, LOCK_NAME, "sweep.toml", "runs.csv", "runs.parquet")

#: Target wall time of one local batch (s): long enough to amortise the call, short enough for
#: Ctrl-C and checkpoints to be prompt.
BATCH_SECONDS = 3.0
#: Assumed per-thread speed used to size batches before anything is measured (run-steps/s).
NOMINAL_RATE = 1.5e6
#: Run indices read from the store at a time when looking for the runs still to do.
WINDOW = 1 << 16


def compute_batch(spec: SweepSpec, indices: list[int], threads: int | None = None,
                  repeats: int = 1) -> list[Record]:
    """Simulate the runs ``indices`` of ``spec``; invalid samples become ``error`` records.
    ``repeats``: how many batches like this one the sweep still runs here, so that ``"auto"``
    weighs compiling a faster loop against the sweep's work, not one batch's (batches are sized
    to seconds: :data:`BATCH_SECONDS`; :func:`usvtrack.sim.batch.simulate_many`)."""
    from ..sim.batch import simulate_many

    records: list[Record | None] = []
    todo, scenarios = [], []
    for idx in indices:
        run = spec.runs[idx]
        try:
            sc = spec.scenario(run)
            preflight.check_scenario(sc)      # arrays sized by options (the delay's queue) fit
        except UsvtrackError as err:
            records.append(Record(run.index, run.sample, run.variant, run.grid, "error", str(err),
                                  run.values, {}, 0.0))
            continue
        todo.append(len(records))
        records.append(None)
        scenarios.append(sc)
    if scenarios:
        try:
            results = simulate_many(scenarios, threads=threads, loop=spec.loop, repeats=repeats)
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


def _batches_left(spec: SweepSpec, runs_left: int, size: int, workers: int = 1) -> int:
    """Batches of ``size`` runs like one of a variant's that each of ``workers`` still runs (the
    ``repeats`` of :func:`compute_batch`; a variant is taken to be one structure), at least 1."""
    per_variant = runs_left // len(spec.variants)
    return max(1, -(-per_variant // (size * max(1, workers))))


def _missing(store: Store, total: int) -> Iterator[int]:
    """The indices not yet in the store, in order, read window by window (constant memory)."""
    start = 0
    while start < total:
        stop = min(total, start + WINDOW)
        done = store.done_between(start, stop)
        for i in range(start, stop):
            if i not in done:
                yield i
        start = stop


def _chunks(indices: Iterable[int], size: int) -> Iterator[list[int]]:
    chunk = []
    for i in indices:
        chunk.append(i)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def _by_structure(indices: Iterable[int], per_sample: int) -> Iterator[int]:
    """The indices window by window, each window ordered by the run's place within its sample
    (variant, condition, grid point), then by sample: consecutive runs then share their compiled
    components, so a batch is one group of the batch kernel whose ``prange`` keeps every thread
    busy. (The enumeration is sample-major, so index order would give each batch one run per
    variant.) Results do not depend on the order: every run is keyed by its index."""
    window: list[int] = []
    for i in indices:
        window.append(i)
        if len(window) == WINDOW:
            yield from sorted(window, key=lambda j: (j % per_sample, j))
            window = []
    yield from sorted(window, key=lambda j: (j % per_sample, j))


def _batches(spec: SweepSpec, todo: Iterable[int], threads: int, size: int | None) -> Iterator[list[int]]:
    if size is None:
        steps = max(v.base.simulation.n_steps for v in spec.variants)
        size = int(BATCH_SECONDS * NOMINAL_RATE * threads / steps)
        size = max(threads, min(size, 512))
    return _chunks(_by_structure(todo, spec.runs.per_sample), size)


def run_sweep(path, out: Path, *, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, batch: int | None = None, scheduler_timeout: float = 10.0,
              repair: bool = False) -> str:
    """Run (or resume) the sweep file ``path`` into directory ``out``; return a summary.

    ``scheduler``: a Dask scheduler address (tried for ``scheduler_timeout`` seconds; a refused
    connection fails at once). ``repair``: see :class:`~usvtrack.sweep.store.Store`.
    """
    spec = load_sweep(path)
    out = output_path(out, f"--out {out!r}")
    same_copy = _check_inputs(spec, out)
    client = _connect(scheduler, scheduler_timeout) if scheduler is not None else None   # before writing
    try:
        return _run(spec, out, client, workers, quiet, batch, repair, same_copy)
    finally:
        if client is not None:
            client.close()


def run_spec(spec: SweepSpec, out: Path, *, client=None, workers: int | None = None, quiet: bool = False,
             batch: int | None = None, repair: bool = False) -> str:
    """Run (or resume) an already loaded sweep into ``out``, on the Dask ``client`` if given (the
    caller connects and closes it); return a summary. Used by ``usvtrack bench``."""
    out = output_path(out, f"--out {out!r}")
    return _run(spec, out, client, workers, quiet, batch, repair, _check_inputs(spec, out))


def _check_inputs(spec: SweepSpec, out: Path) -> bool:
    """Refuse a sweep whose file would be overwritten by an output; return whether the sweep file
    is ``out/sweep.toml`` itself (then it is not rewritten)."""
    if spec.path is None:
        return False
    same = False
    for name in OUTPUTS:
        target = out / name
        try:
            hit = target.exists() and os.path.samefile(spec.path, target)
        except OSError:
            hit = False
        if hit and name != "sweep.toml":
            raise OutputError(f"--out {out}: the sweep file {spec.path} is the output {name}; move it "
                              "or choose another directory")
        same = same or hit
    return same


def _run(spec: SweepSpec, out: Path, client, workers, quiet, batch, repair, same_copy) -> str:
    from ..progress import Progress

    total = spec.runs.total
    info = {"name": spec.name, "description": spec.description, "n_runs": total,
            "fields": list(spec.fields), "variants": [v.name for v in spec.variants],
            "seed": spec.seed, "n": spec.n,
            "sweep_file": str(Path(spec.path).resolve()) if spec.path else ""}
    shown = one_line(spec.name)
    with Store(out, spec.fingerprint(), info=info, repair=repair) as store:
        if not same_copy:
            _write(out / "sweep.toml", lambda target: write_text(target, SWEEP_COPY_HEADER.format(
                source=spec.path or "a dictionary") + dumps_toml(spec.to_dict())))
        done = store.count_done()
        threads = workers or os.cpu_count() or 1
        start = time.perf_counter()
        steps = computed = 0
        with Progress(total, shown, "run", quiet=quiet) as bar:
            bar.to(done)
            try:
                if client is not None:
                    steps, computed = _run_dask(spec, _missing(store, total), total - done, store, bar, client,
                                                workers, batch)
                else:
                    for chunk in _batches(spec, _missing(store, total), threads, batch):
                        records = compute_batch(spec, chunk, threads,
                                                _batches_left(spec, total - done - computed, len(chunk)))
                        store.add(records)
                        steps += sum(r.metrics.get("steps", 0) for r in records)
                        computed += len(chunk)
                        bar.add(len(chunk))
            except KeyboardInterrupt:
                n = store.count_done()
                print(f"usvtrack: sweep interrupted: {n} of {total} runs are recorded in {out}; "
                      f"rerun the same command to resume", file=sys.stderr, flush=True)
                raise
        wall = time.perf_counter() - start
        meta = store.meta()
        total_wall = float(meta.get("wall_time_s", 0.0) or 0.0) + wall
        store.set_meta({"wall_time_s": total_wall, "last_session_s": wall,
                        "last_session_run_steps_per_s": steps / wall if wall > 0 else None})
        paths = _write(out / "runs.csv", lambda target: write_exports(store, out))
        counts = store.count()
    rate = f", {steps / wall:.3g} run-steps/s" if computed and wall > 0 else ""
    status = ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "diverged", "error"))
    return (f"{shown}: {sum(counts.values())} of {total} runs recorded ({status}); "
            f"{computed} computed in {wall:.1f} s{rate}\n  results: "
            + ", ".join(str(p) for p in paths) + f"\n  report: usvtrack report {out}")


def _write(target: Path, write):
    """``write(target)``, with a full disk or an unwritable file as one-line errors (the store
    keeps every recorded run)."""
    try:
        return write(target)
    except OSError as err:
        what = "disk full" if is_disk_full(err) else f"cannot write ({err.strerror or err})"
        raise OutputError(f"{target}: {what}; every recorded run is kept in {target.parent / DB_NAME}: "
                          "free some space (or fix the permissions) and rerun the same command") from None


def _connect(address, timeout: float = 10.0):
    if not isinstance(address, str):
        raise UsvtrackTypeError(f"scheduler = {address!r}: must be an address such as tcp://host:8786")
    address = address.strip()
    if not address:
        raise UsvtrackError("--scheduler '': names no scheduler; give an address such as tcp://host:8786, "
                            "or leave the option out to run locally")
    _probe(address, timeout)   # first: a refused connection fails without importing Dask
    try:
        from distributed import Client
    except ImportError:
        raise UsvtrackError("--scheduler needs Dask: pip install 'usvtrack[dask]'") from None
    try:
        return Client(address, timeout=f"{timeout}s")
    except Exception as err:  # noqa: BLE001 - any failure to connect is the address's or the network's
        raise UsvtrackError(f"--scheduler {address}: cannot connect within {timeout:g} s "
                            f"({type(err).__name__}: {err})") from None


def _probe(address: str, timeout: float):
    """Fail at once when nothing listens at a TCP address (Dask itself retries until its timeout)."""
    scheme, sep, rest = address.rpartition("://")
    if sep and scheme not in ("tcp", "tls"):
        return
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsvtrackError(f"--scheduler {address}: not an address such as tcp://host:8786")
    try:
        with socket.create_connection((host, int(port)), timeout=min(timeout, 2.0)):
            pass
    except ConnectionRefusedError:
        raise UsvtrackError(f"--scheduler {address}: connection refused (no scheduler listens on "
                            f"{host}:{port})") from None
    except socket.gaierror as err:
        raise UsvtrackError(f"--scheduler {address}: unknown host {host!r} ({err.strerror})") from None
    except OSError:   # a timeout or an unreachable network: let Dask try for the whole timeout
        pass


def _run_dask(spec, todo, remaining, store, bar, client, workers, batch) -> tuple[int, int]:
    from distributed import as_completed

    steps = computed = 0
    nthreads = sum(client.nthreads().values()) or 1
    size = batch or max(1, min(64, remaining // (4 * nthreads) or 1))
    queue = _chunks(_by_structure(todo, spec.runs.per_sample), size)
    spec_future = client.scatter(spec, broadcast=True)
    pending = as_completed()
    per_worker = _batches_left(spec, remaining, size, len(client.nthreads()))
    submit = lambda chunk: pending.add(client.submit(compute_batch, spec_future, chunk, 1, per_worker,  # noqa: E731
                                                     pure=False))
    for _ in range(workers or 2 * nthreads):
        chunk = next(queue, None)
        if chunk is not None:
            submit(chunk)
    try:
        for fut in pending:
            try:
                records = fut.result()
            except Exception as err:  # noqa: BLE001 - a lost worker or connection, not a wrong sweep
                raise UsvtrackError(f"a Dask task failed ({type(err).__name__}: {err}); every finished "
                                    "batch is recorded: rerun the same command to resume") from None
            store.add(records)
            steps += sum(r.metrics.get("steps", 0) for r in records)
            computed += len(records)
            bar.add(len(records))
            chunk = next(queue, None)
            if chunk is not None:
                submit(chunk)
    except BaseException:
        client.cancel(list(pending.futures))
        raise
    return steps, computed
