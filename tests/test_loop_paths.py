"""Fast paths of the compiled loop give the results of the full computation.

* a disturbance that is identically zero is never evaluated (``I[I_DIST] = 0``): bit-identical
  to evaluating it;
* the divergence check's branch-free pass agrees with the element-by-element search;
* the batch stepper with work arrays allocated once by the caller equals ``simulate``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import scenario_dict, strip_timing
from usvtrack import load_scenario, simulate, signals
from usvtrack._jit import DISABLED
from usvtrack.sim import batch as B
from usvtrack.sim import kernel as K
from usvtrack.sim.simulate import prepare


@pytest.mark.parametrize("disturbance, zero", [
    ({"kind": "none"}, True),
    ({"kind": "const", "value": [0.0, 0.0, 0.0]}, True),
    ({"kind": "harmonic", "terms": [{"axis": "y", "amplitude": 0.0, "omega": 2.0, "phase": 0.3}]}, True),
    ({"kind": "const", "value": [0.0, 1e-300, 0.0]}, False),
    ({"kind": "harmonic", "bias": [0.0, 0.0, -0.5]}, False),
    ({"kind": "harmonic", "terms": [{"axis": "x", "amplitude": 1e-9, "omega": 2.0, "phase": 0.0}]}, False),
    ({"kind": "tv1"}, False),
])
def test_identically_zero_disturbance_is_recognised(disturbance, zero):
    sc = load_scenario({**scenario_dict("line", "pd"), "disturbance": disturbance})
    assert signals.is_zero(sc.disturbance.pack()) is zero
    assert prepare(sc).I[K.I_DIST] == (not zero)


def test_a_tangent_heading_is_not_zero():
    packed = np.zeros((3, signals.HEAD))
    packed[2, signals.TANGENT] = 1.0
    assert not signals.is_zero(packed)
    assert signals.is_zero(np.zeros((3, signals.HEAD)))


def _log(p, I):
    """The full log of a prepared run through the general loop with layout ``I``."""
    n = p.n_steps
    log = np.zeros((n + 1, len(p.labels)))
    W, KW = K.work_arrays(p.tableau[1].size, I)
    status, _, _, rows = K.loop()(p.fresh_state(), 0, n, n, 0.0, p.h, *p.tableau, p.P, p.Q, I,
                                  p.scenario.simulation.max_state, log, 0,
                                  p.scenario.metrics.accumulator(), W, KW, *p.functions)
    assert status == K.OK
    return log[:rows]


@pytest.mark.parametrize("reference, controller, dt", [("ellipse", "pd", 1e-3), ("line", "ptc_fttcs", 1e-4)])
def test_skipping_a_zero_disturbance_is_bit_identical(reference, controller, dt):
    sc = load_scenario({**scenario_dict(reference, controller, t_end=0.2, dt=dt),
                        "disturbance": {"kind": "const", "value": [0.0, 0.0, 0.0]}})
    p = prepare(sc)
    assert p.I[K.I_DIST] == 0
    evaluated = p.I.copy()
    evaluated[K.I_DIST] = 1
    a, b = _log(p, p.I), _log(p, evaluated)
    assert a.shape == b.shape and np.array_equal(a, b)
    d = [p.labels.index(c) for c in ("d_x", "d_y", "d_psi")]
    assert not np.any(a[:, d]) and not np.any(np.signbit(a[:, d]))


def _check_reference(x, bound):
    for j, v in enumerate(x):
        if not math.isfinite(v):
            return K.NON_FINITE, j
        if abs(v) > bound:
            return K.OUT_OF_BOUNDS, j
    return K.OK, -1


entries = st.one_of(st.floats(-1e12, 1e12), st.sampled_from([math.nan, math.inf, -math.inf, 1e9, -1e9,
                                                              K.FLOAT_MAX, -K.FLOAT_MAX]))


@settings(max_examples=300, deadline=None)
@given(st.lists(entries, min_size=0, max_size=9), st.sampled_from([1e9, 1.0, K.FLOAT_MAX, math.inf]))
def test_divergence_check_finds_the_first_bad_entry(values, bound):
    x = np.array(values, dtype=float)
    expected = _check_reference(values, bound)
    assert tuple(K.check(x, bound)) == expected
    assert K.within(x, bound) == (expected[0] == K.OK)      # the one-comparison test agrees


def test_step_batch_with_reused_work_arrays_equals_simulate():
    dicts = [scenario_dict("line", "pd", "tv1", t_end=0.4, dt=1e-3, eta0=(0.5, -0.2, 0.1)),
             scenario_dict("line", "pd", "tv1", t_end=0.4, dt=1e-3, eta0=(-1.0, 0.3, 0.0),
                           controller_options={"kp": 2.0})]
    scs = [load_scenario(d) for d in dicts]
    ps = [prepare(sc) for sc in scs]
    R, n = len(ps), ps[0].n_steps
    S = tuple(np.ascontiguousarray(np.stack([p.S[j] for p in ps])) for j in range(len(ps[0].S)))
    P = tuple(np.ascontiguousarray(np.stack([p.P[j] for p in ps])) for j in range(len(ps[0].P)))
    Q = tuple(np.ascontiguousarray(np.stack([p.Q[j] for p in ps])) for j in range(len(ps[0].Q)))
    ACC = np.stack([sc.metrics.accumulator() for sc in scs])
    I = ps[0].I.copy()
    I[K.I_LOG_EVERY] = 0
    W, KW, log = B.work_batch(R, ps[0].tableau[1].size, I)
    status = np.zeros((R, 3), dtype=np.int64)
    step = B.step_kernel()
    k = np.zeros(R, dtype=np.int64)
    totals = np.full(R, n, dtype=np.int64)
    while k[0] < n:                              # chunks of 7 steps, the same work arrays
        k1 = np.minimum(k + 7, totals)
        step(S, k, k1, totals, np.full(R, ps[0].h), *ps[0].tableau, P, Q, I, np.full(R, 1e9), ACC,
             status, W, KW, log, *ps[0].functions)
        k = k1
    assert not status[:, 0].any()
    for r, sc in enumerate(scs):
        res = simulate(sc)
        final = np.array([res[c][-1] for c in ("x", "y", "psi", "u", "v", "r")])
        assert np.array_equal(S[0][r], final)


@pytest.mark.skipif(DISABLED, reason="the specialised loop needs the JIT")
def test_the_specialised_loop_is_bit_identical_on_a_real_boat():
    """The specialised loop (every kernel inlined, the structure constant) gives the general loop's
    numbers bit for bit, alone and in a batch, on the busiest path: thrusters, 50 Hz control with a
    delay that is not a whole period, sensors and the Kalman filter, a Gauss-Markov current and
    gusty wind, a harmonic disturbance; a log row every 7 steps."""
    def scenario(seed, eta0):
        return load_scenario(scenario_dict(
            "line", "pd", "tv1", t_end=1.0, dt=1e-3, log_every=7, eta0=eta0,
            controller_options={"rate": 50.0, "delay": 0.03}, actuators={"kind": "thrusters"},
            sensors={"enabled": True, "preset": "basin", "seed": seed},
            environment={"seed": seed, "current": {"speed": 0.05, "direction": 1.0, "variation": "gauss_markov"},
                         "wind": {"speed": 2.0, "direction": 0.5, "gusts": "norsok", "gust_components": 8}}))

    scs = [scenario(1, (0.3, -0.2, 0.4)), scenario(2, (-0.5, 0.1, 0.0))]
    fast, slow = simulate(scs[0], loop="specialised"), simulate(scs[0], loop="generic")
    assert list(fast.columns) == list(slow.columns) and len(fast.t) > 100
    for name in slow.columns:
        np.testing.assert_array_equal(fast[name], slow[name], err_msg=name)
    assert strip_timing(fast.metrics) == strip_timing(slow.metrics)
    many_fast = B.simulate_many(scs, loop="specialised")
    many_slow = B.simulate_many(scs, loop="generic")
    assert [strip_timing(m) for m in many_fast] == [strip_timing(m) for m in many_slow]
    assert strip_timing(many_fast[0]) == strip_timing(slow.metrics)


@pytest.mark.skipif(DISABLED, reason="the specialised loop needs the JIT")
def test_auto_takes_the_specialised_batch_only_once_the_batch_is_compiled(monkeypatch):
    """Another process may have compiled a structure's single-run loop and not its batch kernel:
    "auto" then takes the specialised loop for single runs only, so a small batch (a sweep's) does
    not stop for a compile of the batch kernel (measured: a sweep's first rows after 10.7 s
    instead of about 1 s)."""
    from usvtrack.sim import special

    p = prepare(load_scenario(scenario_dict("line", "pd", "none", t_end=0.01, dt=1e-3)))
    monkeypatch.setattr(special, "_loaded", {})
    monkeypatch.setattr(special, "_on_disk", lambda module, function: function == "run")
    assert special.use_specialised("auto", p, 10) and not special.use_specialised("auto", p, 10, "run_batch")
    assert special.use_specialised("auto", p, special.AUTO_STEPS, "run_batch")   # work that pays
    assert special.use_specialised("specialised", p, 10, "run_batch")
    monkeypatch.setattr(special, "_on_disk", lambda module, function: function == "run_batch")
    assert special.use_specialised("auto", p, 10, "run_batch") and not special.use_specialised("auto", p, 10)


@pytest.mark.parametrize("reference, disturbance", [
    ({"kind": "lemniscate"}, {"kind": "tv2"}),                  # cosine terms, tangent heading
    ({"kind": "waypoints"}, {"kind": "harmonic", "bias": [0.1, 0.0, -0.2],
                             "terms": [{"axis": "x", "amplitude": 0.5, "omega": 2.0, "phase": 0.3},
                                       {"axis": "x", "amplitude": 0.2, "omega": 5.0, "phase": 0.0}]}),
    ({"kind": "zigzag"}, {"kind": "tv1"}),                      # 7 ramps per axis, tangent heading
    ({"kind": "line", "heading_form": "fraction"}, {"kind": "none"}),   # the hyperbolic term
    ({"kind": "circle"}, {"kind": "harmonic", "terms": [                # shared first cosines
        {"axis": "x", "amplitude": 0.4, "omega": 0.7, "phase": 0.1},
        {"axis": "y", "amplitude": 0.3, "omega": 0.9, "phase": 0.0},
        {"axis": "y", "amplitude": 0.2, "omega": 0.7, "phase": 0.1},
        {"axis": "psi", "amplitude": 0.1, "omega": 0.9, "phase": 0.0}]}),
])
def test_signals_with_constant_term_counts_are_the_general_ones(reference, disturbance):
    """A specialised loop evaluates the reference and the disturbance with their term counts
    constant (``special._signals_source``, ``signals.counted``): the values of
    ``kernel.reference_at`` and ``disturbance_at``, bit for bit, at times across every term's
    support. (The generated functions run as Python here, calling the compiled evaluations: one
    compile for every case; the loops that inline them are checked by the bit-identity tests.)"""
    from usvtrack.sim import special

    p = prepare(load_scenario({"reference": reference, "disturbance": disturbance, "controller": {"kind": "pd"}}))
    counts = signals.counts_of(p.Q)
    assert any(n for signal in counts for axis in signal for n in axis[1:5])  # a term is there
    namespace = {"_signals": signals}
    exec(special._signals_source(counts), namespace)
    for name, general, packed, size in (("reference_at", K.reference_at, p.Q[0], 9),
                                        ("disturbance_at", K.disturbance_at, p.Q[1], 3)):
        for t in np.linspace(0.0, 120.0, 397):
            a, b = np.zeros(size), np.zeros(size)
            namespace[name](t, packed, a, np.full(2, np.nan))
            general(t, packed, b, np.full(2, np.nan))
            assert a.tobytes() == b.tobytes(), (name, t, a, b)


def test_axes_share_a_first_cosine_term_at_the_same_frequency_and_phase_only():
    """``signals.shares``: the paper's disturbances drive surge and sway at one frequency (E15), so
    a specialised loop computes that sine and cosine once per time; other axes, other terms, and a
    tangent heading share nothing."""
    def shares(reference, disturbance):
        p = prepare(load_scenario({"reference": reference, "disturbance": disturbance,
                                   "controller": {"kind": "pd"}}))
        return tuple(signals.shares(q) for q in p.Q)

    assert shares({"kind": "line"}, {"kind": "tv1"}) == ((-1, -1, -1), (0, 0, -1))
    harmonic = {"kind": "harmonic", "terms": [
        {"axis": "x", "amplitude": 0.4, "omega": 0.7, "phase": 0.1},
        {"axis": "y", "amplitude": 0.3, "omega": 0.9, "phase": 0.0},
        {"axis": "y", "amplitude": 0.2, "omega": 0.7, "phase": 0.1},   # not a first term
        {"axis": "psi", "amplitude": 0.1, "omega": 0.9, "phase": 0.0}]}
    assert shares({"kind": "line"}, harmonic)[1] == (-1, 1, 1)
    harmonic["terms"][3]["phase"] = 1e-9                                # another phase
    assert shares({"kind": "line"}, harmonic)[1] == (-1, -1, -1)
    assert shares({"kind": "lemniscate"}, {"kind": "none"})[0][2] == -1  # a tangent heading


def test_component_sources_are_read_once_per_function(monkeypatch):
    """Naming a specialised loop reads each component's source once per process: it used to cost
    3 ms of every run (10 components through ``inspect.getsource``)."""
    from usvtrack.sim import special

    p = prepare(load_scenario({"reference": {"kind": "line"}, "controller": {"kind": "pd"}}))
    struct = special.structure(p)
    special._source_identity.cache_clear()
    calls = []
    real = special.inspect.getsource
    monkeypatch.setattr(special.inspect, "getsource", lambda f: calls.append(f) or real(f))
    first = special.key(p.functions, struct)
    distinct = len({special.python(f) for f in p.functions})
    assert len(calls) == distinct
    assert special.key(p.functions, struct) == first
    assert len(calls) == distinct


def test_a_law_at_every_step_is_part_of_the_loop_structure():
    """Only a loop whose law acts at every step (I_M = 1) gets it as a constant (its control
    instant unconditional); a run with a control rate has its own loop, with m a run-time value,
    and so do the sizes of its parameter vectors."""
    import ast

    from usvtrack.sim import special

    base = {"reference": {"kind": "line"}, "controller": {"kind": "pd"}, "simulation": {"dt": 1e-3}}
    ideal = prepare(load_scenario(base))
    rated = prepare(load_scenario({**base, "controller": {"kind": "pd", "rate": 50.0}}))
    assert int(ideal.I[K.I_M]) == 1 and int(rated.I[K.I_M]) == 20
    s_ideal, s_rated = special.structure(ideal), special.structure(rated)
    assert ("I_M", 1) in s_ideal[0] and not any(name == "I_M" for name, _ in s_rated[0])
    assert special.key(ideal.functions, s_ideal) != special.key(rated.functions, s_rated)
    assert s_ideal[5] == (tuple(a.shape[0] for a in ideal.P), ideal.scenario.metrics.accumulator().shape[0])
    run = lambda struct: next(f for f in ast.parse(special.source(struct)).body      # noqa: E731
                              if isinstance(f, ast.FunctionDef) and f.name == "run")
    text_ideal, text_rated = ast.unparse(run(s_ideal)), ast.unparse(run(s_rated))
    assert "I[I_M]" not in text_ideal and "I[I_M]" in text_rated
    assert "P_in" in text_ideal and "acc_in" in text_ideal      # both held on the stack


@pytest.mark.parametrize("method, stages", [("euler", 1), ("rk4", 4), ("heun", 2)])
def test_the_specialised_run_unrolls_its_stages(method, stages):
    """The generated ``run`` calls :func:`kernel.stage` once per Runge–Kutta stage with a constant
    index, and has no loop over the stages left."""
    import ast

    from usvtrack.sim import special

    p = prepare(load_scenario({"reference": {"kind": "line"}, "controller": {"kind": "pd"},
                               "simulation": {"method": method}}))
    tree = ast.parse(special.source(special.structure(p)))
    run = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "run")
    calls = [n for n in ast.walk(run) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "stage"]
    assert [c.args[0].value for c in calls] == list(range(stages))
    assert not [n for n in ast.walk(run) if isinstance(n, ast.For) and "range(1, s)" in ast.unparse(n.iter)]


def test_unrolling_computes_what_the_loop_computes():
    """special._Unroll on a stage loop of its own shape: the same values, copy by copy."""
    import ast
    import textwrap

    from usvtrack.sim import special

    src = textwrap.dedent("""
        def f(x, s):
            out = [x]
            for i in range(1, s):
                y = out[-1] * 2 + i
                out.append(y)
            for j in range(0, s):       # another loop variable: unrolled too
                out.append(j * x)
            for i in range(0, s):       # a break inside: left alone
                if i > 5:
                    break
                out.append(-i)
            return out
        """)
    tree = ast.parse(src)
    fn = tree.body[0]
    special._Unroll(4).visit(fn)
    ast.fix_missing_locations(tree)
    assert sum(isinstance(n, ast.For) for n in ast.walk(fn)) == 1
    space_loop, space_unrolled = {}, {}
    exec(src, space_loop)
    exec(compile(tree, "<unrolled>", "exec"), space_unrolled)
    for x in (0.5, -3.0, 7.25):
        assert space_unrolled["f"](x, 4) == space_loop["f"](x, 4)


def test_switches_and_table_exponents_are_compiled_in():
    """A component's switches (entries of its parameter vector that pick a code path) and its
    exponents whose value is in ``special.EXPONENTS`` are part of a specialised loop's structure:
    the generated single-run loop and lane block store them as constants into their stack copies
    of the parameters. An exponent outside the table stays a run-time value."""
    from usvtrack.control.ptc_fttcs import CP_COMPENSATE, CP_RHO, CP_RHO_SW, CP_SWITCHING
    from usvtrack.model import B_ORDER
    from usvtrack.observe.ptc_smo import OP_SAME_SLOPE
    from usvtrack.sim import special
    from usvtrack.vessels.cybership2 import C13

    def fixed(**controller):
        return prepare(load_scenario(scenario_dict("line", "ptc_fttcs", controller_options=controller))).fixed

    paper = dict(((j, i), v) for j, i, v in fixed())
    assert paper[(2, CP_RHO)] == 0.5 and paper[(2, CP_RHO_SW)] == 1.0
    assert paper[(2, CP_SWITCHING)] == 1.0 and paper[(2, CP_COMPENSATE)] == 1.0
    assert paper[(0, B_ORDER)] == 0.0 and paper[(0, C13)] == 0.0 and paper[(3, OP_SAME_SLOPE)] == 1.0
    other = dict(((j, i), v) for j, i, v in fixed(rho=0.3, rho_switch="off"))
    assert (2, CP_RHO) not in other and other[(2, CP_RHO_SW)] == 1.0 and other[(2, CP_SWITCHING)] == 0.0

    p = prepare(load_scenario(scenario_dict("line", "ptc_fttcs")))
    struct = special.structure(p)
    assert struct[6] == p.fixed
    assert f"P[2][{CP_RHO}] = 0.5" in special.source(struct)
    assert f"PL[2][{CP_RHO}, l] = 0.5" in special.lanes_source(struct, special._lane_shapes(p))
    q = prepare(load_scenario(scenario_dict("line", "ptc_fttcs", controller_options={"rho_switch": "off"})))
    assert special.key(p.functions, struct) != special.key(q.functions, special.structure(q))
    assert B._structure(p) != B._structure(q)             # separate batch groups


def test_the_sliding_mode_laws_compile_in_their_switches_and_table_exponents():
    """ISMC's classical reaching law, q/p = 1 and sgn switch are compiled in, so that no ``pow``
    is left in its loops (a vector loop computes every branch of ``fpow`` it cannot rule out: the
    ISMC lanes ran 0.74x the scalar batch, note 27); FITSMC's q/p = 3/5 stays a run-time value, and
    of the tanh switch only the choice is compiled in, not the width (one loop for every width)."""
    def fixed(kind, **options):
        sc = load_scenario(scenario_dict("line", kind, controller_options=options))
        return dict(((j, i), v) for j, i, v in prepare(sc).fixed if j == 2)      # cp

    assert fixed("ismc") == {(2, 0): 0.0, (2, 4): 1.0, (2, 5): 0.0, (2, 13): 0.0, (2, 14): 0.0}
    fitsmc = fixed("fitsmc", fitsmc_switch="tanh", tanh_width=0.02, alpha=1.0)
    assert (2, 4) not in fitsmc and (2, 15) not in fitsmc and (2, 9) not in fitsmc     # 3/5, width, 0.15
    assert fitsmc[(2, 5)] == 1.0 and fitsmc[(2, 14)] == 1.0 and fitsmc[(2, 7)] == 1.0


@pytest.mark.skipif(DISABLED, reason="the specialised loop needs the JIT")
def test_compiled_in_switches_give_the_general_loops_bits():
    """Runs whose switches take their other values (the paper's c13, an underactuated hull) get a
    loop of their own, and it computes what the general loop does, alone and in a batch with a
    run of the default switches."""
    def scenario(**vessel):
        return load_scenario(scenario_dict("ellipse", "pd", "tv1", t_end=0.3, dt=1e-3, log_every=3,
                                           eta0=(0.4, -0.2, 0.3), vessel=vessel))

    switched = scenario(c13_form="paper_table1", actuation="underactuated")
    assert prepare(switched).fixed != prepare(scenario()).fixed
    fast, slow = simulate(switched, loop="specialised"), simulate(switched, loop="generic")
    for name in slow.columns:
        np.testing.assert_array_equal(fast[name], slow[name], err_msg=name)
    scs = [switched, scenario()]
    many_fast, many_slow = B.simulate_many(scs, loop="specialised"), B.simulate_many(scs, loop="generic")
    assert [strip_timing(m) for m in many_fast] == [strip_timing(m) for m in many_slow]
    assert strip_timing(many_fast[0]) == strip_timing(slow.metrics)


@pytest.mark.parametrize("log_every, chunk", [(1, 97), (7, 97), (7, 10**6), (100, 33), (499, 250)])
def test_log_rows_fall_on_multiples_of_log_every_whatever_the_chunks(log_every, chunk, monkeypatch):
    """The log rows are the steps 0, log_every, 2 log_every, ... and the final sample, whatever
    the chunks (a chunk may start between two rows), and a chunked run logs what one call does."""
    import importlib

    sim_mod = importlib.import_module("usvtrack.sim.simulate")   # (the package exports the function)
    sc = load_scenario(scenario_dict("line", "pd", t_end=1.0, dt=1e-3, log_every=log_every))
    whole = simulate(sc)
    monkeypatch.setattr(sim_mod, "CHUNK", chunk)
    chunked = simulate(sc)
    steps = list(range(0, 1001, log_every)) + ([1000] if 1000 % log_every else [])
    np.testing.assert_allclose(whole["t"], np.array(steps) * 1e-3, rtol=0, atol=1e-12)
    for name in whole.columns:
        assert np.array_equal(whole[name], chunked[name], equal_nan=True), name


@pytest.mark.parametrize("loop", ["generic", "specialised"])
def test_a_diverging_run_logs_its_last_good_sample_as_a_full_log_has_it(loop):
    """A run that diverges between two log rows logs the sample of its last good state once more
    (:func:`usvtrack.sim.kernel.relog`, outside the step loop): that row, and every other, is
    bit for bit the row of the same run logged at every step; the metrics are the same too."""
    base = scenario_dict("line", "pd", eta0=(0.5, -0.3, 0.2),       # |r| > 0.8 at step 710
                         simulation={"t_end": 2.0, "dt": 1e-3, "max_state": 0.8, "log_every": 1})
    every = simulate(load_scenario(base), loop=loop)
    assert every.diverged and len(every.t) > 500
    last = round(every.t[-1] / 1e-3)                    # the step of the last good state
    log_every = next(n for n in (7, 11, 13) if last % n)
    sparse = simulate(load_scenario({**base, "simulation": {**base["simulation"], "log_every": log_every}}),
                      loop=loop)
    steps = list(range(0, last + 1, log_every)) + [last]
    assert np.array_equal(np.round(sparse.t / 1e-3), steps)
    for name in every.columns:
        assert np.array_equal(sparse[name], every[name][steps], equal_nan=True), name
    assert strip_timing(sparse.metrics) == strip_timing(every.metrics)
