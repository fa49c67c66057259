"""Environment steps per second: the compiled vector environment of usvtrack/Tracking-v0 against
Gymnasium's SyncVectorEnv over the single environment, same N, same scenario, same run.

Both are made with ``gymnasium.make_vec`` (``vectorization_mode="vector_entry_point"`` and
``"sync"``), reset with the same seed and stepped with the same uniformly random actions; episodes
end and autoreset as they do in training; the repeats of the two are interleaved (both see the
same machine load). Prints env-steps/s of each and the ratio (target >= 20x).
The default scenario (``usvtrack/gym/tracking.toml``: PD at 10 Hz, dt = 0.01 s, 10 RK4 steps per
environment step) is used unless ``--scenario`` is given. Run:

    python benchmarks/bench_gym.py [--num-envs 64] [--steps 400] [--residual]
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import usvtrack.gym as ug


def rate(envs, actions: np.ndarray) -> float:
    """env-steps/s of one pass over ``actions`` (steps, N, 3) after a reset with seed 0."""
    envs.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        envs.step(a)
    return actions.shape[0] * actions.shape[1] / (time.perf_counter() - start)


def best_rates(fast, sync, actions: np.ndarray, repeat: int) -> tuple[float, float]:
    """The best env-steps/s of each, the repeats interleaved (both see the same machine load)."""
    v = s = 0.0
    for _ in range(repeat):
        v = max(v, rate(fast, actions))
        s = max(s, rate(sync, actions))
    return v, s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--residual", action="store_true")
    ap.add_argument("--threads", type=int, default=None,
                    help="Numba threads of the vector env (default: all; on a loaded machine the "
                         "parallel barrier can cost more than it gains)")
    args = ap.parse_args(argv)
    if args.threads:
        import numba

        numba.set_num_threads(args.threads)
    kwargs = dict(scenario=args.scenario, residual=args.residual)
    n = args.num_envs
    actions = np.random.default_rng(0).uniform(-1, 1, size=(args.steps, n, 3))
    fast = gymnasium.make_vec(ug.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec(ug.ENV_ID, num_envs=n, vectorization_mode="sync", **kwargs)
    rate(fast, actions[:5])                          # compile / load from the cache
    rate(sync, actions[:5])
    v, s = best_rates(fast, sync, actions, args.repeat)
    import numba

    print(f"N = {n}, {numba.get_num_threads()} thread(s), {args.steps} steps, {'residual' if args.residual else 'direct'} actions: vector env "
          f"{v:,.0f} env-steps/s, SyncVectorEnv {s:,.0f} env-steps/s, ratio {v / s:.1f}x")


if __name__ == "__main__":
    main()
