"""The compiled closed loop: the boat's sampled-data loop, with no Python call per step.

One step k of the loop, at t_k = t0 + k h (h the integration step)::

    sensors: channels whose period divides k take a sample of the true state (noise, bias,
             quantisation; seeded by channel and sample index)                          [S_SENSORS]
    control instant (k a multiple of m, the steps per control period):
        advance the controller and observer states over the last period (sampled mode only),
        estimate x^ (the true state without sensors), model terms at x^ into mp,
        tau_c = law(...), allocation -> actuator commands, queued for k + delay
    the command due at k becomes active (zero-order hold after the delay)
    Runge-Kutta stages of the continuous state [plant, actuator states (, controller and observer
        states in the ideal loop)]: environment at the stage, actuator forces, plant derivative
    stage 0 gives Θ (E25), the metrics and (every log_every steps) a log row
    guard: a non-finite state or |X_i| > max_state stops the loop (last good sample logged)
    discrete environment processes advance (Gauss-Markov current)

*Ideal loop* (no ``rate``, no ``delay``, no sensors: the paper's setting): the law runs at every
step on the exact state, and the controller and observer states are integrated with the plant,
exactly as before the real-boat components existed (bit-identical). *Sampled mode*: they are
discrete-time states, advanced once per control period (docs/real_boat.md).

Component kernels arrive as first-class functions (see :mod:`usvtrack._jit`), so this one compiled
loop serves every vessel, actuator, estimator, controller, observer and integrator, and is cached
on disk. Per-run data travels in three tuples of arrays — states ``S``, parameters ``P``, signals
``Q`` — plus the integer layout ``I`` and the work arrays ``W``/``KW``; adding a component means
adding an entry to a tuple, not a dozen arguments.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from .. import environment as env_mod
from .. import sensors as sensors_mod
from .. import signals
from .._jit import (ADOT_T, ALLOC_T, EST_T, FORCES_T, HYDRO_T, LAW_T, MATRICES_T, OBS_T, OSTEP_T,
                    ZDOT_T, compiled, entry, float64, int64, kernel, mat, vec)
from ..actuators.ideal import allocate as ideal_allocate
from ..metrics import accumulate
from ..model import C_HAT, N_HAT, accelerations, disturb, lumped_disturbance

OK, NON_FINITE, OUT_OF_BOUNDS = 0, 1, 2

# -- layout of the integer vector I ------------------------------------------------------------
I_NZC, I_NZO, I_NXA, I_NCMD, I_NAUX, I_THETA = 0, 1, 2, 3, 4, 5
I_M = 6            # integration steps per control period
I_DELAY = 7        # control delay in integration steps
I_NBUF = 8         # slots of the command queue
I_LOG_EVERY = 9
I_SAMPLED = 10     # 1: controller/observer states are discrete (rate, delay or sensors given)
I_SENSORS = 11     # 1: sensors on
I_ESTIMATOR = 12   # 1: an estimator runs (else x^ = the held measurement, or the true state)
I_ENV = 13         # 1: environment on
I_IDEAL_ACT = 14   # 1: ideal actuators (allocation inlined, tau = command)
I_MODEL = 15       # model terms the law needs: 0 none, 1 n(nu^), 2 n(nu^), C(nu^), D(nu^)
I_OSTEP = 16       # 1: the observer has its own discrete step
I_LOG_CMD = 17     # 1: log the actuator commands
I_EXT = 18         # 1: add the external tau S[ext] to the law's command (RL actions, residuals)
I_DIST = 19        # 1: the disturbance d(t) is not identically zero (else it is never evaluated)
I_SIZE = 20
#: The largest finite double (the guard's bound is clipped to it: :func:`within`).
FLOAT_MAX = float(np.finfo(np.float64).max)

# -- indices into the state tuple S, the parameter tuple P and the signal tuple Q --------------
#: S: continuous states xp (6), xa, z, zo; the values held since the last control instant: x^
#: (6), reference (9); the active command: tau_c (3), tau_a (3), cmd (ncmd), flags [limited,
#: t of the last instant]; the command queue; sensor, estimator and environment states; an
#: external tau (3) added to the law's output when I[I_EXT] is set.
S_NAMES = ("xp", "xa", "z", "zo", "xhat", "refh", "tauc", "taua", "cmd", "flags", "queue",
           "sensors", "estimator", "environment", "ext")
P_NAMES = ("mp", "ap", "cp", "op", "sp", "ep", "vp", "mpar")
Q_NAMES = ("rp", "dp")

def queue_row(ncmd: int) -> int:
    """Width of one queued command: cmd (ncmd), tau_a (3), tau_c (3), limited (1)."""
    return ncmd + 7


#: Work vectors W: stage states, derivatives, per-step buffers.
W_NAMES = ("xs", "xas", "zs", "os", "dxp", "dxa", "dz", "dzo", "tau", "tau_c", "ref", "d",
           "theta", "theta_hat", "aux", "cache", "cd", "eo", "zo_new", "xhat", "cmd_new",
           "taua_new")


def work_arrays(stages: int, I: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Work arrays ``(W, KW)`` of :func:`run` (the kernels allocate nothing)."""
    nzc, nzo, nxa, naux, ncmd = I[I_NZC], I[I_NZO], I[I_NXA], I[I_NAUX], I[I_NCMD]
    sizes = dict(xs=6, xas=nxa, zs=nzc, os=nzo, dxp=6, dxa=nxa, dz=nzc, dzo=nzo, tau=3, tau_c=3,
                 ref=9, d=3, theta=3, theta_hat=3, aux=naux, cache=2, cd=18, eo=env_mod.OUT_SIZE,
                 zo_new=nzo, xhat=6, cmd_new=ncmd, taua_new=3)
    W = tuple(np.zeros(sizes[n]) for n in W_NAMES)
    KW = tuple(np.zeros((stages, n)) for n in (6, nxa, nzc, nzo))
    return W, KW


#: Entries of ``S`` whose size the structure fixes (:func:`fixed_state_sizes`); the specialised
#: loop holds them on the stack.
S_FIXED = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 14)


def fixed_state_sizes(I: np.ndarray) -> dict[int, int]:
    """Sizes of the entries :data:`S_FIXED` of ``S`` (as :func:`usvtrack.sim.simulate.prepare`
    makes them) from the structural entries of ``I``."""
    nxa, nzc, nzo, ncmd = int(I[I_NXA]), int(I[I_NZC]), int(I[I_NZO]), int(I[I_NCMD])
    return dict(zip(S_FIXED, (6, nxa, nzc, nzo, 6, 9, 3, 3, ncmd, 2, 3)))


def log_labels(I, state_labels, aux_labels, command_labels, sensor_labels, estimate_labels,
               env_labels) -> tuple[str, ...]:
    """Names of the log columns written by :func:`run`, in order."""
    from .simulate import D_LABELS, REF_LABELS, TAU_C_LABELS, TAU_LABELS, THETA_LABELS

    out = ("t", *state_labels, *TAU_LABELS, *TAU_C_LABELS, *REF_LABELS, *D_LABELS, *THETA_LABELS,
           *aux_labels)
    if I[I_SENSORS]:
        out += tuple(sensor_labels)
    if I[I_ESTIMATOR]:
        out += tuple(estimate_labels)
    if I[I_ENV]:
        out += tuple(env_labels)
    if I[I_LOG_CMD]:
        out += tuple(command_labels)
    return out


@entry
def reference_at(t, rp, ref, cache):
    """[eta_d, eta_d_dot, eta_d_ddot] at ``t`` into ``ref``; ``cache[0] = t``. The callers skip
    the call where ``t`` is cached (a stage at the time of the one before; a call passes a dozen
    array fields: PTC-FTTCS + PTC-SMO 3470 -> 3316 instructions per step, note 26)."""
    for i in range(3):
        v, dv, ddv = signals.evaluate(t, rp, i, 2)
        ref[i] = v
        ref[3 + i] = dv
        ref[6 + i] = ddv
    cache[0] = t


@entry
def disturbance_at(t, dp, d, cache):
    """d(t) into ``d``; ``cache[1] = t`` (the callers skip a cached ``t``: :func:`reference_at`)."""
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
    """out = x + h * sum_{m < n} AB[i, m] K[m] (a Runge–Kutta stage or, with i = n = s, the step).

    Zero coefficients are skipped (with the tableau a constant, as in a specialised loop, the terms
    vanish from the code): the sum starts at its first nonzero term, the same value as the full
    sum from +0 but for the sign of a zero sum, which reaches ``out`` only where ``x`` is -0 too
    (note 26); a non-finite stage derivative with a zero coefficient still reaches the state
    through the final weights. With n = 0 (an explicit method's first stage) out = x: x + h * 0
    is x but for the sign of a zero, and a specialised loop then sees that stage 0 is taken at the
    state itself (what the control instant computed there, such as the sine and cosine of the
    heading, is not computed again)."""
    for j in range(x.shape[0]):
        if n == 0:
            out[j] = x[j]
            continue
        inc = 0.0
        first = True
        for m in range(n):
            a = AB[i, m]
            if a != 0.0:
                inc = a * K[m, j] if first else inc + a * K[m, j]
                first = False
        out[j] = x[j] + h * inc


@kernel
def within(x, bound):
    """Whether every entry of ``x`` is finite and within ``bound`` in magnitude (one branch-free
    pass, one comparison per entry: with the bound at most the largest finite double, ``|x| <= b``
    is False for NaN, ±inf and out of bounds alike; an infinite ``max_state`` means no bound)."""
    b = min(bound, FLOAT_MAX)                      # loop-invariant in the step loops
    fine = True
    for j in range(x.shape[0]):
        fine &= abs(x[j]) <= b
    return fine


@kernel
def check(x, bound):
    """(status, index) of the first non-finite or out-of-bounds entry of ``x``; (OK, -1) if none.

    The common case (all entries fine, :func:`within`) is one branch-free pass; only a failing
    state is searched."""
    if within(x, bound):
        return OK, -1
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


@kernel
def copy_at(dst, off, src, n):
    """dst[off:off+n] = src[0:n]."""
    for j in range(n):
        dst[off + j] = src[j]


@kernel
def read_at(dst, src, off, n):
    """dst[0:n] = src[off:off+n]."""
    for j in range(n):
        dst[j] = src[off + j]


@kernel
def stage_rates(i, ts, S, P, W, KW, I, hydro, adot, forces, zdot, obs):
    """The derivatives at Runge–Kutta stage ``i`` (time ``ts``, stage states in ``W``, the
    reference and disturbance at ``ts`` in ``W``), stored into row ``i`` of ``KW``: actuator
    forces and states, environment, plant (E4, E5, E10), and in the continuous loop the controller
    and observer states. Returns the actuators' at-limit flag (0.0 with ideal actuators)."""
    xp, xa, z, zo, xhat_prev, refh, tauc, taua, cmd, flags, queue, ss, es, ev, ext = S
    mp, ap, cp, op, sp, ep, vp, mpar = P
    (xs, xas, zs, os, dxp, dxa, dz, dzo, tau, tau_c, ref, d, theta, theta_hat, aux, cache, cd,
     eo, zo_new, xhat, cmd_new, taua_new) = W
    Kp, Ka, Kz, Ko = KW
    nzc, nzo = I[I_NZC], I[I_NZO]
    lim = 0.0
    if I[I_IDEAL_ACT] != 0:
        for j in range(3):
            tau[j] = cmd[j]
    else:
        lim = forces(xas, cmd, xs, ap, tau)
        adot(xas, cmd, xs, ap, dxa)
    if I[I_ENV] != 0:
        env_mod.evaluate(ts, xs, vp, ev, eo)
        for j in range(3):
            tau[j] += eo[env_mod.TAU + j]
        n1, n2, n3 = hydro(xs[3] - eo[env_mod.NU_C], xs[4] - eo[env_mod.NU_C + 1],
                           xs[5] - eo[env_mod.NU_C + 2], mp)
    else:
        n1, n2, n3 = hydro(xs[3], xs[4], xs[5], mp)
    accelerations(xs, tau, n1, n2, n3, mp, dxp)                                 # E4, E5
    if I[I_DIST] != 0:
        disturb(xs[2], d, dxp)                                                   # E10
    if I[I_ENV] != 0:
        for j in range(3):
            dxp[3 + j] += eo[env_mod.DNU_C + j]                                  # docs: N3
    if I[I_SAMPLED] == 0:
        if nzc > 0:
            zdot(ts, xs, zs, ref, tauc, taua, cp, mp, dz)
        if nzo > 0:
            obs(ts, xs, os, taua, op, mp, dzo)
        store(Kz, i, dz)
        store(Ko, i, dzo)
    store(Kp, i, dxp)
    store(Ka, i, dxa)
    return lim


@kernel
def stage(i, k, t0, h, S, P, Q, W, KW, I, AB, c, hydro, adot, forces, zdot, obs):
    """Runge–Kutta stage ``i`` of step ``k``: the stage states, the signals at the stage's time and
    :func:`stage_rates` (its value: the actuators' at-limit flag)."""
    xp, xa, z, zo = S[0], S[1], S[2], S[3]
    rp, dp = Q
    (xs, xas, zs, os, dxp, dxa, dz, dzo, tau, tau_c, ref, d, theta, theta_hat, aux, cache, cd,
     eo, zo_new, xhat, cmd_new, taua_new) = W
    Kp, Ka, Kz, Ko = KW
    continuous = I[I_SAMPLED] == 0
    combine(xp, Kp, AB, i, i, h, xs)
    combine(xa, Ka, AB, i, i, h, xas)
    if continuous:
        combine(z, Kz, AB, i, i, h, zs)
        combine(zo, Ko, AB, i, i, h, os)
    ts = t0 + (k + c[i]) * h
    if I[I_DIST] != 0 and cache[1] != ts:
        disturbance_at(ts, dp, d, cache)
    if continuous and I[I_NZC] > 0 and cache[0] != ts:
        reference_at(ts, rp, ref, cache)
    return stage_rates(i, ts, S, P, W, KW, I, hydro, adot, forces, zdot, obs)


@kernel
def account(t, h, last, at_limit, S, P, W, I, acc, live):
    """Accumulate the metrics of the sample at ``t`` (stage 0 of its step; Θ already in ``W``);
    ``last``: the final sample, whose tau is not applied; ``live``: the sample counts (without a
    branch: :func:`usvtrack.metrics.accumulate`)."""
    xp, tauc, flags = S[0], S[6], S[9]
    mpar = P[7]
    tau, ref, theta, theta_hat = W[8], W[10], W[12], W[13]
    obs_err = -1.0
    if I[I_NZO] > 0:
        obs_err = max(abs(theta[0] - theta_hat[0]), abs(theta[1] - theta_hat[1]),
                      abs(theta[2] - theta_hat[2]))
    sat = (flags[0] != 0.0) | (at_limit != 0.0)
    accumulate(acc, mpar, t, h, xp[0] - ref[0], xp[1] - ref[1], xp[2] - ref[2], tau,
               not last, obs_err, tauc, xp, sat, live)


@kernel
def guard(S, W, I, bound):
    """(status, index) of the new state in ``W`` (:func:`check` through [xp, xa, z, zo]; the
    discrete controller and observer states in the sampled loop)."""
    continuous = I[I_SAMPLED] == 0
    status, bad = check(W[0], bound)
    if status == OK:
        status, bad = check(W[1], bound)
        bad += 6
    if status == OK:
        status, bad = check(W[2] if continuous else S[2], bound)
        bad += 6 + S[1].shape[0]
    if status == OK:
        status, bad = check(W[3] if continuous else S[3], bound)
        bad += 6 + S[1].shape[0] + I[I_NZC]
    return status, bad


@kernel
def accept(S, W, I):
    """The new state in ``W`` becomes the state (after :func:`guard`)."""
    copy_into(S[0], W[0])
    copy_into(S[1], W[1])
    if I[I_SAMPLED] == 0:
        copy_into(S[2], W[2])
        copy_into(S[3], W[3])


@kernel
def control_instant(k, t, T, S, P, W, KW, I, AB, c, ref,
                    hydro, matrices, allocate, estimate, law, zdot, obs, ostep):
    """One control instant at step ``k`` (time ``t``, period ``T``): advance the controller and
    observer states over the last period (sampled mode), take the controller's state x^, fill the
    model terms, run the law and the allocation, and queue the command. ``ref`` is the reference
    at ``t``. Shared by the simulation loop and the real-time controller objects."""
    xp, xa, z, zo, xhat_prev, refh, tauc, taua, cmd, flags, queue, ss, es, ev, ext = S
    mp, ap, cp, op, sp, ep, vp, mpar = P
    (xs, xas, zs, os, dxp, dxa, dz, dzo, tau, tau_c, ref_w, d, theta, theta_hat, aux, cache, cd,
     eo, zo_new, xhat, cmd_new, taua_new) = W
    Kp, Ka, Kz, Ko = KW
    nzc, nzo, ncmd, theta_index = I[I_NZC], I[I_NZO], I[I_NCMD], I[I_THETA]
    m, delay, nbuf = I[I_M], I[I_DELAY], I[I_NBUF]
    sampled, sensing, estimating = I[I_SAMPLED] != 0, I[I_SENSORS] != 0, I[I_ESTIMATOR] != 0
    ideal_act, model_terms, own_ostep = I[I_IDEAL_ACT] != 0, I[I_MODEL], I[I_OSTEP] != 0
    s = c.shape[0]
    tp = flags[1]
    if sampled and k > 0 and nzc > 0:       # z over [t_prev, t], inputs held
        for i in range(s):
            combine(z, Kz, AB, i, i, T, zs)
            zdot(tp, xhat_prev, zs, refh, tauc, taua, cp, mp, dz)
            store(Kz, i, dz)
        combine(z, Kz, AB, s, s, T, zs)
        copy_into(z, zs)
    if sensing:
        if estimating:
            estimate(T, ss, taua, ep, es, xhat)
        else:
            read_at(xhat, ss, 0, 6)
    if sampled and k > 0 and nzo > 0:       # zo over [t_prev, t]
        if own_ostep:                       # the observer's own (e.g. implicit) step
            ostep(tp, T, xhat if sensing else xp, zo, taua, op, mp, zo_new)
            copy_into(zo, zo_new)
        else:                               # explicit RK, measurement held (ZOH)
            for i in range(s):
                combine(zo, Ko, AB, i, i, T, os)
                obs(tp + c[i] * T, xhat_prev, os, taua, op, mp, dzo)
                store(Ko, i, dzo)
            combine(zo, Ko, AB, s, s, T, os)
            copy_into(zo, os)
    for i in range(3):
        theta_hat[i] = zo[theta_index + i] if nzo > 0 else 0.0
    xc = xhat if sensing else xp            # the state the controller sees
    if model_terms > 0:
        n1, n2, n3 = hydro(xc[3], xc[4], xc[5], mp)
        mp[N_HAT], mp[N_HAT + 1], mp[N_HAT + 2] = n1, n2, n3
        if model_terms > 1:
            matrices(xc[3], xc[4], xc[5], mp, cd)
            copy_at(mp, C_HAT, cd, 18)
    law(t, xc, z, ref, theta_hat, cp, mp, tau_c, aux)
    if I[I_EXT] != 0:
        for i in range(3):
            tau_c[i] += ext[i]
    if ideal_act:
        lim = ideal_allocate(tau_c, xc, ap, cmd_new, taua_new)
    else:
        lim = allocate(tau_c, xc, ap, cmd_new, taua_new)
    if delay == 0:
        copy_into(cmd, cmd_new)
        copy_into(taua, taua_new)
        copy_into(tauc, tau_c)
        flags[0] = lim
    else:
        width = ncmd + 7                    # one queued command (queue_row)
        off = 0 if nbuf == 1 else ((k // m) % nbuf) * width
        copy_at(queue, off, cmd_new, ncmd)
        copy_at(queue, off + ncmd, taua_new, 3)
        copy_at(queue, off + ncmd + 3, tau_c, 3)
        queue[off + ncmd + 6] = lim
    if sampled:
        copy_into(xhat_prev, xc)
        copy_into(refh, ref)
    flags[1] = t


@kernel
def activate(k, S, I):
    """With a control delay: the queued command due at step ``k`` becomes active (held until the
    next one; zero-order hold after the delay). Without a delay the control instant activates it."""
    tauc, taua, cmd, flags, queue = S[6], S[7], S[8], S[9], S[10]
    m, delay, nbuf, ncmd = I[I_M], I[I_DELAY], I[I_NBUF], I[I_NCMD]
    if delay > 0 and k >= delay and (m == 1 or (k - delay) % m == 0):
        width = ncmd + 7
        off = 0 if nbuf == 1 else (((k - delay) // m) % nbuf) * width
        read_at(cmd, queue, off, ncmd)
        read_at(taua, queue, off + ncmd, 3)
        read_at(tauc, queue, off + ncmd + 3, 3)
        flags[0] = queue[off + ncmd + 6]


@kernel
def catch_up(k, S, I):
    """Activate what the loop would have activated between the previous control instant and step
    ``k`` (a delay that is not a multiple of the control period activates between instants)."""
    m, delay = I[I_M], I[I_DELAY]
    if m > 1 and delay > 0:
        last = k - 1 - ((k - 1 - delay) % m)      # the last step < k that activates
        if last > k - m and last >= delay:
            activate(last, S, I)


@entry
def control_step(k, t, T, S, P, W, KW, I, AB, c, ref,
                 hydro, matrices, allocate, estimate, law, zdot, obs, ostep):
    """The control instant at step ``k`` as the loop performs it, for a controller running outside
    the simulator (:mod:`usvtrack.realtime`): catch up on activations since the last instant, then
    :func:`control_instant`, then the activation due at ``k``."""
    catch_up(k, S, I)
    control_instant(k, t, T, S, P, W, KW, I, AB, c, ref,
                    hydro, matrices, allocate, estimate, law, zdot, obs, ostep)
    activate(k, S, I)


@entry
def run(S, k0, k1, n_total, t0, h, AB, c, P, Q, I, max_state, log, row, acc, W, KW,
        hydro, matrices, allocate, adot, forces, estimate, law, zdot, obs, ostep):
    """Advance the states ``S`` (in place) from step ``k0`` to ``k1``; at ``k1 == n_total`` also
    sample the final state. Returns ``(status, step, state index, next log row)``; the state index
    counts through ``[xp, xa, z, zo]``. ``AB`` is the Butcher matrix with the weights appended as
    its last row, ``c`` the nodes.

    The phases of a step that the lock-step lanes share (:mod:`usvtrack.sim.lanes`) are kernels of
    their own: :func:`control_instant`, :func:`stage_rates`, :func:`account`, :func:`guard` and
    :func:`accept`; a Runge–Kutta stage is one call of :func:`stage`, so that a specialised loop
    can write the loop over stages 1..s-1 out (:class:`usvtrack.sim.special._Unroll`).
    """
    xp, xa, z, zo, xhat_prev, refh, tauc, taua, cmd, flags, queue, ss, es, ev, ext = S
    mp, ap, cp, op, sp, ep, vp, mpar = P
    rp, dp = Q
    (xs, xas, zs, os, dxp, dxa, dz, dzo, tau, tau_c, ref, d, theta, theta_hat, aux, cache, cd,
     eo, zo_new, xhat, cmd_new, taua_new) = W
    Kp, Ka, Kz, Ko = KW
    nzo, m, log_every = I[I_NZO], I[I_M], I[I_LOG_EVERY]
    sensing, environment, disturbed = I[I_SENSORS] != 0, I[I_ENV] != 0, I[I_DIST] != 0
    continuous = I[I_SAMPLED] == 0
    s = c.shape[0]
    T = m * h                       # control period
    cache[0] = np.nan
    cache[1] = np.nan
    if not disturbed:
        for j in range(3):
            d[j] = 0.0
    status, bad = OK, 0
    k = k0
    next_log = k0 + (-k0) % log_every if log_every > 0 else -1    # the next step that logs
    while True:
        t = t0 + k * h
        last = k == n_total
        if cache[0] != t:
            reference_at(t, rp, ref, cache)
        if disturbed and cache[1] != t:
            disturbance_at(t, dp, d, cache)
        if sensing:
            sensors_mod.measure(k, xp, sp, ss)
        if m == 1 or k % m == 0:
            control_instant(k, t, T, S, P, W, KW, I, AB, c, ref,
                            hydro, matrices, allocate, estimate, law, zdot, obs, ostep)
        activate(k, S, I)
        # Runge-Kutta stage 0 is the sample itself; then its bookkeeping at t_k: Θ, metrics, log
        at_limit = stage(0, k, t0, h, S, P, Q, W, KW, I, AB, c, hydro, adot, forces, zdot, obs)
        logging = log_every > 0 and (last or k == next_log)     # a count, not k % log_every
        if nzo > 0 or logging:
            lumped_disturbance(xp, dxp, taua, mp, theta)                    # E25
        account(t, h, last, at_limit, S, P, W, I, acc, True)
        if logging:
            row = log_sample(t, log, row, S, W, I)
            next_log += log_every
        if last:
            return status, k, bad, row
        for i in range(1, s):       # the other stages
            stage(i, k, t0, h, S, P, Q, W, KW, I, AB, c, hydro, adot, forces, zdot, obs)
        # new state, guarded
        combine(xp, Kp, AB, s, s, h, xs)
        combine(xa, Ka, AB, s, s, h, xas)
        if continuous:
            combine(z, Kz, AB, s, s, h, zs)
            combine(zo, Ko, AB, s, s, h, os)
        status, bad = guard(S, W, I, max_state)
        if status != OK:
            if log_every > 0 and k % log_every != 0:
                row = relog(k, t0, h, S, P, Q, W, KW, I, AB, c, log, row,
                            hydro, adot, forces, zdot, obs)
            return status, k, bad, row
        accept(S, W, I)
        if environment:
            env_mod.advance(k, h, xp, vp, ev)
        k += 1
        if k == k1 and k1 < n_total:
            return OK, k, 0, row


@kernel
def relog(k, t0, h, S, P, Q, W, KW, I, AB, c, log, row, hydro, adot, forces, zdot, obs):
    """After a divergence in step ``k``: the sample of the last good state (t_k) once more, into
    ``log[row]`` (the stages after it overwrote the work arrays); return the next row. Its own
    kernel, not a second way round the loop of :func:`run`: that cost each step about a tenth of
    its instructions (the specialised PD loop: 1287 -> 1142 per step, callgrind)."""
    xp, taua, mp, rp, dp = S[0], S[7], P[0], Q[0], Q[1]
    dxp, ref, d, theta, cache = W[4], W[10], W[11], W[12], W[15]
    t = t0 + k * h
    cache[0] = np.nan
    cache[1] = np.nan
    reference_at(t, rp, ref, cache)
    if I[I_DIST] != 0:
        disturbance_at(t, dp, d, cache)
    stage(0, k, t0, h, S, P, Q, W, KW, I, AB, c, hydro, adot, forces, zdot, obs)
    lumped_disturbance(xp, dxp, taua, mp, theta)                            # E25
    return log_sample(t, log, row, S, W, I)


@kernel
def log_sample(t, log, row, S, W, I):
    """Write the sample at ``t`` (the state ``S``, its stage-0 values in ``W``) into row ``row``
    of ``log``, in the columns of :func:`log_labels`; return the next row."""
    xp, xa, z, zo, tauc, cmd, ss = S[0], S[1], S[2], S[3], S[6], S[8], S[11]
    tau, ref, d, theta, aux, eo, xhat = W[8], W[10], W[11], W[12], W[14], W[17], W[19]
    log[row, 0] = t
    j = put(log, row, 1, xp)
    j = put(log, row, j, xa)
    j = put(log, row, j, z)
    j = put(log, row, j, zo)
    j = put(log, row, j, tau)
    j = put(log, row, j, tauc)
    j = put(log, row, j, ref)
    j = put(log, row, j, d)
    j = put(log, row, j, theta)
    j = put(log, row, j, aux)
    if I[I_SENSORS] != 0:
        for q in range(6):
            log[row, j + q] = ss[q]
        j += 6
    if I[I_ESTIMATOR] != 0:
        j = put(log, row, j, xhat)
    if I[I_ENV] != 0:
        for q in range(env_mod.OUT_SIZE - env_mod.LOG):
            log[row, j + q] = eo[env_mod.LOG + q]
        j += env_mod.OUT_SIZE - env_mod.LOG
    if I[I_LOG_CMD] != 0:
        j = put(log, row, j, cmd)
    return row + 1


def _signature():
    S_T = types.UniTuple(vec, len(S_NAMES))
    P_T = types.UniTuple(vec, len(P_NAMES))
    Q_T = types.UniTuple(mat, len(Q_NAMES))
    W_T = types.UniTuple(vec, len(W_NAMES))
    KW_T = types.UniTuple(mat, 4)
    ivec = int64[::1]
    return types.UniTuple(int64, 4)(
        S_T, int64, int64, int64, float64, float64, mat, vec, P_T, Q_T, ivec, float64, mat, int64,
        vec, W_T, KW_T, HYDRO_T, MATRICES_T, ALLOC_T, ADOT_T, FORCES_T, EST_T, LAW_T, ZDOT_T, OBS_T,
        OSTEP_T)


RUN_SIG = _signature()
CONTROL_SIG = types.void(
    int64, float64, float64, types.UniTuple(vec, len(S_NAMES)), types.UniTuple(vec, len(P_NAMES)),
    types.UniTuple(vec, len(W_NAMES)), types.UniTuple(mat, 4), int64[::1], mat, vec, vec,
    HYDRO_T, MATRICES_T, ALLOC_T, EST_T, LAW_T, ZDOT_T, OBS_T, OSTEP_T)


def loop():
    """The compiled :func:`run` (compiled on first use, then loaded from the disk cache)."""
    return compiled(run, RUN_SIG, frozen=True)


def controller_kernel():
    """The compiled :func:`control_step`."""
    return compiled(control_step, CONTROL_SIG, frozen=True)
