"""Speed of the compiled closed loop against a plain Python + NumPy loop of the same system.

Prints, measured in the same process on this machine:

* single-run steps/s of the PD closed loop (line, RK4, dt = 1e-4) and of the full PTC-FTTCS +
  PTC-SMO closed loop (line + tv1, RK4, dt = 1e-4), with the steps/s of the plain loop
  (``tests/naive.py``, an independent NumPy implementation of the same equations) and the ratio;
* batch throughput (run-steps/s) of PTC-FTTCS + PTC-SMO over many runs in parallel threads.

Figures are the best of several repeats (the machine is shared). Targets (issues #2-#4): PD >= 3M steps/s and >= 300x; PTC >= 1.5M steps/s and >= 200x;
batch >= 2.5M run-steps/s on 2 cores. Run:  python benchmarks/bench_closed_loop.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
warnings.filterwarnings("ignore", category=Warning, module="numba")

import naive  # noqa: E402

import usvtrack as ut  # noqa: E402
from usvtrack.sim.batch import simulate_many  # noqa: E402


def compiled_rate(scenario, repeat: int) -> float:
    ut.simulate(scenario.updated({"simulation.t_end": 0.01}))  # compile / load from cache
    return max(ut.simulate(scenario).metrics["steps_per_second"] for _ in range(repeat))


def batch_rate(scenario, runs: int, threads: int, repeat: int) -> float:
    rng = np.random.default_rng(0)
    scenarios = [scenario.updated({"initial.eta": rng.uniform(-2, 2, 3).tolist()}) for _ in range(runs)]
    simulate_many(scenarios[:1], threads=threads)
    best = 0.0
    for _ in range(repeat):
        start = time.perf_counter()
        results = simulate_many(scenarios, threads=threads)
        best = max(best, sum(m["steps"] for m in results) / (time.perf_counter() - start))
    return best


def row(name, rate, plain, target_rate, target_ratio):
    ratio = rate / plain
    ok = "meets" if rate >= target_rate and ratio >= target_ratio else "MISSES"
    print(f"{name:32s} {rate:>12,.0f} {plain:>10,.0f} {ratio:>8,.0f}x   {ok} target "
          f">= {target_rate / 1e6:g}M steps/s and >= {target_ratio}x")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    args = parser.parse_args()
    t_end, repeat, plain_steps = (20.0, 2, 2000) if args.quick else (100.0, 5, 6000)
    sim = {"t_end": t_end, "dt": 1e-4, "method": "rk4", "log_every": 100}
    pd = ut.load_scenario({"reference": {"kind": "line"}, "controller": {"kind": "pd"}, "simulation": sim})
    ptc = ut.load_scenario({"reference": {"kind": "line"}, "disturbance": {"kind": "tv1"},
                            "controller": {"kind": "ptc_fttcs"}, "observer": {"kind": "ptc_smo"},
                            "simulation": sim})
    print(f"usvtrack {ut.__version__}, {os.cpu_count()} cores; {int(t_end / 1e-4):,} steps per compiled run\n")
    print(f"{'closed loop (RK4, dt = 1e-4)':32s} {'compiled':>12s} {'plain':>10s} {'ratio':>9s}")
    row("PD, line", compiled_rate(pd, repeat),
        naive.steps_per_second("pd", "line", "none", dt=1e-4, n_steps=plain_steps, repeat=repeat), 3e6, 300)
    single = compiled_rate(ptc, repeat)
    row("PTC-FTTCS + PTC-SMO, line + tv1", single,
        naive.steps_per_second("ptc", "line", "tv1", dt=1e-4, n_steps=plain_steps, repeat=repeat), 1.5e6, 200)
    threads = os.cpu_count() or 1
    ellipse = ptc.updated({"reference": {"kind": "ellipse"}, "disturbance": {"kind": "tv2"},
                           "simulation.t_end": 2.0 if args.quick else 5.0})
    rate = batch_rate(ellipse, 8 * threads, threads, repeat)
    print(f"\nbatch, PTC-FTTCS + PTC-SMO (ellipse + tv2), {8 * threads} runs on {threads} threads: "
          f"{rate:,.0f} run-steps/s = {rate / single:.2f}x the single run "
          f"({'meets' if rate >= 2.5e6 else 'MISSES'} target >= 2.5M run-steps/s)")


if __name__ == "__main__":
    main()
