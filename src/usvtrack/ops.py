"""Element-wise operators of SPEC §0.2 (E0), compiled, on scalars.

Kernels work on scalars and 3-tuples (no heap allocation in the hot loop), so these operators take
and return floats; apply them per component.
"""

from __future__ import annotations

import math

from . import trig
from ._jit import kernel

#: Floor used when a negative power of |x| is needed (SPEC §0.2): |x|^-a := max(|x|, EPS_POW)^-a.
EPS_POW = 1e-12


@kernel
def sgn(x):
    """sign(x) with sign(0) = 0 (E0)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@kernel
def fpow(x, a):
    """x^a for x >= 0, with the exponents the laws use (0, 1/2, 1, 3/2, 2, -1/2, -1) done by
    sqrt and products instead of the much slower general ``pow``."""
    if a == 0.5:
        return math.sqrt(x)
    if a == 1.5:
        return x * math.sqrt(x)
    if a == 1.0:
        return x
    if a == 2.0:
        return x * x
    if a == 0.0:
        return 1.0
    if a == -0.5:
        return 1.0 / math.sqrt(x)
    if a == -1.0:
        return 1.0 / x
    return x ** a


@kernel
def sig(x, a):
    """sig^a(x) = |x|^a sign(x) (E0)."""
    return fpow(abs(x), a) * sgn(x)


@kernel
def sat(x, b):
    """Saturation of width b > 0: 1 above b, x/b inside [-b, b], -1 below -b (E0)."""
    if x > b:
        return 1.0
    if x < -b:
        return -1.0
    return x / b


@kernel
def neg_pow(x, a):
    """|x|^-a with the SPEC §0.2 floor max(|x|, 1e-12), for a >= 0."""
    return fpow(max(abs(x), EPS_POW), -a)


@kernel
def switch(x, width):
    """sign(x) if ``width == 0``, else tanh(x / width): the smooth replacement of sgn."""
    if width == 0.0:
        return sgn(x)
    return trig.tanh(x / width)
