"""Many runs at once: the same compiled loop over a batch of scenarios, in parallel threads.

``simulate_many`` prepares every scenario, groups those that share their component kernels and
array layout, and runs each group through :func:`run_batch`, a ``prange`` over runs that calls the
single-run loop without logging (or, with ``loop="lanes"``, groups of continuous runs through the
lock-step lanes of :mod:`usvtrack.sim.lanes`). Each run is independent and deterministic, so
results do not depend on the number of threads or on how runs are grouped. Only metrics come back
(see :mod:`usvtrack.metrics`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numba
import numpy as np
from numba import prange, types

from .. import environment as env_mod
from .. import signals
from .._jit import (ADOT_T, ALLOC_T, EST_T, FORCES_T, HYDRO_T, LAW_T, MATRICES_T, OBS_T, OSTEP_T,
                    ZDOT_T, compiled, entry, float64, int64, kernel, python)
from . import kernel as K
from .simulate import Prepared, _divergence_message, finish_metrics, prepare

if TYPE_CHECKING:
    from ..scenario import Scenario

vec, mat, cube = float64[::1], float64[:, ::1], float64[:, :, ::1]
ivec, imat = int64[::1], int64[:, ::1]


@kernel(allocates=True)
def work(stages, I):
    """The work arrays of :func:`kernel.run` for one run (as :func:`kernel.work_arrays`)."""
    nzc, nzo, nxa, naux, ncmd = I[K.I_NZC], I[K.I_NZO], I[K.I_NXA], I[K.I_NAUX], I[K.I_NCMD]
    z = np.zeros
    W = (z(6), z(nxa), z(nzc), z(nzo), z(6), z(nxa), z(nzc), z(nzo), z(3), z(3), z(9), z(3), z(3),
         z(3), z(naux), z(2), z(18), z(env_mod.OUT_SIZE), z(nzo), z(6), z(ncmd), z(3))
    KW = (z((stages, 6)), z((stages, nxa)), z((stages, nzc)), z((stages, nzo)))
    return W, KW


@entry(parallel=True)
def run_batch(S, n_steps, h, AB, c, P, Q, I, max_state, ACC, status,
              hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep):
    """Run every run r (row r of each array of ``S``, ``P``, ``Q``) to its ``n_steps[r]`` without
    logging; write the accumulators ``ACC[r]`` and ``status[r] = (code, step, state index)``."""
    R = n_steps.shape[0]
    s = c.shape[0]
    log = np.zeros((1, 1))
    for r in prange(R):
        Sr = (S[0][r].copy(), S[1][r].copy(), S[2][r].copy(), S[3][r].copy(), S[4][r].copy(),
              S[5][r].copy(), S[6][r].copy(), S[7][r].copy(), S[8][r].copy(), S[9][r].copy(),
              S[10][r].copy(), S[11][r].copy(), S[12][r].copy(), S[13][r].copy(), S[14][r].copy())
        Pr = (P[0][r].copy(), P[1][r], P[2][r], P[3][r], P[4][r], P[5][r], P[6][r], P[7][r])
        Qr = (Q[0][r], Q[1][r])
        W, KW = work(s, I)
        acc = ACC[r].copy()          # not written in place: neighbouring rows share cache lines
        code, step, bad, _ = K.run(Sr, 0, n_steps[r], n_steps[r], 0.0, h[r], AB, c, Pr, Qr, I,
                                   max_state[r], log, 0, acc, W, KW, hydro, matrices, allocate,
                                   adot, forces, estimate, law, zdot, obs, ostep)
        ACC[r] = acc
        status[r, 0] = code
        status[r, 1] = step
        status[r, 2] = bad


@entry(parallel=True, nrt=False)
def step_batch(S, k0, k1, n_total, h, AB, c, P, Q, I, max_state, ACC, status, W, KW, log,
               hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep):
    """Advance every run r from step ``k0[r]`` to ``k1[r]`` (of ``n_total[r]``) IN PLACE: row r of
    each array of ``S`` is run r's state, and stays so between calls (vector environments step many
    boats one control period at a time this way). Row r of ``W``/``KW`` (:func:`work_batch`) is run
    r's work space and ``log`` a (1, 1) placeholder, allocated once by the caller, so the stepper
    allocates nothing and runs without reference counting. No log; ``status`` as
    :func:`run_batch`."""
    R = k0.shape[0]
    for r in prange(R):
        if k0[r] >= k1[r] or k0[r] > n_total[r]:      # nothing to do, or past the horizon
            continue
        Sr = (S[0][r], S[1][r], S[2][r], S[3][r], S[4][r], S[5][r], S[6][r], S[7][r], S[8][r],
              S[9][r], S[10][r], S[11][r], S[12][r], S[13][r], S[14][r])
        Pr = (P[0][r], P[1][r], P[2][r], P[3][r], P[4][r], P[5][r], P[6][r], P[7][r])
        Qr = (Q[0][r], Q[1][r])
        Wr = (W[0][r], W[1][r], W[2][r], W[3][r], W[4][r], W[5][r], W[6][r], W[7][r], W[8][r],
              W[9][r], W[10][r], W[11][r], W[12][r], W[13][r], W[14][r], W[15][r], W[16][r],
              W[17][r], W[18][r], W[19][r], W[20][r], W[21][r])
        KWr = (KW[0][r], KW[1][r], KW[2][r], KW[3][r])
        code, step, bad, _ = K.run(Sr, k0[r], k1[r], n_total[r], 0.0, h[r], AB, c, Pr, Qr, I,
                                   max_state[r], log, 0, ACC[r], Wr, KWr, hydro, matrices, allocate,
                                   adot, forces, estimate, law, zdot, obs, ostep)
        status[r, 0] = code
        status[r, 1] = step
        status[r, 2] = bad


def work_batch(runs: int, stages: int, I: np.ndarray):
    """The work arrays ``(W, KW, log)`` of :func:`step_batch` for ``runs`` runs:
    :func:`kernel.work_arrays` with a leading run axis, and the placeholder log."""
    W, KW = K.work_arrays(stages, I)
    return (tuple(np.zeros((runs, *a.shape)) for a in W),
            tuple(np.zeros((runs, *a.shape)) for a in KW), np.zeros((1, 1)))


BATCH_SIG = types.void(
    types.UniTuple(mat, len(K.S_NAMES)), ivec, vec, mat, vec, types.UniTuple(mat, len(K.P_NAMES)),
    types.UniTuple(cube, len(K.Q_NAMES)), ivec, vec, mat, imat, HYDRO_T, MATRICES_T, ALLOC_T,
    ADOT_T, FORCES_T, EST_T, LAW_T, ZDOT_T, OBS_T, OSTEP_T)


STEP_SIG = types.void(
    types.UniTuple(mat, len(K.S_NAMES)), ivec, ivec, ivec, vec, mat, vec,
    types.UniTuple(mat, len(K.P_NAMES)), types.UniTuple(cube, len(K.Q_NAMES)), ivec, vec, mat, imat,
    types.UniTuple(mat, len(K.W_NAMES)), types.UniTuple(cube, 4), mat,
    HYDRO_T, MATRICES_T, ALLOC_T, ADOT_T, FORCES_T, EST_T, LAW_T, ZDOT_T, OBS_T, OSTEP_T)


def batch_kernel():
    """The compiled :func:`run_batch`."""
    K.loop()
    return compiled(run_batch, BATCH_SIG, frozen=True)


def step_kernel():
    """The compiled :func:`step_batch`."""
    K.loop()
    return compiled(step_batch, STEP_SIG, frozen=True)


def _structure(p: Prepared):
    """Runs with equal keys share one batch: the same kernels and the same array shapes."""
    I = p.I.copy()
    I[K.I_LOG_EVERY] = 0
    return (tuple(python(f) for f in p.functions), I.tobytes(), tuple(a.shape for a in p.S),
            tuple(a.shape for a in p.P), p.tableau[0].tobytes(), p.tableau[1].tobytes(),
            signals.counts_of(p.Q), p.fixed)


def simulate_many(scenarios: Sequence["Scenario"], *, threads: int | None = None,
                  progress: Callable[[int], None] | None = None, loop: str | None = None,
                  repeats: int = 1) -> list[dict]:
    """Metrics of every scenario (in order), computed in parallel batches.

    Parameters
    ----------
    scenarios : sequence of Scenario
    threads : int, optional
        Numba threads to use (default: all).
    progress : callable, optional
        Called with the number of runs finished after each group.
    loop : {"auto", "specialised", "lanes", "generic"}, optional
        Which compiled loop runs (:mod:`usvtrack.sim.special`); with ``"lanes"``, groups of
        continuous runs advance in lock-step lanes (:mod:`usvtrack.sim.lanes`; ``"auto"`` takes
        them once they are compiled, or where the work pays for compiling them:
        :func:`usvtrack.sim.special.use_lanes`). The results are the same, bit for bit.
    repeats : int, optional
        How many batches like this one the caller will run (a tuner: its evaluations). ``"auto"``
        weighs a compile of the specialised loop against this much work, not one batch's.

    Returns
    -------
    list of dict
        The metrics dictionary of each run, as :func:`usvtrack.simulate` gives, with ``status``,
        ``message``, ``steps`` and ``wall_time_s`` (the group's wall time shared equally).
    """
    if threads is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    groups: dict = {}
    preps = [prepare(sc) for sc in scenarios]
    for i, p in enumerate(preps):
        groups.setdefault(_structure(p), []).append(i)
    out: list[dict | None] = [None] * len(scenarios)
    for indices in groups.values():
        group = [preps[i] for i in indices]
        for i, metrics in zip(indices, _run_group(group, _kernel(group, loop, repeats))):
            out[i] = metrics
        if progress is not None:
            progress(len(indices))
    return out  # type: ignore[return-value]


def _kernel(group: list[Prepared], loop: str | None, repeats: int = 1):
    """The batch kernel for a group: the lock-step lanes or the specialised batch (both called
    without the components), or the general one; ``repeats``: see :func:`simulate_many`."""
    from . import special

    steps = sum(p.n_steps for p in group) * max(1, repeats)
    if len(group) > 1 and special.use_lanes(loop, group[0], steps):
        fast = special.lanes(group[0])
    elif special.use_specialised(loop, group[0], steps, "run_batch"):
        fast = special.batched(group[0])
    else:
        return batch_kernel()
    return lambda *args: fast(*args[:-len(special.COMPONENTS)])


def _pad(a: np.ndarray, width: int) -> np.ndarray:
    """A packed signal padded with zero-amplitude terms to ``width`` columns."""
    return np.pad(a, ((0, 0), (0, width - a.shape[1])))


def _run_group(preps: list[Prepared], kernel) -> list[dict]:
    p0 = preps[0]
    R = len(preps)
    width = max(q.shape[1] for p in preps for q in p.Q)
    stack = lambda arrays: np.ascontiguousarray(np.stack(arrays))  # noqa: E731
    S = tuple(stack([p.S[j] for p in preps]) for j in range(len(p0.S)))
    P = tuple(stack([p.P[j] for p in preps]) for j in range(len(p0.P)))
    Q = tuple(stack([_pad(p.Q[j], width) for p in preps]) for j in range(len(p0.Q)))
    ACC = stack([p.scenario.metrics.accumulator() for p in preps])
    n_steps = np.array([p.n_steps for p in preps], dtype=np.int64)
    h = np.array([p.h for p in preps])
    max_state = np.array([p.scenario.simulation.max_state for p in preps])
    status = np.zeros((R, 3), dtype=np.int64)
    AB, c = p0.tableau
    I = p0.I.copy()
    I[K.I_LOG_EVERY] = 0                     # metrics only, no log
    start = time.perf_counter()
    kernel(S, n_steps, h, AB, c, P, Q, I, max_state, ACC, status, *p0.functions)
    wall = (time.perf_counter() - start) / R
    results = []
    for r, p in enumerate(preps):
        code, step, bad = (int(v) for v in status[r])
        diverged = code != K.OK
        steps = step if diverged else p.n_steps
        message = (_divergence_message(code, step, bad, p.state_labels, p.h, p.scenario.simulation.max_state)
                   if diverged else "")
        results.append(finish_metrics(p.scenario, p, ACC[r], diverged, message, steps, wall))
    return results
