"""The kernels run unchanged as plain Python (NUMBA_DISABLE_JIT=1) and give the compiled results."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import ROOT, run, scenario_dict
from usvtrack.metrics import flatten

DATA = scenario_dict("line", "ptc_fttcs", "tv1", t_end=0.01, dt=1e-4, log_every=1)

CHILD = textwrap.dedent("""
    import json, sys
    import usvtrack as ut
    from usvtrack import _jit
    res = ut.simulate(ut.load_scenario(json.loads(sys.argv[1])))
    json.dump({"disabled": _jit.DISABLED, "metrics": res.metrics,
               "columns": {k: v.tolist() for k, v in res.columns.items()}}, sys.stdout)
""")


@pytest.fixture(scope="module")
def interpreted():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(DATA)], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _close(a, b, rel=1e-12):
    if a is None or b is None:
        return a is b
    if isinstance(a, bool) or isinstance(a, str):
        return a == b
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-300)


def test_interpreted_run_matches_compiled(interpreted):
    assert interpreted["disabled"] is True
    compiled = run(DATA)
    mine, theirs = flatten(compiled.metrics), flatten(interpreted["metrics"])
    assert mine.keys() == theirs.keys()
    for key in mine:
        if key in ("wall_time_s", "steps_per_second"):
            continue
        assert _close(mine[key], theirs[key]), (key, mine[key], theirs[key])
    assert compiled.metrics["steps"] == 100
    for name, column in compiled.columns.items():
        np.testing.assert_allclose(interpreted["columns"][name], column, rtol=1e-12, atol=1e-12,
                                   err_msg=name)
