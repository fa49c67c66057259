"""usvtrack's own sine and cosine (usvtrack.trig, T1-T3): accuracy against glibc, identities,
special values, and that a vectorised loop computes the same bits as a scalar one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numba import njit

from usvtrack import trig
from usvtrack._jit import python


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
