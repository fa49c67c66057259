"""Compiler options and the typed function interfaces of the compiled loop.

Every ``@njit`` in usvtrack goes through :func:`kernel`, :func:`scalar_kernel` or :func:`entry`, so
compiler options live in one place. Component kernels (controller laws, observers, ...) are
*first-class functions*: the simulation loop receives them as arguments typed by the signatures
below, so one compiled loop serves every controller/observer combination and its machine code is
cached on disk (``cache=True``). Functions are compiled lazily, for exactly their signature, the
first time a simulation needs them.

All kernels run unchanged under ``NUMBA_DISABLE_JIT=1`` (plain Python, for debugging and coverage).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import shutil
import threading
from pathlib import Path

import numba
import numba.core.options
import numpy as np
from numba import float64, int64, types, void

#: Options shared by every compiled function.
#:
#: * ``error_model="numpy"``: 1/0 gives inf instead of raising, so a blow-up surfaces as a
#:   non-finite state that the loop reports.
#: * ``fastmath`` stays off: it would let LLVM assume that no NaN occurs, which breaks divergence
#:   detection.
#: * ``_nrt=False``: kernels never allocate (work arrays come from the caller), so they need no
#:   reference counting. With it on, every array passed between inlined helpers costs an atomic
#:   increment/decrement pair that the loop pays at every step (measured: the closed loop runs
#:   about 1.5x faster without). The option is private to Numba; :data:`NRT_FREE` records whether
#:   this Numba accepts it.
JIT_OPTIONS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
NRT_FREE = hasattr(numba.core.options.DefaultOptions, "_nrt")

DISABLED = bool(numba.config.DISABLE_JIT)


def _source_keyed_cache_dir() -> str | None:
    """A Numba cache directory named after a hash of usvtrack's sources (and Numba's version).

    Numba invalidates a cached function only when *its own* file changes, but our loop inlines
    kernels from other modules: after editing ``model.py``, the cached loop would silently keep
    the old plant. Keying the whole cache on every source file makes any change recompile.
    ``NUMBA_CACHE_DIR`` set by the user wins; an unwritable location falls back to Numba's own.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1(numba.__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "usvtrack" / "numba"
    target = base / digest.hexdigest()[:16]
    try:
        target.mkdir(parents=True, exist_ok=True)
        old = sorted((d for d in base.iterdir() if d.is_dir() and d != target),
                     key=lambda d: d.stat().st_mtime)
        for d in old[:-2]:   # keep the two most recent other versions
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        return None
    return str(target)


CACHE_DIR = _source_keyed_cache_dir()
if CACHE_DIR is not None:
    numba.config.CACHE_DIR = CACHE_DIR

#: Kernel arrays are C-contiguous: with layout "A" every access goes through strides and the
#: closed loop runs about 1.5x slower.
vec = float64[::1]
mat = float64[:, ::1]

#: Controller law: ``law(t, x, z, ref, theta_hat, cp, mp, tau, aux)`` writes the commanded ``tau``
#: (3, N, N, N·m) and ``aux``. ``x = [eta, nu]`` (6) as the controller sees it (the true state in the
#: ideal loop, the measured or estimated state with sensors), ``z`` the controller's own states,
#: ``ref = [eta_d, deta_d, ddeta_d]`` (9), ``theta_hat`` the observer estimate (3, zeros without an
#: observer), ``cp`` the controller's packed parameters, ``mp`` the vessel's model vector (its
#: constant parameters and, refreshed by the loop at every control instant, the model terms at
#: ``x``: see :mod:`usvtrack.model`).
LAW_SIG = void(float64, vec, vec, vec, vec, vec, vec, vec, vec)
#: Controller-state derivative: ``zdot(t, x, z, ref, tau_c, tau_a, cp, mp, dz)`` writes ``dz``;
#: ``tau_c`` is the commanded and ``tau_a`` the achievable tau (after allocation and limits), for
#: anti-windup.
ZDOT_SIG = void(float64, vec, vec, vec, vec, vec, vec, vec, vec)
#: Observer dynamics: ``obs(t, x, zo, tau, op, mp, dzo)`` writes ``dzo``.
OBS_SIG = void(float64, vec, vec, vec, vec, vec, vec)
#: Discrete observer step (observers with their own discretisation):
#: ``ostep(t, T, x, zo, tau, op, mp, zo_next)`` advances ``zo`` over one control period ``T`` (s).
OSTEP_SIG = void(float64, float64, vec, vec, vec, vec, vec, vec)

#: Vessel hydrodynamics: ``hydro(u, v, r, mp) -> (X, Y, N) = C(nu) nu + D(nu) nu`` (N, N, N·m) at
#: the velocity relative to the water ``nu = (u, v, r)`` (m/s, m/s, rad/s).
HYDRO_SIG = types.UniTuple(float64, 3)(float64, float64, float64, vec)
#: Vessel model matrices: ``matrices(u, v, r, mp, out)`` writes C(nu) row-major into ``out[0:9]``
#: and D(nu) into ``out[9:18]``; ``C(nu) nu + D(nu) nu`` equals ``hydro(u, v, r, mp)``.
MATRICES_SIG = void(float64, float64, float64, vec, vec)

#: Actuator allocation, at control instants: ``allocate(tau_c, x, ap, cmd, tau_a) -> limited``
#: turns the commanded tau into actuator commands ``cmd`` and writes the tau they produce in steady
#: state ``tau_a`` (3); returns 1.0 if tau_c had to be limited, else 0.0. ``x`` as the controller
#: sees it.
ALLOC_SIG = float64(vec, vec, vec, vec, vec)
#: Actuator dynamics: ``adot(xa, cmd, x, ap, dxa)`` writes the derivative of the actuator states.
ADOT_SIG = void(vec, vec, vec, vec, vec)
#: Actuator forces: ``forces(xa, cmd, x, ap, tau) -> at_limit`` writes the tau the actuators apply
#: to the hull (N, N, N·m) at the true state ``x``; returns 1.0 if an actuator is at a limit.
FORCES_SIG = float64(vec, vec, vec, vec, vec)

#: State estimator, at control instants: ``estimate(T, ss, tau_a, ep, es, x_hat)`` reads the sensor
#: state ``ss`` (held measurement and freshness flags, :mod:`usvtrack.sensors`), updates its own
#: state ``es`` over the control period ``T`` (s) and writes the estimate ``x_hat = [eta, nu]``.
EST_SIG = void(float64, vec, vec, vec, vec, vec)

LAW_T = types.FunctionType(LAW_SIG)
ZDOT_T = types.FunctionType(ZDOT_SIG)
OBS_T = types.FunctionType(OBS_SIG)
OSTEP_T = types.FunctionType(OSTEP_SIG)
HYDRO_T = types.FunctionType(HYDRO_SIG)
MATRICES_T = types.FunctionType(MATRICES_SIG)
ALLOC_T = types.FunctionType(ALLOC_SIG)
ADOT_T = types.FunctionType(ADOT_SIG)
FORCES_T = types.FunctionType(FORCES_SIG)
EST_T = types.FunctionType(EST_SIG)

_lock = threading.Lock()


def kernel(fn=None, *, allocates: bool = False, numba_inline: bool = False):
    """Decorate a compiled helper: ``numba.njit`` with :data:`JIT_OPTIONS` and without reference
    counting (``_nrt=False``: a call that passes arrays otherwise costs an atomic reference-count
    round trip per array), inlined into every compiled caller by LLVM (:func:`_llvm_inlining`).
    ``allocates=True``: a helper that creates arrays (the per-run work arrays of a batch) keeps
    reference counting; only callers that allocate themselves may call it.
    ``numba_inline=True``: inlined by Numba at IR level instead (the lanes' per-lane helpers,
    :func:`usvtrack.sim.special.lanes`: inlined by LLVM, the loops over the lanes that call them
    stayed scalar; architecture.md, note 24).

    Where this Numba lacks the internals that takes, the helper is inlined by Numba at IR level
    (``inline="always"``) as before: the same machine code, but Numba then copies and re-types the
    helper at every call site, which made the first compiles 2-4x longer (architecture.md,
    note 23)."""
    if fn is None:
        return lambda f: kernel(f, allocates=allocates, numba_inline=numba_inline)
    if _kernel_stem is None or numba_inline:
        return numba.njit(**JIT_OPTIONS, inline="always")(fn)
    _KERNELS.add(_kernel_stem(fn))
    return numba.njit(**JIT_OPTIONS, **({"_nrt": False} if NRT_FREE and not allocates else {}))(fn)


#: The mangled-name stems (module and qualified name) of the functions decorated by :func:`kernel`.
_KERNELS: set[str] = set()


def _stem(name: str) -> str:
    """The identifier of a Numba function's mangled name, its length-encoded components:
    ``_ZN8usvtrack3sim6kernel5stage`` of ``_ZN8usvtrack3sim6kernel5stageB3v12B...``."""
    end = 3
    while end < len(name) and name[end].isdigit():
        digits = end
        while name[end].isdigit():
            end += 1
        end += int(name[digits:end])
    return name[:end]


def _llvm_inlining():
    """Make LLVM inline the :func:`kernel` helpers as Numba's IR inlining did, and return the
    function that gives a helper's mangled-name stem (None where this Numba lacks the internals).

    Numba compiles each helper into a library of its own and links a copy of it into every caller's
    module before optimising the caller; three of its library's private methods are wrapped:

    * ``add_ir_module``: a helper's function is marked ``alwaysinline`` (its callers inline it
      whatever LLVM's cost model says), and its library as a helper's;
    * ``_optimize_functions``: a helper's module is not optimised on its own before linking;
    * ``_optimize_final_module``: before a helper's library is optimised for its own use (a call
      from Python), the copy that callers link in is kept unoptimised (``_shared_module``, what
      Numba also caches for later links). Optimised alone, without its callers' constant sizes,
      the helper's small loops would be vectorised and versioned, and inlined so they stayed
      (measured: 1372 instead of 1151 instructions per PD step); unoptimised, LLVM optimises it
      once inside each caller, as it did the IR-inlined copy (1150)."""
    import llvmlite.binding as llvm
    from numba.core import codegen, itanium_mangler

    library = getattr(codegen, "CPUCodeLibrary", None)
    methods = ("add_ir_module", "_optimize_functions", "_optimize_final_module")
    if library is None or not all(hasattr(library, m) for m in methods):
        return None
    add_ir_module, optimize_functions, optimize_module = (getattr(library, m) for m in methods)

    def marked(self, ir_module):
        for fn in ir_module.functions:
            if fn.name.startswith("_ZN") and not fn.is_declaration and _stem(fn.name) in _KERNELS:
                fn.attributes.add("alwaysinline")
                self._usvtrack_kernel = True
        add_ir_module(self, ir_module)

    def functions(self, ll_module):
        if not getattr(self, "_usvtrack_kernel", False):
            optimize_functions(self, ll_module)

    def module(self):
        if getattr(self, "_usvtrack_kernel", False) and getattr(self, "_shared_module", 0) is None:
            linked = self._final_module.clone()       # what _get_module_for_linking would give
            for fn in linked.functions:
                if not fn.is_declaration and fn.linkage == llvm.Linkage.external:
                    fn.linkage = "linkonce_odr"
            self._shared_module = linked
        optimize_module(self)

    library.add_ir_module, library._optimize_functions, library._optimize_final_module = \
        marked, functions, module
    return lambda fn: itanium_mangler.PREFIX + itanium_mangler.mangle_identifier(
        f"{fn.__module__}.{fn.__qualname__}.x")[:-3]


_kernel_stem = None if DISABLED else _llvm_inlining()

#: How far back (instructions within a block) LLVM's store-to-load forwarding looks for the store
#: a load reads (``-memdep-block-scan-limit``, LLVM's GVN; its default is 100). The specialised
#: loops store their compiled-in switches and exponents into the stack copies of the parameter
#: vectors (:func:`usvtrack.sim.special.compiled_in`) and count on LLVM to forward them to the
#: kernels' loads, so that the branches on them fold; past the default limit they did not in the
#: lock-step lanes' Runge–Kutta stages 1-3, which then computed both sides of every switch (the
#: PTC-SMO observer two tanh per axis instead of one). Forwarding a stored value changes no bit.
#: Measured: architecture.md, note 25. Set for every compile of the process (an LLVM option is
#: global); it only lets LLVM see further.
MEMDEP_SCAN_LIMIT = 10_000


def _forward_further():
    import llvmlite.binding as llvm

    llvm.set_option("usvtrack", f"-memdep-block-scan-limit={MEMDEP_SCAN_LIMIT}")


if not DISABLED:
    _forward_further()


def scalar_kernel(fn):
    """Decorate a compiled helper of scalars only (no arrays): plain ``numba.njit`` with
    :data:`JIT_OPTIONS`, inlined by LLVM when its cost model says so. With no arrays there is no
    reference counting to save; Numba's IR inlining (which :func:`kernel` no longer uses) would copy
    and re-type it at every call site (measured for :func:`usvtrack.trig.sincos`: the first compile of
    the general loop 90 s -> 127 s, the lanes 66 s -> 92 s; the loop runs as fast either way).
    Its cost model may leave calls (21 of ``sincos`` in the PTC-FTTCS + PTC-SMO lane block, around
    which the vectoriser then works): :func:`usvtrack.trig.sincos` is therefore marked to be
    inlined everywhere (:data:`inline_everywhere`; architecture.md, note 19)."""
    return numba.njit(**JIT_OPTIONS)(fn)


def entry(fn=None, *, parallel: bool = False, nrt: bool | None = None):
    """Decorate a compiled entry point: the loop, a batch, or a component kernel (controller law,
    observer), reached from Python or through a first-class function argument.

    Entry points are not marked for inlining (the mark slows the function itself down) and are
    compiled without reference counting (``_nrt=False``, see :data:`JIT_OPTIONS`): they allocate
    nothing. Parallel entry points keep it unless ``nrt=False`` (they may allocate per-run work
    arrays); without it, the per-run array views of a ``prange`` cost no atomic operations.
    """

    def wrap(f):
        options = dict(JIT_OPTIONS)
        if parallel:
            options["parallel"] = True
        if NRT_FREE and not (parallel if nrt is None else nrt):
            options["_nrt"] = False
        return numba.njit(**options)(f)

    return wrap(fn) if fn is not None else wrap


@contextlib.contextmanager
def optimised_twice():
    """Meanwhile, each library that Numba finalises runs its LLVM module pipeline (Numba's cheap
    pass, then the full one) twice.

    Numba optimises a library once, after linking in the libraries it calls; the copy of a callee
    that it links into a caller's library is optimised there a second time. A process that
    compiles a caller runs the callee's own, once-optimised library; a process that loads the
    caller from the disk cache runs the copy. For the lock-step lanes' ``lane_block`` the two
    differ: the second optimisation simplifies what the first vectorised (PTC-FTTCS + PTC-SMO:
    6544 instructions per 8-lane step once, 4618 twice; architecture.md, note 19). Optimised
    twice, the process that compiles the lanes runs them as fast as those that load them.
    Numba's private ``CPUCodeLibrary._optimize_final_module`` is wrapped for the duration (under
    the compile lock); a Numba without it is left as it is."""
    from numba.core import codegen
    library = getattr(codegen, "CPUCodeLibrary", None)
    once = getattr(library, "_optimize_final_module", None)
    if once is None:
        yield
        return

    def twice(self):
        once(self)
        once(self)

    library._optimize_final_module = twice
    try:
        yield
    finally:
        library._optimize_final_module = once


#: The (dispatcher, signature, frozen) that :func:`compiled` has compiled, by identity.
_ready: dict[tuple[int, int, bool], tuple] = {}


def compiled(dispatcher, signature, *, frozen: bool = False, twice: bool = False):
    """Return ``dispatcher`` compiled for ``signature`` (once per process; a no-op without JIT).

    ``frozen=True`` forbids any further specialisation, so a call with mismatching argument types
    fails loudly instead of silently compiling (and caching) a second variant. ``twice=True``:
    LLVM optimises the libraries of this compile twice (:func:`optimised_twice`).
    """
    if DISABLED:
        return dispatcher
    key = (id(dispatcher), id(signature), frozen)
    if key in _ready:           # (a run asks for about ten: no hashing of their argument types)
        return dispatcher
    with _lock:
        if signature.args not in dispatcher.overloads:
            with optimised_twice() if twice else contextlib.nullcontext():
                dispatcher.compile(signature)
        if frozen:
            dispatcher.disable_compile()
        _ready[key] = (dispatcher, signature)           # (holds them: their ids stay theirs)
    return dispatcher


#: Alignment of the stack arrays (bytes): one cache line, the width of an AVX-512 register.
STACK_ALIGN = 64


def _stack_intrinsics():
    """``stack_vector(n)``, ``stack_matrix(n, m)`` and ``stack_tensor(n, m, p)``: an uninitialised
    float64 array of literal shape on the stack of the compiled function that calls it
    (``alloca``: no allocation, no reference count). LLVM knows that such memory aliases nothing
    else, so it keeps the values in registers across the stores of the loop; the specialised loops
    hold their work vectors in them, the lock-step lanes their struct-of-arrays states.

    Each array starts on a cache line (:data:`STACK_ALIGN`): a lane row of 8 doubles is one
    AVX-512 register, and an unaligned row would span two lines at every load and store (LLVM
    aligns an ``alloca`` to its element, 8 bytes, unless asked)."""
    import llvmlite.ir as llvm_ir
    from numba.core import cgutils
    from numba.extending import intrinsic

    def typed(*dims):
        if not all(isinstance(d, types.IntegerLiteral) for d in dims):
            return None
        shape = [d.literal_value for d in dims]
        array_t = types.Array(types.float64, len(shape), "C")

        def codegen(context, builder, sig, args):
            intp = context.get_value_type(types.intp)
            size = max(1, int(np.prod(shape)))
            data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)
            data.align = STACK_ALIGN
            strides = [8 * int(np.prod(shape[i + 1:])) for i in range(len(shape))]
            ary = context.make_array(array_t)(context, builder)
            context.populate_array(ary, data=data, shape=[llvm_ir.Constant(intp, n) for n in shape],
                                   strides=[llvm_ir.Constant(intp, n) for n in strides],
                                   itemsize=llvm_ir.Constant(intp, 8), meminfo=None)
            return ary._getvalue()

        return array_t(*dims), codegen

    @intrinsic
    def stack_vector(typingctx, n):
        return typed(n)

    @intrinsic
    def stack_matrix(typingctx, n, m):
        return typed(n, m)

    @intrinsic
    def stack_tensor(typingctx, n, m, p):
        return typed(n, m, p)

    return stack_vector, stack_matrix, stack_tensor


stack_vector, stack_matrix, stack_tensor = _stack_intrinsics()


def _attribute_intrinsic(attribute: str):
    """A function of no arguments that, compiled, sets the LLVM function attribute ``attribute``
    on the compiled function that calls it (inlined there by Numba, so that the attribute lands
    on the caller); in plain Python it does nothing."""

    def mark():
        return None

    if DISABLED:
        return mark
    from numba.extending import intrinsic, overload

    @intrinsic
    def set_attribute(typingctx):
        def codegen(context, builder, sig, args):
            # llvmlite's attribute set admits only flag attributes; a key-value attribute is
            # written as its text, which the IR takes as it is
            set.add(builder.function.attributes, attribute)
            return context.get_dummy_value()

        return types.none(), codegen

    @overload(mark, inline="always")
    def compiled_mark():
        return lambda: set_attribute()

    return mark


#: ``wide_vectors()``: LLVM may vectorise the compiled function that calls it with the machine's
#: widest vectors. On CPUs with AVX-512 LLVM's loop vectoriser otherwise stops at 256 bits (its
#: ``prefer-256-bit`` tuning); the function attribute ``"prefer-vector-width"="512"`` lifts that
#: for this function alone (Clang's ``-mprefer-vector-width``; elsewhere the widest vectors are
#: smaller and it changes nothing). The width changes how many lanes one instruction takes, not
#: what a lane computes.
wide_vectors = _attribute_intrinsic('"prefer-vector-width"="512"')
#: ``inline_everywhere()``: LLVM inlines the compiled function that calls it into each caller
#: (``alwaysinline``), whatever its cost model says (:func:`scalar_kernel`).
inline_everywhere = _attribute_intrinsic("alwaysinline")


def vector_doubles() -> int:
    """How many doubles one vector register holds in the code Numba compiles here: 8 with
    AVX-512 (``avx512f``), else 4 (AVX2; also where the target is not known). Numba's CPU
    (``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``) if set, else the host's."""
    features = numba.config.CPU_FEATURES
    if features is None and not numba.config.CPU_NAME:
        import llvmlite.binding as llvm
        features = llvm.get_host_cpu_features().flatten()
    return 8 if "+avx512f" in (features or "").split(",") else 4


def pow2(k):
    """``2.0**k`` (exact) for an integral float ``k`` in [-1022, 1023]; any other ``k`` gives an
    unspecified value. Compiled, it is three instructions that vectorise (:func:`_pow2_intrinsic`);
    ``math.ldexp`` would be a libm call."""
    return math.ldexp(1.0, int(k)) if math.isfinite(k) else math.nan


def _pow2_intrinsic():
    """Compiled :func:`pow2`: ``k + (2**52 + 1023)`` holds the biased exponent ``k + 1023`` in
    its low mantissa bits (the addition is exact); shifted left by 52 they are the exponent field
    of ``2**k`` (IEEE 754 binary64), whose mantissa bits are zero."""
    import llvmlite.ir as llvm_ir
    from numba.extending import intrinsic, overload

    @intrinsic
    def bits(typingctx, k):
        if k != types.float64:
            return None

        def codegen(context, builder, sig, args):
            f64, i64 = llvm_ir.DoubleType(), llvm_ir.IntType(64)
            biased = builder.fadd(args[0], llvm_ir.Constant(f64, 2.0**52 + 1023.0))
            field = builder.shl(builder.bitcast(biased, i64), llvm_ir.Constant(i64, 52))
            return builder.bitcast(field, f64)

        return types.float64(types.float64), codegen

    @overload(pow2, inline="always")
    def compiled_pow2(k):
        return lambda k: bits(k)


_pow2_intrinsic()


def python(fn):
    """The plain-Python function behind a compiled kernel (itself when JIT is disabled)."""
    return getattr(fn, "py_func", fn)


__all__ = [
    "JIT_OPTIONS",
    "DISABLED",
    "LAW_SIG", "ZDOT_SIG", "OBS_SIG", "OSTEP_SIG", "HYDRO_SIG", "MATRICES_SIG", "ALLOC_SIG",
    "ADOT_SIG", "FORCES_SIG", "EST_SIG",
    "LAW_T", "ZDOT_T", "OBS_T", "OSTEP_T", "HYDRO_T", "MATRICES_T", "ALLOC_T", "ADOT_T", "FORCES_T",
    "EST_T",
    "kernel",
    "scalar_kernel",
    "entry",
    "compiled",
    "pow2",
    "python",
    "float64",
    "int64",
]
