"""simulate_many (parallel batches of the compiled loop) against one simulate() per scenario."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from conftest import PAPER, same_metrics, scenario_dict
from usvtrack import load_scenario, simulate
from usvtrack.sim.batch import simulate_many

MIXED = [
    scenario_dict("line", "ptc_fttcs", "tv1", t_end=0.2, dt=1e-4),
    scenario_dict("ideal", "fitsmc", t_end=6.0, dt=1e-3),
    scenario_dict("ellipse", "pd", "tv1", t_end=6.0, dt=1e-3, controller_options={"kp": 2.0}),
    scenario_dict("wave", "ptc_fttcs", "tv2", t_end=0.3, dt=1e-4,
                  controller_options={"sp_derivative": "exact"}),
    scenario_dict("ideal", "ismc", t_end=6.0, dt=1e-3, method="heun"),
    scenario_dict("line", "ftc_fttcs", "const", t_end=6.0, dt=1e-3),
    scenario_dict("ellipse", "pd", t_end=5.5, dt=1e-3, method="euler"),
    scenario_dict("constant", "open_loop", "tv1", t_end=3.0, dt=1e-3, nu0=(0.5, 0.1, 0.2),
                  controller_options={"tau": [1.0, 0.0, 0.3]}),
    scenario_dict("line", "ptc_fttcs", "const", t_end=0.2, dt=1e-4, vessel={"params": "skjetne"},
                  metrics={"after": 0.1, "settling_thresholds": [0.05]}),
]


@pytest.fixture(scope="module")
def scenarios():
    out = [load_scenario(d) for d in MIXED]
    out.append(load_scenario(PAPER / "ablation_ptc_fixed_rho.toml"))      # one that diverges
    return out


@pytest.fixture(scope="module")
def singles(scenarios):
    return [simulate(sc).metrics for sc in scenarios]


@pytest.fixture
def restore_threads():
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)


@pytest.mark.parametrize("threads", [1, 2])
def test_simulate_many_equals_simulate(threads, scenarios, singles, restore_threads):
    many = simulate_many(scenarios, threads=threads)
    assert len(many) == len(scenarios)
    for sc, a, b in zip(scenarios, singles, many):
        assert same_metrics(a, b), (sc.label(), a, b)
    assert many[-1]["diverged"] is True and many[-1]["message"] == singles[-1]["message"]
    assert all(m["steps_per_second"] > 0 for m in many)


def test_progress_and_order(scenarios, singles, restore_threads):
    done = []
    reversed_scenarios = scenarios[::-1]
    many = simulate_many(reversed_scenarios, threads=2, progress=done.append)
    assert sum(done) == len(scenarios)
    for a, b in zip(singles[::-1], many):
        assert same_metrics(a, b)


def test_results_do_not_depend_on_batch_width_and_a_divergence_stays_in_its_run(restore_threads):
    """Runs of one structure split into batches of 1, 3, 8 and 64 give the same metrics, bit for
    bit, and a diverging run among them changes nothing in the others."""
    base = scenario_dict("line", "ptc_fttcs", "tv1", t_end=0.05, dt=1e-4)
    rng = np.random.default_rng(3)
    scs = [load_scenario({**base, "initial": {"eta": rng.uniform(-2, 2, 3).tolist(), "nu": [0, 0, 0]}})
           for _ in range(64)]
    scs[5] = scs[5].updated({"simulation.max_state": 1.0})          # diverges (|x| > 1 at once)
    whole = simulate_many(scs, threads=2)
    assert whole[5]["diverged"] and not any(m["diverged"] for i, m in enumerate(whole) if i != 5)
    for width in (1, 3, 8):
        parts = [m for i in range(0, len(scs), width) for m in simulate_many(scs[i:i + width], threads=1)]
        assert all(same_metrics(a, b) for a, b in zip(whole, parts)), width
    alone = simulate_many([s for i, s in enumerate(scs) if i != 5], threads=2)
    assert all(same_metrics(a, b) for a, b in zip(alone, whole[:5] + whole[6:]))
