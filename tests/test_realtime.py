"""Real-time controller objects (usvtrack.realtime): the simulator's loop reproduced sample by sample
from Python, bad input, fixed memory, state and warm starts, the UDP example."""

from __future__ import annotations

import re
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import usvtrack as ut
from usvtrack.errors import UsvtrackError
from usvtrack.realtime import Controller, InputError
from usvtrack.sim import kernel as K
from usvtrack.sim.simulate import assemble, prepare

from conftest import PAPER, ROOT, scenario_dict

BASE = dict(reference="ellipse", disturbance="tv1", t_end=1.0, dt=1e-3)

#: Sampled-data configurations (every one runs the same loop in simulate and from Python).
CASES = {
    "pd_50Hz": scenario_dict(controller="pd", controller_options={"rate": 50.0}, **BASE),
    # a delay of 1.5 control periods: commands become active between control instants
    "pd_delay_1.5T": scenario_dict(controller="pd", controller_options={"rate": 50.0, "delay": 0.03}, **BASE),
    # PTC-FTTCS + PTC-SMO at 200 Hz needs slower gains than the paper's (which diverge below ~10 kHz)
    "ptc_smo_200Hz": scenario_dict(controller="ptc_fttcs", controller_options={"rate": 200.0, "Td2": 1.0},
                                   observer="ptc_smo", **BASE) | {"observer": {"kind": "ptc_smo", "beta1": 50.0, "Td1": 3.0}},
    "ptc_smo_200Hz_delay_2.4T": scenario_dict(
        controller="ptc_fttcs", controller_options={"rate": 200.0, "Td2": 1.0, "delay": 0.012},
        **BASE) | {"observer": {"kind": "ptc_smo", "beta1": 50.0, "Td1": 3.0}},
    # FITSMC with the paper's gains diverges at 200 Hz and below on this reference
    "fitsmc_500Hz_delay_1.5T": scenario_dict(controller="fitsmc", controller_options={"rate": 500.0, "delay": 0.003},
                                             **BASE),
}


def drive(ctrl: Controller):
    """Run ``ctrl.scenario`` with ``ctrl`` as the controller: the plant is the simulator's own,
    advanced one control period at a time through its external-tau input with an open-loop law
    (and the scenario's rate and delay, so the command reaches it as in the closed loop). Returns
    the logged columns as :func:`usvtrack.simulate` names them."""
    sc = ctrl.scenario
    plant = sc.updated({"controller": {"kind": "open_loop", "rate": sc.controller.rate,
                                       "delay": sc.controller.delay}})
    p = prepare(plant)
    p.I[K.I_EXT] = 1
    S = p.fresh_state()
    AB, c = p.tableau
    W, KW = K.work_arrays(c.size, p.I)
    n, m = p.n_steps, int(p.I[K.I_M])
    log = np.zeros((n + 3, len(p.labels)))
    acc = plant.metrics.accumulator()
    run = K.loop()
    nz, no = len(sc.controller.state_labels), len(sc.observer.state_labels)
    held = np.zeros((n + 1, nz + no + len(sc.controller.aux_labels)))
    row, k = 0, 0
    while True:
        cmd = ctrl.step(k * p.h, S[0].copy())
        S[14][:] = cmd.tau_c                    # the boat receives the command
        k1 = min(k + m, n)
        # n_total = n + 1 until the last instant: stop before sampling step n
        status, _, _, row = run(S, k, k1, n if k == n else n + 1, 0.0, p.h, AB, c, p.P, p.Q, p.I,
                                plant.simulation.max_state, log, row, acc, W, KW, *p.functions)
        assert status == K.OK
        held[k:k1 + (k == n)] = np.concatenate([ctrl.state[:nz + no], cmd.aux])
        if k == n:
            break
        k = k1
    cols = assemble(log[:row], p)
    names = sc.controller.state_labels + sc.observer.state_labels + sc.controller.aux_labels
    cols |= {name: held[:, i] for i, name in enumerate(names)}
    if no:
        o = sc.observer.theta_index
        for i, axis in enumerate(("x", "y", "psi")):
            cols[f"theta_err_{axis}"] = cols[f"theta_{axis}"] - cols[sc.observer.state_labels[o + i]]
    return cols


def assert_reproduces(ctrl: Controller):
    res = ut.simulate(ctrl.scenario)
    assert res.status == "ok"
    mine = drive(ctrl)
    assert set(mine) == set(res.columns)
    for name, ref in res.columns.items():
        scale = max(np.abs(ref).max(), 1e-300)
        err = np.abs(mine[name] - ref).max() / scale
        assert err <= 1e-12, f"{name}: relative difference {err:.3g}"
    return res


@pytest.mark.parametrize("case", sorted(CASES))
def test_step_reproduces_simulate(case):
    """Every logged column of the closed loop driven from Python equals simulate's (<= 1e-12
    relative to the column's magnitude; in practice bit-identical)."""
    assert_reproduces(Controller.from_scenario(CASES[case], loop="generic"))


def test_ideal_scenario_runs_at_the_integration_rate():
    """The paper's ideal loop has no sampled equivalent but rate = 1/dt; PTC-FTTCS + PTC-SMO with
    the paper's gains, 0.05 s of Fig. 7a."""
    sc = ut.load_scenario(PAPER / "fig7a_ptc.toml").updated({"simulation.t_end": 0.05,
                                                             "simulation.log_every": 1})
    ctrl = Controller.from_scenario(sc, loop="generic")
    assert ctrl.scenario.controller.rate == pytest.approx(1 / sc.simulation.dt)
    assert ctrl.period == pytest.approx(sc.simulation.dt)
    assert_reproduces(ctrl)


def test_specialised_path_is_bit_identical_to_the_general_one():
    fast = Controller.from_scenario(CASES["pd_delay_1.5T"])
    slow = Controller.from_scenario(CASES["pd_delay_1.5T"], loop="generic")
    rng = np.random.default_rng(3)
    for i in range(200):
        y = rng.normal(size=6)
        a, b = fast.step(0.02 * i, y), slow.step(0.02 * i, y)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.cmd, b.cmd)
    np.testing.assert_array_equal(fast.state, slow.state)


@pytest.fixture(scope="module")
def ptc():
    return Controller.from_scenario(CASES["ptc_smo_200Hz_delay_2.4T"], loop="generic")


BAD = [
    (np.zeros(5), "shape (6,)"),
    (np.zeros((2, 3)), "shape (6,)"),
    (np.array([0, 0, np.nan, 0, 0, 0]), "'psi' is not finite"),
    (np.array([0, 0, 0, np.inf, 0, 0]), "'u' is not finite"),
    ([0.0] * 7, "6 entries"),
    ("abcdef", "real numbers"),
    (3.0, "array of 6 numbers"),
    ({"x": 0.0, "y": 0.0, "psi": 0.0}, "missing 'u'"),
    ({"x": 0, "y": 0, "psi": 0, "u": 0, "v": 0, "r": 0, "q": 1}, "unknown entry 'q'"),
]


@pytest.mark.parametrize("measurement, words", BAD, ids=[w for _, w in BAD])
def test_bad_measurement_raises_one_line_and_leaves_the_state(ptc, measurement, words):
    ptc.step(0.0, np.ones(6))
    before, k = ptc.state, ptc.k
    with pytest.raises(InputError, match=re.escape(words)) as info:
        ptc.step(0.005, measurement)
    assert isinstance(info.value, UsvtrackError) and isinstance(info.value, ValueError)
    assert "\n" not in str(info.value) and str(info.value).startswith("measurement = ")
    np.testing.assert_array_equal(ptc.state, before)
    assert ptc.k == k


@pytest.mark.parametrize("kwargs, words", [
    (dict(t=np.nan), "t = nan: must be finite"),
    (dict(eta_d=[0.0, np.inf, 0.0]), "eta_d = .*must be finite"),
    (dict(eta_d=np.zeros(3), eta_d_ddot=np.zeros(2)), "eta_d_ddot = .*shape \\(3,\\)"),
])
def test_bad_time_or_reference_leaves_the_state(ptc, kwargs, words):
    before = ptc.state
    t = kwargs.pop("t", 1.0)
    with pytest.raises(InputError, match=words):
        ptc.step(t, np.ones(6), **kwargs)
    np.testing.assert_array_equal(ptc.state, before)


def test_bad_state_is_rejected(ptc):
    before = ptc.state
    with pytest.raises(InputError, match="shape"):
        ptc.state = before[:-1]
    bad = before.copy()
    bad[0] = np.nan
    with pytest.raises(InputError, match="not finite"):
        ptc.state = bad
    np.testing.assert_array_equal(ptc.state, before)


def test_caller_reference_equals_the_scenario_reference():
    a = Controller.from_scenario(CASES["fitsmc_500Hz_delay_1.5T"], loop="generic")
    b = Controller.from_scenario(CASES["fitsmc_500Hz_delay_1.5T"], loop="generic")
    ref = a.scenario.reference
    for i in range(50):
        t = 0.002 * i
        y = np.array([0.1 * i, 2.0, 2.0, 0.1, 0.0, 0.0])
        eta, deta, ddeta = (v[0] for v in ref.evaluate(np.array([t])))
        np.testing.assert_array_equal(a.step(t, y).tau, b.step(t, dict(zip("x y psi u v r".split(), y)),
                                                                 eta, deta, ddeta).tau)
    np.testing.assert_array_equal(a.state, b.state)


def test_state_restores_a_run_and_reset_starts_over(ptc):
    ptc.reset()
    fresh = ptc.state
    rng = np.random.default_rng(1)
    ys = rng.normal(scale=0.1, size=(60, 6))
    for i in range(30):
        ptc.step(0.005 * i, ys[i])
    saved = ptc.state
    first = [ptc.step(0.005 * i, ys[i]).tau.copy() for i in range(30, 60)]
    ptc.state = saved
    again = [ptc.step(0.005 * i, ys[i]).tau.copy() for i in range(30, 60)]
    np.testing.assert_array_equal(first, again)
    ptc.reset()
    np.testing.assert_array_equal(ptc.state, fresh)
    assert ptc.k == 0 and len(ptc.state_labels) == fresh.size
    assert "theta_hat_x" in ptc.state_labels


def test_sensor_channels_not_in_the_mapping_keep_their_held_values():
    sc = scenario_dict(controller="pd", controller_options={"rate": 50.0}, sensors={"seed": 1}, **BASE)
    a = Controller.from_scenario(sc, loop="generic")
    b = Controller.from_scenario(sc, loop="generic")
    y1 = np.array([0.1, 1.9, 2.1, 0.2, -0.1, 0.05])
    a.step(0.0, y1)
    b.step(0.0, y1)
    pose = {"x": 0.2, "y": 2.0, "psi": 2.05}
    ta = a.step(0.02, pose).tau
    tb = b.step(0.02, np.array([0.2, 2.0, 2.05, *y1[3:]])).tau
    np.testing.assert_array_equal(ta, tb)
    with pytest.raises(InputError, match="channel 'velocity' needs u and v"):
        a.step(0.04, pose | {"u": 0.0})


def test_from_components_with_caller_reference():
    from usvtrack.control import PD

    ctrl = Controller.from_components(PD(kp=2.0), rate=20.0, loop="generic")
    with pytest.raises(InputError, match="give eta_d"):
        ctrl.step(0.0, np.zeros(6))
    cmd = ctrl.step(0.0, np.zeros(6), eta_d=[1.0, 0.0, 0.0])
    # at rest with e = -1 m in x: tau_u = M11 * kp * 1 m (computed torque, no velocity terms)
    M = ctrl.scenario.vessel.mass_matrix()
    assert cmd.tau[0] == pytest.approx(2.0 * M[0, 0], rel=1e-12)
    assert cmd.tau[1] == pytest.approx(2.0 * M[1, 0], abs=1e-12)


def _peak(fn, n=3000, tries=3) -> tuple[int, int]:
    """Peak and kept traced memory (bytes) above the start while calling ``fn(i)`` n times; the
    least of ``tries`` measures, since tracemalloc also sees other threads (pytest-xdist's channel
    to its controller allocates now and then)."""
    for i in range(50):
        fn(i)
    best = None
    for _ in range(tries):
        tracemalloc.start()
        try:
            start, _ = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            for i in range(n):
                fn(i)
            end, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        got = (peak - start, end - start)
        best = got if best is None else (min(best[0], got[0]), min(best[1], got[1]))
    return best


def test_step_allocates_nothing():
    """A step creates no NumPy array and keeps no memory (tracemalloc, against an empty call and
    against a call that creates the smallest array)."""
    ctrl = Controller.from_scenario(CASES["pd_delay_1.5T"])
    y = np.array([0.1, 2.0, 2.0, 0.0, 0.0, 0.0])
    eta = np.zeros(3)
    mapping = dict(zip("x y psi u v r".split(), y))
    times = [0.02 * i for i in range(4000)]

    def nothing(i):
        return times[i]

    base, _ = _peak(nothing)
    for call in (lambda i: ctrl.step(times[i], y), lambda i: ctrl.step(times[i], mapping, eta_d=eta)):
        peak, kept = _peak(call)
        assert peak - base < 64, f"a step allocated {peak - base} bytes"
        assert kept < 256                # nothing kept per call (3000 calls)
    control, _ = _peak(lambda i: (ctrl.step(times[i], y), np.empty(0)))
    assert control - base >= 64          # the measure sees one small array per call


def test_udp_example_runs_and_stops():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "realtime_loop.py"), "--duration", "1.0",
                          "--fast", "--loop", "generic"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    words = out.stdout.split()
    assert words[0] == "20" and "(0 missed);" in out.stdout
    error = float(out.stdout.rsplit("error", 1)[1].split()[0])
    assert error < 1.0
