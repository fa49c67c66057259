"""Speed of the compiled closed loop, as ratios measured in the same run.

For two closed loops — PD on the line, and PTC-FTTCS + PTC-SMO on the line with tv1 (Cybership II,
RK4, dt = 1e-4) — prints the steps/s of

* usvtrack's general loop (component kernels as first-class functions) and its specialised loop
  (every kernel inlined, :mod:`usvtrack.sim.special`),
* a hand-written, fully specialised Numba loop of the same closed loop (``hand_loops.py``: the
  practical limit), accumulating the simulator's metrics at every step (checked here to compute
  the same trajectory and the same metrics), the same loop with its numbers (vessel, gains,
  reference, disturbance, metrics' thresholds) as an array argument instead of compiled-in
  constants (``*_valued``: how usvtrack's loops take their parameters; checked bit-identical), and
  its lean variant (sum of e², max |e| and effort only, the yardstick of earlier rounds),
* a plain Python + NumPy loop of the same equations (``tests/naive.py``),

and the ratios; then batch throughput (run-steps/s) of usvtrack's specialised scalar batch and of
its lock-step lanes (:mod:`usvtrack.sim.lanes`) against a ``prange`` of the hand loop over the same
runs. Figures are the best of several repeats (the machine is
shared). Targets (issues #2, #7, #12): specialised single run >= 0.9x the hand loop; batch >= 2.5x
(PTC) / 3x (PD) the hand loop's scalar batch. Last, the ceiling of lock-step SIMD batches: hand-written
struct-of-arrays lanes of the PD loop (``hand_loops.pd_line_lanes_*``) against the hand scalar
batch, and of the PTC-FTTCS + PTC-SMO loop (``hand_loops.ptc_line_tv1_lanes*``, lean and with the
simulator's metrics: the ceiling of its 2.5x target), with the vector instruction set LLVM used.

Run:  python benchmarks/bench_closed_loop.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
import warnings

import numpy as np
from numba import njit, prange

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
sys.path.insert(0, os.path.dirname(__file__))
warnings.filterwarnings("ignore", category=Warning, module="numba")

import hand_loops  # noqa: E402
import naive  # noqa: E402

import usvtrack as ut  # noqa: E402
from usvtrack.sim import lanes, special  # noqa: E402
from usvtrack.sim.batch import _run_group  # noqa: E402
from usvtrack.sim.simulate import prepare  # noqa: E402

DT = 1e-4


def best_rate(fn, steps: int, repeat: int) -> float:
    """Best steps/s of ``fn()`` over ``repeat`` calls."""
    fn()
    best = 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = max(best, steps / (time.perf_counter() - start))
    return best


def scenarios(t_end: float):
    sim = {"t_end": t_end, "dt": DT, "method": "rk4", "log_every": 100}
    pd = ut.load_scenario({"reference": {"kind": "line"}, "controller": {"kind": "pd"}, "simulation": sim})
    ptc = ut.load_scenario({"reference": {"kind": "line"}, "disturbance": {"kind": "tv1"},
                            "controller": {"kind": "ptc_fttcs"}, "observer": {"kind": "ptc_smo"},
                            "simulation": sim})
    return pd, ptc


def hand_pd(eta0, n, loop=hand_loops.pd_line_full, numbers=hand_loops.NUMBERS_ARRAY):
    """A hand PD loop from the pose ``eta0`` (``numbers``: the argument the ``*_valued`` loops
    read and the others ignore)."""
    return loop(*eta0, 0.0, 0.0, 0.0, DT, n, numbers)


def hand_ptc(eta0, n, loop=hand_loops.ptc_line_tv1_full, numbers=hand_loops.NUMBERS_ARRAY):
    s0 = np.zeros(12)
    s0[:3] = eta0
    return loop(s0, DT, n, numbers)


def _pd_batch(loop, width):
    @njit(parallel=True)
    def batch(E0, n):
        """A prange of the hand PD loop over the runs' initial poses E0 (runs, 3)."""
        out = np.zeros((E0.shape[0], width))
        for r in prange(E0.shape[0]):
            out[r] = loop(E0[r, 0], E0[r, 1], E0[r, 2], 0.0, 0.0, 0.0, DT, n)
        return out
    return batch


def _ptc_batch(loop, width):
    @njit(parallel=True)
    def batch(E0, n):
        """A prange of the hand PTC-FTTCS + PTC-SMO loop over the runs' initial poses E0 (runs, 3)."""
        out = np.zeros((E0.shape[0], width))
        for r in prange(E0.shape[0]):
            s0 = np.zeros(12)
            s0[0], s0[1], s0[2] = E0[r, 0], E0[r, 1], E0[r, 2]
            out[r] = loop(s0, DT, n)
        return out
    return batch


def _ptc_lanes_batch(lanes, width):
    @njit(parallel=True)
    def batch(E0, n):
        """The hand PTC-FTTCS + PTC-SMO lanes over blocks of ``hand_loops.LANES`` runs, one block
        per thread at a time (the runs a multiple of the block)."""
        B = hand_loops.LANES
        out = np.zeros((E0.shape[0], width))
        for b in prange(E0.shape[0] // B):
            S0 = np.zeros((B, 12))
            S0[:, :3] = E0[b * B:(b + 1) * B]
            out[b * B:(b + 1) * B] = lanes(S0, DT, n)
        return out
    return batch


#: the hand PTC-FTTCS + PTC-SMO batch with the simulator's metrics and lean, and the hand lanes of both
hand_batch_ptc = _ptc_batch(hand_loops.ptc_line_tv1_full, 12 + len(hand_loops.FULL0))
hand_batch_ptc_lean = _ptc_batch(hand_loops.ptc_line_tv1, 12 + len(hand_loops.LEAN0))
lanes_ptc = _ptc_lanes_batch(hand_loops.ptc_line_tv1_lanes, 12 + len(hand_loops.LEAN0))
lanes_ptc_full = _ptc_lanes_batch(hand_loops.ptc_line_tv1_lanes_full, 12 + len(hand_loops.FULL0))


#: the hand PD batch with the simulator's metrics (against usvtrack's batches) and lean (against
#: the hand lock-step lanes, which keep the lean metrics)
hand_batch_pd = _pd_batch(hand_loops.pd_line_full, 6 + len(hand_loops.FULL0))
hand_batch_pd_lean = _pd_batch(hand_loops.pd_line, 9)


def _lanes_batch(lanes):
    @njit(parallel=True)
    def batch(E0, n, B):
        """The hand lock-step loop over blocks of B lanes, one block per thread at a time."""
        out = np.zeros((E0.shape[0], 9))
        for b in prange(E0.shape[0] // B):
            out[b * B:(b + 1) * B] = lanes(E0[b * B:(b + 1) * B].copy(), DT, n)
        return out
    return batch


lanes_libm = _lanes_batch(hand_loops.pd_line_lanes_libm)
lanes_poly = _lanes_batch(hand_loops.pd_line_lanes_poly)


def instruction_set(dispatcher) -> str:
    """The widest vector registers in the machine code of a compiled function (compiled in this
    process: Numba keeps no assembly of a function it loads from its disk cache)."""
    asm = dispatcher.inspect_asm(dispatcher.signatures[0]) if dispatcher.signatures else ""
    if not asm:
        return "not known (loaded from the disk cache: run with NUMBA_CACHE_DIR set to an empty directory)"
    counts = {reg: len(re.findall(rf"%{reg}\d", asm)) for reg in ("zmm", "ymm", "xmm")}
    names = {"zmm": "AVX-512 (zmm, 8 doubles)", "ymm": "AVX2 (ymm, 4 doubles)", "xmm": "SSE2 (xmm, 2 doubles)"}
    packed = len(re.findall(r"\bv?(mul|add|fmadd\d*)pd\b", asm))
    widest = next((names[r] for r in ("zmm", "ymm") if counts[r]), names["xmm"])
    return f"{widest}; {packed} packed multiply/add instructions"


def _settling(last, t_last):
    """usvtrack's settling time from the last violation (metrics._settling)."""
    return 0.0 if np.isnan(last) else (None if last >= t_last else last + DT)


def check_same(sc, hand, eta0, n, states):
    """The hand loop and usvtrack compute the same trajectory and the same metrics (relative
    1e-9); ``n`` steps past the metrics' window start, so that every metric is exercised."""
    res = ut.simulate(sc.updated({"initial.eta": list(eta0), "simulation.t_end": n * DT,
                                  "simulation.log_every": n}))
    out = hand(eta0, n)
    m = dict(zip(hand_loops.FULL_NAMES, out[states:]))
    ours = [res[c][-1] for c in res.state_labels[:states]]
    theirs = list(out[:states])
    um = res.metrics
    for key, names in (("iae", "iae"), ("itae", "itae"), ("peak_tau", "peak"), ("tau_total_variation", "tv"),
                       ("peak_tau_after_5s", "peak_after"), ("max_error_after_5s", "me"),
                       ("final_error", "final"), ("peak_tau_commanded", "peak_c")):
        ours += list(um[key].values())
        theirs += [m[f"{names}{i}"] for i in (1, 2, 3)]
    ours += [um["energy"], um["control_effort"]] + list(um["rms_error_after_5s"].values())
    theirs += [m["energy"], m["effort"]] + [np.sqrt(m[f"se{i}"] / m["n_after"]) for i in (1, 2, 3)]
    ours += [um["saturated_fraction"], n * DT, n * DT]       # ideal actuators: never saturated
    theirs += [0.0, m["applied_time"], m["t_last"]]
    settle = [um["settling_time"][k] for k in ("0.1", "0.01", "0.001")]
    their_settle = [_settling(m[f"settle{i}"], m["t_last"]) for i in (1, 2, 3)]
    if states == 12:
        settle += [um["observer_settling_time"][k] for k in ("1", "0.1")]
        their_settle += [_settling(m[f"obs_settle{i}"], m["t_last"]) for i in (1, 2)]
        ours.append(um["observer_max_error_after_5s"])
        theirs.append(m["obs_max"])
    ours, theirs = np.array(ours, dtype=float), np.array(theirs, dtype=float)
    err = np.max(np.abs(ours - theirs) / (1.0 + np.abs(theirs)))
    same_settle = all((a is None and b is None) or (a is not None and b is not None and abs(a - b) <= 1.5 * DT)
                      for a, b in zip(settle, their_settle))
    if err > 1e-9 or not same_settle:
        raise SystemExit(f"hand loop and usvtrack disagree ({err:.2e}; settling {settle} against {their_settle}):"
                         " the benchmark compares different loops")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    args = parser.parse_args()
    t_end, repeat, plain_steps = (5.0, 3, 1000) if args.quick else (20.0, 5, 4000)
    n = int(round(t_end / DT))
    pd, ptc = scenarios(t_end)
    eta0 = (0.5, -0.3, 0.2)
    print(f"usvtrack {ut.__version__}, {os.cpu_count()} cores; {n:,} steps per run, RK4, dt = {DT:g}\n")
    header = (f"{'closed loop':30s} {'general':>11s} {'special.':>11s} {'hand':>11s} {'hand args':>11s}"
              f" {'lean hand':>11s} {'plain':>9s} {'spec/hand':>9s} {'spec/args':>9s} {'args/hand':>9s}"
              f" {'spec/lean':>9s} {'gen/hand':>9s} {'spec/plain':>10s}")
    print(header)
    rows = (("PD, line", pd, hand_pd, hand_loops.pd_line, hand_loops.pd_line_full_valued, 6, "pd", "none"),
            ("PTC-FTTCS + PTC-SMO, line+tv1", ptc, hand_ptc, hand_loops.ptc_line_tv1,
             hand_loops.ptc_line_tv1_full_valued, 12, "ptc", "tv1"))
    for name, sc, hand, lean, valued, states, law, dist in rows:
        sc = sc.updated({"initial.eta": list(eta0)})
        check_same(sc, hand, eta0, 60_000, states)
        if not np.array_equal(hand(eta0, 20_000), hand(eta0, 20_000, valued), equal_nan=True):
            raise SystemExit("the hand loop with its numbers as arguments differs from the one with them"
                             " compiled in")
        gen = best_rate(lambda: ut.simulate(sc, loop="generic"), n, repeat)
        spec = best_rate(lambda: ut.simulate(sc, loop="specialised"), n, repeat)
        hnd = best_rate(lambda: hand(eta0, n), n, repeat)
        args_ = best_rate(lambda: hand(eta0, n, valued), n, repeat)
        lhnd = best_rate(lambda: hand(eta0, n, lean), n, repeat)
        plain = naive.steps_per_second(law, "line", dist, dt=DT, n_steps=plain_steps, repeat=repeat)
        print(f"{name:30s} {gen:>11,.0f} {spec:>11,.0f} {hnd:>11,.0f} {args_:>11,.0f} {lhnd:>11,.0f}"
              f" {plain:>9,.0f} {spec / hnd:>9.2f} {spec / args_:>9.2f} {args_ / hnd:>9.2f} {spec / lhnd:>9.2f}"
              f" {gen / hnd:>9.2f} {spec / plain:>9,.0f}x")
    print("hand: the simulator's metrics at every step (as usvtrack, checked equal); hand args: the same loop"
          " with its numbers read from an array argument (bit-identical); lean hand: sum of e², max |e| and"
          " effort only")
    threads = os.cpu_count() or 1
    runs = 8 * threads
    rng = np.random.default_rng(0)
    E0 = rng.uniform(-2, 2, (runs, 3))
    print(f"\nbatch of {runs} runs on {threads} threads (run-steps/s); usvtrack: the specialised scalar batch"
          f" and the lock-step lanes ({lanes.LANES} runs per block), hand: a prange of the hand loop")
    print(f"{'closed loop':30s} {'scalar':>11s} {'lanes':>11s} {'hand batch':>11s} {'lanes/hand':>10s}"
          f" {'scalar/hand':>11s} {'lanes/scalar':>12s}")
    for name, sc, batch, law in (("PD, line", pd, hand_batch_pd, "pd"),
                                 ("PTC-FTTCS + PTC-SMO, line+tv1", ptc, hand_batch_ptc, "ptc")):
        preps = [prepare(sc.updated({"initial.eta": e.tolist()})) for e in E0]
        scalar_kernel, lanes_kernel = special.batched(preps[0]), special.lanes(preps[0])
        run = lambda kernel: _run_group(preps, lambda *a: kernel(*a[:-len(special.COMPONENTS)]))  # noqa: E731
        scalar = best_rate(lambda: run(scalar_kernel), runs * n, repeat)
        lock = best_rate(lambda: run(lanes_kernel), runs * n, repeat)
        hnd = best_rate(lambda: batch(E0, n), runs * n, repeat)
        print(f"{name:30s} {scalar:>11,.0f} {lock:>11,.0f} {hnd:>11,.0f} {lock / hnd:>10.2f} {scalar / hnd:>11.2f}"
              f" {lock / scalar:>12.2f}")
        block = sys.modules[special._lanes_name(preps[0], special.structure(preps[0]),
                                                special._lane_shapes(preps[0]))].lane_block
        print(f"{'':30s} instruction set of the lanes' block: {instruction_set(block)}")
    lock_step(n, 16 * threads, repeat)


def lock_step(n, runs, repeat):
    """The SIMD ceiling: hand lock-step lanes of the PD loop against the hand scalar batch (runs
    in blocks of B lanes, one block per thread at a time)."""
    E0 = np.random.default_rng(1).uniform(-2, 2, (runs, 3))
    ref = hand_batch_pd_lean(E0, 200)
    print(f"\nlock-step lanes, PD, line (hand-written, struct-of-arrays; run-steps/s; {runs} runs)")
    print(f"{'loop':42s} {'lanes':>5s} {'run-steps/s':>12s} {'vs scalar batch':>15s} {'max |diff|':>10s}")
    scalar = best_rate(lambda: hand_batch_pd_lean(E0, n), runs * n, repeat)
    print(f"{'hand scalar batch (prange of lean pd_line)':42s} {'-':>5s} {scalar:>12,.0f} {1.0:>15.2f} {0.0:>10.1e}")
    for label, batch in (("hand lanes, usvtrack.trig sin/cos", lanes_poly), ("hand lanes, libm sin/cos", lanes_libm)):
        for B in (4, 8, 16):
            diff = float(np.max(np.abs(batch(E0, 200, B) - ref)))
            rate = best_rate(lambda: batch(E0, n, B), runs * n, repeat)
            print(f"{label:42s} {B:>5d} {rate:>12,.0f} {rate / scalar:>15.2f} {diff:>10.1e}")
    print("instruction set of the lanes loop:", instruction_set(hand_loops.pd_line_lanes_poly))
    ptc_lock_step(n, runs, repeat)


def ptc_lock_step(n, runs, repeat):
    """The SIMD ceiling of the PTC-FTTCS + PTC-SMO batch target: hand lock-step lanes against the
    hand scalar batch, each with the lean metrics and with the simulator's (checked bit-identical)."""
    E0 = np.random.default_rng(2).uniform(-2, 2, (runs, 3))
    print(f"\nlock-step lanes, PTC-FTTCS + PTC-SMO, line+tv1 (hand-written; run-steps/s; {runs} runs,"
          f" {hand_loops.LANES} lanes per block)")
    print(f"{'metrics':42s} {'hand batch':>12s} {'hand lanes':>12s} {'lanes/batch':>11s}")
    for label, scalar, lock in (("lean (sum e², max |e|, effort)", hand_batch_ptc_lean, lanes_ptc),
                                ("the simulator's (as usvtrack's lanes)", hand_batch_ptc, lanes_ptc_full)):
        if not np.array_equal(scalar(E0, 300), lock(E0, 300), equal_nan=True):
            raise SystemExit("the hand PTC lanes differ from the hand scalar loop")
        rate_s = best_rate(lambda: scalar(E0, n), runs * n, repeat)
        rate_l = best_rate(lambda: lock(E0, n), runs * n, repeat)
        print(f"{label:42s} {rate_s:>12,.0f} {rate_l:>12,.0f} {rate_l / rate_s:>11.2f}")
    print("instruction set of the lanes loop:", instruction_set(hand_loops.ptc_line_tv1_lanes_full))


if __name__ == "__main__":
    main()
