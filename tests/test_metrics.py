"""Run metrics against analytic responses (IAE/ITAE of the computed-torque PD error dynamics), and
the branch-free form the lock-step lanes compile against the scalar loops' form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import run, scenario_dict
from usvtrack import metrics
from usvtrack._jit import python
from usvtrack.metrics import MetricsSpec


def test_iae_itae_of_critically_damped_pd():
    """With an exact model PD (kp = 1, kd = 2) gives e(t) = (e0 + (de0 + e0) t) exp(-t) per earth
    axis, so IAE = ∫|e| and ITAE = ∫ t|e| are known in closed form (here e keeps its sign)."""
    res = run(scenario_dict("line", "pd", t_end=30.0, dt=1e-3, log_every=1000, eta0=(1.0, 0.0, 0.5)))
    speed = 0.05 * math.pi
    cases = {"x": (1.0, -speed), "y": (0.0, -speed), "psi": (0.5 - 2.0, -0.2)}   # psi_d = 0.2 t + 2
    for axis, (e0, de0) in cases.items():
        b = de0 + e0                             # e = (e0 + b t) e^-t
        iae = abs(e0 + b)                        # ∫ (e0 + b t) e^-t = e0 + b
        itae = abs(e0 + 2 * b)                   # ∫ t (e0 + b t) e^-t = e0 + 2 b
        assert res.metrics["iae"][axis] == pytest.approx(iae, rel=2e-3)
        assert res.metrics["itae"][axis] == pytest.approx(itae, rel=2e-3)


def _updates(seed: int, n: int):
    """A random sequence of samples for ``metrics.accumulate``: times in order, errors with NaN
    and ties at the thresholds, tau with repeats, every flag in every combination."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.0, 0.4, n))
    for k in range(n):
        e = rng.choice([0.1, 0.01, -0.001, 0.0, -0.0, math.nan, 1e3, *rng.normal(0, 0.2, 4)], 3)
        tau = rng.choice([0.0, -0.0, 2.5, *rng.normal(0, 5, 3)], 3)
        obs = rng.choice([-1.0, 0.0, 1.0, 0.1, math.nan, abs(rng.normal(0, 1))])
        yield (t[k], 1e-3, *e, tau, bool(rng.integers(2)), obs, rng.normal(0, 5, 3),
               rng.normal(0, 1, 6), bool(rng.integers(2)), bool(rng.integers(4)))


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_the_select_form_of_the_metrics_gives_the_same_bits(seed):
    """The lock-step lanes bind ``metrics.put_select`` (no branch) where the scalar loops bind
    ``metrics._put`` (a branch): every accumulator entry must come out the same, bit for bit,
    including NaN errors, signed zeros, ties at thresholds and stopped lanes (``live`` False)."""
    spec = MetricsSpec(after=1.0)
    mpar = spec.pack()
    accumulate = python(metrics.accumulate)
    out = []
    for put in (metrics._put, metrics.put_select):
        acc = spec.accumulator()
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(metrics, "_put", python(put))
            for args in _updates(seed, 60):
                accumulate(acc, mpar, *args)
        out.append(acc)
    assert out[0].tobytes() == out[1].tobytes()
