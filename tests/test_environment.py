"""The environment: spectra, the sea a seeded run generates, current, wind, wave loads, seeds and
determinism, Froude scaling, bad input (docs/environment.md)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import integrate, stats
from scipy.signal import welch

import usvtrack as ut
from conftest import same_metrics, scenario_dict
from usvtrack import environment as env
from usvtrack._jit import entry, python
from usvtrack.cli import main
from usvtrack.environment import layout as L
from usvtrack.environment import noise, spectra, waves, wind
from usvtrack.environment.spectra import G
from usvtrack.errors import ConfigError
from usvtrack.sim.batch import simulate_many
from usvtrack.sim.simulate import prepare
from usvtrack.vessels import Geometry
from usvtrack.vessels.cybership2 import Cybership2

RHO = 1025.0

#: The Otter's main dimensions from MSS otter.m (L = 2.0 m, B = 1.08 m, pontoons 0.25 m wide at
#: y = ±0.395 m, 55 kg + 25 kg payload, draft ∇ / (2 C_b B_pont L) = 0.195 m with C_b = 0.4); the
#: above-water areas are assumed for these tests (0.3 m high above the water line).
OTTER = Geometry(length=2.0, beam=1.08, draft=80.0 / RHO / (2 * 0.4 * 0.25 * 2.0), mass=80.0,
                 frontal_area=1.08 * 0.3, lateral_area=2.0 * 0.3,
                 hulls=((-0.395, 0.25), (0.395, 0.25)))


@pytest.fixture
def otter_hull(monkeypatch):
    """Cybership II's dynamics with the Otter's geometry (the environment sees only the geometry)."""
    monkeypatch.setattr(Cybership2, "geometry", lambda self: OTTER)
    return OTTER


def scenario(environment, *, controller="open_loop", reference="constant", t_end=1.0, dt=1e-2,
             log_every=1, **extra):
    return ut.load_scenario(scenario_dict(reference, controller, t_end=t_end, dt=dt, log_every=log_every,
                                          environment=environment, **extra))


# -- spectra ---------------------------------------------------------------------------------------


def test_pierson_moskowitz_is_the_ittc_spectrum_of_mss():
    """S = A ω^-5 exp(-B ω^-4), A = 487 Hs²/T0⁴, B = 1949/T0⁴ (MSS waveSpectrum.m, type 3; its
    rounded constants differ from 5/16 (2π)⁴ = 487.04 and 5/4 (2π)⁴ = 1948.2 by 0.05 %)."""
    Hs, Tp = 2.0, 8.0
    w = np.linspace(0.6, 3.0, 50)
    mss = 487 * Hs**2 / Tp**4 * w**-5 * np.exp(-1949 / (Tp**4 * w**4))
    np.testing.assert_allclose(spectra.pierson_moskowitz(w, Hs, Tp), mss, rtol=2e-3)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_holds_hs(gamma):
    """4 sqrt(m0) of the DNV-normalised JONSWAP spectrum is Hs within 1 %; γ = 1 is PM."""
    Hs, Tp = 3.0, 9.0
    wp = 2 * math.pi / Tp
    m0 = integrate.quad(lambda w: spectra.jonswap(w, Hs, Tp, gamma), 1e-3, 20 * wp, points=[wp], limit=400)[0]
    assert 4 * math.sqrt(m0) == pytest.approx(Hs, rel=0.01)
    if gamma == 1.0:
        w = np.linspace(0.2, 3, 20)
        np.testing.assert_allclose(spectra.jonswap(w, Hs, Tp, 1.0), spectra.pierson_moskowitz(w, Hs, Tp))


@given(st.floats(0.05, 300.0))
def test_spreading_integrates_to_one(s):
    total = integrate.quad(lambda th: spectra.spreading(th, s), -math.pi, math.pi, limit=400)[0]
    assert total == pytest.approx(1.0, abs=1e-8)


def test_sampled_directions_follow_the_spreading_function():
    rng = np.random.default_rng(3)
    beta = spectra.wave_directions(0.7, 8.0, 400, rng) - 0.7
    cdf = lambda x: np.array([integrate.quad(lambda th: spectra.spreading(th, 8.0), -math.pi, v)[0]  # noqa: E731
                              for v in np.atleast_1d(x)])
    assert stats.kstest(beta, cdf).statistic < 2.0 / 400          # Latin hypercube: tighter than iid
    assert np.all(spectra.wave_directions(0.7, 0.0, 10, rng) == 0.7)


# -- the sea of a seeded run -----------------------------------------------------------------------


@entry
def _record(x, vp, ev, out):
    """The wave elevation at the fixed state ``x`` at every environment update."""
    for n in range(out.shape[0]):
        env.update(n, x, vp, ev)
        out[n] = ev[L.ZETA]


def _elevation(environment, duration):
    sc = scenario(environment, dt=0.05)
    p = prepare(sc)
    vp, ev = p.P[6], p.S[13].copy()
    zeta = np.zeros(int(duration / vp[L.T_S]))
    _record(np.zeros(6), vp, ev, zeta)
    return sc, vp[L.T_S], zeta


@pytest.mark.parametrize("spectrum", ["jonswap", "pierson_moskowitz"])
def test_elevation_spectrum_matches_target(spectrum):
    """Welch PSD (40 s Hann segments) of a 30 000 s record at a fixed point within 10 % of the
    target in the band holding 80 % of the energy; 4 sqrt(m0) within 5 % of Hs. (The Welch
    estimate's own scatter over ~1500 segments is about 3 %.)"""
    Hs, Tp = 0.05, 1.2
    sc, Ts, zeta = _elevation({"seed": 5, "sample_time": 0.05,
                               "waves": {"spectrum": spectrum, "Hs": Hs, "Tp": Tp, "components": 1000}},
                              30000.0)
    f, p = welch(zeta, fs=1.0 / Ts, nperseg=int(40.0 / Ts))
    omega, psd = 2 * np.pi * f, p / (2 * np.pi)
    target = sc.environment.target_spectrum()
    grid = np.linspace(1e-3, 20 * 2 * np.pi / Tp, 400_001)
    cum = np.cumsum(target(grid))
    lo, hi = np.interp([0.1, 0.9], cum / cum[-1], grid)
    band = (omega >= lo) & (omega <= hi)
    assert band.sum() > 20
    assert np.max(np.abs(psd[band] / target(omega[band]) - 1.0)) < 0.10
    assert 4 * math.sqrt(np.var(zeta)) == pytest.approx(Hs, rel=0.05)
    assert 4 * math.sqrt(np.trapezoid(psd, omega)) == pytest.approx(Hs, rel=0.05)


def test_logged_elevation_is_the_harmonic_sum_at_the_moving_vessel():
    """The recurrences of the phasors give the closed form sum a_i cos(ω_i t + φ_i − k_i·r) at
    every update, for a vessel that moves (encounter frequencies) and turns."""
    sc = scenario({"seed": 2, "waves": {"spectrum": "jonswap", "Hs": 0.05, "Tp": 1.0, "components": 60}},
                  t_end=30.0, dt=1e-3, log_every=1, nu0=(0.6, 0.1, 0.3))
    res = ut.simulate(sc)
    omega, amp, phase, beta = sc.environment.components()
    steps = prepare(sc).P[6][L.M]
    rows = np.arange(0, res.t.size, int(steps))                     # the update instants
    t, x, y = res.t[rows], res["x"][rows], res["y"][rows]
    k = omega**2 / G
    th = omega * t[:, None] + phase - k * (x[:, None] * np.cos(beta) + y[:, None] * np.sin(beta))
    exact = (amp * np.cos(th)).sum(axis=1)
    np.testing.assert_allclose(res["wave_elevation"][rows], exact, rtol=0, atol=1e-10)
    held = res["wave_elevation"]
    for r in rows[:50]:                                             # zero-order hold in between
        assert np.all(held[r:r + int(steps)] == held[r])


# -- current ---------------------------------------------------------------------------------------


def test_uncontrolled_vessel_drifts_with_the_current():
    """τ = 0: the velocity over ground tends to the current (0.2 m/s towards 1 rad), ν_r -> 0."""
    sc = scenario({"current": {"speed": 0.2, "direction": 1.0}}, t_end=800.0, dt=1e-2, log_every=100,
                  eta0=(0.0, 0.0, 0.4))
    res = ut.simulate(sc)
    psi, u, v = res["psi"][-1], res["u"][-1], res["v"][-1]
    x_dot = math.cos(psi) * u - math.sin(psi) * v
    y_dot = math.sin(psi) * u + math.cos(psi) * v
    assert x_dot == pytest.approx(0.2 * math.cos(1.0), abs=1e-6)
    assert y_dot == pytest.approx(0.2 * math.sin(1.0), abs=1e-6)
    assert res["r"][-1] == pytest.approx(0.0, abs=1e-9)
    assert res["current_u"][-1] == pytest.approx(0.2 * math.cos(1.0), rel=1e-12)
    assert res["current_v"][-1] == pytest.approx(0.2 * math.sin(1.0), rel=1e-12)


def test_gauss_markov_current_has_the_stated_mean_and_variance():
    mean, std, T = 0.2, 0.02, 2.0
    dstd = 0.1
    sc = scenario({"seed": 11, "current": {"speed": mean, "direction": 0.5, "variation": "gauss_markov",
                                           "time_constant": T, "speed_std": std, "direction_std": dstd}},
                  t_end=8000.0, dt=0.02, log_every=10)
    res = ut.simulate(sc)
    speed = np.hypot(res["current_u"], res["current_v"])
    direction = np.arctan2(res["current_v"], res["current_u"])
    n_eff = 8000.0 / (2 * T)                                     # independent samples of an OU process
    assert speed.mean() == pytest.approx(mean, abs=4 * std / math.sqrt(n_eff))
    assert speed.var() == pytest.approx(std**2, rel=4 * math.sqrt(2 / n_eff))
    assert direction.mean() == pytest.approx(0.5, abs=4 * dstd / math.sqrt(n_eff))
    assert direction.var() == pytest.approx(dstd**2, rel=4 * math.sqrt(2 / n_eff))
    lag = int(T / (0.02 * 10))                                   # autocorrelation e^{-1} at lag T
    d = speed - speed.mean()
    assert np.dot(d[:-lag], d[lag:]) / np.dot(d, d) == pytest.approx(math.exp(-1), abs=0.05)


def test_current_limits_hold():
    sc = scenario({"seed": 1, "current": {"speed": 0.2, "variation": "gauss_markov", "time_constant": 1.0,
                                          "speed_std": 0.2, "speed_min": 0.1, "speed_max": 0.3,
                                          "direction_std": 1.0, "direction_limit": 0.2}},
                  t_end=500.0, dt=0.05, log_every=1)
    res = ut.simulate(sc)
    speed = np.hypot(res["current_u"], res["current_v"])
    direction = np.arctan2(res["current_v"], res["current_u"])
    assert speed.min() >= 0.1 - 1e-12 and speed.max() <= 0.3 + 1e-12
    assert speed.min() < 0.1 + 1e-3 and speed.max() > 0.3 - 1e-3      # the limits are reached
    assert np.abs(direction).max() <= 0.2 + 1e-12


# -- wind ------------------------------------------------------------------------------------------

_Q = 0.5 * 1.224


@pytest.mark.parametrize("gamma_deg", [0.0, 45.0, 90.0, 180.0])
def test_blendermann_loads_by_hand(otter_hull, gamma_deg):
    """Vessel at rest, heading 0, wind of 5 m/s whose angle of attack is γ: X, Y, N from the
    Blendermann formula (speed boat: C_Dt = 0.90, C_Dl,AF = 0.55 bow / 0.60 stern, δ = 0.60)."""
    V, sl = 5.0, 0.1
    g = math.radians(gamma_deg)
    res = ut.simulate(scenario({"wind": {"speed": V, "direction": -g, "centroid": sl, "ship_type": "speed_boat"}},
                               t_end=0.01))
    af, al, loa = OTTER.frontal_area, OTTER.lateral_area, OTTER.length
    cdt, cdl_af = 0.90, 0.55 if gamma_deg <= 90 else 0.60
    den = 1 - 0.5 * 0.60 * (1 - cdl_af * af / al / cdt) * math.sin(2 * g) ** 2
    cy = cdt * math.sin(g) / den
    expected = (-_Q * V**2 * af * cdl_af * math.cos(g) / den, _Q * V**2 * al * cy,
                _Q * V**2 * al * loa * (sl - 0.18 * (g - math.pi / 2)) * cy)
    got = (res["wind_X"][0], res["wind_Y"][0], res["wind_N"][0])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert res["wind_speed"][0] == V


@pytest.mark.parametrize("gamma_deg", [0.0, 90.0, 180.0, -90.0])
def test_simple_coefficients_by_hand(otter_hull, gamma_deg):
    V = 4.0
    g = math.radians(gamma_deg)
    res = ut.simulate(scenario({"wind": {"speed": V, "direction": -g, "coefficients": "simple"}}, t_end=0.01))
    expected = (-0.7 * math.cos(g) * _Q * V**2 * OTTER.frontal_area,
                0.825 * math.sin(g) * _Q * V**2 * OTTER.lateral_area,
                0.125 * math.sin(2 * g) * _Q * V**2 * OTTER.lateral_area * OTTER.length)
    np.testing.assert_allclose((res["wind_X"][0], res["wind_Y"][0], res["wind_N"][0]), expected,
                               rtol=1e-12, atol=1e-12)


def test_wind_yaw_moment_is_odd_in_the_angle():
    """C_N(−γ) = −C_N(γ): the port side mirrors the starboard side (Blendermann's formula is given
    for 0 <= γ <= π)."""
    vp = np.zeros(64)
    vp[L.W_KIND] = 1.0
    vp[L.W_COEF:L.W_COEF + 6] = 0.9, 0.55, 0.6, 0.6, 0.5, 0.05
    for g in np.linspace(0.05, 3.1, 9):
        a = python(wind.coefficients)(math.sin(g), math.cos(g), vp)
        b = python(wind.coefficients)(-math.sin(g), math.cos(g), vp)
        np.testing.assert_allclose(b, (a[0], -a[1], -a[2]), rtol=1e-14)


def test_relative_wind_includes_the_vessel_velocity(otter_hull):
    """Running at u into calm air is a head wind of speed u (Fossen's u_rw = u − u_w)."""
    res = ut.simulate(scenario({"wind": {"speed": 3.0, "direction": math.pi / 2, "ship_type": "speed_boat"}},
                               t_end=0.01, nu0=(1.0, 0.0, 0.0)))
    V2, g = 1.0 + 9.0, -math.atan2(3.0, 1.0)     # wind from the east blows towards −y: v_w = −3
    cdt, cdl_af, delta = 0.90, 0.55, 0.60
    af, al = OTTER.frontal_area, OTTER.lateral_area
    den = 1 - 0.5 * delta * (1 - cdl_af * af / al / cdt) * math.sin(2 * g) ** 2
    assert res["wind_X"][0] == pytest.approx(-_Q * V2 * af * cdl_af * math.cos(g) / den, rel=1e-12)
    assert res["wind_Y"][0] == pytest.approx(_Q * V2 * al * cdt * math.sin(g) / den, rel=1e-12)


def test_gusts_have_the_norsok_variance(otter_hull):
    """The gust record's variance is the sum of its components' a²/2 and within 5 % of the NORSOK
    spectrum integrated over the band."""
    U = 10.0
    sc = scenario({"seed": 4, "wind": {"speed": U, "gusts": "norsok", "gust_components": 200}},
                  t_end=36000.0, dt=0.1, log_every=1)
    res = ut.simulate(sc)
    p = prepare(sc).P[6]
    o, m = int(p[L.O_GUST]), int(p[L.N_GUST])
    amp = p[o + m:o + 2 * m]
    band = integrate.quad(lambda f: spectra.norsok_wind(f, U), *spectra.GUST_BAND, limit=200)[0]
    assert np.sum(amp**2) / 2 == pytest.approx(band, rel=0.05)
    assert res["wind_speed"].var() == pytest.approx(np.sum(amp**2) / 2, rel=0.05)
    assert res["wind_speed"].mean() == pytest.approx(U, rel=0.01)


def test_norsok_spectrum_by_hand():
    """S(f) = 320 (U/10)² / (1 + f̃^n)^(5/(3n)), f̃ = 172 f (U/10)^-0.75, n = 0.468 (z = 10 m)."""
    f, U = 0.01, 15.0
    ft = 172 * f * (U / 10) ** -0.75
    assert spectra.norsok_wind(f, U) == pytest.approx(320 * 1.5**2 / (1 + ft**0.468) ** (5 / (3 * 0.468)), rel=1e-14)


# -- wave loads ------------------------------------------------------------------------------------


def _fk_quadrature(k, beta_r, boxes, length, draft, theta0):
    """X, Y, N of −∮ p n dS over the boxes for p = ρ g e^{kz} cos(θ0 − k_ξ ξ − k_η η) (unit amplitude)."""
    kx, ky = k * math.cos(beta_r), k * math.sin(beta_r)
    p = lambda xi, eta, z: RHO * G * math.exp(k * z) * math.cos(theta0 - kx * xi - ky * eta)  # noqa: E731
    X = Y = N = 0.0
    for y0, b in boxes:
        for sign in (1, -1):
            xi = sign * length / 2                 # ends: n = (±1, 0)
            fx = -sign * integrate.dblquad(lambda z, eta: p(xi, eta, z), y0 - b / 2, y0 + b / 2, -draft, 0)[0]
            mx = integrate.dblquad(lambda z, eta: eta * p(xi, eta, z), y0 - b / 2, y0 + b / 2, -draft, 0)[0]
            eta = y0 + sign * b / 2                # sides: n = (0, ±1)
            fy = -sign * integrate.dblquad(lambda z, s: p(s, eta, z), -length / 2, length / 2, -draft, 0)[0]
            my = integrate.dblquad(lambda z, s: s * p(s, eta, z), -length / 2, length / 2, -draft, 0)[0]
            X += fx
            Y += fy
            N += -sign * my + sign * mx            # N = −∮ p (ξ n_η − η n_ξ) dS
    return X, Y, N


@pytest.mark.parametrize("boxes,length,draft", [([(0.0, 0.29)], 1.255, 0.1),
                                                ([(-0.395, 0.25), (0.395, 0.25)], 2.0, 0.195)])
@pytest.mark.parametrize("k,beta_r", [(0.5, 0.3), (3.0, 2.0), (10.0, -1.1), (25.0, math.pi / 2)])
def test_froude_krylov_against_quadrature(boxes, length, draft, k, beta_r):
    ax, ay, an = waves.froude_krylov(np.array(k), beta_r, boxes, length, draft, RHO)
    for theta0 in (0.4, 2.1):
        X, Y, N = _fk_quadrature(k, beta_r, boxes, length, draft, theta0)
        scale = max(abs(ax), abs(ay), 1e-3)
        assert float(ax * math.sin(theta0)) == pytest.approx(X, abs=1e-7 * scale)
        assert float(ay * math.sin(theta0)) == pytest.approx(Y, abs=1e-7 * scale)
        assert float(an * math.cos(theta0)) == pytest.approx(N, abs=1e-7 * scale * length)


def test_froude_krylov_long_wave_limit():
    """kL -> 0: the force is ρ ∇ times the fluid's horizontal acceleration −g k a cos β sin θ0."""
    k, beta_r, L_, B, T = 1e-4, 0.6, 1.2, 0.3, 0.1
    ax, ay, _ = waves.froude_krylov(np.array(k), beta_r, [(0.0, B)], L_, T, RHO)
    assert ax == pytest.approx(-RHO * L_ * B * T * G * k * math.cos(beta_r), rel=1e-3)
    assert ay == pytest.approx(-RHO * L_ * B * T * G * k * math.sin(beta_r), rel=1e-3)


def test_mean_drift_by_hand():
    """Beam and head seas: ½ ρ g a² (1 − e^{−2kT}) times the exposed length and width (N23)."""
    k, a, boxes, L_, T = 4.0, 0.02, [(-0.395, 0.25), (0.395, 0.25)], 2.0, 0.195
    q = 0.5 * RHO * G * a**2 * (1 - math.exp(-2 * k * T))
    dx, dy = waves.mean_drift(np.array(k), math.pi / 2, a, boxes, L_, T, RHO)
    assert (float(dx), float(dy)) == pytest.approx((0.0, q * L_), abs=1e-12)
    dx, dy = waves.mean_drift(np.array(k), math.pi, a, boxes, L_, T, RHO)
    assert (float(dx), float(dy)) == pytest.approx((-q * 0.5, 0.0), abs=1e-12)


def test_held_wave_loads_are_the_tables_at_the_heading(otter_hull):
    """The logged loads at an update equal the sum over components of the Froude–Krylov loads at
    the vessel's heading (the tables interpolate between 2.5° headings: within 1 % rms)."""
    sc = scenario({"seed": 8, "waves": {"spectrum": "jonswap", "Hs": 0.1, "Tp": 2.0, "direction": 0.8,
                                        "spreading": 5.0, "components": 80, "drift": False}},
                  t_end=20.0, dt=1e-2, log_every=1, nu0=(0.3, 0.0, 0.05))
    res = ut.simulate(sc)
    omega, amp, phase, beta = sc.environment.components()
    cb = OTTER.mass / RHO / (2 * OTTER.length * 0.25 * OTTER.draft)
    k = omega**2 / G
    got, want = [], []
    steps = int(prepare(sc).P[6][L.M])
    for row in range(0, res.t.size, 3 * steps):                    # update instants
        t, x, y, psi = res.t[row], res["x"][row], res["y"][row], res["psi"][row]
        th = omega * t + phase - k * (x * np.cos(beta) + y * np.sin(beta))
        ax, ay, an = waves.froude_krylov(k, beta - psi, waves.hull_boxes(OTTER), OTTER.length, OTTER.draft, RHO)
        want.append(cb * np.array([(amp * ax * np.sin(th)).sum(), (amp * ay * np.sin(th)).sum(),
                                   (amp * an * np.cos(th)).sum()]))
        got.append([res["wave_X"][row], res["wave_Y"][row], res["wave_N"][row]])
    got, want = np.array(got), np.array(want)
    for j in range(3):
        assert np.sqrt(np.mean((got[:, j] - want[:, j]) ** 2)) < 0.01 * np.sqrt(np.mean(want[:, j] ** 2))


def test_heading_series_is_exact():
    ev = np.zeros(L.E_HEAD)
    for psi_u, d in [(0.3, 0.09), (-2.0, -0.1), (10.0, 0.01), (1.0, 0.4), (-1.0, -0.15)]:
        ev[L.PSI_U], ev[L.COS_PSI], ev[L.SIN_PSI] = psi_u, math.cos(psi_u), math.sin(psi_u)
        c, s = python(env.heading)(psi_u + d, ev)
        assert c == pytest.approx(math.cos(psi_u + d), abs=4e-16)
        assert s == pytest.approx(math.sin(psi_u + d), abs=4e-16)


# -- seeds and determinism -------------------------------------------------------------------------

FULL = {"seed": 7, "current": {"speed": 0.1, "direction": 2.0, "variation": "gauss_markov",
                               "time_constant": 5.0, "speed_std": 0.02},
        "wind": {"speed": 2.0, "direction": 0.5, "gusts": "norsok", "gust_components": 30},
        "waves": {"spectrum": "jonswap", "Hs": 0.04, "Tp": 1.1, "spreading": 4.0, "components": 60}}


def _full(seed=7, **kw):
    return scenario(FULL | {"seed": seed}, controller="pd", reference="ellipse", t_end=8.0, dt=1e-3,
                    log_every=5, **kw)


def test_same_seed_is_bit_identical_other_seed_differs(otter_hull):
    a, b, c = ut.simulate(_full()), ut.simulate(_full()), ut.simulate(_full(seed=8))
    for name in a.columns:
        assert np.array_equal(a[name], b[name]), name
    for name in ("wave_elevation", "wave_X", "wind_speed", "current_u", "x"):
        assert not np.array_equal(a[name], c[name]), name


def test_chunked_run_is_bit_identical(otter_hull, monkeypatch):
    whole = ut.simulate(_full())
    monkeypatch.setattr(sys.modules["usvtrack.sim.simulate"], "CHUNK", 777)
    chunked = ut.simulate(_full())
    for name in whole.columns:
        assert np.array_equal(whole[name], chunked[name]), name
    assert same_metrics(whole.metrics, chunked.metrics)


def test_batches_and_threads_are_bit_identical(otter_hull):
    import numba

    before = numba.get_num_threads()
    try:
        runs = [_full(seed=s) for s in (1, 2, 3)]
        one, two = simulate_many(runs, threads=1), simulate_many(runs, threads=2)
    finally:
        numba.set_num_threads(before)
    for sc, a, b in zip(runs, one, two):
        assert same_metrics(a, b)
        assert same_metrics(a, ut.simulate(sc).metrics)


def test_calm_environment_is_the_calm_water_path():
    """An [environment] that sets nothing (or sea state 0) runs exactly the loop without one."""
    plain = ut.load_scenario(scenario_dict("ellipse", "pd", t_end=2.0))
    for table in ({}, {"seed": 3, "sea_state": 0}, {"current": {"speed": 0.0}, "wind": {"speed": 0.0}}):
        sc = plain.updated({"environment": table})
        assert not sc.environment.enabled
        a, b = ut.simulate(plain), ut.simulate(sc)
        assert a.columns.keys() == b.columns.keys()
        for name in a.columns:
            assert np.array_equal(a[name], b[name]), name


def test_current_noise_is_the_project_generator():
    """The current's normals are usvtrack.rng's Philox4x64 block (n, process, 0, 0) under the key
    (seed, environment stream)."""
    from usvtrack import rng

    u = np.uint64
    seed = 5 + (1 << 32)
    z = rng.normals4(u(123), u(1), u(0), u(0), u(seed), u(rng.STREAMS["environment"]))
    assert noise.normal_pair(5.0, 1.0, 1, 123) == (z[0], z[1])
    assert noise.normal_pair(5.0, 1.0, 1, 124) != (z[0], z[1])


# -- presets and Froude scaling --------------------------------------------------------------------


def test_sea_state_on_the_model_is_froude_scaled(otter_hull):
    """Sea state 4 (Hs 1.875 m, Tp 8.8 s, wind 19 kn at 19.5 m) for the full-scale ship on a 1:70 model."""
    sc = scenario({"sea_state": 4, "scale": 70.0})
    r = sc.environment.resolved(1e-3)
    assert r.waves == ("pierson_moskowitz", 1.875, 8.8)
    assert r.wind_speed == pytest.approx(19 * 0.514444 * (10 / 19.5) ** (1 / 7), rel=1e-12)
    omega, amp, _, _ = sc.environment.components()
    full = ut.load_scenario(scenario_dict("constant", "open_loop", environment={"sea_state": 4})).environment
    omega_f, amp_f, _, _ = full.components()
    np.testing.assert_allclose(omega, omega_f * math.sqrt(70.0), rtol=1e-14)
    np.testing.assert_allclose(amp, amp_f / 70.0, rtol=1e-14)
    assert r.T_s == pytest.approx(0.010)                         # Tp/100 = 8.8 / sqrt(70) / 100 -> 10 steps
    target = sc.environment.target_spectrum()
    w = np.linspace(0.5, 20, 200_001)
    assert 4 * math.sqrt(np.trapezoid(target(w), w)) == pytest.approx(1.875 / 70, rel=0.01)


def test_current_is_froude_scaled():
    sc = scenario({"scale": 49.0, "current": {"speed": 0.7}}, t_end=0.02)
    assert ut.simulate(sc)["current_u"][0] == pytest.approx(0.1, rel=1e-14)


# -- bad input -------------------------------------------------------------------------------------

WAVES = {"spectrum": "jonswap", "Hs": 0.05, "Tp": 1.2}


@pytest.mark.parametrize("change,words", [
    ({"Hs": 0.0}, ["environment.waves.Hs = 0", "> 0"]),
    ({"Hs": -0.1}, ["environment.waves.Hs = -0.1", "> 0"]),
    ({"Tp": 0.5}, ["environment.waves.Tp = 0.5", "3.6 sqrt(Hs) = 0.805", "DNV-RP-C205"]),
    ({"gamma": 0.9}, ["environment.waves.gamma = 0.9", ">= 1"]),
    ({"direction": math.nan}, ["environment.waves.direction = nan", "finite"]),
    ({"direction": math.inf}, ["environment.waves.direction = inf", "finite"]),
    ({"spectrum": "bretschneider"}, ["environment.waves.spectrum = 'bretschneider'", "'jonswap'",
                                     "'pierson_moskowitz'"]),
])
def test_bad_wave_input_is_one_line(change, words):
    with pytest.raises(ConfigError) as err:
        scenario({"waves": WAVES | change})
    text = str(err.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


@pytest.mark.parametrize("table,words", [
    ({"waves": {"spectrum": "jonswap"}}, ["environment.waves.Hs = 'auto'", "sea_state"]),
    ({"sea_state": 7}, ["environment.sea_state = 7", "<= 6"]),
    ({"current": {"direction": math.nan}}, ["environment.current.direction = nan", "finite"]),
    ({"wind": {"direction": -math.inf}}, ["environment.wind.direction = -inf", "finite"]),
    ({"current": {"speed": 0.5, "variation": "gauss_markov", "speed_max": 0.3}},
     ["environment.current.speed = 0.5", "speed_max"]),
    ({"sample_time": 0.0015, "current": {"speed": 0.1}},
     ["environment.sample_time = 0.0015", "multiple of simulation.dt"]),
])
def test_bad_environment_input_is_one_line(table, words):
    with pytest.raises(ConfigError) as err:
        s = scenario(table, dt=1e-3, t_end=0.01)
        ut.simulate(s)
    text = str(err.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


@pytest.mark.parametrize("key,value", [("Hs", "-1.0"), ("Tp", "0.3"), ("gamma", "0.5"), ("direction", "nan"),
                                       ("spectrum", '"wallops"')])
def test_cli_rejects_bad_waves(tmp_path, capsys, key, value):
    table = {"spectrum": '"jonswap"', "Hs": "0.05", "Tp": "1.2"} | {key: value}
    path = tmp_path / "bad.toml"
    path.write_text('[reference]\nkind = "line"\n[controller]\nkind = "pd"\n[simulation]\nt_end = 0.01\n'
                    "[environment.waves]\n" + "".join(f"{k} = {v}\n" for k, v in table.items()),
                    encoding="utf-8")
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and f"environment.waves.{key}" in err
    assert not out.exists()


def test_environment_figure_is_written(tmp_path, otter_hull):
    from usvtrack import plots

    res = ut.simulate(scenario(FULL, t_end=5.0, dt=1e-2))
    paths = plots.run_figures(res, tmp_path)
    assert tmp_path / "environment.png" in paths
    assert (tmp_path / "environment.png").stat().st_size > 10_000


def test_environment_figure_columns_have_their_own_row_gaps(otter_hull):
    """The spectrum's axis labels need room below the elevation panel on the right only: the left
    column's three time panels are tightly stacked, and no panel overlaps another."""
    from matplotlib.transforms import Bbox

    from usvtrack import plots

    res = ut.simulate(scenario(FULL, t_end=5.0, dt=1e-2))
    fig = plots.finalize(plots.environment_figure(res))
    A = fig._usvtrack_layout.axes
    H = fig.get_size_inches()[1] * fig.dpi
    boxes = [[A[i, j].get_position() for i in range(3)] for j in range(2)]
    gaps = [[(col[i].y0 - col[i + 1].y1) * H for i in range(2)] for col in boxes]
    pad = plots._PAD * fig.dpi
    assert max(gaps[0]) < 3 * pad                         # left: tightly stacked (no x labels between)
    assert gaps[1][1] > max(gaps[0]) + 3 * pad            # right: room for the t axis above the spectrum
    renderer = fig.canvas.get_renderer()
    tight = [ax.get_tightbbox(renderer) for ax in A.flat]
    for a in range(len(tight)):
        for b in range(a + 1, len(tight)):
            both = Bbox.intersection(tight[a], tight[b])
            assert both is None or both.height < 1.0 or both.width < 1.0


def test_sea_state_sweep_is_valid(otter_hull):
    """scenarios/sweeps/sea_states.toml: 20 samples x 8 controllers x 7 sea states, every run a
    valid scenario; the condition axis raises the sea state, the samples differ in seed and initial
    state, and every controller and sea state of one sample share its seeds (paired)."""
    from conftest import ROOT
    from usvtrack.sweep.spec import load_sweep

    spec = load_sweep(ROOT / "scenarios" / "sweeps" / "sea_states.toml")
    per_sample = 8 * 7
    assert len(spec.runs) == 20 * per_sample
    assert {v.name.split(" | ")[0] for v in spec.variants} == {
        "PD", "PID", "ISMC", "FITSMC", "FTC-FTTCS", "PTC-FTTCS implicit", "backstepping",
        "super-twisting"}
    hs = []
    for run in spec.runs[:per_sample]:                           # sample 0: every variant and sea state
        sc = spec.scenario(run)
        r = sc.environment.resolved(sc.simulation.dt)
        hs.append(0.0 if r.waves is None else r.waves[1])
        assert sc.environment.enabled
        assert run.values["environment.seed"] == spec.runs[0].values["environment.seed"]
    assert sorted(set(hs)) == [0.0, 0.05, 0.3, 0.875, 1.875, 3.25, 5.0]
    seeds = {spec.scenario(run).environment.seed for run in spec.runs[::per_sample]}
    assert len(seeds) == 20


def test_environment_runs_as_plain_python(otter_hull):
    """NUMBA_DISABLE_JIT=1: the environment's kernels run as Python and give the compiled run."""
    import json
    import os
    import subprocess

    from conftest import ROOT

    data = scenario_dict("ellipse", "pd", t_end=0.05, dt=1e-3, log_every=1, environment=FULL)
    child = ("import json, sys\nimport usvtrack as ut\nfrom usvtrack import _jit\n"
             "from usvtrack.vessels import Geometry\nfrom usvtrack.vessels.cybership2 import Cybership2\n"
             f"g = Geometry(**{OTTER.__dict__!r})\nCybership2.geometry = lambda self: g\n"
             "res = ut.simulate(ut.load_scenario(json.loads(sys.argv[1])))\n"
             "json.dump({'disabled': _jit.DISABLED, 'columns': {k: v.tolist() for k, v in res.columns.items()}}, sys.stdout)\n")
    proc = subprocess.run([sys.executable, "-c", child, json.dumps(data)], capture_output=True, text=True,
                          env=dict(os.environ, NUMBA_DISABLE_JIT="1"), cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["disabled"] is True
    compiled = ut.simulate(ut.load_scenario(data))
    for name in ("wave_elevation", "wave_X", "wave_N", "wind_X", "wind_speed", "current_u", "x", "psi"):
        np.testing.assert_allclose(out["columns"][name], compiled[name], rtol=1e-12, atol=1e-14, err_msg=name)
