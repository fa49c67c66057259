"""The compiler plumbing of ``_jit``: helpers (``@kernel``) inlined by LLVM (architecture.md, note 23).

The helpers below are defined here, uncached, so each test compiles them afresh (code loaded from
the disk cache has no IR text to inspect)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numba import njit

from usvtrack import _jit
from usvtrack._jit import DISABLED

pytestmark = pytest.mark.skipif(DISABLED or _jit._kernel_stem is None,
                                reason="LLVM inlining needs the JIT and Numba's code-library internals")


def _uncached(fn):
    """``_jit.kernel(fn)``, without the disk cache."""
    kernel = _jit.kernel(fn)
    kernel.targetoptions.pop("cache", None)
    kernel.enable_caching = lambda: None
    return kernel


def _double_into(a, b):
    for i in range(a.size):      # a loop LLVM vectorises (with a run-time overlap check) on its own
        b[i] = 2.0 * a[i]


def _twice(a, b):
    double_into(a, b)
    double_into(b, b)


double_into = _uncached(_double_into)
twice = _uncached(_twice)


def test_the_stem_is_the_mangled_names_identifier():
    assert _jit._stem("_ZN34usvtrack_loop_c63bf50183083569b3b93runB3v33B52c8tJTIe") == \
        "_ZN34usvtrack_loop_c63bf50183083569b3b93run"
    assert _jit._stem("_ZN8usvtrack3sim6kernel5stageB3v12") == "_ZN8usvtrack3sim6kernel5stage"
    a = np.arange(5.0)
    b = np.empty(5)
    double_into(a, b)
    (overload,) = double_into.overloads.values()
    assert _jit._stem(overload.fndesc.mangled_name) == _jit._kernel_stem(_double_into)
    assert _jit._kernel_stem(_double_into) in _jit._KERNELS


def test_a_kernel_is_marked_alwaysinline_and_inlined_into_its_caller():
    @njit
    def caller(a, b):
        twice(a, b)
        return b[3]

    a = np.arange(8.0)
    b = np.empty(8)
    assert caller(a, b) == 12.0 and np.array_equal(b, 4.0 * a)
    ir = next(iter(caller.inspect_llvm().values()))
    stems = (_jit._kernel_stem(_twice), _jit._kernel_stem(_double_into))
    called = re.findall(r"call [^@\n]*@\"?(_ZN[^\"(]+)", ir)
    assert not [c for c in called if _jit._stem(c) in stems], called
    own = next(iter(twice.inspect_llvm().values()))
    group = re.search(rf"^define [^\n]*{stems[0]}B[^\n]*#(\d+)", own, re.M).group(1)
    attributes = dict(re.findall(r"^attributes #(\d+) = \{([^}]*)\}", own, re.M))
    assert "alwaysinline" in attributes[group].split()


def test_callers_link_the_kernel_unoptimised_while_it_runs_optimised():
    """Optimised alone, the loop of ``_double_into`` is vectorised for any size and overlap; the
    copy that callers link in is kept as Numba lowered it, for LLVM to optimise inside each caller
    with what it knows there (architecture.md, note 23)."""
    a = np.arange(6.0)
    b = np.empty(6)
    double_into(a, b)
    (overload,) = double_into.overloads.values()
    library = overload.library
    assert "vector.body" in str(library._final_module)           # its own, optimised code
    linked = str(library._get_module_for_linking())
    assert "vector.body" not in linked and "alwaysinline" in linked
