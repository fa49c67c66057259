"""usvtrack's own sine, cosine and tanh (usvtrack.trig, T1-T6): accuracy against glibc,
identities, special values, that their loops vectorise, and that a vectorised loop computes the
same bits as a scalar one."""

from __future__ import annotations

import math
import platform
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numba import njit

from usvtrack import trig
from usvtrack._jit import DISABLED, pow2, python


@njit(cache=True)
def _both(x):
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.size):           # no call left in the loop: LLVM may vectorise it
        s[i], c[i] = trig.sincos(x[i])
    return s, c


@njit(cache=True, fastmath=False)
def _one_by_one(x):
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = trig.sin(x[i]), trig.cos(x[i])
        if s[i] > 2.0:                # an exit the vectoriser cannot take: this loop stays scalar
            break
    return s, c


def _mapped(fn):
    """A compiled loop ``y[i] = fn(x[i])`` with no call left in it (LLVM may vectorise it), with
    the loop's error model (a division that may raise would keep a branch of tanh scalar)."""
    @njit(error_model="numpy")
    def loop(x):
        y = np.empty_like(x)
        for i in range(x.size):
            y[i] = fn(x[i])
        return y
    return loop


_tanh, _expm1, _pow2 = _mapped(trig.tanh), _mapped(trig._expm1), _mapped(pow2)


@njit(cache=True)
def _tanh_one_by_one(x):
    y = np.empty_like(x)
    for i in range(x.size):
        y[i] = trig.tanh(x[i])
        if y[i] > 2.0:                # stays scalar, as in _one_by_one
            break
    return y


def ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize(("bound", "ulp"), [(math.pi / 4, 1.0), (2 * math.pi, 1.0), (100.0, 1.0),
                                            (1e4, 2.0), (trig.ACCURATE_TO, 2.0)])
def test_within_an_ulp_or_two_of_glibc(bound, ulp):
    x = np.random.default_rng(7).uniform(-bound, bound, 400_000)
    s, c = _both(x)
    assert ulps(s, np.sin(x)).max() <= ulp
    assert ulps(c, np.cos(x)).max() <= ulp
    assert np.mean(s == np.sin(x)) > 0.75          # most results are glibc's bits


def test_near_multiples_of_half_pi():
    k = np.arange(-4000, 4000)
    x = np.concatenate([k * np.pi / 2, np.nextafter(k * np.pi / 2, np.inf), k * np.pi / 4])
    s, c = _both(x)
    assert ulps(s, np.sin(x)).max() <= 1.0         # tiny results keep their relative accuracy
    assert ulps(c, np.cos(x)).max() <= 1.0


@pytest.mark.parametrize("bound", [1e7, 1e9, 1e12])
def test_beyond_the_accurate_range_error_below_half_an_ulp_of_x(bound):
    x = np.random.default_rng(3).uniform(-bound, bound, 100_000)
    s, c = _both(x)
    half_ulp_x = 0.5 * np.spacing(np.abs(x))
    assert np.all(np.abs(s - np.sin(x)) <= half_ulp_x)
    assert np.all(np.abs(c - np.cos(x)) <= half_ulp_x)


def test_special_values():
    s, c = _both(np.array([np.nan, np.inf, -np.inf, 0.0, 1e-300, -1e-300]))
    assert np.all(np.isnan(s[:3])) and np.all(np.isnan(c[:3]))
    assert list(s[3:]) == [0.0, 1e-300, -1e-300] and list(c[3:]) == [1.0, 1.0, 1.0]


@given(st.floats(-1e5, 1e5))
def test_identities(x):
    s, c = trig.sincos(x)
    assert abs(s * s + c * c - 1.0) <= 4e-16
    ns, nc = trig.sincos(-x)
    assert abs(ns + s) <= 2.3e-16 and abs(nc - c) <= 2.3e-16
    assert trig.sin(x) == s and trig.cos(x) == c
    assert python(trig.sincos)(x) == (s, c)       # the plain-Python function: the same bits


def test_vectorised_and_scalar_loops_agree_bit_for_bit():
    x = np.random.default_rng(11).uniform(-50.0, 50.0, 10_001)
    s1, c1 = _both(x)
    s2, c2 = _one_by_one(x)
    assert np.array_equal(s1, s2) and np.array_equal(c1, c2)


@pytest.mark.skipif(DISABLED, reason="an LLVM attribute")
def test_sincos_is_marked_to_be_inlined_into_every_caller():
    """``sincos`` carries ``alwaysinline`` (_jit.inline_everywhere): LLVM's cost model left 21 calls
    of it in the PTC-FTTCS + PTC-SMO lanes (architecture.md, note 19). Compiled afresh: ``sincos``
    is cached, and code loaded from the disk cache (another test or worker may have written it) has
    no IR text."""
    options = {k: v for k, v in trig.sincos.targetoptions.items() if k not in ("cache", "nopython")}
    sincos = njit(**options)(trig.sincos.py_func)
    sincos(0.5)
    ir = next(iter(sincos.inspect_llvm().values()))
    group = re.search(r"^define [^\n]*sincos[^\n]*#(\d+)", ir, re.M).group(1)
    attributes = dict(re.findall(r"^attributes #(\d+) = \{([^}]*)\}", ir, re.M))
    assert "alwaysinline" in attributes[group].split()


# -- tanh (T4-T6)

def _signed_log_uniform(lo, hi, n, seed):
    rng = np.random.default_rng(seed)
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n)) * rng.choice([-1.0, 1.0], n)


@pytest.mark.parametrize(("lo", "hi", "ulp"), [(1e-300, 1e-8, 0.0), (1e-8, 0.25, 1.0), (0.25, 1.0, 2.0),
                                               (1.0, 5.0, 1.0), (5.0, trig.TANH_ONE, 1.0)])
def test_tanh_within_an_ulp_or_two_of_glibc(lo, hi, ulp):
    x = _signed_log_uniform(lo, hi, 400_000, seed=int(hi * 1e3) % 997)
    y = _tanh(x)
    assert ulps(y, np.tanh(x)).max() <= ulp
    assert np.mean(y == np.tanh(x)) > 0.6          # most results are glibc's bits


def test_tanh_special_values():
    y = _tanh(np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, -1e-310, 22.0, -1e300, 19.1]))
    assert np.isnan(y[0])
    assert list(y[1:]) == [1.0, -1.0, 0.0, -0.0, 5e-324, -1e-310, 1.0, -1.0, 1.0]
    assert math.copysign(1.0, y[4]) == -1.0        # the sign of zero is kept


@given(st.floats(-30.0, 30.0))
def test_tanh_identities(x):
    t = trig.tanh(x)
    assert trig.tanh(-x) == -t                     # odd, exactly
    assert -1.0 <= t <= 1.0
    assert python(trig.tanh)(x) == t               # the plain-Python function: the same bits
    if abs(x) < 10.0:                              # the double-angle formula, to a few ulp
        assert abs(trig.tanh(2 * x) - 2 * t / (1 + t * t)) <= 6 * np.spacing(abs(trig.tanh(2 * x)))


def test_expm1_within_two_ulp_of_glibc_on_the_range_tanh_uses():
    x = np.concatenate([np.random.default_rng(5).uniform(0.0, 2 * trig.TANH_ONE, 200_000),
                        _signed_log_uniform(1e-12, 1.0, 200_000, seed=6)])
    assert ulps(_expm1(x), np.expm1(x)).max() <= 2.0


def test_pow2_is_exact():
    k = np.arange(-1022.0, 1024.0)
    want = np.array([math.ldexp(1.0, int(v)) for v in k])
    assert np.array_equal(_pow2(k), want)
    assert all(pow2(v) == w for v, w in zip(k[::97], want[::97]))
    assert math.isnan(python(pow2)(math.nan))


def test_tanh_vectorised_and_scalar_loops_agree_bit_for_bit():
    x = _signed_log_uniform(1e-6, 30.0, 10_001, seed=12)
    assert np.array_equal(_tanh(x), _tanh_one_by_one(x))


@pytest.mark.skipif(DISABLED or platform.machine() not in ("x86_64", "AMD64"),
                    reason="machine code, with x86 instruction names")
@pytest.mark.parametrize("loop", [_both, _tanh])
def test_their_loops_are_vectorised(loop):
    """No call is left in the loop, so LLVM packs it: packed double multiplies (SSE2 ``mulpd`` or
    AVX ``vmulpd``) in the machine code. Compiled afresh: code loaded from Numba's disk cache
    (``_both`` is cached, and another test or worker may have written it) has no assembly text."""
    options = {k: v for k, v in loop.targetoptions.items() if k not in ("cache", "nopython")}
    loop = njit(**options)(loop.py_func)
    loop(np.zeros(8))
    asm = loop.inspect_asm(loop.signatures[0])
    assert len(re.findall(r"\bv?mulpd\b", asm)) >= 8
    assert not re.search(r"call.*(tanh|sin|cos)", asm)


def test_no_compiled_kernel_calls_libm_tanh():
    """The loop's kernels take tanh from :mod:`usvtrack.trig` (one libm call would keep a lane loop
    scalar and give other bits): no function decorated as a kernel or an entry uses ``math.tanh``."""
    import ast
    from pathlib import Path

    import usvtrack

    offenders = []
    for path in Path(usvtrack.__file__).parent.rglob("*.py"):
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, ast.FunctionDef):
                continue
            names = {ast.unparse(d).split("(")[0] for d in fn.decorator_list}
            if names & {"kernel", "entry", "scalar_kernel"} and "math.tanh" in ast.unparse(fn):
                offenders.append(f"{path.name}:{fn.name}")
    assert not offenders
