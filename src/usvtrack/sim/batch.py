"""Many runs at once: the same compiled loop over a batch of scenarios, in parallel threads.

``simulate_many`` groups scenarios that share their component kernels (controller, observer,
integrator) and runs each group through :func:`run_batch`, a ``prange`` over runs that calls the
single-run loop without logging. Each run is independent and deterministic, so results do not
depend on the number of threads. Only metrics come back (see :mod:`usvtrack.metrics`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numba
import numpy as np
from numba import prange, types

from .._jit import LAW_T, OBS_T, ZDOT_T, compiled, entry, float64, int64
from ..metrics import initial_error, summarize
from ..observe import NoObserver
from . import kernel as K
from .simulate import _divergence_message, prepare

if TYPE_CHECKING:
    from ..scenario import Scenario

vec, mat, cube = float64[::1], float64[:, ::1], float64[:, :, ::1]
ivec, imat = int64[::1], int64[:, ::1]


@entry(parallel=True)
def run_batch(X0, nzc, naux, n_steps, h, AB, c, MP, RP, DP, CP, OP, theta_index, law, zdot, obs,
              ACC, MPAR, max_state, status):
    """Run every row of ``X0`` to its ``n_steps`` (no log); write the accumulators ``ACC`` and
    ``status[r] = (code, step, state index)``."""
    R, nx = X0.shape
    s = c.shape[0]
    nzo = nx - 6 - nzc
    log = np.zeros((1, 1))
    for r in prange(R):
        xp = X0[r, 0:6].copy()
        z = X0[r, 6:6 + nzc].copy()
        zo = X0[r, 6 + nzc:nx].copy()
        code, step, bad, _ = K.run(
            xp, z, zo, 0, n_steps[r], n_steps[r], 0.0, h[r], AB, c, MP[r], RP[r], DP[r], CP[r],
            OP[r], theta_index, law, zdot, obs, log, 0, 0, ACC[r], MPAR[r], max_state[r],
            np.zeros((s, 6)), np.zeros((s, nzc)), np.zeros((s, nzo)), np.zeros(6), np.zeros(nzc),
            np.zeros(nzo), np.zeros(6), np.zeros(nzc), np.zeros(nzo), np.zeros(3), np.zeros(9),
            np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(naux), np.zeros(2))
        status[r, 0] = code
        status[r, 1] = step
        status[r, 2] = bad


BATCH_SIG = types.void(mat, int64, int64, ivec, vec, mat, vec, mat, cube, cube, mat, mat, int64, LAW_T,
                       ZDOT_T, OBS_T, mat, mat, vec, imat)


def batch_kernel():
    """The compiled :func:`run_batch`."""
    K.loop()
    return compiled(run_batch, BATCH_SIG, frozen=True)


def _structure(scenario: "Scenario"):
    """Scenarios with equal keys share one batch."""
    return (type(scenario.controller), type(scenario.observer), scenario.simulation.method,
            len(scenario.metrics.settling_thresholds), len(scenario.metrics.observer_thresholds))


def simulate_many(scenarios: Sequence["Scenario"], *, threads: int | None = None,
                  progress: Callable[[int], None] | None = None) -> list[dict]:
    """Metrics of every scenario (in order), computed in parallel batches.

    Parameters
    ----------
    scenarios : sequence of Scenario
    threads : int, optional
        Numba threads to use (default: all).
    progress : callable, optional
        Called with the number of runs finished after each group.

    Returns
    -------
    list of dict
        The metrics dictionary of each run, as :func:`usvtrack.simulate` gives, with ``status``,
        ``message``, ``steps`` and ``wall_time_s`` (the group's wall time shared equally).
    """
    if threads is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    groups: dict = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault(_structure(sc), []).append(i)
    out: list[dict | None] = [None] * len(scenarios)
    kernel = batch_kernel()
    for indices in groups.values():
        for i, metrics in zip(indices, _run_group([scenarios[i] for i in indices], kernel)):
            out[i] = metrics
        if progress is not None:
            progress(len(indices))
    return out  # type: ignore[return-value]


def _run_group(group: list["Scenario"], kernel) -> list[dict]:
    width = max(max(sc.reference.pack().shape[1], sc.disturbance.pack().shape[1]) for sc in group)
    preps = [prepare(sc, width=width) for sc in group]
    p0 = preps[0]
    R = len(preps)
    stack = lambda name: np.ascontiguousarray(np.stack([getattr(p, name) for p in preps]))  # noqa: E731
    X0, MP, RP, DP, CP, OP, MPAR = (stack(n) for n in ("x0", "mp", "rp", "dp", "cp", "op", "mpar"))
    ACC = np.ascontiguousarray(np.stack([sc.metrics.accumulator() for sc in group]))
    n_steps = np.array([p.n_steps for p in preps], dtype=np.int64)
    h = np.array([p.h for p in preps])
    max_state = np.array([sc.simulation.max_state for sc in group])
    status = np.zeros((R, 3), dtype=np.int64)
    law, zdot, obs = p0.functions
    AB, c = p0.tableau
    start = time.perf_counter()
    kernel(X0, p0.nzc, p0.naux, n_steps, h, AB, c, MP, RP, DP, CP, OP, p0.theta_index, law, zdot, obs, ACC,
           MPAR, max_state, status)
    wall = (time.perf_counter() - start) / R
    results = []
    for r, (sc, p) in enumerate(zip(group, preps)):
        code, step, bad = (int(v) for v in status[r])
        diverged = code != K.OK
        steps = step if diverged else p.n_steps
        message = _divergence_message(code, step, bad, p.state_labels, p.h, sc.simulation.max_state) if diverged else ""
        m = summarize(ACC[r], sc.metrics, p.h, observer=not isinstance(sc.observer, NoObserver),
                      diverged=diverged)
        m["initial_error"] = initial_error(sc)
        m |= {"diverged": diverged, "status": "diverged" if diverged else "ok", "message": message,
              "steps": int(steps), "wall_time_s": wall,
              "steps_per_second": steps / wall if wall > 0 else float("nan")}
        results.append(m)
    return results
