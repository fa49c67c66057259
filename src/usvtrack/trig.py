"""Sine and cosine of the compiled loop: written out, so that LLVM can vectorise them.

Numba lowers ``math.sin`` / ``math.cos`` to calls into the platform's libm. A call cannot be
packed into SIMD registers (Numba >= 0.62 has no SVML: ``numba -s`` reports "llvmlite Using SVML
Patched LLVM: False", llvmlite issue #1390), so one call in a loop keeps the whole loop scalar, and
libm's last bit differs between platforms. :func:`sincos` is plain arithmetic instead (T1–T3 of
``docs/architecture.md``, "Sine and cosine"):

* argument reduction ``x = q pi/2 + r``, ``q = round(2x/pi)``, ``|r| <= pi/4``, with pi/2 split in
  three parts (Cody & Waite 1980; the constants of fdlibm's ``e_rem_pio2.c``: the first two have
  33 significant bits, so ``q * part`` is exact for ``|q| < 2**20``)                           (T1)
* ``sin r`` and ``cos r`` by the minimax polynomials of fdlibm's ``k_sin.c`` and ``k_cos.c`` (Sun
  Microsystems 1993), with k_cos.c's compensated ``1 - r**2/2``                                 (T2)
* the quadrant ``q mod 4`` swaps and negates them                                               (T3)

Measured against glibc (``tests/test_trig.py``): within 1 ulp for ``|x| <= 100`` rad and 2 ulp for
``|x| <=`` :data:`ACCURATE_TO`; beyond, the error stays below half an ulp of ``x`` itself. No
branches and no calls, so the same operations run in a scalar loop and in a vectorised one: every
loop (single runs, batches, lanes) computes the same bits, whatever the platform's libm. Scalars
only (the compiled helpers never allocate); NumPy post-processing keeps ``np.sin`` / ``np.cos``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel, scalar_kernel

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


__all__ = ["sincos", "sin", "cos", "cis", "cis_tiny", "ACCURATE_TO"]
