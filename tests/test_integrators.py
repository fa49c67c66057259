"""Explicit Runge–Kutta tableaus and the convergence order of the compiled loop.

The loop holds the control constant over each step (zero-order hold, SPEC §9.1). That makes the
*closed loop* itself depend on dt: as dt -> 0 the sampled-data loop converges to the continuous
one only at first order, whatever the integrator (the held tau misses the O(dt) change of the
model terms and of R(psi) within the step). So the order of a method is seen

* against the exact solution of the *same* sampled-data loop (the control period is dt, the
  plant is integrated exactly between samples: the naive loop with 10 RK4 sub-steps per control
  period, whose own error is 10^-4 of the method's), or
* where the control is constant anyway (open loop).

Against a fine-step (dt = 1e-4) closed-loop reference every method is first order; the last
test pins this down. The test cases keep v and r away from zero: the damping terms |v| r etc.
are only Lipschitz at a sign change, which destroys the higher orders (see test_against_scipy).
"""

from __future__ import annotations

import numpy as np
import pytest

import naive
from conftest import fit_order, run, scenario_dict, state
from usvtrack import ConfigError, load_scenario
from usvtrack.sim.integrators import METHODS, Tableau

DTS = [0.04, 0.02, 0.01, 0.005]
EXPECTED_ORDER = {"euler": 1, "heun": 2, "rk4": 4}

# PD on the ellipse from a small error; u, v stay negative and r positive throughout.
_eta_d, _deta_d, _ = naive.reference("ellipse", 0.0)
ETA0 = tuple(_eta_d + np.array([0.05, -0.05, 0.02]))
NU0 = tuple(naive.R(_eta_d[2]).T @ _deta_d + np.array([0.03, -0.02, 0.01]))


def _final(data) -> np.ndarray:
    res = run(data)
    assert res.status == "ok"
    assert res.t[-1] == pytest.approx(5.0)
    return state(res)


def _pd(dt, method, log_every=None):
    return scenario_dict("ellipse", "pd", t_end=5.0, dt=dt, method=method,
                         log_every=log_every or round(5.0 / dt), eta0=ETA0, nu0=NU0)


@pytest.fixture(scope="module")
def sampled_data_reference():
    """Exact sampled-data solution at t = 5 s for each control period in DTS."""
    out = {}
    for dt in DTS:
        nv = naive.simulate_naive("pd", "ellipse", "none", t_end=5.0, dt=dt, eta0=ETA0, nu0=NU0,
                                  substeps=10, log_every=10 ** 9)
        out[dt] = np.concatenate([nv["eta"][-1], nv["nu"][-1]])
    return out


def test_case_keeps_velocity_signs():
    x = _final(_pd(1e-3, "rk4", log_every=1))
    assert np.all(x[:, 3] < -0.1) and np.all(x[:, 4] < -0.1) and np.all(x[:, 5] > 0.05)


@pytest.mark.parametrize("method", list(EXPECTED_ORDER))
def test_closed_loop_order_against_sampled_data_solution(method, sampled_data_reference):
    errors = [np.abs(_final(_pd(dt, method))[-1] - sampled_data_reference[dt]).max() for dt in DTS]
    order = fit_order(DTS, errors)
    assert order == pytest.approx(EXPECTED_ORDER[method], abs=0.3), (errors, order)
    assert METHODS[method].order == EXPECTED_ORDER[method]


@pytest.mark.parametrize("method", list(EXPECTED_ORDER))
def test_open_loop_order_against_fine_reference(method):
    """Constant tau (ZOH exact), against RK4 with dt = 1e-4."""
    def data(dt, m):
        return scenario_dict("constant", "open_loop", t_end=5.0, dt=dt, method=m,
                             log_every=round(5.0 / dt) if dt > 1e-4 else 1, eta0=(0.4, -0.3, 0.6),
                             nu0=(0.5, 0.2, 0.15), controller_options={"tau": [2.0, 0.5, 0.5]})

    ref = _final(data(1e-4, "rk4"))
    assert np.all(ref[:, 3:] > 0.04)           # no sign change of u, v, r (smooth right-hand side)
    assert np.ptp(ref[:, 2]) > 0.3             # the heading turns
    errors = [np.abs(_final(data(dt, method))[-1] - ref[-1]).max() for dt in DTS]
    order = fit_order(DTS, errors)
    assert order == pytest.approx(EXPECTED_ORDER[method], abs=0.3), (errors, order)


def test_zero_order_hold_limits_closed_loop_to_first_order():
    """Against a dt = 1e-4 RK4 run of the closed loop, euler, heun and rk4 all converge at
    first order: the ZOH error dominates, and it is the same for every method (RK4 and Heun
    agree to 10 %)."""
    ref = _final(_pd(1e-4, "rk4"))[-1]
    errs = {m: [np.abs(_final(_pd(dt, m))[-1] - ref).max() for dt in DTS] for m in EXPECTED_ORDER}
    for m, e in errs.items():
        assert fit_order(DTS, e) == pytest.approx(1.0, abs=0.15), (m, e)
    np.testing.assert_allclose(errs["heun"], errs["rk4"], rtol=0.1)


# -- tableaus ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(METHODS))
def test_tableau_consistency(name):
    t = METHODS[name]
    a, b, c = t.a, t.b, t.c
    assert t.name == name
    assert b.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(a.sum(axis=1), c, atol=1e-15)
    assert c[0] == 0.0
    assert np.all(np.triu(a) == 0.0)
    # order conditions up to the declared order
    cond = {2: [(b @ c, 1 / 2)],
            3: [(b @ c ** 2, 1 / 3), (b @ a @ c, 1 / 6)],
            4: [(b @ c ** 3, 1 / 4), (b @ (c * (a @ c)), 1 / 8), (b @ a @ c ** 2, 1 / 12),
                (b @ a @ a @ c, 1 / 24)]}
    for order in range(2, t.order + 1):
        for value, expected in cond[order]:
            assert value == pytest.approx(expected, abs=1e-14), (name, order)
    # ... and not beyond (the declared order is the actual one)
    if t.order + 1 in cond:
        assert any(abs(v - e) > 1e-6 for v, e in cond[t.order + 1])
    assert not a.flags.writeable and not b.flags.writeable


@pytest.mark.parametrize("a,b,c,why", [
    ([[0.0]], [0.9], [0.0], "weights"),
    ([[0, 0], [1, 0]], [0.5, 0.6], [0, 1], "weights"),
    ([[0, 1], [1, 0]], [0.5, 0.5], [0, 1], "lower triangular"),
    ([[0, 0], [0.5, 0]], [0.5, 0.5], [0, 1], "sum"),
    ([[0, 0], [1, 0]], [0.5, 0.5], [0.1, 1.1], "c\\[0\\]"),
    ([[0, 0], [1, 0]], [0.5, 0.5], [0, 1, 2], "of length"),
    ([[0, 0, 0], [1, 0, 0]], [0.5, 0.5], [0, 1], "2x2"),
])
def test_bad_tableau_rejected(a, b, c, why):
    with pytest.raises(ValueError, match=why):
        Tableau("bad", a, b, c, 1)


def test_every_method_is_a_valid_scenario_choice():
    for name in METHODS:
        assert load_scenario(scenario_dict(method=name)).simulation.method == name
    with pytest.raises(ConfigError, match="simulation.method.*did you mean 'rk4'"):
        load_scenario(scenario_dict(method="rk5"))
