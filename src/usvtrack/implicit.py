"""Consistent (implicit) discretisation of the predefined-time laws: the scalar steps and solvers.

The implicit forms of PTC-FTTCS (:mod:`usvtrack.control.ptc_fttcs`) and PTC-SMO
(:mod:`usvtrack.observe.ptc_smo`) are built from the kernels here; docs/implicit.md derives every
equation (I1)–(I12) and says what is exact and what is approximate. In short:

* the predefined-time field e' = -k (|e|^{1-rho} + |e|^{1+rho}) sgn(e), k = pi / (2 rho T_c),
  becomes theta' = -pi / (2 T_c) Sign(theta) in theta = sgn(e) arctan(|e|^rho); its implicit Euler
  step there is exact, and in e it is the closed form :func:`pt_step` (I1)
  (Jiménez-Rodríguez et al., arXiv 2001.08318: "not only a consistent but exact discretization");
* set-valued terms (the robust xi_d Sign(s) of the law, the Sign of the observer) are stepped
  implicitly, which gives dead zones instead of chattering (Acary & Brogliato 2010; Brogliato &
  Polyakov 2021), :func:`dead_zone` (I3);
* the remaining scalar monotone equations are solved by a bracketed (safeguarded) Newton
  iteration with at most :data:`MAX_ITER` steps: :func:`solve_sliding` (I6) and
  :func:`solve_innovation` (I10);
* actuator limits: the command is projected onto the admissible box in the metric M^-1 (Gauss'
  principle of least constraint), :func:`project_box` (I8).

Kernels work on scalars (no allocation) and run unchanged under ``NUMBA_DISABLE_JIT=1``.
"""

from __future__ import annotations

import math

from ._jit import kernel
from .model import MINV
from .ops import fpow, sgn
from .trig import tanh

#: Cap on the iterations of the safeguarded Newton solvers. Each iteration either takes a Newton
#: step inside the bracket or halves it, so 200 iterations always reach double precision.
MAX_ITER = 200
#: Relative tolerance of the solvers (a few ulps).
TOL = 4e-16


def pt_constant(h: float, tc: float) -> float:
    """c = tan(pi h / (2 T_c)) of (I1) for a step ``h`` (s) and predefined time ``tc`` (s); ``inf``
    if h >= T_c (one step then reaches 0 from any state)."""
    if h >= tc:
        return math.inf
    return math.tan(0.5 * math.pi * h / tc)


@kernel
def _tan_step(e, rho, c):
    """(|e|, y, y⁺) of (I1): y = |e|^rho and y⁺ = tan(arctan(y) - pi h / (2 T_c)), 0 where the
    step reaches 0."""
    a = abs(e)
    if a == 0.0 or math.isinf(c):
        return a, 0.0, 0.0
    y = fpow(a, rho)
    if y <= c:
        return a, y, 0.0
    return a, y, (y - c) / (1.0 + c * y)


@kernel
def pt_step(e, rho, c):
    """Exact step Φ_h(e) of e' = -k (|e|^{1-rho} + |e|^{1+rho}) sgn(e), k = pi / (2 rho T_c) (I1).

    With y = |e|^rho and c = tan(pi h / (2 T_c)) (:func:`pt_constant`):
    Φ_h(e) = sgn(e) [max(0, (y - c) / (1 + c y))]^{1/rho}: the implicit Euler step of
    theta' ∈ -pi/(2 T_c) Sign(theta), theta = arctan(y), written with tan(a - b)."""
    a, y, y_next = _tan_step(e, rho, c)
    if y_next == 0.0:
        return 0.0
    return sgn(e) * fpow(y_next, 1.0 / rho)


@kernel
def pt_step_slope(e, rho, c):
    """dΦ_h/de of :func:`pt_step` (0 where the step reaches 0); in [0, 1)."""
    a, y, y_next = _tan_step(e, rho, c)
    if y_next == 0.0:
        return 0.0
    q = 1.0 + c * y
    return fpow(y_next, 1.0 / rho - 1.0) * fpow(a, rho - 1.0) * (1.0 + c * c) / (q * q)


@kernel
def dead_zone(e, w):
    """sgn(e) max(0, |e| - w): the implicit Euler step of e' ∈ -(w/h) Sign(e) (I3)."""
    a = abs(e) - w
    if a <= 0.0:
        return 0.0
    return sgn(e) * a


@kernel
def _newton_in_bracket(x, f, df, lo, hi):
    """One safeguarded Newton step for a root of an increasing function inside [lo, hi]: the
    residual f and slope df at x shrink the bracket, the Newton point is kept if it falls inside,
    else the midpoint is taken. Returns (x_new, lo, hi, converged)."""
    if f > 0.0:
        hi = x
    else:
        lo = x
    x_new = x - f / df if df > 0.0 else 0.5 * (lo + hi)
    if not (lo < x_new < hi):
        x_new = 0.5 * (lo + hi)
    return x_new, lo, hi, abs(x_new - x) <= TOL * x_new or hi - lo <= TOL * hi


@kernel
def surface(e, T, rho, c_half):
    """Discrete sliding function sigma_T(e) = (2/T) (e - Φ_{T/2}(e)) (I4), m/s for e in m."""
    return 2.0 * (e - pt_step(e, rho, c_half)) / T


@kernel
def solve_sliding(q, rho, c_half):
    """The p with 2 p - Φ_{T/2}(p) = q (I6): unique, sgn(p) = sgn(q), |q|/2 <= |p| <= |q|.

    Closed form p = q/2 where Φ_{T/2}(q/2) = 0; otherwise a Newton iteration kept inside the
    bracket (bisection when a step leaves it)."""
    aq = abs(q)
    if aq == 0.0:
        return 0.0
    lo, hi = 0.5 * aq, aq
    p = lo
    for _ in range(MAX_ITER):
        f = 2.0 * p - pt_step(p, rho, c_half) - aq
        if f == 0.0:
            break
        p, lo, hi, done = _newton_in_bracket(p, f, 2.0 - pt_step_slope(p, rho, c_half), lo, hi)
        if done:
            break
    return sgn(q) * p


@kernel
def innovation_residual(u, A1, A2, mu, beta1, beta2, slope1, ured, sign_form):
    """(G(u), G'(u)) of (I10) in u = sqrt(|e|): the PTC-SMO correction terms T alpha1 phi1 +
    T² alpha2 phi2 (E27/E28) at |e| = u², without the constant A2 of the sign form's Sign."""
    u2 = u * u
    u3 = u2 * u
    if sign_form != 0.0:                                  # E27
        g = u2 + A1 * (u + mu * u3) + A2 * 4.0 * mu * u2
        dg = 2.0 * u + A1 * (1.0 + 3.0 * mu * u2) + A2 * 8.0 * mu * u
        if ured != 0.0:
            g += A2 * 3.0 * mu * mu * u2 * u2
            dg += A2 * 12.0 * mu * mu * u3
        else:
            g += A2 * 3.0 * mu * u3
            dg += A2 * 9.0 * mu * u2
        return g, dg
    t1 = tanh(slope1 * u2)                                # E28
    t2 = tanh(beta2 * u2)
    d1 = slope1 * 2.0 * u * (1.0 - t1 * t1)
    d2 = beta2 * 2.0 * u * (1.0 - t2 * t2)
    g = u2 + A1 * (u + mu * u3) * t1 + A2 * (beta1 * t2 + 4.0 * mu * u2)
    dg = (2.0 * u + A1 * ((1.0 + 3.0 * mu * u2) * t1 + (u + mu * u3) * d1)
          + A2 * (beta1 * d2 + 8.0 * mu * u))
    if ured != 0.0:
        g += A2 * 3.0 * mu * mu * u2 * u2
        dg += A2 * 12.0 * mu * mu * u3
    else:
        g += A2 * 3.0 * mu * beta1 * u3 * t2
        dg += A2 * 3.0 * mu * beta1 * (3.0 * u2 * t2 + u3 * d2)
    return g, dg


@kernel
def solve_innovation(r, A1, A2, mu, beta1, beta2, slope1, ured, sign_form):
    """u >= 0 with G(u) = r (I10), for r >= 0; G is increasing with G(u) >= u² (and, in the sign
    form, G(u) >= A1 u), so u lies in [0, min(sqrt(r), r / A1)]. Newton from the upper end, kept
    inside the bracket (bisection when a step leaves it)."""
    if r <= 0.0:
        return 0.0
    lo, hi = 0.0, math.sqrt(r)
    if sign_form != 0.0 and A1 > 0.0:
        hi = min(hi, r / A1)
    u = hi
    for _ in range(MAX_ITER):
        g, dg = innovation_residual(u, A1, A2, mu, beta1, beta2, slope1, ured, sign_form)
        if g == r:
            break
        u, lo, hi, done = _newton_in_bracket(u, g - r, dg, lo, hi)
        if done:
            break
    return u


@kernel
def _solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, r0, r1, r2):
    """The solution of a 3x3 linear system by Cramer's rule (the systems here are nonsingular)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    x0 = (r0 * c00 + a01 * (a12 * r2 - r1 * a22) + a02 * (r1 * a21 - a11 * r2)) / det
    x1 = (a00 * (r1 * a22 - a12 * r2) + r0 * c01 + a02 * (a10 * r2 - r1 * a20)) / det
    x2 = (a00 * (a11 * r2 - r1 * a21) + a01 * (r1 * a20 - a10 * r2) + r0 * c02) / det
    return x0, x1, x2


@kernel
def _bound_of(state, b):
    """The value a coordinate is held at: 0 free (unused), 1 at +b, 2 at -b."""
    return b if state == 1 else -b


@kernel
def project_box(t0, t1, t2, b0, b1, b2, mp):
    """Projection of tau* = (t0, t1, t2) onto the box |tau_i| <= b_i in the metric M^-1 (I8):
    argmin (tau - tau*)^T M^-1 (tau - tau*) over the box, i.e. 0 ∈ M^-1 (tau - tau*) + N_box(tau).

    Returns ``(tau_0, tau_1, tau_2, limited)``. Exact: the unique KKT point is found among the 27
    patterns of free / upper / lower coordinates (each a 3x3 linear system); an infinite bound is
    never active. Falls back to clipping if rounding rejects every pattern.
    """
    if abs(t0) <= b0 and abs(t1) <= b1 and abs(t2) <= b2:
        return t0, t1, t2, 0.0
    h = (mp[MINV], mp[MINV + 1], mp[MINV + 2], mp[MINV + 3], mp[MINV + 4], mp[MINV + 5],
         mp[MINV + 6], mp[MINV + 7], mp[MINV + 8])
    scale = max(abs(t0), abs(t1), abs(t2))
    for pattern in range(1, 27):
        s0, s1, s2 = pattern % 3, (pattern // 3) % 3, pattern // 9
        if (s0 != 0 and math.isinf(b0)) or (s1 != 0 and math.isinf(b1)) or (s2 != 0 and math.isinf(b2)):
            continue
        # unknowns d = tau - tau*: (H d)_i = 0 on free coordinates, d_i = bound - t_i on held ones
        r0 = 0.0 if s0 == 0 else _bound_of(s0, b0) - t0
        r1 = 0.0 if s1 == 0 else _bound_of(s1, b1) - t1
        r2 = 0.0 if s2 == 0 else _bound_of(s2, b2) - t2
        d0, d1, d2 = _solve3(h[0] if s0 == 0 else 1.0, h[1] if s0 == 0 else 0.0, h[2] if s0 == 0 else 0.0,
                             h[3] if s1 == 0 else 0.0, h[4] if s1 == 0 else 1.0, h[5] if s1 == 0 else 0.0,
                             h[6] if s2 == 0 else 0.0, h[7] if s2 == 0 else 0.0, h[8] if s2 == 0 else 1.0,
                             r0, r1, r2)
        if s0 != 0:
            d0 = r0
        if s1 != 0:
            d1 = r1
        if s2 != 0:
            d2 = r2
        x0, x1, x2 = t0 + d0, t1 + d1, t2 + d2
        slack = 1e-12 * scale
        if ((s0 == 0 and abs(x0) > b0 + slack) or (s1 == 0 and abs(x1) > b1 + slack)
                or (s2 == 0 and abs(x2) > b2 + slack)):
            continue
        g0 = h[0] * d0 + h[1] * d1 + h[2] * d2          # gradient M^-1 (tau - tau*)
        g1 = h[3] * d0 + h[4] * d1 + h[5] * d2
        g2 = h[6] * d0 + h[7] * d1 + h[8] * d2
        gtol = 1e-12 * (abs(g0) + abs(g1) + abs(g2) + 1e-300)
        if ((s0 == 1 and g0 > gtol) or (s0 == 2 and g0 < -gtol) or (s1 == 1 and g1 > gtol)
                or (s1 == 2 and g1 < -gtol) or (s2 == 1 and g2 > gtol) or (s2 == 2 and g2 < -gtol)):
            continue
        return min(max(x0, -b0), b0), min(max(x1, -b1), b1), min(max(x2, -b2), b2), 1.0
    return min(max(t0, -b0), b0), min(max(t1, -b1), b1), min(max(t2, -b2), b2), 1.0


__all__ = ["MAX_ITER", "TOL", "pt_constant", "pt_step", "pt_step_slope", "dead_zone", "surface",
           "solve_sliding", "innovation_residual", "solve_innovation", "project_box"]
