"""Lock-step batches: :data:`LANES` runs advance together, with the loop over runs innermost.

:func:`run_batch` of :mod:`usvtrack.sim.batch` runs each run's loop to its end, one after another
on each thread: the code is scalar and each step waits for the one before. Here a block of
``LANES`` runs takes each step together. Every array is struct-of-arrays, ``(n, LANES)``, on the
stack (:func:`usvtrack._jit.stack_matrix`), the packed signals included, and a step is three loops
over the lanes, each calling the same component kernels as the single-run loop on the lane's
columns (``X[:, l]``): the signals, the control instant and Runge–Kutta stage 0; Θ and the
metrics; the other stages (written out), the new state, the guard's test and the commit. With
the kernels inlined (the specialised loop, :mod:`usvtrack.sim.special`) and the sizes literal,
each loop is straight-line code in the lane index, which LLVM's loop vectoriser packs into SIMD
registers (AVX-512 where the machine has it: :func:`usvtrack._jit.wide_vectors`). A block
holds one vector register's doubles, so that each value takes one register (8 lanes with
AVX-512, 4 with AVX2: :func:`usvtrack._jit.vector_doubles`; architecture.md, note 22). Where the
single run branches on a value, the lanes select: the metrics (:func:`usvtrack.metrics.put_select`)
and the commit (:func:`commit`).

Each lane performs exactly the floating-point operations of the single-run loop's continuous
path (:func:`usvtrack.sim.kernel.run`, in the same order; the sine and cosine are
:func:`usvtrack.trig.sincos`, the same arithmetic vectorised or not), so its results are
bit-identical to a single run and do not depend on the block, the batch width or the threads. A
lane that reaches its last step or diverges stops: its state is no longer committed and its
metrics no longer accumulate, while the other lanes go on. Past the end of the batch the last run
is repeated in the spare lanes and its copies are discarded.

Which runs: asked for with ``loop="lanes"`` (measured with AVX-512: about 4x the specialised
scalar batch for PD, about 2.7x for PTC-FTTCS + PTC-SMO; with AVX2 about 2.5x and 1.7x the hand
batch: note 22; the PTC block has the components' switches and exponents compiled in, so that
it computes neither the other options' code nor libm's ``pow``: architecture.md, note 18;
a compile of 1-10 minutes before note 23, 26-34 s since on an AVX-512 machine, optimised
twice so that the compiling process runs them as fast as the processes that load them: note 19;
the generated module's own helpers are inlined by Numba, not LLVM, so that the loops over the
lanes vectorise: note 24), or with
``"auto"`` once compiled or where the work pays for the compile
(:func:`usvtrack.sim.special.use_lanes`);
the continuous loop only (the paper's ideal timing: no ``rate``, ``delay`` or sensors, so the law
acts at every step) without the environment (:func:`eligible`); the sampled loop keeps the scalar
batch. ``lane_stage``, ``sample``, ``lane_block`` and ``run_lanes`` are templates:
:mod:`usvtrack.sim.special` writes them, with the components bound and the array shapes of a group
of runs, into a generated module (see :func:`usvtrack.sim.special.lanes`).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import kernel, vector_doubles, wide_vectors
from ..model import lumped_disturbance
from .kernel import (I_DIST, I_ENV, I_NZC, I_NZO, I_SAMPLED, I_SENSORS, OK, account, combine,
                     control_instant, guard, stage_rates, within)

#: Runs per block: one vector register per value, 8 doubles with AVX-512, else 4
#: (:func:`usvtrack._jit.vector_doubles`). Measured with AVX2 (AMD Zen 3, 16 runs on 2 threads,
#: 10^5 steps): 8 lanes, two registers per value, ran 31-32 M PD run-steps/s, 4 lanes 40 M
#: (PTC-FTTCS + PTC-SMO: 9.8 against 10.4 M); architecture.md, note 22. A block per thread at a
#: time. The lanes' results do not depend on it (the same bits as single runs).
LANES = vector_doubles()
#: Rows of the per-lane scalars (``V`` of :func:`lane_block`).
V_H, V_T, V_N, V_BOUND, V_ALIVE, V_LIMIT, V_CODE, V_STEP, V_BAD, V_FINE = range(10)
V_SIZE = 10
#: Written for each group of runs by :func:`usvtrack.sim.special.lanes_source`: the stack arrays
#: ``(SL, PL, QL, WL, KWL, ACCL, V)`` and the column views of lane ``l``; the signals' evaluations
#: without a cache (``reference_of``, ``disturbance_of``), with the group's term counts constant.
soa_arrays = lane_views = reference_of = disturbance_of = None


def eligible(I) -> bool:
    """Whether runs of the integer layout ``I`` can run in lock-step lanes: the continuous loop
    (no rate, delay or sensors) without the environment."""
    return I[I_SAMPLED] == 0 and I[I_SENSORS] == 0 and I[I_ENV] == 0


@kernel
def lane_stage(i, k, h, S, P, Q, W, KW, I, AB, c, hydro, adot, forces, zdot, obs):
    """Runge–Kutta stage ``i`` of step ``k`` of one lane (its column views), as
    :func:`usvtrack.sim.kernel.stage` computes it: the stage states
    (:func:`usvtrack.sim.kernel.combine`), the signals at the stage's time and
    :func:`usvtrack.sim.kernel.stage_rates`. The signals are evaluated without the single run's
    cache of the last time (the same values: an evaluation depends on the time alone), and only
    where the stage's node differs from the one before (the same time: they are in ``W`` already;
    with the stages written out, the nodes are constants)."""
    Kp, Ka, Kz, Ko = KW
    combine(S[0], Kp, AB, i, i, h, W[0])
    combine(S[1], Ka, AB, i, i, h, W[1])
    combine(S[2], Kz, AB, i, i, h, W[2])
    combine(S[3], Ko, AB, i, i, h, W[3])
    ts = 0.0 + (k + c[i]) * h
    if c[i] != (c[i - 1] if i > 0 else 0.0):  # a new node; at 0 the sample's signals are in W
        if I[I_DIST] != 0:
            disturbance_of(ts, Q[1], W[11])
        if I[I_NZC] > 0:
            reference_of(ts, Q[0], W[10])
    return stage_rates(i, ts, S, P, W, KW, I, hydro, adot, forces, zdot, obs)


@kernel
def select(x, new, ok):
    """``x`` becomes ``new`` where ``ok`` (else it stays), without a branch."""
    for j in range(x.shape[0]):
        x[j] = new[j] if ok else x[j]


@kernel
def commit(S, W, ok):
    """The new continuous state in ``W`` becomes the state where ``ok`` (else it stays), without
    a branch: :func:`usvtrack.sim.kernel.accept` of the continuous loop. One call per state
    vector, not a loop over a tuple of them: inlined by LLVM, such a loop indexes a tuple on the
    stack, whose pointers hide which lane row is written, and the loop over the lanes then stays
    scalar (architecture.md, note 24)."""
    select(S[0], W[0], ok)
    select(S[1], W[1], ok)
    select(S[2], W[2], ok)
    select(S[3], W[3], ok)


@kernel
def sample(t, h, last, at_limit, S, P, W, I, acc, live):
    """Θ (E25, with an observer) and the metrics of the sample at ``t``, as the single-run loop
    computes them without a log (``live``: the lane has not stopped)."""
    if I[I_NZO] > 0:
        lumped_disturbance(S[0], W[4], S[7], P[0], W[12])
    account(t, h, last, at_limit, S, P, W, I, acc, live)


def lane_block(r0, S, n_steps, h, AB, c, P, Q, I, max_state, ACC, status,
               hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep):
    """Runs ``r0 ... r0 + LANES - 1`` of a batch (as :func:`usvtrack.sim.batch.run_batch`) in
    lock-step. ``soa_arrays`` and ``lane_views`` are written by the generator for the batch's
    shapes."""
    wide_vectors()                             # AVX-512 where the machine has it
    R = n_steps.shape[0]
    nl = min(LANES, R - r0)
    SL, PL, QL, WL, KWL, ACCL, V = soa_arrays()
    disturbed = I[I_DIST] != 0
    s = c.shape[0]
    kmax = 0
    for l in range(LANES):
        r = r0 + min(l, nl - 1)
        for j in range(len(S)):
            for q in range(S[j].shape[1]):
                SL[j][q, l] = S[j][r, q]
        for j in range(len(P)):
            for q in range(P[j].shape[1]):
                PL[j][q, l] = P[j][r, q]
        for j in range(len(Q)):
            for a in range(Q[j].shape[1]):
                for q in range(QL[j].shape[1]):   # the terms its counts give
                    QL[j][a, q, l] = Q[j][r, a, q]
        for q in range(ACC.shape[1]):
            ACCL[q, l] = ACC[r, q]
        V[V_H, l], V[V_N, l], V[V_BOUND, l] = h[r], n_steps[r], max_state[r]
        V[V_ALIVE, l], V[V_LIMIT, l] = 1.0, 0.0
        V[V_CODE, l], V[V_STEP, l], V[V_BAD, l] = OK, 0.0, 0.0
        kmax = max(kmax, n_steps[r])
        for j in range(3):
            WL[11][j, l] = 0.0                 # d stays +0 without a disturbance
    for k in range(kmax + 1):
        alive = 0
        for l in range(LANES):
            alive += V[V_ALIVE, l] != 0.0
        if alive == 0:
            break
        # the last stage's node 1 is this sample's time: its signals are in W (the same values)
        again = k > 0 and c[s - 1] == 1.0
        for l in range(LANES):                 # signals, control instant and stage 0 at t_k
            Sl, Pl, Ql, Wl, KWl = lane_views(l, SL, PL, QL, WL, KWL)
            t = 0.0 + k * V[V_H, l]
            V[V_T, l] = t
            if not (again and I[I_NZC] > 0):
                reference_of(t, Ql[0], Wl[10])
            if disturbed and not again:
                disturbance_of(t, Ql[1], Wl[11])
            control_instant(k, t, V[V_H, l], Sl, Pl, Wl, KWl, I, AB, c, Wl[10])
            V[V_LIMIT, l] = lane_stage(0, k, V[V_H, l], Sl, Pl, Ql, Wl, KWl, I, AB, c,
                                       hydro, adot, forces, zdot, obs)
        for l in range(LANES):                 # sample bookkeeping at t_k: Θ, metrics
            Sl, Pl, Ql, Wl, KWl = lane_views(l, SL, PL, QL, WL, KWL)
            live = V[V_ALIVE, l] != 0.0
            last = k == V[V_N, l]
            sample(V[V_T, l], V[V_H, l], last, V[V_LIMIT, l], Sl, Pl, Wl, I, ACCL[:, l], live)
            stop = live & last
            V[V_ALIVE, l] = 0.0 if stop else V[V_ALIVE, l]
            V[V_STEP, l] = k if stop else V[V_STEP, l]
        for l in range(LANES):                 # the other stages and the step
            Sl, Pl, Ql, Wl, KWl = lane_views(l, SL, PL, QL, WL, KWL)
            hl = V[V_H, l]
            for i in range(1, s):
                lane_stage(i, k, hl, Sl, Pl, Ql, Wl, KWl, I, AB, c, hydro, adot, forces, zdot, obs)
            combine(Sl[0], KWl[0], AB, s, s, hl, Wl[0])
            combine(Sl[1], KWl[1], AB, s, s, hl, Wl[1])
            combine(Sl[2], KWl[2], AB, s, s, hl, Wl[2])
            combine(Sl[3], KWl[3], AB, s, s, hl, Wl[3])
            b = V[V_BOUND, l]                  # guarded: a living lane whose state is fine commits
            fine = within(Wl[0], b) & within(Wl[1], b) & within(Wl[2], b) & within(Wl[3], b)
            V[V_FINE, l] = 1.0 if fine else 0.0
            commit(Sl, Wl, fine & (V[V_ALIVE, l] != 0.0))
        for l in range(LANES):                 # a living lane whose state is not fine stops
            if V[V_ALIVE, l] != 0.0 and V[V_FINE, l] == 0.0:
                Sl, Pl, Ql, Wl, KWl = lane_views(l, SL, PL, QL, WL, KWL)
                code, bad = guard(Sl, Wl, I, V[V_BOUND, l])
                V[V_ALIVE, l] = 0.0
                V[V_CODE, l], V[V_STEP, l], V[V_BAD, l] = code, k, bad
    for l in range(nl):
        for q in range(ACC.shape[1]):
            ACC[r0 + l, q] = ACCL[q, l]
        status[r0 + l, 0] = int(V[V_CODE, l])
        status[r0 + l, 1] = int(V[V_STEP, l])
        status[r0 + l, 2] = int(V[V_BAD, l])


def run_lanes(S, n_steps, h, AB, c, P, Q, I, max_state, ACC, status,
              hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep):
    """:func:`usvtrack.sim.batch.run_batch` in lock-step blocks of :data:`LANES` runs, one block
    per thread at a time."""
    R = n_steps.shape[0]
    for b in prange((R + LANES - 1) // LANES):
        lane_block(b * LANES, S, n_steps, h, AB, c, P, Q, I, max_state, ACC, status,
                   hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep)
