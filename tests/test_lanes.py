"""Lock-step lanes (usvtrack.sim.lanes) against the scalar batch: the same numbers, bit for bit,
whatever the batch width, the threads or a diverging neighbour."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys

import numba
import numpy as np
import pytest

from conftest import same_metrics, scenario_dict
from usvtrack import load_scenario
from usvtrack._jit import DISABLED
from usvtrack.sim import batch as B
from usvtrack.sim import lanes as L
from usvtrack.sim import special
from usvtrack.sim.simulate import prepare

pytestmark = pytest.mark.skipif(DISABLED, reason="the lock-step lanes need the JIT")

#: Continuous loops of four kinds: no controller or observer state (PD on a harmonic reference
#: with the hyperbolic heading and a harmonic disturbance), controller and observer states with
#: switching laws (PTC-FTTCS + PTC-SMO, tanh and square roots), sliding modes with integral states
#: (ISMC: sgn; FITSMC: libm's pow, the tanh switch), actuator dynamics (thrusters) on the Otter.
#: The last ones have no hyperbolic term (a signal's term that is there or not is structure:
#: signals.counts).
CASES = {
    "pd": {**scenario_dict("ellipse", "pd", "tv1", t_end=0.3, dt=1e-3),
           "reference": {"kind": "ellipse", "heading_form": "fraction"}},
    "ptc_smo": scenario_dict("line", "ptc_fttcs", "tv1", t_end=0.03, dt=1e-4),
    "ismc": scenario_dict("line", "ismc", "tv1", t_end=0.1, dt=1e-4),
    "fitsmc_tanh": scenario_dict("ellipse", "fitsmc", "tv1", t_end=0.1, dt=1e-4,
                                 controller_options={"fitsmc_switch": "tanh"}),
    "otter_thrusters": scenario_dict("line", "pd", t_end=0.3, dt=1e-3, vessel={"model": "otter"},
                                     actuators={"kind": "thrusters"}),
}


def runs(case: str, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = CASES[case]
    return [load_scenario({**base, "initial": {"eta": rng.uniform(-2, 2, 3).tolist(),
                                               "nu": rng.uniform(-0.2, 0.2, 3).tolist()}})
            for _ in range(n)]


def by_lanes(scs):
    """Metrics of ``scs`` from the lanes kernel itself (any width, even 1)."""
    preps = [prepare(sc) for sc in scs]
    fast = special.lanes(preps[0])
    return B._run_group(preps, lambda *args: fast(*args[:-len(special.COMPONENTS)]))


@pytest.fixture
def restore_threads():
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)


#: The lanes compile for minutes (before helpers were inlined by LLVM, architecture.md note 23: on
#: an AVX-512 machine PD under 1, the Otter with thrusters over 1, PTC-FTTCS + PTC-SMO 2.5-5, each
#: with its general batch as long again; the PD case took 3.9 on an AVX2 machine, 1.8 since).
#: Measured on the AVX2 machine since note 23, fresh cache: PD 44 s, PTC-FTTCS + PTC-SMO 67 s, the
#: Otter with thrusters 144 s. ``make test`` runs PD (whose lanes compile the divergence and the
#: vectorisation tests below share); PTC-FTTCS + PTC-SMO (47 s on this round's AVX-512 machine in
#: CI, 67 s with AVX2) and the Otter are marked slow, so that ``make test`` stays well within
#: CI's 15 minutes on the slower AVX2 machine too: ``pytest -m slow tests/test_lanes.py``.
@pytest.mark.parametrize("case", [pytest.param("otter_thrusters", marks=pytest.mark.slow), "pd",
                                  *(pytest.param(c, marks=pytest.mark.slow)
                                    for c in ("ptc_smo", "ismc", "fitsmc_tanh"))])
def test_lanes_equal_the_scalar_batch_at_every_width(case, restore_threads):
    scs = runs(case, 11)                     # full blocks of L.LANES (4 or 8) and one with spare lanes
    assert L.eligible(prepare(scs[0]).I)
    scalar = B.simulate_many(scs, threads=2, loop="generic")
    assert not any(m["diverged"] for m in scalar)
    assert all(same_metrics(a, b) for a, b in zip(scalar, B.simulate_many(scs, threads=2, loop="lanes")))
    assert all(same_metrics(a, b) for a, b in zip(scalar, B.simulate_many(scs, threads=2)))   # "auto"
    numba.set_num_threads(1)
    for width in (1, 3, 8):
        parts = [m for i in range(0, len(scs), width) for m in by_lanes(scs[i:i + width])]
        assert all(same_metrics(a, b) for a, b in zip(scalar, parts)), width


def test_a_wide_batch_and_a_divergence_stay_in_their_lanes(restore_threads):
    """64 runs (8 or 16 blocks over 2 threads): run 5 diverges at once (|x| > 1), run 12 after a few
    steps (it starts 1e-4 m inside its bound, moving outwards), run 20 lasts longer than the
    others. Every lane still gives its scalar run's numbers."""
    scs = runs("pd", 64, seed=1)
    scs[5] = scs[5].updated({"simulation.max_state": 1.0})
    scs[12] = scs[12].updated({"initial.eta": [2.4999, 0.0, 0.0], "initial.nu": [1.0, 0.0, 0.0],
                               "simulation.max_state": 2.5})
    scs[20] = scs[20].updated({"simulation.t_end": 0.4})
    scalar = B.simulate_many(scs, threads=2, loop="generic")
    assert scalar[5]["diverged"] and scalar[12]["diverged"]
    assert not any(m["diverged"] for i, m in enumerate(scalar) if i not in (5, 12))
    lanes = B.simulate_many(scs, threads=2, loop="lanes")
    for a, b in zip(scalar, lanes):
        assert same_metrics(a, b), (a, b)
    assert lanes[5]["message"] == scalar[5]["message"] and lanes[12]["steps"] == scalar[12]["steps"]


#: A lanes compile of its own (the other width): 4.6 minutes on an AVX2 machine before note 23,
#: 41 s since (34 s in CI on this round's AVX-512 machine); marked slow for CI's time.
@pytest.mark.slow
def test_the_block_width_changes_no_bit(monkeypatch, restore_threads):
    """The lanes per block (L.LANES: the machine's doubles per vector register) change how many
    runs one instruction takes, not what a run computes: blocks of the other width (a module of
    their own) give the scalar batch's numbers too, with a diverging run among them."""
    scs = runs("pd", 11, seed=2)
    scs[4] = scs[4].updated({"simulation.max_state": 1.0})
    scalar = B.simulate_many(scs, threads=2, loop="generic")
    assert scalar[4]["diverged"] and sum(m["diverged"] for m in scalar) == 1
    monkeypatch.setattr(L, "LANES", 12 - L.LANES)          # 8 where the machine's is 4, and 4 for 8
    wide = B.simulate_many(scs, threads=2, loop="lanes")
    assert all(same_metrics(a, b) for a, b in zip(scalar, wide))
    assert wide[4]["message"] == scalar[4]["message"] and wide[4]["steps"] == scalar[4]["steps"]


def _calls_compiled_here(p) -> dict:
    """``{name: (scalar, packed)}``: the scalar and the packed calls of fabs and floor (the metrics
    and guard's |x|, the sine's range reduction) in the LLVM IR of the lane block of prepared run
    ``p``, compiled in this process; None where this process loaded it from the disk cache (such
    code has no IR to inspect)."""
    special.lanes(p)
    block = sys.modules[special._lanes_name(p, special.structure(p), special._lane_shapes(p))].lane_block
    try:
        ir = next(iter(block.inspect_llvm().values()))
    except Exception:                         # noqa: BLE001 (Numba's errors for code without IR vary)
        return None
    if "define" not in ir:
        return None
    return {f: (len(re.findall(rf"call [^@]*@llvm\.{f}\.f64\(", ir)),
                len(re.findall(rf"call [^@]*@llvm\.{f}\.v\d+f64\(", ir))) for f in ("fabs", "floor")}


#: The counts in a fresh process with an empty cache, where this one loaded the lanes from it.
_VECTORISED = """
import sys
sys.path.insert(0, {tests!r})
from test_lanes import _calls_compiled_here, runs
from usvtrack.sim.simulate import prepare
print(_calls_compiled_here(prepare(runs({case!r}, 1)[0])))
"""


def math_calls(case: str, tmp_path) -> dict:
    """:func:`_calls_compiled_here` of the lanes of ``case``: from this process's compile, or from a
    fresh process with an empty cache where this one loaded them from the disk cache."""
    counts = _calls_compiled_here(prepare(runs(case, 1)[0]))
    if counts is None:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
        script = _VECTORISED.format(tests=os.path.dirname(__file__), case=case)
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                             timeout=600, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
        counts = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    return counts


def test_every_loop_over_the_lanes_vectorises(tmp_path):
    """Each of a step's loops over the lanes is packed into vector instructions: no scalar floor
    and no scalar fabs left in the PD block but the guard's search of a failing lane, one lane at
    a time (``kernel.check`` over the 6 entries of the vessel's state: kept scalar with 4 lanes,
    AVX2; with 8, LLVM merges it into the commit's loop and packs it too). (A loop over a tuple of
    state vectors in ``commit``, and the block's own helpers inlined by LLVM rather than by Numba,
    each left a loop scalar: 29 scalar fabs, 17 against 84 M run-steps/s; architecture.md, note
    24.) In ``make test`` the PD lanes were compiled in this process by the tests above; with
    a warm cache, a fresh process compiles them again (35 s)."""
    counts = math_calls("pd", tmp_path)
    assert counts["fabs"][0] <= 6 and counts["floor"][0] == 0, counts
    assert counts["fabs"][1] >= 10 and counts["floor"][1] >= 2, counts


@pytest.mark.slow
def test_every_stage_of_the_ptc_lanes_folds_the_compiled_in_switches(tmp_path):
    """The PTC-SMO observer's switches (compiled in: one tanh serves both of its terms) fold at
    each of the four Runge-Kutta stages, so the lanes compute one tanh per axis and stage: per
    step 12 tanh (one floor each, in expm1) and 10 sines and cosines (two floors each: the
    heading at 4 stage states; tv1's two frequencies at 3 distinct nodes, surge and sway sharing
    theirs: ``signals.shares``), 32 floors. With LLVM's default store-to-load forwarding limit
    stages 1-3 computed both tanh and selected: 41 (``_jit.MEMDEP_SCAN_LIMIT``; architecture.md,
    notes 25 and 26; 38 and 47 before surge and sway shared their cosine)."""
    counts = math_calls("ptc_smo", tmp_path)
    assert counts["floor"] == (0, 32), counts


def test_the_lanes_take_one_vector_register_per_value(monkeypatch):
    """8 lanes where Numba compiles for AVX-512, 4 otherwise: the features Numba is told, else
    the host's."""
    from usvtrack._jit import vector_doubles

    monkeypatch.setattr(numba.config, "CPU_NAME", "skylake-avx512")
    for features, doubles in (("+avx2,+avx512f,+fma", 8), ("+avx2,-avx512f,+fma", 4), ("+avx2", 4), ("", 4)):
        monkeypatch.setattr(numba.config, "CPU_FEATURES", features)
        assert vector_doubles() == doubles, features
    monkeypatch.setattr(numba.config, "CPU_NAME", None)
    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    import llvmlite.binding as llvm
    assert vector_doubles() == (8 if "+avx512f" in llvm.get_host_cpu_features().flatten().split(",") else 4)
    assert L.LANES in (4, 8)


def test_which_runs_take_the_lanes(monkeypatch):
    pd = load_scenario(CASES["pd"])
    p = prepare(pd)
    assert special.use_lanes("lanes", p)
    assert not any(special.use_lanes(loop, p) for loop in ("specialised", "generic"))
    special.lanes(p)                          # compiled (in make test: by the tests above)
    assert special.lanes_cached(p) and special.use_lanes("auto", p)     # "auto" takes them then
    monkeypatch.setattr(special, "_on_disk", lambda module, function: False)
    euler = prepare(pd.updated({"simulation.method": "euler"}))         # never compiled here
    assert not special.lanes_cached(euler) and not special.use_lanes("auto", euler)
    assert special.use_lanes("lanes", euler)
    big = special.AUTO_LANE_STEPS                                       # work that pays for the compile
    assert special.use_lanes("auto", euler, big) and not special.use_lanes("auto", euler, big - 1)
    assert not special.use_lanes("specialised", euler, big)
    ptc = prepare(load_scenario(CASES["ptc_smo"]).updated({"simulation.method": "euler"}))
    # controller and observer states (with Euler: never compiled here, unlike the RK4 case above)
    # pay as well (note 27):
    assert special.use_lanes("auto", ptc, big) and not special.use_lanes("auto", ptc, big - 1)
    monkeypatch.setattr(special, "lanes_cached", lambda p: True)        # and are taken once compiled
    assert special.use_lanes("auto", ptc)
    monkeypatch.undo()
    sampled = prepare(pd.updated({"controller.rate": 50.0}))
    windy = prepare(pd.updated({"environment.wind.speed": 2.0}))
    assert not L.eligible(sampled.I) and not special.use_lanes("lanes", sampled)
    assert not L.eligible(windy.I) and not special.use_lanes("lanes", windy)
    assert special.use_specialised("lanes", sampled, 1)      # the rest of a "lanes" run: specialised
    with pytest.raises(ValueError, match="continuous loop"):
        special.lanes(sampled)


def test_stack_arrays_start_on_a_cache_line():
    """Every stack array is aligned to _jit.STACK_ALIGN (64 bytes), so a lane row of 8 doubles is
    one aligned AVX-512 load or store, never split over two cache lines. An array of an odd size
    sits between the others: without the alignment most of them would start off a line."""
    from usvtrack._jit import STACK_ALIGN, stack_matrix, stack_tensor, stack_vector

    @numba.njit
    def at(a):
        a[0] = 1.0                           # used, so that LLVM keeps the array on the stack
        return a.ctypes.data % STACK_ALIGN

    @numba.njit
    def offsets():
        return (at(stack_vector(3)), at(stack_matrix(5, 8)), at(stack_vector(1)),
                at(stack_matrix(7, 8)), at(stack_tensor(3, 1, 8)), at(stack_vector(5)),
                at(stack_matrix(2, 8)))

    assert STACK_ALIGN == 64
    assert offsets() == (0,) * 7


def test_a_compile_optimised_twice_runs_the_pipeline_twice_and_restores_it(monkeypatch):
    """``compiled(..., twice=True)`` (the lanes' compile) runs LLVM's module pipeline twice for
    each library it finalises, gives the same function, and leaves Numba's pipeline as it was,
    also when the compile fails."""
    from numba import float64
    from numba.core.codegen import CPUCodeLibrary

    from usvtrack._jit import compiled

    original = CPUCodeLibrary._optimize_final_module
    finalised = []

    def counting(self):
        finalised.append(self.name)
        original(self)

    monkeypatch.setattr(CPUCodeLibrary, "_optimize_final_module", counting)

    def affine(x):
        return 2.0 * x + 1.0

    once = compiled(numba.njit(affine), float64(float64))
    n_once = len(finalised)
    finalised.clear()
    twice = compiled(numba.njit(affine), float64(float64), twice=True)
    assert n_once >= 1 and len(finalised) == 2 * n_once
    assert len(set(finalised)) == n_once                 # each library twice
    assert twice(3.0) == once(3.0) == 7.0
    assert CPUCodeLibrary._optimize_final_module is counting

    def broken(x):
        return x.no_such_attribute

    with pytest.raises(numba.core.errors.TypingError):
        compiled(numba.njit(broken), float64(float64), twice=True)
    assert CPUCodeLibrary._optimize_final_module is counting
