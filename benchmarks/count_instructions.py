"""Instructions per step of usvtrack's specialised loop and of the hand loops, counted by callgrind.

Timings on a shared machine vary by 1.3x and more between runs; the number of instructions a step
executes does not. This counts them with valgrind's callgrind for

* usvtrack's specialised loop (``loop="specialised"``) of the PD or the PTC-FTTCS + PTC-SMO closed
  loop of ``bench_closed_loop.py``,
* the hand loops of the same closed loop (``hand_loops.py``): with the simulator's metrics (its
  numbers compiled in, and ``*_valued``: read from an array argument, as usvtrack takes its
  parameters), and lean,

and prints the instructions per integration step executed in compiled code (the difference of
two runs of different lengths; libm's own instructions are not counted) and, per compiled
function, its own instructions per step (not those of the functions it calls). The code is compiled for one fixed CPU model
(``NUMBA_CPU_NAME=haswell``: AVX2 and FMA, which valgrind executes; this machine's own model may
have AVX-512, which it does not), warmed in a process of its own, then counted, so that Numba
loads it from its cache instead of compiling under valgrind. Needs ``valgrind`` (Debian's package).

Run:  python benchmarks/count_instructions.py [--law pd|ptc] [--steps N]
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))

#: The child: run one subject for ``steps`` integration steps (after a short call that loads it).
CHILD = r"""
import sys
sys.path.insert(0, {here!r})
import numpy as np
import bench_closed_loop as b, hand_loops
law, subject = {law!r}, {subject!r}
steps = {steps}
eta0 = (0.5, -0.3, 0.2)
pd, ptc = b.scenarios(steps * b.DT)
if subject == "usvtrack":
    import usvtrack as ut
    sc = (pd if law == "pd" else ptc).updated({{"initial.eta": list(eta0)}})
    ut.simulate(sc.updated({{"simulation.t_end": 10 * b.DT}}), loop="specialised")
    ut.simulate(sc, loop="specialised")
else:
    hand = b.hand_pd if law == "pd" else b.hand_ptc
    loop = getattr(hand_loops, subject)
    hand(eta0, 10, loop)
    hand(eta0, steps, loop)
"""

SUBJECTS = {"pd": ("usvtrack", "pd_line_full", "pd_line_full_valued", "pd_line"),
            "ptc": ("usvtrack", "ptc_line_tv1_full", "ptc_line_tv1_full_valued", "ptc_line_tv1")}


def self_costs(path: str) -> dict[str, int]:
    """Instructions executed in each function of anonymous (JIT-compiled) code, excluding their
    callees, from a callgrind output file."""
    names: dict[tuple[str, str], str] = {}
    costs: collections.Counter = collections.Counter()
    obj = fn = ""
    skip_next = False
    with open(path) as f:
        for line in f:
            key, _, value = line.partition("=")
            if key in ("ob", "fn", "cob", "cfn") and value:
                ident, _, name = value.strip().partition(" ")
                kind = key[-2:]
                if name:
                    names[(kind, ident)] = name
                if key == "ob":
                    obj = names.get(("ob", ident), "")
                elif key == "fn":
                    fn = names.get(("fn", ident), ident)
                continue
            if key == "calls":
                skip_next = True             # the next cost line is the callee's inclusive cost
                continue
            parts = line.split()
            if not parts or not (parts[0][0].isdigit() or parts[0][0] in "+-*"):
                continue
            if skip_next:
                skip_next = False
                continue
            if obj == "???":
                costs[fn] += int(parts[-1])
    return dict(costs)


def _counted(code: str, env: dict) -> dict[str, int]:
    with tempfile.NamedTemporaryFile(suffix=".callgrind") as out:
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out.name}",
                        sys.executable, "-c", code], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return self_costs(out.name)


def count(law: str, subject: str, steps: int, env: dict) -> tuple[float, list[float]]:
    """Instructions per step of a subject: the difference of two counted runs, ``steps`` and
    ``3 steps`` long (what does not grow with the steps, such as loading the code, cancels), and
    the instructions per step of each compiled function of the longer run with at least 20."""
    subprocess.run([sys.executable, "-c", CHILD.format(here=HERE, law=law, subject=subject, steps=100)],
                   env=env, check=True)                                       # compile, or load
    brief, lengthy = (_counted(CHILD.format(here=HERE, law=law, subject=subject, steps=n), env)
                   for n in (steps, 3 * steps))
    per_step = (sum(lengthy.values()) - sum(brief.values())) / (2 * steps)
    functions = sorted((c / (3 * steps) for c in lengthy.values() if c >= 20 * 3 * steps), reverse=True)
    return per_step, functions


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", choices=tuple(SUBJECTS), default="pd")
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (Debian: apt install valgrind)")
    cache = tempfile.mkdtemp(prefix="usvtrack-count-")
    env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES="", NUMBA_CACHE_DIR=cache)
    print(f"{args.law}: instructions per integration step ({args.steps:,} steps; code for haswell)")
    totals = {}
    for subject in SUBJECTS[args.law]:
        totals[subject], functions = count(args.law, subject, args.steps, env)
        print(f"{subject:20s} {totals[subject]:8.0f}   (per function: " + ", ".join(f"{v:.0f}" for v in functions) + ")")
    hand = totals[SUBJECTS[args.law][1]]
    print(f"usvtrack / hand (simulator's metrics): {totals['usvtrack'] / hand:.2f}; usvtrack / hand with its"
          f" numbers as arguments: {totals['usvtrack'] / totals[SUBJECTS[args.law][2]]:.2f}")
    shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
