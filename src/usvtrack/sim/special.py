"""Specialised loops: the compiled loop with every component kernel inlined.

The general loop (:func:`usvtrack.sim.kernel.run`) receives the component kernels as first-class
functions: one machine code serves every vessel, actuator, controller, observer and integrator,
but each call is indirect (it clobbers every vector register, and nothing is inlined). For one
combination of components this module writes a small Python module into the Numba cache directory
whose ``run`` (and ``run_batch``) are the same source, taken from :mod:`usvtrack.sim.kernel` and
:mod:`usvtrack.sim.batch` by rewriting their syntax trees: the component parameters are removed
and the names are bound, in the generated module, to copies of the component kernels as
:func:`usvtrack._jit.kernel` helpers (inlined by LLVM); ``run`` holds its work vectors and fixed-size states on the stack
(:func:`_on_stack`) and calls its Runge–Kutta stages one by one (:class:`_Unroll`); the reference
and the disturbance are evaluated with their term counts constant (:func:`_signals_source`). Numba
compiles it once and caches it on disk like any other function, keyed by the generated file,
whose name is a hash of the components' identities and sources (and the cache directory is
already keyed by usvtrack's own sources and Numba's version).

Which loop runs (``loop=`` of :func:`usvtrack.simulate` and :func:`usvtrack.sim.batch.simulate_many`,
or the environment variable ``USVTRACK_LOOP``): ``"specialised"``, ``"generic"``, ``"lanes"``
(the specialised loop, and batches of continuous runs in lock-step lanes: :mod:`usvtrack.sim.lanes`)
or ``"auto"`` (default): the specialised loop if it is already compiled on this machine or the
work is long enough to pay for compiling it (:data:`AUTO_STEPS`), else the general one; and the
lanes for a batch once they are compiled, or where the work pays for their compile
(:func:`use_lanes`, :data:`AUTO_LANE_STEPS`). Without JIT
(``NUMBA_DISABLE_JIT=1``) both are the same Python code, and the general loop is used.
"""

from __future__ import annotations

import ast
import copy
import functools
import hashlib
import importlib.util
import inspect
import os
import sys
import textwrap
import threading
from pathlib import Path

import numba
import numpy as np

from .. import _jit, signals
from .. import metrics as M
from .._jit import compiled, entry, kernel, python
from . import batch as B
from . import kernel as K
from . import lanes as L

#: The component parameters of ``kernel.run`` (and ``control_instant``, ``run_batch``), in order.
COMPONENTS = ("hydro", "matrices", "allocate", "adot", "forces", "estimate", "law", "zdot", "obs",
              "ostep")
#: Functions of kernel.py and batch.py that are regenerated with the components bound.
_SOURCES = ((K, ("control_instant", "control_step", "run", "stage", "stage_rates", "relog",
                 "log_sample")),
            (B, ("run_batch", "step_batch")))
#: "auto" compiles a specialised loop for work of at least this many integration steps, about
#: 1 min of the general loop. Measured on 2-core machines: before architecture.md note 23 compiling
#: one took 34-134 s and it ran 1.1-1.7x the general loop; since, on an AVX-512 machine (the PD and
#: PTC-FTTCS + PTC-SMO ideal loops, single run, the general loop's helpers already compiled), 14 s
#: and 19 s (the batch kernel 7-9 s more) for 2.7x the general loop (3.1 -> 8.3 and
#: 1.25 -> 3.4 M steps/s): it pays back after 0.4-0.7 x 10^8 steps there, kept at 2 x 10^8 for
#: slower machines until measured on them.
AUTO_STEPS = 200_000_000
#: "auto" compiles the lock-step lanes for a batch of at least this many run-steps. Measured on
#: 2-core machines: the PD lanes compile in about 70 s (AVX2) and run 2.5-3x the specialised
#: scalar batch (about 17 M run-steps/s), so 2e9 run-steps (2 minutes of the scalar batch) save
#: about what the compile costs; with AVX-512 since architecture.md note 24, 26 s for 4.4x
#: (19 -> 84 M), paid back after 6.5 x 10^8. Every law runs faster in lanes than in the scalar
#: batch (16 runs on 2 AVX-512 cores, note 27): PD 3.9x, PID 3.7x, super-twisting 4.4x, ISMC 3.9x
#: (4.6x with PTC-SMO), backstepping + PTC-SMO 3.9x, PTC-FTTCS + PTC-SMO 3.3x, FTC-FTTCS + PTC-SMO
#: 2.4x, FITSMC 2.1x (libm's ``pow`` in every lane), each compiled in 45-53 s: the slowest gain
#: pays its compile back after 2.2 x 10^8 run-steps (FITSMC: 2.7 M run-steps/s scalar).
AUTO_LANE_STEPS = 2_000_000_000
LOOPS = ("auto", "specialised", "lanes", "generic")

_lock = threading.Lock()
_loaded: dict[str, object] = {}


def choice(loop: str | None) -> str:
    """The loop policy: the argument, else ``USVTRACK_LOOP``, else ``"auto"``."""
    from ..errors import ConfigError

    loop = loop or os.environ.get("USVTRACK_LOOP") or "auto"
    if loop not in LOOPS:
        raise ConfigError("loop", loop, f"must be one of {', '.join(LOOPS)}")
    return loop


def _identity(fn) -> str:
    """What makes a compiled component distinct: its module, name and source text (read once per
    function and code object: reading the source of ten components took 3 ms of every run)."""
    f = python(fn)
    return _source_identity(f, f.__code__)


@functools.lru_cache(maxsize=None)
def _source_identity(f, code) -> str:
    try:
        src = inspect.getsource(f)
    except (OSError, TypeError):     # no source (e.g. defined in an interactive session)
        src = repr(code.co_code)
    return f"{f.__module__}:{f.__qualname__}:{hashlib.sha1(src.encode()).hexdigest()}"


#: Entries of the integer layout ``I`` fixed by the components (array sizes, flags): constants in a
#: specialised loop. The others (steps per control period, delay, queue size, log_every) stay
#: run-time values.
STRUCTURAL = ("I_NZC", "I_NZO", "I_NXA", "I_NCMD", "I_NAUX", "I_THETA", "I_SAMPLED", "I_SENSORS",
              "I_ESTIMATOR", "I_ENV", "I_IDEAL_ACT", "I_MODEL", "I_OSTEP", "I_LOG_CMD", "I_EXT",
              "I_DIST")


#: Exponents of :func:`usvtrack.ops.fpow` that a specialised loop compiles in: the multiples of
#: 1/2 in [-2, 2], so that the laws' exponents derived from them (rho, 1 - rho, 1 + rho, rho - 1,
#: -rho) fall in ``fpow``'s table of square roots and products and its general ``pow`` vanishes
#: (a vector loop computes every branch of ``fpow`` it cannot rule out). Other values stay
#: run-time values: one loop serves them all.
EXPONENTS = tuple(0.5 * k for k in range(-4, 5))


def compiled_in(owners, P) -> tuple:
    """``(j, i, value)`` for the entries of the parameter vectors ``P`` (``P[j]`` packed by
    ``owners[j]``) that a specialised loop compiles in: each component's ``switches`` (entries
    that pick a code path) and those of its ``exponents`` whose value is in :data:`EXPONENTS`.
    They are part of the loop's structure: runs that differ in one get loops of their own, and
    the same values give the same code paths, so the same bits."""
    out = []
    for j, (owner, vec) in enumerate(zip(owners, P)):
        out += [(j, i, float(vec[i])) for i in owner.switches]
        out += [(j, i, float(vec[i])) for i in owner.exponents if float(vec[i]) in EXPONENTS]
    return tuple(sorted(set(out)))


def _fixing(fixed, target: str, lane: str = "") -> list[str]:
    """Statements storing the compiled-in entries into the stack copies ``target[j]`` of the
    parameter vectors (``lane``: the column index of the lanes' arrays). LLVM forwards a stored
    constant to the loads that follow, so the branches on it fold."""
    col = f", {lane}" if lane else ""
    return [f"{target}[{j}][{i}{col}] = {value!r}" for j, i, value in fixed]


def structure(p) -> tuple:
    """What a specialised loop is compiled for besides its kernels, from prepared run ``p``: the
    structural entries of ``I``, the Butcher tableau ``(AB, c)``, the term counts of the reference
    and the disturbance (:func:`usvtrack.signals.counts_of`) and the sizes of the parameter
    vectors ``P`` and of the metrics accumulator (:func:`_on_stack`). A loop whose law acts at
    every step (the ideal loop; ``I_M = 1``) has that as a constant too: its control instant is
    then unconditional, so LLVM shares what the law and Runge–Kutta stage 0 both compute at the
    state (the sine and cosine of the heading, the model terms)."""
    AB, c = p.tableau
    every_step = (("I_M", 1),) if p.I[K.I_M] == 1 else ()     # the law at every step: see below
    return (tuple((name, int(p.I[getattr(K, name)])) for name in STRUCTURAL) + every_step,
            tuple(map(float, AB.ravel())), AB.shape, tuple(map(float, c)), signals.counts_of(p.Q),
            (tuple(a.shape[0] for a in p.P), int(p.scenario.metrics.accumulator().shape[0])),
            p.fixed)


def _signals_source(counts, cached: bool = True) -> str:
    """``reference_at`` and ``disturbance_at`` of :mod:`usvtrack.sim.kernel` with the signals'
    term counts constant (:func:`usvtrack.signals.counted`): the same operations without the loops
    over absent terms (a tangent heading keeps the general evaluation), and a first cosine term
    that axes share (:func:`usvtrack.signals.shares`) evaluated once. ``cached=False``: the
    lock-step lanes' ``reference_of`` and ``disturbance_of``, the same without the cache of the
    last time (an evaluation depends on the time alone, so the values are the same)."""
    def evaluation(packed, axis, order, tangent, hyperbolic, n_cos, n_step, n_ramp, share):
        if tangent and axis == 2:
            return f"_signals.evaluate(t, {packed}, 2, {order})"
        given = f"True, s{share}_, c{share}_" if share >= 0 else "False, 0.0, 0.0"
        return (f"_signals.counted(t, {packed}, {axis}, {order}, {hyperbolic != 0}, {n_cos}, "
                f"{n_step}, {n_ramp}, {given})")

    def shared(packed, axes):          # the first cosine terms that axes share, computed once
        return [f"    s{i}_, c{i}_ = _signals.first_term(t, {packed}, {i})"
                for i in sorted({axis[5] for axis in axes if axis[5] >= 0})]

    ref, dist = counts
    last = lambda i: ([f"    cache[{i}] = t"] if cached else [])                        # noqa: E731
    args, name = (", cache", "_at") if cached else ("", "_of")
    out = [f"def reference{name}(t, rp, ref{args}):",
           '    """kernel.reference_at, the term counts constant."""', *shared("rp", ref)]
    for i in range(3):
        out += [f"    v, dv, ddv = {evaluation('rp', i, 2, *ref[i])}",
                f"    ref[{i}] = v", f"    ref[{3 + i}] = dv", f"    ref[{6 + i}] = ddv"]
    out += [*last(0), "", "", f"def disturbance{name}(t, dp, d{args}):",
            '    """kernel.disturbance_at, the term counts constant."""', *shared("dp", dist)]
    out += [f"    d[{i}] = {evaluation('dp', i, 0, *dist[i])}[0]" for i in range(3)]
    out += last(1)
    return "\n".join(out)


def key(functions, struct) -> str:
    """A hash naming the specialised loop of these component kernels and this structure."""
    text = "|".join(_identity(f) for f in functions) + repr(struct)
    return hashlib.sha1(text.encode()).hexdigest()[:20]


class _Strip(ast.NodeTransformer):
    """Remove the component parameters from definitions and calls; ``K.run(...)`` -> ``run(...)``;
    structural entries of ``I`` become constants; the tableau ``AB``, ``c`` becomes the module's
    constant arrays ``_AB``, ``_C``."""

    def __init__(self, constants: dict[str, int]):
        self.constants = constants

    def visit_Subscript(self, node):
        self.generic_visit(node)
        if (isinstance(node.value, ast.Name) and node.value.id == "I" and isinstance(node.slice, ast.Name)
                and node.slice.id in self.constants):
            return ast.copy_location(ast.Constant(self.constants[node.slice.id]), node)
        return node

    def visit_Name(self, node):
        if node.id in ("AB", "c") and isinstance(node.ctx, ast.Load):
            return ast.copy_location(ast.Name(id="_AB" if node.id == "AB" else "_C", ctx=node.ctx), node)
        return node

    def visit_FunctionDef(self, node):
        node.decorator_list = []
        node.args.args = [a for a in node.args.args if a.arg not in COMPONENTS]
        self.generic_visit(node)
        return node

    def visit_Call(self, node):
        self.generic_visit(node)
        names = {a.id for a in node.args if isinstance(a, ast.Name)}
        if names & set(COMPONENTS) and not (isinstance(node.func, ast.Name) and node.func.id in COMPONENTS):
            node.args = [a for a in node.args if not (isinstance(a, ast.Name) and a.id in COMPONENTS)]
        if isinstance(node.func, ast.Attribute) and node.func.attr == "run":
            # the compiled single-run loop takes the (writable) tableau arguments, not the constants
            node.func = ast.Name(id="run", ctx=ast.Load())
            node.args = [ast.Name(id={"_AB": "AB", "_C": "c"}[a.id], ctx=a.ctx)
                         if isinstance(a, ast.Name) and a.id in ("_AB", "_C") else a for a in node.args]
        return node


def _shapes(struct) -> tuple[list, list, dict[int, int]]:
    """Shapes of the work arrays ``W``, ``KW`` and sizes of the fixed entries of ``S`` of a
    structure: the arrays a specialised ``run`` keeps on the stack."""
    constants, c = struct[0], struct[3]
    I = np.zeros(K.I_SIZE, dtype=np.int64)
    for name, value in constants:
        I[getattr(K, name)] = value
    W, KW = K.work_arrays(len(c), I)
    return [w.shape for w in W], [w.shape for w in KW], K.fixed_state_sizes(I)


def _on_stack(fn: ast.FunctionDef, struct) -> None:
    """Make the generated ``run`` work on stack copies (:func:`usvtrack._jit.stack_vector`) of its
    work arrays, of the states of fixed size, of the parameter vectors (the control instant writes
    the model terms into ``mp``) and of the metrics accumulator, copied in on entry and out on
    return, so the caller sees exactly what the general loop leaves. LLVM then knows that they
    alias nothing and keeps their values in registers. The returns of the main loop become one
    exit, so the copies back (plain loops, nothing inlined) appear once."""
    W, KW, S = _shapes(struct)
    P, nacc = struct[5]
    vec = lambda n: f"_stack_vector({n})"                          # noqa: E731
    states = (vec(S[i]) if i in S else f"S_in[{i}]" for i in range(len(K.S_NAMES)))
    pro = ["S_in, W_in, KW_in, P_in, acc_in = S, W, KW, P, acc",
           "W = (" + ", ".join(vec(shape[0]) for shape in W) + ",)",
           "KW = (" + ", ".join(f"_stack_matrix({a}, {b})" for a, b in KW) + ",)",
           "S = (" + ", ".join(states) + ",)",
           "P = (" + ", ".join(vec(n) for n in P) + ",)",
           f"acc = {vec(nacc)}"]
    shapes = ([("W", i, shape) for i, shape in enumerate(W)]
              + [("KW", i, shape) for i, shape in enumerate(KW)]
              + [("S", i, (n,)) for i, n in sorted(S.items())]
              + [("P", i, (n,)) for i, n in enumerate(P)] + [("acc", None, (nacc,))])

    def copies(into_stack: bool) -> list[str]:
        out = []
        for t, i, shape in shapes:
            if 0 in shape:
                continue
            dst, src = (f"{t}[{i}]", f"{t}_in[{i}]") if i is not None else (t, f"{t}_in")
            if not into_stack:
                dst, src = src, dst
            if len(shape) == 1:
                out.append(f"for j_ in range({shape[0]}):\n    {dst}[j_] = {src}[j_]")
            else:
                out.append(f"for i_ in range({shape[0]}):\n    for j_ in range({shape[1]}):\n"
                           f"        {dst}[i_, j_] = {src}[i_, j_]")
        return out

    main = next(st for st in fn.body if isinstance(st, ast.While))
    if any(isinstance(node, ast.Return) for st in fn.body if st is not main for node in ast.walk(st)):
        raise RuntimeError("run(): a return outside its main loop")

    class Exit(ast.NodeTransformer):   # return X -> out_ = X; break (of the main loop)
        def visit_Return(self, node):
            return [ast.Assign(targets=[ast.Name("out_", ast.Store())], value=node.value), ast.Break()]

        def visit_For(self, node):     # a break there would leave that loop only
            if any(isinstance(n, ast.Return) for n in ast.walk(node)):
                raise RuntimeError("run(): a return inside an inner loop")
            return node

        visit_While = visit_For

    main.body = [Exit().visit(st) for st in main.body]
    at = fn.body.index(main)
    fn.body[at + 1:at + 1] = ast.parse("\n".join(copies(False) + ["return out_"])).body
    start = 1 if isinstance(fn.body[0], ast.Expr) else 0           # after the docstring
    fn.body[start:start] = ast.parse("\n".join(pro + copies(True) + _fixing(struct[6], "P"))).body


class _Unroll(ast.NodeTransformer):
    """Unroll the loops ``for i in range(a, s)`` over the Runge–Kutta stages (``a`` a constant,
    ``s`` the tableau's stage count) that hold no ``break`` or ``continue``: one copy of the body
    per stage, ``i`` a constant in each. Every tableau entry of a stage is then a constant, zero
    terms of the stage sums vanish and the stage derivatives can stay in registers. The same
    operations in the same order: the same bits."""

    def __init__(self, stages: int):
        self.stages = stages

    def visit_For(self, node):
        self.generic_visit(node)
        it = node.iter
        jumps = any(isinstance(n, (ast.Break, ast.Continue)) for st in node.body for n in ast.walk(st))
        if not (isinstance(node.target, ast.Name) and isinstance(it, ast.Call)
                and isinstance(it.func, ast.Name) and it.func.id == "range" and len(it.args) == 2
                and isinstance(it.args[0], ast.Constant) and isinstance(it.args[1], ast.Name)
                and it.args[1].id == "s" and not node.orelse and not jumps):
            return node
        name = node.target.id

        class Bind(ast.NodeTransformer):
            def __init__(self, value):
                self.value = value

            def visit_Name(self, n):
                if n.id == name and isinstance(n.ctx, ast.Load):
                    return ast.copy_location(ast.Constant(self.value), n)
                return n

        return [Bind(i).visit(copy.deepcopy(st)) for i in range(it.args[0].value, self.stages)
                for st in node.body]


def _stripped(module, names, constants, tag, edit=None) -> tuple[list[str], list[str]]:
    """The binding lines and stripped bodies of functions ``names`` of ``module`` (``tag``: its
    name in the generated module; ``edit(name, tree)``: a last change to a syntax tree)."""
    lines, bodies = [], []
    for name in names:
        fn = python(getattr(module, name))
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
        tree = _Strip(dict(constants)).visit(tree)
        if edit is not None:
            edit(name, tree.body[0])
        tree = ast.fix_missing_locations(tree)
        bodies.append(ast.unparse(tree))
        used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        glob = fn.__globals__
        for g in sorted(used):
            if g in glob and g not in names and g not in COMPONENTS and g != "run":
                lines.append(f"{g} = {tag}.{g}")
    return lines, bodies


def _header(struct) -> list[str]:
    ab, ab_shape, c = struct[1:4]
    return ['"""Generated by usvtrack.sim.special: the loop with inlined components. Do not edit."""',
            f"# LLVM memdep-block-scan-limit {_jit.MEMDEP_SCAN_LIMIT}: no cache of another is reused",
            "import numpy as _np",
            "from usvtrack import metrics as _metrics, signals as _signals",
            "from usvtrack.sim import kernel as _K, batch as _B, lanes as _L",
            "from usvtrack._jit import stack_vector as _stack_vector, stack_matrix as _stack_matrix",
            "from usvtrack._jit import stack_tensor as _stack_tensor",
            "",
            f"_AB = _np.array({list(ab)!r}).reshape({ab_shape!r})",
            f"_C = _np.array({list(c)!r})"]


def source(struct) -> str:
    """The generated module's text for a structure (:func:`structure`); the kernels are bound
    after import."""
    lines, bodies = _header(struct), []
    def edit(name, fn):
        if name == "run":
            _Unroll(len(struct[3])).visit(fn)
            _on_stack(fn, struct)

    for module, names in _SOURCES:
        more, text = _stripped(module, names, struct[0], "_K" if module is K else "_B", edit)
        lines += more
        bodies += text
    lines += [f"{c} = None" for c in COMPONENTS]
    bodies.append(_signals_source(struct[4]))
    return "\n".join(dict.fromkeys(lines)) + "\n\n\n" + "\n\n\n".join(bodies) + "\n"


#: What the lanes' generated module compiles anew from each module (with the components bound,
#: or a helper substituted), and the helpers substituted there: the metrics update their entries
#: with selects (:func:`usvtrack.metrics.put_select`), so that the lanes' sample vectorises; the
#: scalar loops keep the branches, which run faster there. The same values either way.
_LANE_SOURCES = ((K, ("control_instant", "stage_rates", "account"), "_K"),
                 (M, ("accumulate",), "_metrics"),
                 (L, ("lane_stage", "sample", "lane_block", "run_lanes"), "_L"))
_LANE_HELPERS = {"_put": "_metrics.put_select"}


def lanes_source(struct, shapes) -> str:
    """The generated module of the lock-step lanes (:mod:`usvtrack.sim.lanes`) for a structure and
    the shapes of a group's arrays (:func:`_lane_shapes`). The lanes run the continuous loop, so
    its timing entries of ``I`` are constants too (law at every step, no delay, no queue); the
    stages are written out (:class:`_Unroll`)."""
    S, P, W, KW, nacc = shapes
    Q = [(3, signals.HEAD + 3 * max(sum(axis[2:5]) for axis in q)) for q in struct[4]]
    n = L.LANES
    constants = dict(struct[0]) | {"I_M": 1, "I_DELAY": 0, "I_NBUF": 1}
    mat = lambda rows: f"_stack_matrix({rows}, {n})"                        # noqa: E731
    tup = lambda items: "(" + "".join(f"{x}, " for x in items) + ")"       # noqa: E731
    lines, bodies = _header(struct), []

    def edit(name, fn):
        if name == "lane_block":
            _Unroll(len(struct[3])).visit(fn)

    anew = {name for _, names, _ in _LANE_SOURCES for name in names} | set(_LANE_HELPERS)
    anew |= {"soa_arrays", "lane_views", "reference_of", "disturbance_of"}
    for module, names, tag in _LANE_SOURCES:
        more, text = _stripped(module, names, constants, tag, edit)
        lines += [x for x in more if x.split(" = ")[0] not in anew]
        bodies += text
    lines += [f"{name} = {value}" for name, value in _LANE_HELPERS.items()]
    arrays = [tup(mat(k) for k in S), tup(mat(k) for k in P),
              tup(f"_stack_tensor({a}, {b}, {n})" for a, b in Q), tup(mat(k) for k in W),
              tup(f"_stack_tensor({a}, {b}, {n})" for a, b in KW), mat(nacc), mat(L.V_SIZE)]
    views = [tup(f"SL[{j}][:, l]" for j in range(len(S))), tup(f"PL[{j}][:, l]" for j in range(len(P))),
             tup(f"QL[{j}][:, :, l]" for j in range(len(Q))),
             tup(f"WL[{j}][:, l]" for j in range(len(W))), tup(f"KWL[{j}][:, :, l]" for j in range(len(KW)))]
    bodies += ["def soa_arrays():\n    return (" + ", ".join(arrays) + ")",
               "\n    ".join(["def lane_views(l, SL, PL, QL, WL, KWL):", *_fixing(struct[6], "PL", "l"),
                           "return (" + ", ".join(views) + ")"]),
               _signals_source(struct[4], cached=False)]
    lines += [f"{c} = None" for c in COMPONENTS]
    return "\n".join(dict.fromkeys(lines)) + "\n\n\n" + "\n\n\n".join(bodies) + "\n"


def _signature(sig):
    """``sig`` without its first-class function (component) arguments."""
    return sig.return_type(*[a for a in sig.args if not isinstance(a, numba.types.FunctionType)])


def import_generated(name: str, text: str):
    """Write the generated module source ``text`` as ``name``.py into the cache's ``loops``
    directory (atomically, only if it changed) and import it under ``name``."""
    directory = Path(_jit.CACHE_DIR or numba.config.CACHE_DIR or ".") / "loops"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod           # the Numba cache re-imports the module by name
    spec.loader.exec_module(mod)
    return mod

def _module(functions, struct):
    """The generated module for these components and structure (written and imported once per
    process)."""
    name = f"usvtrack_loop_{key(functions, struct)}"
    mod = _loaded.get(name)
    if mod is not None:
        return mod
    mod = import_generated(name, source(struct))
    for comp, fn in zip(COMPONENTS, functions):
        setattr(mod, comp, kernel(python(fn)))
    mod.run = entry(mod.run)
    mod.reference_at = entry(mod.reference_at)
    mod.disturbance_at = kernel(mod.disturbance_at)
    mod.control_instant = kernel(mod.control_instant)
    mod.stage_rates = kernel(mod.stage_rates)
    mod.stage = kernel(mod.stage)
    mod.relog = kernel(mod.relog)
    mod.log_sample = kernel(mod.log_sample)
    mod.control_step = entry(mod.control_step)
    mod.run_batch = entry(parallel=True)(mod.run_batch)
    mod.step_batch = entry(parallel=True, nrt=False)(mod.step_batch)
    _loaded[name] = mod
    return mod


def _lane_shapes(p) -> tuple:
    """The per-run array sizes of a prepared run that the lanes hold on the stack."""
    W, KW = K.work_arrays(len(p.tableau[1]), p.I)
    return (tuple(a.shape[0] for a in p.S), tuple(a.shape[0] for a in p.P), tuple(w.shape[0] for w in W),
            tuple(w.shape for w in KW),
            int(p.scenario.metrics.accumulator().shape[0]))


def _lanes_name(p, struct, shapes) -> str:
    return f"usvtrack_lanes_{key(p.functions, (struct, shapes, L.LANES))}"


def lanes(p):
    """The lock-step batch kernel (:func:`usvtrack.sim.lanes.run_lanes`, without the components)
    of a prepared run's group; only for runs :func:`usvtrack.sim.lanes.eligible` admits."""
    if not L.eligible(p.I):
        raise ValueError("lock-step lanes run the continuous loop without the environment only")
    struct, shapes = structure(p), _lane_shapes(p)
    name = _lanes_name(p, struct, shapes)
    with _lock:
        mod = _loaded.get(name)
        if mod is None:
            mod = import_generated(name, lanes_source(struct, shapes))
            for comp, fn in zip(COMPONENTS, p.functions):
                setattr(mod, comp, kernel(python(fn)))
            # the module's own helpers are inlined by Numba: inlined by LLVM, the loops over the
            # lanes that call them stay scalar (PD: 17 against 79 M run-steps/s; note 24)
            for fn in (*(n for _, names, _ in _LANE_SOURCES for n in names
                         if n not in ("lane_block", "run_lanes")),
                       "soa_arrays", "lane_views", "reference_of", "disturbance_of"):
                setattr(mod, fn, kernel(getattr(mod, fn), numba_inline=True))
            mod.lane_block = entry(mod.lane_block)    # compiled on its own: no parfor pass over it
            mod.run_lanes = entry(parallel=True, nrt=False)(mod.run_lanes)
            _loaded[name] = mod
    # optimised twice: the compiling process then runs what a process loading the cache runs
    return compiled(mod.run_lanes, _signature(B.BATCH_SIG), frozen=True, twice=True)


def is_cached(functions, struct, function: str = "run") -> bool:
    """Whether ``function`` of the specialised loop of these components (``"run"``, a single run;
    ``"run_batch"``, a batch) is already compiled on this machine: in this process, or in the disk
    cache (where another process may have compiled one without the other)."""
    if _jit.DISABLED:
        return False
    name = f"usvtrack_loop_{key(functions, struct)}"
    mod = _loaded.get(name)
    return (mod is not None and bool(getattr(mod, function).overloads)) or _on_disk(name, function)


def _on_disk(module: str, function: str) -> bool:
    """Whether ``function`` of the generated ``module`` is in the disk cache (Numba keeps the
    index of a module in ``loops/`` beside it, in a directory named ``loops_<hash of the path>``)."""
    directory = Path(_jit.CACHE_DIR or numba.config.CACHE_DIR or ".")
    return any(directory.glob(f"loops*/**/{module}.{function}-*.nbi"))


def single(p):
    """The specialised single-run loop of a prepared run: ``run(S, k0, ..., W, KW)`` (kernel.run
    without the components)."""
    struct = structure(p)
    sizes = _shapes(struct)[2]
    for i, n in sizes.items():       # the loop copies exactly these sizes to and from the stack
        if p.S[i].shape != (n,):
            raise RuntimeError(f"state {K.S_NAMES[i]!r} has shape {p.S[i].shape}; the loop's "
                               f"structure gives ({n},)")
    with _lock:
        mod = _module(p.functions, struct)
    return compiled(mod.run, _signature(K.RUN_SIG), frozen=True)


def batched(p):
    """The specialised batch kernel of a prepared run's group: ``run_batch(S, ..., status)``
    without the components."""
    single(p)
    with _lock:
        mod = _module(p.functions, structure(p))
    return compiled(mod.run_batch, _signature(B.BATCH_SIG), frozen=True)


def controller(p):
    """The specialised :func:`kernel.control_step` of a prepared run (without the components)."""
    with _lock:
        mod = _module(p.functions, structure(p))
    return compiled(mod.control_step, _signature(K.CONTROL_SIG), frozen=True)


def stepper(p):
    """The specialised :func:`batch.step_batch` of a prepared run's group (without the components)."""
    single(p)
    with _lock:
        mod = _module(p.functions, structure(p))
    return compiled(mod.step_batch, _signature(B.STEP_SIG), frozen=True)


def lanes_cached(p) -> bool:
    """Whether the lock-step lanes of prepared run ``p``'s group are already compiled on this
    machine (in this process or in the disk cache)."""
    if _jit.DISABLED or not L.eligible(p.I):
        return False
    name = _lanes_name(p, structure(p), _lane_shapes(p))
    return name in _loaded or _on_disk(name, "run_lanes")


def use_lanes(loop: str | None, p, steps: int = 0) -> bool:
    """Whether a batch shaped like prepared run ``p`` (``steps`` run-steps in all) runs in
    lock-step lanes (:func:`usvtrack.sim.lanes.eligible` runs only): asked for
    (``loop="lanes"``), or with ``"auto"`` when they are already compiled (:func:`lanes_cached`)
    or when the work pays for compiling them (:data:`AUTO_LANE_STEPS`: measured faster than the
    scalar batch for every law); the same bits either way."""
    if _jit.DISABLED or not L.eligible(p.I):
        return False
    loop = choice(loop)
    if loop != "auto":
        return loop == "lanes"
    return lanes_cached(p) or steps >= AUTO_LANE_STEPS


def use_specialised(loop: str | None, p, steps: int, function: str = "run") -> bool:
    """Apply the loop policy to work of ``steps`` integration steps shaped like prepared run ``p``,
    done by ``function`` of the specialised loop (``"run"`` or ``"run_batch"``: "auto" takes it
    when that one is compiled, so a small batch never waits for a compile)."""
    loop = choice(loop)
    if _jit.DISABLED or loop == "generic":
        return False
    if loop in ("specialised", "lanes"):
        return True
    return steps >= AUTO_STEPS or is_cached(p.functions, structure(p), function)
