"""Sine, cosine and tanh written out as plain arithmetic, so that LLVM can vectorise them.

Numba lowers ``math.sin``, ``math.cos`` and ``math.tanh`` to calls into the platform's libm. A call
cannot be packed into SIMD registers (Numba >= 0.62 has no SVML: ``numba -s`` reports "llvmlite
Using SVML Patched LLVM: False", llvmlite issue #1390), so one call in a loop keeps the whole loop
scalar, and libm's last bit differs between platforms. These are plain arithmetic instead (T1–T6
of ``docs/architecture.md``, "Sine, cosine and tanh"):

* argument reduction ``x = q pi/2 + r``, ``q = round(2x/pi)``, ``|r| <= pi/4``, with pi/2 split in
  three parts (Cody & Waite 1980; the constants of fdlibm's ``e_rem_pio2.c``: the first two have
  33 significant bits, so ``q * part`` is exact for ``|q| < 2**20``)                           (T1)
* ``sin r`` and ``cos r`` by the minimax polynomials of fdlibm's ``k_sin.c`` and ``k_cos.c`` (Sun
  Microsystems 1993), with k_cos.c's compensated ``1 - r**2/2``                                 (T2)
* the quadrant ``q mod 4`` swaps and negates them                                               (T3)
* ``expm1 y = 2**k (expm1 r + 1) - 1`` with ``y = k ln2 + r``, ``|r| <= ln2/2`` (ln 2 in two parts,
  fdlibm's ``s_expm1.c``) and ``expm1 r`` by its Taylor series to ``r**14``                    (T4)
* ``tanh x = sgn(x) t / (t + 2)`` for ``|x| < 1`` and ``sgn(x) (1 - 2 / (t + 2))`` above, with
  ``t = expm1(2|x|)`` (the form of fdlibm's ``s_tanh.c``); 1 from ``|x| = 22``                (T5)
* below ``|x| = 1/4``, tanh by its Taylor series to ``x**21``                                  (T6)

Measured against glibc (``tests/test_trig.py``): sine and cosine within 1 ulp for ``|x| <= 100``
rad and 2 ulp for ``|x| <=`` :data:`ACCURATE_TO`, beyond which the error stays below half an ulp
of ``x`` itself; tanh within 1 ulp below ``|x| = 1/4`` and from 1, 2 ulp between. No calls, so a
loop of them vectorises; the sine and cosine have no branches, tanh one, which LLVM's vectoriser
turns into a select (the same bits). Scalars only (the compiled helpers never allocate); NumPy
post-processing keeps ``np.sin``, ``np.cos``, ``np.tanh``.

Every loop (single runs, batches, lanes) takes its sine, cosine and tanh from here (the laws, the
observer, ``usvtrack.ops.switch``), so they compute the same bits whatever the platform's libm and
a loop of them can vectorise. Measured in the loop: single runs of PTC-FTTCS + PTC-SMO 1.12x faster
than with libm's tanh, its lanes 1.05-1.6x (noisy; docs/architecture.md, "Sine, cosine and tanh";
``benchmarks/bench_tanh.py``).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ._jit import inline_everywhere, kernel, pow2, scalar_kernel

#: pi/2 = PIO2_1 + PIO2_2 + PIO2_2T (fdlibm e_rem_pio2.c: pio2_1, pio2_2, pio2_2t).
PIO2_1 = 1.57079632673412561417e+00
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21
#: Largest |x| (rad) for which the reduction (T1) is accurate to the last bit of ``r``.
ACCURATE_TO = 1.0e6

# fdlibm k_sin.c S1..S6 and k_cos.c C1..C6 (T2).
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@scalar_kernel
def sincos(x):
    """``(sin x, cos x)`` of a float ``x`` (rad), T1–T3."""
    inline_everywhere()
    q = np.floor(x * (2.0 / math.pi) + 0.5)
    r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_2T                           # T1
    z = r * r
    s = r + z * r * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))    # T2
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    quadrant = q - 4.0 * np.floor(0.25 * q)                                  # T3
    odd = (quadrant == 1.0) | (quadrant == 3.0)
    sin_x = c if odd else s
    cos_x = s if odd else c
    return (-sin_x if quadrant >= 2.0 else sin_x,
            -cos_x if (quadrant == 1.0) | (quadrant == 2.0) else cos_x)


@kernel
def sin(x):
    """``sin x`` (rad) by :func:`sincos`."""
    return sincos(x)[0]


@kernel
def cos(x):
    """``cos x`` (rad) by :func:`sincos`."""
    return sincos(x)[1]


# ln 2 = LN2_HI + LN2_LO (fdlibm s_expm1.c: ln2_hi has 32 significant bits, so k * LN2_HI is
# exact for |k| < 2**20) (T4).
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.0 / math.log(2.0)
#: |x| from which tanh x rounds to +-1 in binary64 (fdlibm s_tanh.c) (T5).
TANH_ONE = 22.0
# Taylor coefficients of expm1 (1/n!, n = 2..14: the next term is below 1e-19 at |r| = ln2/2) (T4).
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13, _E14 = (
    1.0 / math.factorial(n) for n in range(2, 15))


def _tanh_series(terms):
    """Odd Taylor coefficients ``x, x**3, ...`` of tanh, exact from tanh' = 1 - tanh**2."""
    a = [Fraction(0)] * (2 * terms + 1)
    for n in range(2 * terms):
        a[n + 1] = (Fraction(n == 0) - sum(a[i] * a[n - i] for i in range(n + 1))) / (n + 1)
    return tuple(float(c) for c in a[1::2])


# x**3 ... x**21 (T6): at |x| = 1/4 the first omitted term is below 1e-17 of tanh x.
_T3, _T5, _T7, _T9, _T11, _T13, _T15, _T17, _T19, _T21 = _tanh_series(11)[1:]


@kernel
def _expm1(y):
    """``exp(y) - 1`` for ``|y| <= 2 TANH_ONE`` (T4; tanh only needs this range). The series in
    Estrin's scheme: the same polynomial as Horner's, with a dependency chain of 5 multiply-adds
    instead of 13 (a tanh in an observer sits on the critical path of each Runge-Kutta stage)."""
    k = np.floor(y * _INV_LN2 + 0.5)
    r = (y - k * LN2_HI) - k * LN2_LO
    r2 = r * r
    r4 = r2 * r2
    q0 = (_E2 + _E3 * r) + (_E4 + _E5 * r) * r2
    q1 = (_E6 + _E7 * r) + (_E8 + _E9 * r) * r2
    q2 = (_E10 + _E11 * r) + (_E12 + _E13 * r) * r2
    p = r + r2 * ((q0 + q1 * r4) + (q2 + _E14 * r4) * (r4 * r4))
    s = pow2(k)
    return s * p + (s - 1.0)


@kernel
def tanh(x):
    """``tanh x`` of a float ``x``, T4–T6 (NaN stays NaN). One of the two forms runs: in scalar
    code a branch, which keeps single runs as fast as with libm's; inlined into a loop (a
    :func:`usvtrack._jit.kernel`), LLVM's vectoriser computes both and selects, which gives the
    same bits."""
    a = abs(x)
    if a < 0.25:
        w = a * a
        w2 = w * w
        w4 = w2 * w2
        q0 = (_T3 + _T5 * w) + (_T7 + _T9 * w) * w2
        q1 = (_T11 + _T13 * w) + (_T15 + _T17 * w) * w2
        z = a + a * w * ((q0 + q1 * w4) + (_T19 + _T21 * w) * (w4 * w4))  # T6 (Estrin)
    else:
        b = TANH_ONE if a > TANH_ONE else a
        t = _expm1(b + b)
        small = b < 1.0
        z = (t if small else -2.0) / (t + 2.0) + (0.0 if small else 1.0)    # T5, one division
    return math.copysign(z, x)


# -- small angles: the series (docs/environment.md N2), for rotating phasors by a small step

@kernel
def cis(a):
    """(cos a, sin a) for |a| <= 1 by the Taylor series to a^12 and a^13 (error below 1e-11; below
    1e-16 for |a| <= 0.25)."""
    a2 = a * a
    c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (
        1.0 / 40320.0 - a2 * (1.0 / 3628800.0 - a2 / 479001600.0)))))
    s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (
        1.0 / 362880.0 - a2 * (1.0 / 39916800.0 - a2 / 6227020800.0))))))
    return c, s


@kernel
def cis_tiny(a):
    """(cos a, sin a) for |a| <= 0.1 by the series to a^8 and a^9 (error below 3e-17)."""
    a2 = a * a
    c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 / 40320.0)))
    s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 / 362880.0))))
    return c, s


__all__ = ["sincos", "sin", "cos", "tanh", "cis", "cis_tiny", "ACCURATE_TO", "TANH_ONE"]
