"""Physical and control-theoretic behaviour, and the signals (references E14, disturbances E15)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import naive
from conftest import PAPER, run, scenario_dict
from usvtrack import load_scenario
from usvtrack.disturbances import DISTURBANCES, TV1, TV2
from usvtrack.references import REFERENCES, Term
from usvtrack.signals import evaluate_array

# -- steady surge --------------------------------------------------------------------------------


@pytest.mark.parametrize("tau_u", [2.0, 5.0, -2.0])
def test_steady_surge_speed(tau_u):
    """Open loop tau = [tau_u, 0, 0] from rest: u -> u* with d11(u*) u* = tau_u, v = r = 0."""
    p = naive.PARAMS["paper_table2"]
    # d11(u) u = -Xu u - Xuu |u| u - Xuuu u^3; for u > 0 a cubic in u (odd in u)
    roots = np.roots([-p["Xuuu"], -p["Xuu"], -p["Xu"], -abs(tau_u)])
    real = roots[np.abs(roots.imag) < 1e-12].real
    u_star = math.copysign(float(real[real > 0].max()), tau_u)
    d11u = lambda u: (-p["Xu"] - p["Xuu"] * abs(u) - p["Xuuu"] * u * u) * u - tau_u  # noqa: E731
    assert brentq(d11u, -10, 10, xtol=1e-15) == pytest.approx(u_star, abs=1e-12)
    # time constant m11 / (d(d11 u)/du) is ~3 s (tau_u = 2): 100 s is ~30 time constants
    res = run(scenario_dict("constant", "open_loop", t_end=100.0, dt=1e-2, log_every=100,
                            controller_options={"tau": [tau_u, 0.0, 0.0]}))
    assert res["u"][-1] == pytest.approx(u_star, abs=1e-10)
    assert np.all(res["v"] == 0.0) and np.all(res["r"] == 0.0) and np.all(res["psi"] == 0.0)
    # straight run along x at the final speed
    assert np.diff(res["x"][-3:]) == pytest.approx([u_star * 1.0] * 2, rel=1e-9)
    if tau_u == 2.0:
        assert u_star == pytest.approx(0.579, abs=1e-3)


# -- FITSMC vs ISMC, and the paper's surfaces ----------------------------------------------------


def _windows(res, edges):
    e = np.abs(res.array("e_x", "e_y", "e_psi")).max(axis=1)
    return [float(e[(res.t >= a) & (res.t < b)].max()) for a, b in zip(edges[:-1], edges[1:])]


@pytest.fixture(scope="module")
def ideal_runs():
    return {name: run(load_scenario(PAPER / f"{name}.toml"))
            for name in ("fig2_fitsmc", "fig2_ismc", "ablation_fitsmc_paper",
                         "ablation_fitsmc_as_printed")}


def test_fitsmc_beats_ismc_on_ideal(ideal_runs):
    fit, ism = ideal_runs["fig2_fitsmc"], ideal_runs["fig2_ismc"]
    assert fit.status == ism.status == "ok"
    rf, ri = fit.metrics["rms_error_after_5s"], ism.metrics["rms_error_after_5s"]
    total = lambda m: math.sqrt(sum(v * v for v in m.values()))  # noqa: E731
    assert total(rf) < 0.9 * total(ri)                 # measured 0.0031 vs 0.0038
    assert rf["x"] < ri["x"] and rf["psi"] < ri["psi"]
    # (y is a tie: ~9.9e-6 vs 9.3e-6; the y error is tiny for both.) The clear difference is
    # convergence: FITSMC reaches ~1e-7 while ISMC still has ~3e-4 at the end.
    late_fit, late_ism = _windows(fit, [30, 60.001]), _windows(ism, [30, 60.001])
    assert late_fit[0] < 1e-5 and late_ism[0] > 1e-4
    assert fit.metrics["settling_time"]["0.001"] < 20.0       # measured 11.5 s
    assert ism.metrics["settling_time"]["0.001"] > 30.0       # measured 34.5 s


def test_fitsmc_paper_surface_does_not_converge(ideal_runs):
    """lambda0 = 0: undamped sliding dynamics, the error keeps oscillating at ~0.15 (SPEC App. A)."""
    res = ideal_runs["ablation_fitsmc_paper"]
    assert res.status == "ok"
    peaks = _windows(res, [20, 30, 40, 50, 60.001])
    assert all(0.1 < p < 0.25 for p in peaks), peaks
    assert peaks[-1] > 0.95 * peaks[0]                  # no decay
    assert res.metrics["settling_time"]["0.1"] is None


def test_fitsmc_paper_as_printed_grows(ideal_runs):
    """s starting with e (paper (14) as printed): a growing oscillation (SPEC App. A)."""
    res = ideal_runs["ablation_fitsmc_as_printed"]
    peaks = _windows(res, [5, 10, 20, 30, 40])
    assert all(b > a for a, b in zip(peaks, peaks[1:])), peaks
    assert peaks[-1] > 20 * peaks[0]


# -- PD convergence ------------------------------------------------------------------------------


def _pd_prediction():
    """e(t) = (e0 + (de0 + e0) t) exp(-t) per axis for kp = 1, kd = 2 (double pole at -1),
    from rest at the origin on `ideal`: e0 = -eta_d(0), de0 = -eta_d_dot(0)."""
    eta_d, deta_d, _ = naive.reference("ideal", 0.0)
    e0, de0 = -eta_d, -deta_d
    return lambda t: (e0 + np.outer(t, de0 + e0)) * np.exp(-t)[:, None]


def test_pd_converges_exponentially():
    predict = _pd_prediction()
    t = np.arange(0.0, 20.0, 1e-5)
    emax = np.abs(predict(t)).max(axis=1)
    expected = {eps: float(t[emax >= eps].max()) for eps in (0.1, 0.01, 0.001)}
    deviation = {}
    for dt in (1e-3, 1e-4):
        res = run(scenario_dict("ideal", "pd", t_end=20.0, dt=dt, log_every=round(1e-2 / dt)))
        st = res.metrics["settling_time"]
        deviation[dt] = {eps: st[f"{eps:g}"] - expected[eps] for eps in expected}
        e = res.array("e_x", "e_y", "e_psi")
        err = np.abs(e - predict(res.t)).max()
        # the held control leaves an O(dt) residual (6e-4 at dt = 1e-3; the reference moves)
        assert err < 1e3 * dt, (dt, err)
        if dt == 1e-4:
            for eps, dev in deviation[dt].items():
                assert abs(dev) < {0.1: 2e-3, 0.01: 5e-3, 0.001: 3e-2}[eps], deviation
            # exponential rate: log max|e| on [5, 11] s has the slope of the prediction
            m = (res.t >= 5.0) & (res.t <= 11.0)
            slope = np.polyfit(res.t[m], np.log(np.abs(e[m]).max(axis=1)), 1)[0]
            slope_pred = np.polyfit(res.t[m], np.log(np.abs(predict(res.t[m])).max(axis=1)), 1)[0]
            assert slope == pytest.approx(slope_pred, abs=0.02)
            assert -1.0 < slope < -0.7
    # the settling-time deviation is first order in dt (ZOH), e.g. 0.13 s -> 0.013 s at 1e-3
    ratio = deviation[1e-3][0.001] / deviation[1e-4][0.001]
    assert 7.0 < ratio < 13.0, deviation


# -- references and disturbances -------------------------------------------------------------------

TIMES = np.array([0.0, 0.37, 1.9, 5.25, 13.0, 47.3, 99.0])

_REF_OPTIONS = {
    "harmonic": [dict(bias=[1.0, -2.0, 0.3], rate=[0.1, 0.2, -0.05],
                      terms=[Term(axis="x", amplitude=2.0, omega=0.7, phase=0.3),
                             Term(axis="psi", amplitude=0.5, omega=1.3, phase=-1.0),
                             Term(axis="x", amplitude=-0.4, omega=0.11)])],
    "constant": [dict(eta=[1.0, 2.0, 3.0])],
    "line": [dict(heading_form="linear"), dict(heading_form="fraction")],
    "ellipse": [dict(heading_form="linear"), dict(heading_form="fraction")],
}


def _reference_instances():
    for kind in REFERENCES.kinds():
        for options in _REF_OPTIONS.get(kind, [{}]):
            yield pytest.param(REFERENCES.get(kind)(**options), id=f"{kind}-{options.get('heading_form', '')}")


def _fd_check(packed, t, h=1e-4, tol=2e-7):
    """First and second derivatives of a packed signal against central differences."""
    out = evaluate_array(packed, t)
    plus, minus = evaluate_array(packed, t + h), evaluate_array(packed, t - h)
    scale = 1.0 + np.abs(out[:, 0]).max()
    np.testing.assert_allclose(out[:, 1], (plus[:, 0] - minus[:, 0]) / (2 * h), atol=tol * scale)
    np.testing.assert_allclose(out[:, 2], (plus[:, 1] - minus[:, 1]) / (2 * h), atol=tol * scale)
    np.testing.assert_allclose(out[:, 2], (plus[:, 0] - 2 * out[:, 0] + minus[:, 0]) / h ** 2,
                               atol=1e-4 * scale)
    return out


@pytest.mark.parametrize("ref", list(_reference_instances()))
def test_reference_derivatives_match_finite_differences(ref):
    t = TIMES + 0.5                                   # central differences need t - h >= 0 ...
    _fd_check(ref.pack(), t)
    eta, deta, ddeta = ref.evaluate(t)
    assert eta.shape == deta.shape == ddeta.shape == (t.size, 3)


@pytest.mark.parametrize("kind,form", [("ideal", "linear"), ("line", "linear"), ("line", "fraction"),
                                       ("ellipse", "linear"), ("ellipse", "fraction"),
                                       ("wave", "linear")])
def test_reference_values_match_spec(kind, form):
    options = {"heading_form": form} if kind in ("line", "ellipse") else {}
    eta, deta, ddeta = REFERENCES.get(kind)(**options).evaluate(TIMES)
    for i, t in enumerate(TIMES):
        expected = naive.reference(kind, float(t), form)
        np.testing.assert_allclose(eta[i], expected[0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(deta[i], expected[1], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(ddeta[i], expected[2], rtol=1e-12, atol=1e-13)


def test_fraction_heading_form():
    eta, deta, ddeta = REFERENCES.get("line")(heading_form="fraction").evaluate(np.array([0.0, 3.0]))
    assert eta[:, 2] == pytest.approx([0.1, 0.2 / 5])
    assert deta[:, 2] == pytest.approx([-0.2 / 4, -0.2 / 25])
    assert ddeta[:, 2] == pytest.approx([0.4 / 8, 0.4 / 125])


_FORMS = list(itertools.product(["minus2", "square", "half"], [True, False]))


@pytest.mark.parametrize("cls", [TV1, TV2])
@pytest.mark.parametrize("form,has_t", _FORMS)
def test_captioned_disturbances(cls, form, has_t):
    d = cls(dist_offset_form=form, dist_third_has_t=has_t)
    values = _fd_check(d.pack(), TIMES + 0.5)[:, 0]
    for t, row in zip(TIMES + 0.5, values):
        np.testing.assert_allclose(row, naive.disturbance(d.kind, float(t), form, has_t),
                                   rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(d.evaluate(TIMES + 0.5), values)


def test_square_form_is_cos_squared():
    t = np.linspace(0.0, 30.0, 301)
    d = TV1(dist_offset_form="square").evaluate(t)
    np.testing.assert_allclose(d[:, 0], 24 * np.cos(0.1 * np.pi * t) ** 2, atol=1e-12)
    np.testing.assert_allclose(d[:, 1], 20 * np.cos(0.1 * np.pi * t), atol=1e-12)
    np.testing.assert_allclose(d[:, 2], 3 * np.cos(0.3 * np.pi * t) ** 2, atol=1e-12)
    d = TV1().evaluate(t)                              # default: "- 2"
    np.testing.assert_allclose(d[:, 0], 24 * np.cos(0.1 * np.pi * t) - 2, atol=1e-12)
    np.testing.assert_allclose(d[:, 2], 3 * np.cos(0.3 * np.pi * t) - 2, atol=1e-12)
    d = TV2(dist_third_has_t=False).evaluate(t)
    np.testing.assert_allclose(d[:, 2], 3 * np.cos(0.3 * np.pi) - 2, atol=1e-12)


@pytest.mark.parametrize("kind", DISTURBANCES.kinds())
def test_every_disturbance_kind_is_smooth(kind):
    cls = DISTURBANCES.get(kind)
    options = {"bias": [1.0, 0.0, -1.0],
               "terms": [Term(axis="y", amplitude=3.0, omega=2.0, phase=0.5)]} if kind == "harmonic" else {}
    values = _fd_check(cls(**options).pack(), TIMES + 0.5)[:, 0]
    if kind in ("none", "const", "tv1", "tv2"):
        for t, row in zip(TIMES + 0.5, values):
            np.testing.assert_allclose(row, naive.disturbance(kind, float(t)), rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("reference,disturbance", [("ideal", "tv1"), ("ellipse", "tv2"),
                                                   ("wave", "const"), ("line", "none")])
def test_compiled_signals_in_the_log(reference, disturbance):
    """The compiled loop's reference and disturbance samples (columns x_d ... d_psi) equal E14/E15."""
    res = run(scenario_dict(reference, "pd", disturbance, t_end=3.0, dt=1e-3, log_every=50))
    for i, t in enumerate(res.t):
        eta_d, deta_d, ddeta_d = naive.reference(reference, float(t))
        got = [res[c][i] for c in ("x_d", "y_d", "psi_d", "x_d_dot", "y_d_dot", "psi_d_dot",
                                   "x_d_ddot", "y_d_ddot", "psi_d_ddot")]
        np.testing.assert_allclose(got, np.concatenate([eta_d, deta_d, ddeta_d]), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose([res["d_x"][i], res["d_y"][i], res["d_psi"][i]],
                                   naive.disturbance(disturbance, float(t)), rtol=1e-13, atol=1e-12)
        nu_d = naive.R(eta_d[2]).T @ deta_d                              # E13
        np.testing.assert_allclose([res["u_d"][i], res["v_d"][i], res["r_d"][i]], nu_d, atol=1e-13)


# -- regression expectations of SPEC Appendix A ---------------------------------------------------


def _ptc(reference="line", disturbance="tv1", t_end=3.0, method="rk4", controller=None, observer=None):
    data = scenario_dict(reference, "ptc_fttcs", disturbance, t_end=t_end, dt=1e-4, method=method,
                         log_every=10, controller_options=controller)
    data["observer"] = {"kind": "ptc_smo", **(observer or {})}
    return run(data)


def _late_error(res, after=1.0):
    return float(np.abs(res.array("e_x", "e_y", "e_psi"))[res.t >= after].max())


def test_appendix_a_ptc_line_tv1():
    """App. A 3 (explicit Euler, dt = 1e-4): max|eps1| < 1e-2 at 0.029 s, < 1e-3 at 0.12 s;
    observer < 1 at 0.14-0.16 s, < 0.1 at ~1.5 s; peak ||tau|| ~ 7.6e5 at t = 0; steady |eps1|
    ~ 1e-5 ... 1e-7."""
    res = _ptc(method="euler")
    st, ost = res.metrics["settling_time"], res.metrics["observer_settling_time"]
    assert st["0.01"] == pytest.approx(0.029, abs=0.002)
    assert st["0.001"] == pytest.approx(0.12, abs=0.01)
    assert 0.14 <= ost["1"] <= 0.17
    assert ost["0.1"] == pytest.approx(1.5, abs=0.1)
    assert max(res.metrics["peak_tau"].values()) == pytest.approx(7.6e5, rel=0.01)
    assert _late_error(res) < 1e-5
    # RK4 (the default) gives the same tracking times; the observer settles earlier
    rk4 = _ptc()
    assert rk4.metrics["settling_time"]["0.01"] == pytest.approx(0.029, abs=0.002)
    assert rk4.metrics["settling_time"]["0.01"] < 2 * 0.05       # T < 2 T_d2 (E39), practical
    assert rk4.metrics["observer_settling_time"]["0.1"] < 1.5


def test_appendix_a_ptc_variants():
    exact = _ptc(controller={"sp_derivative": "exact"})      # 0.033 / 0.07 s
    assert exact.metrics["settling_time"]["0.01"] == pytest.approx(0.033, abs=0.003)
    assert exact.metrics["settling_time"]["0.001"] == pytest.approx(0.07, abs=0.01)
    ellipse = _ptc("ellipse", "tv2")                          # 0.05 s, 0.10-0.21 s, 9.6e6
    assert ellipse.metrics["settling_time"]["0.01"] == pytest.approx(0.05, abs=0.005)
    assert 0.10 <= ellipse.metrics["settling_time"]["0.001"] <= 0.22
    assert max(ellipse.metrics["peak_tau"].values()) == pytest.approx(9.6e6, rel=0.01)
    # without compensation: still stable, |eps1| ~ 1e-3, about 100x worse
    plain = _ptc(controller={"ptc_compensate": False})
    assert plain.status == "ok"
    assert 3e-4 < _late_error(plain) < 5e-3
    assert _late_error(plain) > 100 * _late_error(_ptc())
    # tanh(e) (slope 1) in the x2_hat equation: the observer misses T_d1, ~5.4-5.8 s to reach 0.1
    slow = _ptc(t_end=7.0, observer={"smo_delta1_tanh_slope": "paper"})
    assert 5.0 < slow.metrics["observer_settling_time"]["0.1"] < 6.2


@pytest.mark.parametrize("name", ["ablation_smo_beta2_negative", "ablation_ptc_fixed_rho"])
def test_appendix_a_ablations_diverge(name):
    res = run(load_scenario(PAPER / f"{name}.toml"))
    assert res.status == "diverged" and res.diverged
    assert res.t[-1] < 0.01                                  # blows up within milliseconds
    assert "diverged at t = " in res.message


def test_appendix_a_ftc_baseline():
    """App. A 4: FTC-FTTCS tracks line + const to < 1e-3, but tv1 leaves ~1.7 m errors."""
    const = run(scenario_dict("line", "ftc_fttcs", "const", t_end=20.0, dt=1e-3, log_every=10))
    assert const.metrics["settling_time"]["0.001"] < 5.0
    tv1 = run(scenario_dict("line", "ftc_fttcs", "tv1", t_end=30.0, dt=1e-3, log_every=10))
    assert 1.2 < _late_error(tv1, after=5.0) < 2.5
