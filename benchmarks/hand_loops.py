"""Hand-written, fully specialised Numba loops of two closed loops: the practical speed limit.

Straight-line scalar code for one fixed configuration each — Cybership II (paper_table2, standard
c13), RK4 with the control held over each step (ZOH), dt fixed by the caller. No arrays in the step,
no branches on options, no function pointers:

* :func:`pd_line`: computed-torque PD (kp = 1, kd = 2) on the line reference, no disturbance;
* :func:`ptc_line_tv1`: PTC-FTTCS (E34–E38, paper options: ρ switch, E35 derivative, Θ̂
  compensation) with PTC-SMO (E28 tanh form, E29 gains, paper third term) on the line with tv1.

Every number of a loop (the vessel, the gains, the reference, the disturbance, the metrics' window
and thresholds) comes from a named tuple ``c`` (:class:`Numbers`). The loops take their numbers
either from the literal :data:`NUMBERS`, which Numba folds into the code (the fully specialised
limit: zeros, ones and products of constants vanish), or, in their ``*_valued`` variant, from an
array argument, read once per call: the same code specialised on the kinds but not on the values,
as usvtrack's loops are (its parameters are arguments, never compiled in).

Each in two bookkeepings: ``*_full`` accumulates every run metric the simulator accumulates
(``usvtrack.metrics.accumulate``: settling, windowed RMS and max, peaks, effort, total variation,
energy, IAE, ITAE, and with the observer Θ (E25) and its error at every step): the same outputs,
hence the loop to compare usvtrack with. The lean ones keep only the sum of e², max |e| and the
effort, as earlier rounds measured.

The lock-step lanes (end of the file) advance several runs together, struct-of-arrays, with the
whole step the body of one loop over the runs: the ceiling of a SIMD batch. The PTC-FTTCS + PTC-SMO
lanes take the scalar loop's own step (:func:`ptc_law`, :func:`ptc_advance`), so each run is the
scalar loop's, bit for bit (tests/test_hand_loops.py).

Every loop is compiled with usvtrack's error model (``error_model="numpy"``, as
``usvtrack._jit.JIT_OPTIONS``: 1/0 gives inf). With Numba's default ("python") every division by a
value not known to be nonzero carries a zero test that raises, and in a loop over lanes that exit
keeps LLVM's vectoriser off ("early exit loop": the PTC lanes ran scalar, 5.1 M run-steps/s on one
thread against 14.5 M).

They are used by ``bench_closed_loop.py`` and checked against ``usvtrack.simulate`` there (final
states and metrics agree to ~1e-9), so the speed ratio compares the same computation.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.core import cgutils, errors
from numba.extending import intrinsic
from numba.np.unsafe.ndarray import to_fixed_tuple

from usvtrack._jit import stack_matrix, wide_vectors
from usvtrack.trig import cos, sincos, tanh

# Cybership II, paper_table2 (SPEC §2.2), derived M (E6/E7)
M11, M22, M23, M33 = 25.8, 33.8, 1.0948, 2.76
_DET = M22 * M33 - M23 * M23
SPEED = 0.05 * math.pi
#: The numbers of the loops: Cybership II (M, M^-1, the damping of E8), the PD gains, the line
#: (x_d = VX t, y_d = VY t, psi_d = P0 + VP t), PTC-FTTCS (Table 3) and PTC-SMO (E29),
#: tv1 (E15) and the metrics' window and thresholds.
Numbers = namedtuple("Numbers", (
    "M11 M22 M23 M33 I11 I22 I23 I33 XU XUU XUUU YV YVV YRV YR YVR YRR NV NVV NRV NR NVR NRR "
    "KP1 KP2 KP3 KD1 KD2 KD3 VX VY P0 VP "
    "TD2 RHO_SW XI_B XI_D DELTA_RHO A1 A2 A3SQ BETA1 BETA2 DX0 DX1 DY1 DP0 DP1 W_TV W_P "
    "T_AFTER EPS1 EPS2 EPS3 OBS1 OBS2"))
NUMBERS = Numbers(
    M11, M22, M23, M33, 1 / M11, M33 / _DET, -M23 / _DET, M22 / _DET,
    -0.7225, -1.3274, -5.8664, -0.8612, -36.2823, -0.805, 0.1079, -0.845, -3.45,
    0.1052, 5.0437, 0.13, -1.9, 0.08, -0.75,
    1.0, 1.0, 1.0, 2.0, 2.0, 2.0, SPEED, SPEED, 2.0, 0.2,
    0.05, 1.0, 0.06, 0.06, 1e-3, 16.0, 2.0, 13.8 ** 2, 1200.0, 5.870,
    -2.0, 24.0, 20.0, -2.0, 3.0, 0.1 * math.pi, 0.3 * math.pi,
    5.0, 0.1, 0.01, 0.001, 1.0, 0.1)
#: :data:`NUMBERS` as the array the ``*_valued`` loops take.
NUMBERS_ARRAY = np.array(NUMBERS, dtype=float)
_N_NUMBERS = len(NUMBERS)


@njit(inline="always")
def literal(given):
    """The loop's numbers compiled in (``given`` is ignored)."""
    return NUMBERS


@njit(inline="always")
def valued(given):
    """The loop's numbers read from the array ``given`` (:data:`NUMBERS_ARRAY`'s layout)."""
    return Numbers(*to_fixed_tuple(given, _N_NUMBERS))


@njit(inline="always")
def hydro(u, v, r, c):
    c13 = -c.M22 * v - c.M23 * r
    c23 = c.M11 * u
    au, av, ar = abs(u), abs(v), abs(r)
    d11 = -c.XU - c.XUU * au - c.XUUU * u * u
    d22 = -c.YV - c.YVV * av - c.YRV * ar
    d23 = -c.YR - c.YVR * av - c.YRR * ar
    d32 = -c.NV - c.NVV * av - c.NRV * ar
    d33 = -c.NR - c.NVR * av - c.NRR * ar
    return (c13 * r + d11 * u, c23 * r + d22 * v + d23 * r, -c13 * u - c23 * v + d32 * v + d33 * r)


@njit(inline="always")
def plant(psi, u, v, r, X, Y, N, dx, dy, dpsi, c):
    """eta_dot and nu_dot of E4/E5 with the earth-frame disturbance (dx, dy, dpsi) of E10."""
    sp, cp = sincos(psi)
    n1, n2, n3 = hydro(u, v, r, c)
    a1 = c.I11 * (X - n1)
    a2 = c.I22 * (Y - n2) + c.I23 * (N - n3)
    a3 = c.I23 * (Y - n2) + c.I33 * (N - n3)
    return (cp * u - sp * v, sp * u + cp * v, r,
            a1 + cp * dx + sp * dy, a2 - sp * dx + cp * dy, a3 + dpsi)


# -- run metrics -----------------------------------------------------------------------------
#
# Two bookkeepings with one interface, ``step(m, k, t, h, e1, e2, e3, X, Y, N, u, v, r, obs_err,
# applied, c)`` on a tuple ``m`` of scalars: ``lean`` (sum of e², max |e|, effort over the applied
# steps) and ``full``: what the simulator accumulates (``usvtrack.metrics.accumulate``), specialised
# for this file's configuration (window from c.T_AFTER, settling and observer thresholds of
# :data:`NUMBERS`, ideal actuators: tau_c = tau, never saturated), including the final sample
# (``applied`` False).

nan = math.nan
LEAN0 = (0.0, 0.0, 0.0)
#: settle (3), observer settle (2), samples after T_AFTER, sum e² (3), max |e| (3), observer max,
#: effort, peak tau (3), peak tau after (3), total variation (3), previous tau (3), energy, IAE
#: (3), ITAE (3), time of the last sample, final error (3), peak commanded tau (3), applied time.
#: The simulator's saturated time is zero here (ideal actuators never saturate): no entry.
FULL0 = (nan, nan, nan, nan, nan) + (0.0,) * 36
FULL_NAMES = ("settle1", "settle2", "settle3", "obs_settle1", "obs_settle2", "n_after", "se1",
              "se2", "se3", "me1", "me2", "me3", "obs_max", "effort", "peak1", "peak2", "peak3",
              "peak_after1", "peak_after2", "peak_after3", "tv1", "tv2", "tv3", "prev1", "prev2",
              "prev3", "energy", "iae1", "iae2", "iae3", "itae1", "itae2", "itae3", "t_last",
              "final1", "final2", "final3", "peak_c1", "peak_c2", "peak_c3", "applied_time")


@njit(inline="always")
def lean(m, k, t, h, e1, e2, e3, X, Y, N, u, v, r, obs_err, applied, c):
    if not applied:
        return m
    se, me, eff = m
    return (se + e1 * e1 + e2 * e2 + e3 * e3, max(me, abs(e1), abs(e2), abs(e3)),
            eff + (X * X + Y * Y + N * N) * h)


@njit(inline="always")
def full(m, k, t, h, e1, e2, e3, X, Y, N, u, v, r, obs_err, applied, c):
    (s1, s2, s3, o1, o2, na, q1, q2, q3, x1, x2, x3, om, eff, p1, p2, p3, a1, a2, a3,
     v1, v2, v3, t1, t2, t3, en, i1, i2, i3, j1, j2, j3, tl, f1, f2, f3, g1, g2, g3, ta) = m
    tl, f1, f2, f3 = t, e1, e2, e3
    b1, b2, b3 = abs(e1), abs(e2), abs(e3)
    emax = max(b1, b2, b3)
    s1, s2, s3 = (t if emax >= c.EPS1 else s1), (t if emax >= c.EPS2 else s2), (t if emax >= c.EPS3 else s3)
    if obs_err >= 0.0:
        o1, o2 = (t if obs_err >= c.OBS1 else o1), (t if obs_err >= c.OBS2 else o2)
    late = t >= c.T_AFTER
    if late:
        na += 1.0
        q1, q2, q3 = q1 + e1 * e1, q2 + e2 * e2, q3 + e3 * e3
        x1, x2, x3 = max(x1, b1), max(x2, b2), max(x3, b3)
        if obs_err >= 0.0:
            om = max(om, obs_err)
    if applied:
        eff += (X * X + Y * Y + N * N) * h
        c1, c2, c3 = abs(X), abs(Y), abs(N)
        p1, p2, p3 = max(p1, c1), max(p2, c2), max(p3, c3)
        g1, g2, g3 = max(g1, c1), max(g2, c2), max(g3, c3)       # tau_c = tau: ideal actuators
        ta += h
        if late:
            a1, a2, a3 = max(a1, c1), max(a2, c2), max(a3, c3)
        if k > 0:
            v1, v2, v3 = v1 + abs(X - t1), v2 + abs(Y - t2), v3 + abs(N - t3)
        t1, t2, t3 = X, Y, N
        en += abs(X * u + Y * v + N * r) * h
        b1, b2, b3 = b1 * h, b2 * h, b3 * h
        i1, i2, i3 = i1 + b1, i2 + b2, i3 + b3
        j1, j2, j3 = j1 + t * b1, j2 + t * b2, j3 + t * b3
    return (s1, s2, s3, o1, o2, na, q1, q2, q3, x1, x2, x3, om, eff, p1, p2, p3, a1, a2, a3,
            v1, v2, v3, t1, t2, t3, en, i1, i2, i3, j1, j2, j3, tl, f1, f2, f3, g1, g2, g3, ta)


@njit(inline="always")
def packed(states, m):
    """The final states and the metrics tuple as one array."""
    out = np.empty(len(states) + len(m))
    for i in range(len(states)):
        out[i] = states[i]
    for i in range(len(m)):
        out[len(states) + i] = m[i]
    return out


def _pd(metrics, m0, numbers):
    @njit(cache=True, error_model="numpy")
    def pd_line(x0, y0, psi0, u0, v0, r0, h, n, given=None):
        """n RK4 steps of the PD closed loop; returns the final state and the metrics."""
        c = numbers(given)
        x, y, psi, u, v, r = x0, y0, psi0, u0, v0, r0
        m = m0
        for k in range(n + 1):
            t = k * h
            xd, yd, pd = c.VX * t, c.VY * t, c.P0 + c.VP * t
            sp, cp = sincos(psi)
            ex, ey, ep = x - xd, y - yd, psi - pd
            dx_, dy_ = cp * u - sp * v, sp * u + cp * v
            edx, edy, edp = dx_ - c.VX, dy_ - c.VY, r - c.VP
            a1, a2, a3 = -c.KD1 * edx - c.KP1 * ex, -c.KD2 * edy - c.KP2 * ey, -c.KD3 * edp - c.KP3 * ep
            b1, b2 = a1 + r * dy_, a2 - r * dx_              # a - S(r) eta_dot
            q1, q2, q3 = cp * b1 + sp * b2, -sp * b1 + cp * b2, a3
            n1, n2, n3 = hydro(u, v, r, c)
            X, Y, N = n1 + c.M11 * q1, n2 + c.M22 * q2 + c.M23 * q3, n3 + c.M23 * q2 + c.M33 * q3
            m = metrics(m, k, t, h, ex, ey, ep, X, Y, N, u, v, r, -1.0, k < n, c)
            if k == n:
                break
            k1 = plant(psi, u, v, r, X, Y, N, 0.0, 0.0, 0.0, c)
            k2 = plant(psi + 0.5 * h * k1[2], u + 0.5 * h * k1[3], v + 0.5 * h * k1[4],
                       r + 0.5 * h * k1[5], X, Y, N, 0.0, 0.0, 0.0, c)
            k3 = plant(psi + 0.5 * h * k2[2], u + 0.5 * h * k2[3], v + 0.5 * h * k2[4],
                       r + 0.5 * h * k2[5], X, Y, N, 0.0, 0.0, 0.0, c)
            k4 = plant(psi + h * k3[2], u + h * k3[3], v + h * k3[4], r + h * k3[5], X, Y, N,
                       0.0, 0.0, 0.0, c)
            x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            y += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            psi += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            u += h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
            v += h / 6.0 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
            r += h / 6.0 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        return packed((x, y, psi, u, v, r), m)
    return pd_line


#: the PD loop with (sum e², max |e|, effort) and with the simulator's metrics (FULL_NAMES); the
#: latter with its numbers as an argument (``given``: :data:`NUMBERS_ARRAY`)
pd_line = _pd(lean, LEAN0, literal)
pd_line_full = _pd(full, FULL0, literal)
pd_line_full_valued = _pd(full, FULL0, valued)


# PTC-FTTCS (Table 3 defaults, ρ = 1/2 and the switch to c.RHO_SW = 1: the code of those exponents)
# and PTC-SMO (E29 gains)


@njit(inline="always")
def sat(s, c):
    return 1.0 if s > c.XI_B else (-1.0 if s < -c.XI_B else s / c.XI_B)


@njit(inline="always")
def ptc_axis(e1, e2, dd_ref, theta_hat, c):
    """w of E37 for one axis (E34, E35, E38)."""
    rho = 0.5
    k = math.pi / (2.0 * c.TD2 * rho)
    a = abs(e1)
    s = e2 + k * (math.sqrt(a) + a * math.sqrt(a)) * sat(e1, c)
    if s != 0.0 and a < c.DELTA_RHO:
        rho = 1.0
        k = math.pi / (2.0 * c.TD2 * c.RHO_SW)
        s = e2 + k * (1.0 + a * a) * sat(e1, c)
    if rho == 0.5:
        g = 0.5 / math.sqrt(max(a, 1e-12)) + 1.5 * math.sqrt(a)
        sa = abs(s)
        mag = math.sqrt(sa) + sa * math.sqrt(sa)
    else:
        g = 2.0 * a
        sa = abs(s)
        mag = 1.0 + sa * sa
    ss = sat(s, c)
    return dd_ref - theta_hat - k * g * e2 - k * mag * ss - c.XI_D * ss


@njit(inline="always")
def smo_axis(e, bt, theta_hat, c):
    """(x2_hat_dot, theta_hat_dot) of E28 for one axis."""
    ae = abs(e)
    rt = math.sqrt(ae)
    th = tanh(c.BETA2 * e)
    return (bt + theta_hat + c.A1 * (rt + c.A3SQ * ae * rt) * th,
            c.A2 * (c.BETA1 * th + 4.0 * c.A3SQ * e + 3.0 * c.A3SQ * c.BETA1 * ae * rt * th))


@njit(inline="always")
def ptc_rhs(t, psi, u, v, r, o1, o2, o3, o4, o5, o6, X, Y, N, c):
    """Plant (with tv1, E15) and observer derivatives at time t."""
    cw = cos(c.W_TV * t)
    dx, dy, dpsi = c.DX1 * cw + c.DX0, c.DY1 * cw, c.DP1 * cos(c.W_P * t) + c.DP0
    p = plant(psi, u, v, r, X, Y, N, dx, dy, dpsi, c)
    sp, cp = sincos(psi)
    m1, m2, m3 = c.I11 * X, c.I22 * Y + c.I23 * N, c.I23 * Y + c.I33 * N     # B tau = R M^-1 tau
    b1, b2, b3 = cp * m1 - sp * m2, sp * m1 + cp * m2, m3
    q1 = smo_axis(p[0] - o1, b1, o4, c)
    q2 = smo_axis(p[1] - o2, b2, o5, c)
    q3 = smo_axis(p[2] - o3, b3, o6, c)
    return p, (q1[0], q2[0], q3[0], q1[1], q2[1], q3[1])


@njit(inline="always")
def ptc_law(s, k, t, h, m, applied, metrics, c):
    """The control instant of the PTC-FTTCS + PTC-SMO loop at t = k h from the 12 states ``s``:
    tau = (X, Y, N), the first Runge–Kutta stage (p1, g1) and the metrics ``m`` updated."""
    x, y, psi, u, v, r, o1, o2, o3, o4, o5, o6 = s
    sp, cp = sincos(psi)
    ex, ey, ep = x - c.VX * t, y - c.VY * t, psi - (c.P0 + c.VP * t)
    edx, edy, edp = cp * u - sp * v - c.VX, sp * u + cp * v - c.VY, r - c.VP
    w1, w2, w3 = (ptc_axis(ex, edx, 0.0, o4, c), ptc_axis(ey, edy, 0.0, o5, c),
                  ptc_axis(ep, edp, 0.0, o6, c))
    q1, q2 = cp * w1 + sp * w2, -sp * w1 + cp * w2              # tau = M R^T w
    X, Y, N = c.M11 * q1, c.M22 * q2 + c.M23 * w3, c.M23 * q2 + c.M33 * w3
    p1, g1 = ptc_rhs(t, psi, u, v, r, o1, o2, o3, o4, o5, o6, X, Y, N, c)
    # Θ = R nu_dot + S(r) eta_dot - R M^-1 tau (E25) against the observer's estimate
    m1, m2, m3 = c.I11 * X, c.I22 * Y + c.I23 * N, c.I23 * Y + c.I33 * N
    th1 = cp * p1[3] - sp * p1[4] - r * p1[1] - (cp * m1 - sp * m2)
    th2 = sp * p1[3] + cp * p1[4] + r * p1[0] - (sp * m1 + cp * m2)
    th3 = p1[5] - m3
    obs_err = max(abs(th1 - o4), abs(th2 - o5), abs(th3 - o6))
    m = metrics(m, k, t, h, ex, ey, ep, X, Y, N, u, v, r, obs_err, applied, c)
    return X, Y, N, p1, g1, m


@njit(inline="always")
def ptc_advance(s, t, h, X, Y, N, p1, g1, c):
    """The 12 states one RK4 step on from ``s``, the control held (ZOH), stage 1 given."""
    x, y, psi, u, v, r, o1, o2, o3, o4, o5, o6 = s
    hh = 0.5 * h
    p2, g2 = ptc_rhs(t + hh, psi + hh * p1[2], u + hh * p1[3], v + hh * p1[4], r + hh * p1[5],
                     o1 + hh * g1[0], o2 + hh * g1[1], o3 + hh * g1[2], o4 + hh * g1[3],
                     o5 + hh * g1[4], o6 + hh * g1[5], X, Y, N, c)
    p3, g3 = ptc_rhs(t + hh, psi + hh * p2[2], u + hh * p2[3], v + hh * p2[4], r + hh * p2[5],
                     o1 + hh * g2[0], o2 + hh * g2[1], o3 + hh * g2[2], o4 + hh * g2[3],
                     o5 + hh * g2[4], o6 + hh * g2[5], X, Y, N, c)
    p4, g4 = ptc_rhs(t + h, psi + h * p3[2], u + h * p3[3], v + h * p3[4], r + h * p3[5],
                     o1 + h * g3[0], o2 + h * g3[1], o3 + h * g3[2], o4 + h * g3[3],
                     o5 + h * g3[4], o6 + h * g3[5], X, Y, N, c)
    w = h / 6.0
    return (x + w * (p1[0] + 2.0 * p2[0] + 2.0 * p3[0] + p4[0]),
            y + w * (p1[1] + 2.0 * p2[1] + 2.0 * p3[1] + p4[1]),
            psi + w * (p1[2] + 2.0 * p2[2] + 2.0 * p3[2] + p4[2]),
            u + w * (p1[3] + 2.0 * p2[3] + 2.0 * p3[3] + p4[3]),
            v + w * (p1[4] + 2.0 * p2[4] + 2.0 * p3[4] + p4[4]),
            r + w * (p1[5] + 2.0 * p2[5] + 2.0 * p3[5] + p4[5]),
            o1 + w * (g1[0] + 2.0 * g2[0] + 2.0 * g3[0] + g4[0]),
            o2 + w * (g1[1] + 2.0 * g2[1] + 2.0 * g3[1] + g4[1]),
            o3 + w * (g1[2] + 2.0 * g2[2] + 2.0 * g3[2] + g4[2]),
            o4 + w * (g1[3] + 2.0 * g2[3] + 2.0 * g3[3] + g4[3]),
            o5 + w * (g1[4] + 2.0 * g2[4] + 2.0 * g3[4] + g4[4]),
            o6 + w * (g1[5] + 2.0 * g2[5] + 2.0 * g3[5] + g4[5]))


def _ptc(metrics, m0, numbers):
    @njit(cache=True, error_model="numpy")
    def ptc_line_tv1(s0, h, n, given=None):
        """n RK4 steps of the PTC-FTTCS + PTC-SMO closed loop from the 12 states ``s0``; returns
        the final states and the metrics."""
        c = numbers(given)
        s = to_fixed_tuple(s0, 12)
        m = m0
        for k in range(n):
            t = k * h
            X, Y, N, p1, g1, m = ptc_law(s, k, t, h, m, True, metrics, c)
            s = ptc_advance(s, t, h, X, Y, N, p1, g1, c)
        m = ptc_law(s, n, n * h, h, m, False, metrics, c)[5]
        return packed(s, m)
    return ptc_line_tv1


ptc_line_tv1 = _ptc(lean, LEAN0, literal)
ptc_line_tv1_full = _ptc(full, FULL0, literal)
ptc_line_tv1_full_valued = _ptc(full, FULL0, valued)


# -- lock-step lanes: the SIMD ceiling of a batch ------------------------------------------------
#
# ``pd_line_lanes`` advances B runs of the PD closed loop together, struct-of-arrays: the state is
# a (9, B) array and the whole step (law, four RK4 stages, metrics) is the body of one loop over
# the lanes, so LLVM's loop vectoriser can pack lanes into SIMD registers. With ``math.sin`` /
# ``math.cos`` the calls stay scalar (no vector libm: Numba >= 0.62 has no SVML); usvtrack's own
# ``trig.sincos`` (the sine and cosine of every loop here and of usvtrack's) is plain arithmetic
# and vectorises.


@njit(inline="always")
def sincos_libm(x):
    return math.sin(x), math.cos(x)


def _lanes(sincos):
    @njit(inline="always")
    def rates(psi, u, v, r, X, Y, N):
        sp, cp = sincos(psi)
        c = NUMBERS
        n1, n2, n3 = hydro(u, v, r, c)
        return (cp * u - sp * v, sp * u + cp * v, r, c.I11 * (X - n1),
                c.I22 * (Y - n2) + c.I23 * (N - n3), c.I23 * (Y - n2) + c.I33 * (N - n3))

    @njit(cache=True, error_model="numpy")
    def pd_line_lanes(E0, h, n):
        """n RK4 steps of B = len(E0) PD closed loops in lock-step from the initial poses E0 (B, 3);
        returns (B, 9): final states and (sum e², max |e|, effort), as :func:`pd_line`."""
        wide_vectors()             # AVX-512 where the machine has it, as usvtrack's lanes
        B = E0.shape[0]
        X_ = np.zeros((9, B))
        for l in range(B):
            X_[0, l], X_[1, l], X_[2, l] = E0[l, 0], E0[l, 1], E0[l, 2]
        for k in range(n):
            t = k * h
            xd, yd, pd = SPEED * t, SPEED * t, 0.2 * t + 2.0
            for l in range(B):
                x, y, psi, u, v, r = X_[0, l], X_[1, l], X_[2, l], X_[3, l], X_[4, l], X_[5, l]
                sp, cp = sincos(psi)
                ex, ey, ep = x - xd, y - yd, psi - pd
                dx_, dy_ = cp * u - sp * v, sp * u + cp * v
                edx, edy, edp = dx_ - SPEED, dy_ - SPEED, r - 0.2
                a1, a2, a3 = -2.0 * edx - ex, -2.0 * edy - ey, -2.0 * edp - ep
                b1, b2 = a1 + r * dy_, a2 - r * dx_
                q1, q2, q3 = cp * b1 + sp * b2, -sp * b1 + cp * b2, a3
                n1, n2, n3 = hydro(u, v, r, NUMBERS)
                X, Y, N = n1 + M11 * q1, n2 + M22 * q2 + M23 * q3, n3 + M23 * q2 + M33 * q3
                X_[6, l] += ex * ex + ey * ey + ep * ep
                X_[7, l] = max(X_[7, l], max(abs(ex), max(abs(ey), abs(ep))))
                X_[8, l] += (X * X + Y * Y + N * N) * h
                k1 = rates(psi, u, v, r, X, Y, N)
                k2 = rates(psi + 0.5 * h * k1[2], u + 0.5 * h * k1[3], v + 0.5 * h * k1[4],
                           r + 0.5 * h * k1[5], X, Y, N)
                k3 = rates(psi + 0.5 * h * k2[2], u + 0.5 * h * k2[3], v + 0.5 * h * k2[4],
                           r + 0.5 * h * k2[5], X, Y, N)
                k4 = rates(psi + h * k3[2], u + h * k3[3], v + h * k3[4], r + h * k3[5], X, Y, N)
                w = h / 6.0
                X_[0, l] = x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                X_[1, l] = y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
                X_[2, l] = psi + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
                X_[3, l] = u + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
                X_[4, l] = v + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
                X_[5, l] = r + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        return X_.T.copy()

    return pd_line_lanes


#: lock-step PD lanes with usvtrack's sine/cosine (bit-identical to :func:`pd_line`) and with
#: libm's (within ~1e-13 of it): what the lanes would gain without a vectorisable sine/cosine.
pd_line_lanes_poly = _lanes(sincos)
pd_line_lanes_libm = _lanes(sincos_libm)


@intrinsic
def column(typingctx, S, l, n):
    """Column ``l`` of the 2-d array ``S`` as a tuple of its first ``n`` (a literal) entries: one
    load each, no array view (a view counts references, which keeps a lane loop scalar)."""
    if not isinstance(n, types.IntegerLiteral):
        raise errors.RequireLiteralValue(n)
    size = n.literal_value

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        loads = [builder.load(cgutils.get_item_pointer(context, builder, sig.args[0], ary,
                                                       [context.get_constant(types.intp, i), args[1]]))
                 for i in range(size)]
        return context.make_tuple(builder, sig.return_type, loads)
    return types.UniTuple(S.dtype, size)(S, l, n), codegen


@intrinsic
def put_column(typingctx, S, l, values):
    """Store the tuple ``values`` into the first entries of column ``l`` of ``S``."""
    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        for i in range(len(sig.args[2])):
            builder.store(builder.extract_value(args[2], i),
                          cgutils.get_item_pointer(context, builder, sig.args[0], ary,
                                                   [context.get_constant(types.intp, i), args[1]]))
        return context.get_dummy_value()
    return types.none(S, l, values), codegen


#: runs per block of the hand PTC-FTTCS + PTC-SMO lanes
LANES = 8


def _ptc_lanes(metrics, m0):
    rows = 12 + len(m0)

    @njit(cache=True, error_model="numpy")
    def ptc_line_tv1_lanes(S0, h, n):
        """n RK4 steps of B = LANES PTC-FTTCS + PTC-SMO closed loops in lock-step from the states
        S0 (B, 12); returns (B, 12 + metrics), as :func:`ptc_line_tv1` for each row. B is a
        constant and S on the stack: in a heap array of run-time width LLVM cannot tell the rows
        apart and keeps the loop scalar ("unsafe dependent memory operations")."""
        wide_vectors()
        c = NUMBERS
        B = LANES
        S = stack_matrix(rows, LANES)
        for l in range(B):
            put_column(S, l, to_fixed_tuple(S0[l], 12) + m0)
        for k in range(n):
            t = k * h
            for l in range(B):
                sm = column(S, l, rows)
                X, Y, N, p1, g1, m = ptc_law(sm[:12], k, t, h, sm[12:], True, metrics, c)
                put_column(S, l, ptc_advance(sm[:12], t, h, X, Y, N, p1, g1, c) + m)
        for l in range(B):
            sm = column(S, l, rows)
            put_column(S, l, sm[:12] + ptc_law(sm[:12], n, n * h, h, sm[12:], False, metrics, c)[5])
        out = np.empty((B, rows))
        for l in range(B):
            for i in range(rows):
                out[l, i] = S[i, l]
        return out
    return ptc_line_tv1_lanes


#: lock-step PTC-FTTCS + PTC-SMO lanes (every number compiled in): with the lean metrics, the SIMD
#: ceiling of this closed loop; with the simulator's (FULL_NAMES), the same outputs as usvtrack's
#: lanes. Each row is bit-identical to the scalar loop's.
ptc_line_tv1_lanes = _ptc_lanes(lean, LEAN0)
ptc_line_tv1_lanes_full = _ptc_lanes(full, FULL0)
