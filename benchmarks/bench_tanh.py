"""usvtrack's vectorisable tanh (``usvtrack.trig.tanh``, T4–T6) against libm's, measured in the same run.

A call to libm keeps a loop scalar; ``trig.tanh`` is arithmetic with one branch, which LLVM turns
into a select when it vectorises a loop. The compiled loop takes its tanh from ``trig`` (the laws,
the observer; measured in the whole loop: docs/architecture.md, "Sine, cosine and tanh"). This
prints, for both:

* accuracy against glibc's ``np.tanh`` (max ulp, share of identical results) per range;
* latency: a chain ``x = tanh(3x + 0.1)``, each call waiting for the last (ns per call);
* throughput in a loop over an array, which LLVM vectorises for usvtrack's tanh only (ns per value);
* the observer's derivative (E28, three axes per stage, each stage waiting for the last: the shape
  of the Runge–Kutta stages of a single run), ns per stage.

Run:  python benchmarks/bench_tanh.py
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from usvtrack import trig

BETA2, A1, A2, A3SQ, BETA1 = 5.87, 8.0, 1.0, 10.0, 1200.0     # the PTC-SMO gains of Table 3 (E29)


def kernels(tanh):
    """The three measured loops, compiled with ``tanh``."""

    @njit(error_model="numpy")       # the loop's error model (usvtrack._jit.JIT_OPTIONS)
    def chain(x, n):
        s = 0.0
        for _ in range(n):
            x = tanh(3.0 * x + 0.1)
            s += x
        return s

    @njit(error_model="numpy")
    def sweep(x, out):
        for i in range(x.size):
            out[i] = tanh(x[i])

    @njit(error_model="numpy")
    def observer(e0, n):
        e1, e2, e3 = e0, -0.5 * e0, 0.25 * e0
        for _ in range(n):
            t1, t2, t3 = tanh(BETA2 * e1), tanh(BETA2 * e2), tanh(BETA2 * e3)
            r1, r2, r3 = math.sqrt(abs(e1)), math.sqrt(abs(e2)), math.sqrt(abs(e3))
            # driven, so that e stays near 0.1 (|beta2 e| about 0.6) instead of decaying to 0
            e1 = 0.5 * e1 + 0.05 - 1e-6 * (A1 * (r1 + A3SQ * abs(e1) * r1) * t1 + A2 * BETA1 * t1)
            e2 = 0.5 * e2 - 0.05 - 1e-6 * (A1 * (r2 + A3SQ * abs(e2) * r2) * t2 + A2 * BETA1 * t2)
            e3 = 0.5 * e3 + 0.04 - 1e-6 * (A1 * (r3 + A3SQ * abs(e3) * r3) * t3 + A2 * BETA1 * t3)
        return e1 + e2 + e3

    return chain, sweep, observer


def per_call(fn, n, *args, repeat=5):
    """Best ns per iteration of ``fn(*args)`` over ``repeat`` calls."""
    fn(*args)
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn(*args)
        best = min(best, (time.perf_counter() - start) / n * 1e9)
    return best


@njit(error_model="numpy")
def _libm_tanh(x):
    return math.tanh(x)


def main():
    n = 2_000_000
    x = np.random.default_rng(0).uniform(-3.0, 3.0, n)
    out = np.empty(n)
    rng = np.random.default_rng(1)
    libm, own = kernels(_libm_tanh), kernels(trig.tanh)
    print("accuracy of usvtrack.trig.tanh against glibc (400 000 log-uniform points per range)")
    for lo, hi in ((1e-300, 1e-8), (1e-8, 0.25), (0.25, 1.0), (1.0, trig.TANH_ONE)):
        xs = np.exp(rng.uniform(math.log(lo), math.log(hi), 400_000)) * rng.choice([-1.0, 1.0], 400_000)
        ys = np.empty_like(xs)
        own[1](xs, ys)
        ulp = np.abs(ys - np.tanh(xs)) / np.spacing(np.abs(np.tanh(xs)))
        print(f"  |x| in [{lo:g}, {hi:g}]: max {ulp.max():.0f} ulp, {np.mean(ulp == 0):.0%} glibc's bits")
    print(f"\n{'ns per':28s} {'libm':>8s} {'usvtrack':>9s} {'usvtrack/libm':>14s}")
    rows = {"call, latency (chain)": lambda k: per_call(k[0], n, 0.1, n),
            "value, array loop": lambda k: per_call(k[1], n, x, out),
            "observer stage (3 axes)": lambda k: per_call(k[2], n, 0.3, n)}
    for name, measure in rows.items():
        a, b = measure(libm), measure(own)
        print(f"{name:28s} {a:>8.1f} {b:>9.1f} {b / a:>14.2f}")


if __name__ == "__main__":
    main()
