"""Wall time of `usvtrack reproduce` (all figures), with a warm and with a cold Numba cache.

Targets (issue #3): under 20 s warm, under 60 s cold, on this 2-core machine.
Run:  python benchmarks/bench_reproduce.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time


def timed(env: dict, out: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "usvtrack", "reproduce", "--out", out, "-q"], env=env, check=True)
    return time.perf_counter() - start


def main():
    with tempfile.TemporaryDirectory() as tmp:
        cold_env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba-cache"))
        cold = timed(cold_env, os.path.join(tmp, "cold"))
        warm = timed(cold_env, os.path.join(tmp, "warm"))
    print(f"usvtrack reproduce (all figures, {os.cpu_count()} cores): cold cache {cold:.1f} s "
          f"({'meets' if cold < 60 else 'MISSES'} < 60 s), warm cache {warm:.1f} s "
          f"({'meets' if warm < 20 else 'MISSES'} < 20 s)")


if __name__ == "__main__":
    main()
