"""The compiled closed loop: joint state, explicit Runge–Kutta, zero-order hold, logging, metrics
and divergence guard, with no Python call per step.

The joint state is held as three arrays: the plant state ``xp = [eta, nu]`` (6), the controller
states ``z`` and the observer states ``zo``. Each step k:

1. *control* at t_k = t0 + k h: reference and disturbance at t_k, theta_hat from the observer
   states, ``tau = law(...)``, then the actuation and saturation limits;
2. *stages* of the Runge–Kutta method with tau held (SPEC §9.1); stage 0 is f(t_k, X, tau), from
   which the lumped disturbance Θ (E25), the metrics and (every ``log_every`` steps) a log row are
   taken;
3. *guard*: a non-finite state, or |X_i| > ``max_state``, stops the loop before the bad state is
   stored; the last good sample is logged and the status says which state failed when.

Component kernels arrive as first-class functions (see :mod:`usvtrack._jit`), so this one compiled
loop serves every controller, observer and integrator, and is cached on disk. The loop creates no
array views per step (each costs a reference-count round trip): buffers are whole arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from .. import signals
from .._jit import LAW_T, OBS_T, ZDOT_T, compiled, entry, float64, int64, kernel, mat, vec
from ..metrics import accumulate
from ..model import limit_tau, lumped_disturbance, plant_rhs

OK, NON_FINITE, OUT_OF_BOUNDS = 0, 1, 2


def workspace(stages: int, nzc: int, nzo: int, naux: int) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`run`, in its argument order (the kernels allocate nothing)."""
    z = np.zeros
    return (z((stages, 6)), z((stages, nzc)), z((stages, nzo)), z(6), z(nzc), z(nzo), z(6), z(nzc),
            z(nzo), z(3), z(9), z(3), z(3), z(3), z(naux), z(2))


def log_columns(nx: int, naux: int) -> int:
    """Number of log columns: t, X (nx), tau (3), ref (9), d (3), Θ (3), aux (naux)."""
    return 1 + nx + 18 + naux


@kernel
def reference_at(t, rp, ref, cache):
    """[eta_d, eta_d_dot, eta_d_ddot] at ``t`` into ``ref`` (skipped if ``t`` is cached)."""
    if cache[0] == t:
        return
    for i in range(3):
        v, dv, ddv = signals.evaluate(t, rp, i, 2)
        ref[i] = v
        ref[3 + i] = dv
        ref[6 + i] = ddv
    cache[0] = t


@kernel
def disturbance_at(t, dp, d, cache):
    """d(t) into ``d`` (skipped if ``t`` is cached)."""
    if cache[1] == t:
        return
    for i in range(3):
        d[i] = signals.evaluate(t, dp, i, 0)[0]
    cache[1] = t


@kernel
def store(K, i, v):
    """K[i, :] = v."""
    for j in range(v.shape[0]):
        K[i, j] = v[j]


@kernel
def combine(x, K, AB, i, n, h, out):
    """out = x + h * sum_{m < n} AB[i, m] K[m] (a Runge–Kutta stage or, with i = n = s, the step)."""
    for j in range(x.shape[0]):
        inc = 0.0
        for m in range(n):
            inc += AB[i, m] * K[m, j]
        out[j] = x[j] + h * inc


@kernel
def check(x, bound):
    """(status, index) of the first non-finite or out-of-bounds entry of ``x``; (OK, -1) if none."""
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return NON_FINITE, j
        if abs(x[j]) > bound:
            return OUT_OF_BOUNDS, j
    return OK, -1


@kernel
def put(log, row, j, v):
    """Write ``v`` into ``log[row, j:]``; return the next column."""
    for i in range(v.shape[0]):
        log[row, j + i] = v[i]
    return j + v.shape[0]


@kernel
def copy_into(dst, src):
    for j in range(src.shape[0]):
        dst[j] = src[j]


@entry
def run(xp, z, zo, k0, k1, n_total, t0, h, AB, c, mp, rp, dp, cp, op, theta_index,
        law, zdot, obs, log, log_every, row, acc, mpar, max_state,
        Kp, Kz, Ko, xs, zs, os, dxp, dz, dzo, tau, ref, d, theta, theta_hat, aux, cache):
    """Advance the state ``(xp, z, zo)`` (in place) from step ``k0`` to ``k1``; at
    ``k1 == n_total`` also sample the final state. Returns ``(status, step, state index, next log
    row)``; the state index counts through ``[xp, z, zo]``. ``AB`` is the Butcher matrix with the
    weights appended as its last row, ``c`` the nodes.

    The component kernels are called in this function's body only (one call site each): calling a
    first-class function from an inlined helper costs reference-count traffic on every array.
    """
    s = c.shape[0]
    nzc, nzo = z.shape[0], zo.shape[0]
    cache[0] = np.nan
    cache[1] = np.nan
    status, bad = OK, 0
    relog = False  # after a divergence: sample the last good state once more, for the log
    k = k0
    while True:
        t = t0 + k * h
        last = k == n_total
        # 1. control at t_k, held over the step
        reference_at(t, rp, ref, cache)
        disturbance_at(t, dp, d, cache)
        for i in range(3):
            theta_hat[i] = zo[theta_index + i] if nzo > 0 else 0.0
        law(t, xp, z, ref, theta_hat, cp, mp, tau, aux)
        limit_tau(tau, mp)
        # 2. Runge-Kutta stages (stage 0 is the sample itself)
        for i in range(s):
            combine(xp, Kp, AB, i, i, h, xs)
            combine(z, Kz, AB, i, i, h, zs)
            combine(zo, Ko, AB, i, i, h, os)
            ts = t0 + (k + c[i]) * h
            disturbance_at(ts, dp, d, cache)
            if nzc > 0:
                reference_at(ts, rp, ref, cache)
            plant_rhs(xs, tau, d, mp, dxp)                              # E4, E5, E10
            if nzc > 0:
                zdot(ts, xs, zs, ref, cp, mp, dz)
            if nzo > 0:
                obs(ts, xs, os, tau, op, mp, dzo)
            store(Kp, i, dxp)
            store(Kz, i, dz)
            store(Ko, i, dzo)
            if i > 0:
                continue
            # sample bookkeeping at t_k: Θ, metrics, log
            logging = log_every > 0 and (last or relog or k % log_every == 0)
            if nzo > 0 or logging:
                lumped_disturbance(xp, dxp, tau, mp, theta)             # E25
            if not relog:
                obs_err = -1.0
                if nzo > 0:
                    obs_err = max(abs(theta[0] - theta_hat[0]), abs(theta[1] - theta_hat[1]),
                                  abs(theta[2] - theta_hat[2]))
                accumulate(acc, mpar, t, h, xp[0] - ref[0], xp[1] - ref[1], xp[2] - ref[2], tau,
                           not last, obs_err)
            if logging:
                log[row, 0] = t
                j = put(log, row, 1, xp)
                j = put(log, row, j, z)
                j = put(log, row, j, zo)
                j = put(log, row, j, tau)
                j = put(log, row, j, ref)
                j = put(log, row, j, d)
                j = put(log, row, j, theta)
                put(log, row, j, aux)
                row += 1
            if last or relog:
                break
        if last or relog:
            return status, k, bad, row
        # 3. new state, guarded
        combine(xp, Kp, AB, s, s, h, xs)
        combine(z, Kz, AB, s, s, h, zs)
        combine(zo, Ko, AB, s, s, h, os)
        status, bad = check(xs, max_state)
        if status == OK:
            status, bad = check(zs, max_state)
            bad += 6
        if status == OK:
            status, bad = check(os, max_state)
            bad += 6 + nzc
        if status != OK:
            if log_every > 0 and k % log_every != 0:
                relog = True
                cache[0] = np.nan
                cache[1] = np.nan
                continue
            return status, k, bad, row
        copy_into(xp, xs)
        copy_into(z, zs)
        copy_into(zo, os)
        k += 1
        if k == k1 and k1 < n_total:
            return OK, k, 0, row


RUN_SIG = types.UniTuple(int64, 4)(
    vec, vec, vec, int64, int64, int64, float64, float64, mat, vec, vec, mat, mat, vec, vec,
    int64, LAW_T, ZDOT_T, OBS_T, mat, int64, int64, vec, vec, float64,
    mat, mat, mat, vec, vec, vec, vec, vec, vec, vec, vec, vec, vec, vec, vec, vec)


def loop():
    """The compiled :func:`run` (compiled on first use, then loaded from the disk cache)."""
    return compiled(run, RUN_SIG, frozen=True)
