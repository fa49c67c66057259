"""The Otter USV (docs/vessels.md V1–V17): hand-derived values, model properties, the published
model (MSS otter.m run in GNU Octave, tests/data/otter_reference.json), and every controller on it."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import brentq, fsolve

from conftest import ROOT, TESTS, run, scenario_dict
from usvtrack import ConfigError, load_scenario
from usvtrack._jit import python
from usvtrack.model import C_HAT, accelerations, cd_apply
from usvtrack.vessels import VESSELS, Cybership2, Otter
from usvtrack.vessels.otter import A11, DR, HOERNER_B_2T, HOERNER_CD, KCF, hoerner, hydro, matrices

G, RHO = 9.81, 1025.0
REFERENCE = json.loads((TESTS / "data" / "otter_reference.json").read_text())

#: Envelope of the Otter: |u| <= 3.5 m/s (U_max = 3.09 m/s), |v| <= 1.5 m/s, |r| <= 1.5 rad/s.
velocity = st.tuples(st.floats(-3.5, 3.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
payload = st.tuples(st.floats(0.0, 45.0), st.floats(-0.6, 0.6), st.floats(-0.4, 0.4))


def otter_mp(payload_mass=25.0, x_p=0.05, y_p=0.0, **options) -> np.ndarray:
    return Otter(payload_mass=payload_mass, payload_position=(x_p, y_p, -0.35), **options).pack()


def c_and_d(nu, mp) -> tuple[np.ndarray, np.ndarray]:
    out = np.zeros(18)
    matrices(*nu, mp, out)
    return out[:9].reshape(3, 3), out[9:].reshape(3, 3)


# -- mass matrix, by hand from docs/vessels.md V2-V6 ---------------------------------------------


def test_mass_matrix_by_hand():
    # V2: m_t = 55 + 25 = 80 kg; x_g = (55*0.2 + 25*0.05)/80 = 0.153125 m, y_g = 0
    # V3: hull 0.2 - 0.153125 = 0.046875 m ahead of the CG, payload 0.05 - 0.153125 = -0.103125 m
    Ig_zz = 55 * 0.5 ** 2 + 55 * 0.046875 ** 2 + 25 * 0.103125 ** 2
    assert Ig_zz == pytest.approx(14.13671875, abs=1e-14)
    Iz = Ig_zz + 80 * 0.153125 ** 2                     # V4
    assert Iz == pytest.approx(55 * 0.04 + 13.75 + 25 * 0.05 ** 2, abs=1e-13)   # about the CO
    Xudot = -2.7 * RHO * (55 / RHO) ** (5 / 3) / 2.0 ** 2   # V5, Söding
    assert Xudot == pytest.approx(-5.281521, abs=1e-6)
    expected = np.array([[80 - Xudot, 0.0, 0.0],
                         [0.0, 80 + 1.5 * 55, 80 * 0.153125],
                         [0.0, 80 * 0.153125, Iz + 1.7 * Ig_zz]])
    M = Otter().mass_matrix()
    np.testing.assert_allclose(M, expected, rtol=1e-15, atol=1e-13)
    np.testing.assert_allclose(M, [[85.281521, 0, 0], [0, 162.5, 12.25], [0, 12.25, 40.044921875]],
                               atol=1e-6)
    # without payload: x_g = 0.2, I_z = 55 (0.25 + 0.04)
    np.testing.assert_allclose(Otter(payload_mass=0.0).mass_matrix(),
                               [[55 - Xudot, 0, 0], [0, 137.5, 11.0], [0, 11.0, 15.95 + 1.7 * 13.75]],
                               rtol=1e-14, atol=1e-13)
    # the packed M^-1 is the inverse
    mp = Otter().pack()
    np.testing.assert_allclose(mp[9:18].reshape(3, 3) @ M, np.eye(3), atol=1e-14)


@given(p=payload)
def test_mass_matrix_symmetric_positive_definite(p):
    M = Otter(payload_mass=p[0], payload_position=(p[1], p[2], -0.2)).mass_matrix()
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 30.0            # kg (smallest ~ M33 - M23^2/M22)
    assert M[0, 2] == pytest.approx(-p[0] * p[2], abs=1e-12)      # -m_t y_g = -m_p y_p


# -- C skew-symmetric, D dissipative, hydro = C nu + D nu -----------------------------------------


@given(nu=velocity, p=payload)
def test_coriolis_skew_and_damping_dissipative(nu, p):
    nu = np.array(nu)
    mp = otter_mp(*p)
    C, D = c_and_d(nu, mp)
    np.testing.assert_array_equal(C, -C.T)
    np.testing.assert_array_equal(D, D.T)
    # V16: D >= D_L(0) = diag(-Xu, -Yv, -Nr) > 0, whose smallest entry is -N_r >= 39.3 kg m²/s
    assert float(nu @ D @ nu) >= 39.3 * float(nu @ nu) * (1 - 1e-12)
    assert np.linalg.eigvalsh(D).min() > 39.3
    # the work of the hydrodynamic forces is the damping's alone (C does no work)
    work = float(nu @ np.array(hydro(*nu, mp)))
    assert work == pytest.approx(float(nu @ D @ nu), rel=1e-12, abs=1e-12)


@given(nu=velocity, p=payload, munk=st.sampled_from(["keep", "cancel"]))
def test_hydro_equals_matrices_product(nu, p, munk):
    mp = otter_mp(*p, munk_moment=munk)
    C, D = c_and_d(nu, mp)
    h = np.array(hydro(*nu, mp))
    np.testing.assert_allclose(h, C @ nu + D @ nu, rtol=1e-13, atol=1e-12)
    # bit-identical to the loop's product with the matrices of a control instant
    out = np.zeros(18)
    matrices(*nu, mp, out)
    mp[C_HAT:C_HAT + 18] = out
    assert tuple(python(cd_apply)(mp, *nu)) == tuple(h)


def test_hydro_by_hand():
    """Pure surge, sway and yaw at the defaults, from V10-V15 by hand."""
    mp = Otter().pack()
    T = 80 / RHO / (2 * 0.4 * 0.25 * 2.0)                       # V12: 0.195122 m
    ratio = 0.25 / (2 * T)                                      # 0.640625, between two table rows
    Cd = 1.08356 + (ratio - 0.558473) / (0.646401 - 0.558473) * (0.998631 - 1.08356)
    assert hoerner(ratio) == pytest.approx(Cd, rel=1e-14)
    k = 0.5 * RHO * T * Cd * 0.1                                # V15, dx = L/20
    Xu = -24.4 * G / (6 * 0.5144)
    # surge: linear only
    assert hydro(1.5, 0.0, 0.0, mp) == pytest.approx((-Xu * 1.5, 0.0, 0.0), rel=1e-14, abs=1e-14)
    # sway: linear + cross-flow over the 21 strip points (21 dx = 1.05 L); 5 % above the integral
    v = -0.7
    assert hydro(0.0, v, 0.0, mp)[1] == pytest.approx(162.5 * v + 21 * k * abs(v) * v, rel=1e-13)
    # yaw: -m x_g r^2 in surge; N = -N_r (1 + 10|r|) r + k r|r| sum |x_i|^3, sum = 2 * 3.025
    r = 0.4
    X, Y, N = hydro(0.0, 0.0, r, mp)
    assert X == pytest.approx(-80 * 0.153125 * r * r, rel=1e-14)
    assert Y == pytest.approx(0.0, abs=1e-13)
    assert N == pytest.approx(40.044921875 * (1 + 10 * r) * r + k * r * r * 6.05, rel=1e-13)
    # Munk moment (V8): N = (a22 - a11) u v at r = 0, minus the (odd-in-v) cross-flow yaw term 0
    u, v = 1.2, 0.3
    a11, a22 = 5.281521009576, 82.5
    N_keep = hydro(u, v, 0.0, mp)[2]
    N_cancel = hydro(u, v, 0.0, otter_mp(munk_moment="cancel"))[2]
    assert N_keep - N_cancel == pytest.approx((a22 - a11) * u * v, rel=1e-10)
    assert N_cancel == pytest.approx(80 * 0.153125 * 0.0 + 0.0, abs=1e-12)   # symmetric strips


def test_hoerner_table_ends():
    assert hoerner(HOERNER_B_2T[0]) == HOERNER_CD[0]
    assert hoerner(10.0) == HOERNER_CD[-1] == 0.559315
    assert hoerner(1.0) == pytest.approx(0.828415 + (1.0 - 0.988002) / (1.30807 - 0.988002)
                                         * (0.759941 - 0.828415), rel=1e-14)


# -- the published model: MSS otter.m run in GNU Octave ------------------------------------------


def _mss_cases():
    cols = REFERENCE["input_columns"]
    for i, row in enumerate(REFERENCE["inputs"]):
        yield i, dict(zip(cols, row))


@pytest.mark.parametrize("i,case", list(_mss_cases()), ids=lambda v: str(v) if isinstance(v, int) else "")
def test_against_mss_otter(i, case):
    """M (surge, sway, yaw block), the hydrodynamic forces at nu_r and the 3-DOF nu_dot of otter.m
    (tests/data/README.md), to 1e-10 relative to the largest entry. Measured: 1e-14."""
    vessel = Otter(payload_mass=case["payload_mass"],
                   payload_position=(case["x_p"], case["y_p"], case["z_p"]))
    M = vessel.mass_matrix()
    np.testing.assert_allclose(M.ravel(), REFERENCE["M3"][i], rtol=0, atol=1e-10 * 162.5)
    mp = vessel.pack()
    u, v, r, psi = case["u"], case["v"], case["r"], case["psi"]
    u_c = case["V_c"] * math.cos(case["beta_c"] - psi)          # body-frame current, as otter.m
    v_c = case["V_c"] * math.sin(case["beta_c"] - psi)
    n = np.array(hydro(u - u_c, v - v_c, r, mp))
    force = np.array(REFERENCE["force3"][i])                    # tau - hydro with tau = 0
    np.testing.assert_allclose(-n, force, rtol=0, atol=1e-10 * max(1.0, np.abs(force).max()))
    # the plant derivative as the loop forms it: M^-1 (tau - hydro(nu_r)) + d(nu_c)/dt (V1)
    x = np.array([0.0, 0.0, psi, u, v, r])
    dx = np.zeros(6)
    accelerations(x, np.zeros(3), *n, mp, dx)
    nu_dot = dx[3:] + np.array([r * v_c, -r * u_c, 0.0])
    expected = np.array(REFERENCE["nu_dot_3dof"][i])
    np.testing.assert_allclose(nu_dot, expected, rtol=0, atol=1e-10 * max(1.0, np.abs(expected).max()))


def test_against_python_vehicle_simulator_with_its_coefficients():
    """PythonVehicleSimulator's older otter.py (tests/data/README.md) differs from MSS in X_udot,
    the payload inertia, rho and the Hoerner table (docs/vessels.md, version choice); with those
    four coefficients put into mp our kernel gives its forces to 1e-10 (measured 1e-15)."""
    pvs = REFERENCE["pvs"]
    k = pvs["coefficients"]
    # its M: X_udot = -0.1 m, and I_g about the CO (lever arms x_g = 0.153125, x_p = 0.05) moved
    # to the CO once more by H(r_g)
    Ig_zz = 55 * 0.25 + 55 * 0.153125 ** 2 + 25 * 0.05 ** 2
    np.testing.assert_allclose(pvs["M3"], [[80 + 5.5, 0, 0], [0, 162.5, 12.25],
                                           [0, 12.25, Ig_zz + 80 * 0.153125 ** 2 + 1.7 * Ig_zz]],
                               rtol=1e-14, atol=1e-13)
    assert k["a11"] == 5.5 and k["rho"] == 1026.0
    assert k["N_r"] == pytest.approx(-pvs["M3"][2][2], rel=1e-15)          # T_yaw = 1 s
    mp = Otter().pack()
    theirs = mp.copy()
    theirs[A11], theirs[DR] = k["a11"], -k["N_r"]
    theirs[KCF] = 0.5 * k["rho"] * k["draft"] * k["Cd_2D"] * 2.0 / 20
    diff_as_is = 0.0
    for (u, v, r, psi, V_c, beta_c), force in zip(pvs["inputs"], pvs["force3"]):
        u_c, v_c = V_c * math.cos(beta_c - psi), V_c * math.sin(beta_c - psi)
        scale = max(1.0, np.abs(force).max())
        np.testing.assert_allclose(-np.array(hydro(u - u_c, v - v_c, r, theirs)), force, rtol=0,
                                   atol=1e-10 * scale)
        diff_as_is = max(diff_as_is, np.abs(-np.array(hydro(u - u_c, v - v_c, r, mp)) - force).max() / scale)
    assert 1e-3 < diff_as_is < 0.1                          # measured 0.061 (yaw damping, +6.5 %)


def test_mss_reference_covers_the_envelope():
    X = np.array(REFERENCE["inputs"])
    assert len(X) == 100 and REFERENCE["source"]["commit"].startswith("736a3d1")
    assert X[:, 4].min() < 3 and X[:, 4].max() > 40          # payloads 0..45 kg
    assert X[:, 8].max() > 0.9                               # currents up to ~1 m/s
    assert np.abs(X[:, 2]).max() > 0.9 and X[:, 0].max() > 3.0


# -- steady surge speed (V17) ----------------------------------------------------------------------


@pytest.mark.parametrize("X", [100.0, -40.0])
def test_steady_surge_speed(X):
    """u_inf = X U_max / (24.4 g) (V17): by hand, by brentq on the kernel, and through the loop."""
    u_star = X * 6 * 0.5144 / (24.4 * G)
    mp = Otter().pack()
    assert brentq(lambda u: hydro(u, 0.0, 0.0, mp)[0] - X, -10, 10, xtol=1e-15) == \
        pytest.approx(u_star, abs=1e-13)
    if X == 100.0:
        assert u_star == pytest.approx(1.289417, abs=1e-6)
    # time constant M11 / -Xu = 1.10 s: 40 s are 36 time constants
    res = run({"vessel": {"model": "otter"}, "reference": {"kind": "constant"},
               "controller": {"kind": "open_loop", "tau": [X, 0.0, 0.0]},
               "simulation": {"t_end": 40.0, "dt": 0.01, "log_every": 100}})
    assert res.status == "ok"
    assert res["u"][-1] == pytest.approx(u_star, abs=1e-10)
    assert np.all(res["v"] == 0.0) and np.all(res["r"] == 0.0)
    assert res["x"][-1] - res["x"][-2] == pytest.approx(u_star, rel=1e-9)   # 1 s between rows


def test_equal_propellers_thrust_and_speed_by_hand():
    """The numbers docs/vessels.md gives for equal propeller speeds (otter.m's thrust law)."""
    k_pos = 0.02216 / 2
    n_max = math.sqrt(0.5 * 24.4 * G / k_pos)
    assert n_max == pytest.approx(103.93, abs=5e-3)
    assert n_max * 60 / (2 * math.pi) == pytest.approx(992.5, abs=0.5)     # "993 rpm"
    tau_x = 2 * k_pos * 80.0 ** 2
    assert tau_x == pytest.approx(141.824, abs=1e-9)
    mp = Otter().pack()
    u = brentq(lambda u: hydro(u, 0.0, 0.0, mp)[0] - tau_x, 0, 10, xtol=1e-15)
    assert u == pytest.approx(1.828703, abs=1e-6)
    assert brentq(lambda u: hydro(u, 0.0, 0.0, mp)[0] - 2 * k_pos * n_max ** 2, 0, 10,
                  xtol=1e-15) == pytest.approx(6 * 0.5144, rel=1e-12)


def _propellers(n1, n2):
    """(tau_X, 0, tau_N) of otter.m's two propellers at shaft speeds n1, n2 > 0 (rad/s)."""
    t1, t2 = 0.02216 / 2 * n1 * n1, 0.02216 / 2 * n2 * n2
    return [t1 + t2, 0.0, 0.395 * (t1 - t2)]


@pytest.mark.parametrize("row", REFERENCE["steady_6dof"]["rows"], ids=lambda r: f"{r[0]:g}-{r[1]:g}")
def test_steady_state_matches_6dof_otter(row):
    """The 3-DOF loop at otter.m's propeller forces reaches the steady (u, v, r) of the 6-DOF
    otter.m (RK4 in Octave, 100 s): straight running exactly (6e-15), turning to 1e-4 (measured
    5e-6 and 4e-5: the 6-DOF boat heels and trims, so p = -r sin(theta) and q != 0)."""
    n1, n2, u6, v6, _, _, _, r6 = row[:8]
    res = run({"vessel": {"model": "otter"}, "reference": {"kind": "constant"},
               "controller": {"kind": "open_loop", "tau": _propellers(n1, n2)},
               "simulation": {"t_end": 100.0, "dt": 0.01, "log_every": 1000}})
    nu = np.array([res["u"][-1], res["v"][-1], res["r"][-1]])
    assert np.abs(nu - [res["u"][-2], res["v"][-2], res["r"][-2]]).max() < 1e-12   # steady
    six = np.array([u6, v6, r6])
    tol = 1e-13 if n1 == n2 else 1e-4
    np.testing.assert_allclose(nu, six, rtol=0, atol=tol * np.abs(six).max())


def _linear_sway_yaw(u0, mp):
    """A = -M^-1 dhydro/dnu at (u0, 0, 0), sway-yaw block (the cross-flow term is quadratic)."""
    h = 1e-7
    J = np.column_stack([(np.array(hydro(u0 + h * e[0], h * e[1], h * e[2], mp))
                          - np.array(hydro(u0 - h * e[0], -h * e[1], -h * e[2], mp))) / (2 * h)
                         for e in np.eye(3)])
    Minv = mp[9:18].reshape(3, 3)
    return -(Minv @ J)[1:, 1:]


def test_straight_running_is_course_unstable_above_1_16_m_s():
    """With the Munk moment otter.m's Otter is course-unstable in straight running above
    u = 1.157 m/s (default payload): det of the linear sway-yaw damping+Coriolis matrix
    [[-Y_v, (m_t + a11) u], [(a22 - a11) u, -N_r + m_t x_g u]] changes sign. Cancelling the Munk
    moment makes it stable up to U_max (docs/vessels.md)."""
    c = Otter().coefficients()
    a11, a22, m, xg = -c["Xudot"], -c["Yvdot"], c["m"], c["xg"]
    det = lambda u: -c["Yv"] * (-c["Nr"] + m * xg * u) - (m + a11) * u * (a22 - a11) * u  # noqa: E731
    u_crit = brentq(det, 0.1, 3.0, xtol=1e-14)
    assert u_crit == pytest.approx(1.1566, abs=1e-4)
    mp = Otter().pack()
    assert np.linalg.eigvals(_linear_sway_yaw(0.9 * u_crit, mp)).real.max() < 0
    assert np.linalg.eigvals(_linear_sway_yaw(1.1 * u_crit, mp)).real.max() > 0
    calm = Otter(munk_moment="cancel").pack()
    for u0 in np.linspace(0.1, 6 * 0.5144, 12):
        assert np.linalg.eigvals(_linear_sway_yaw(u0, calm)).real.max() < 0
    # a second, turning equilibrium under equal thrust (the straight one is a saddle above u_crit)
    tau = _propellers(80.0, 80.0)
    nu = fsolve(lambda x: np.array(hydro(*x, mp)) - tau, [1.8, -0.08, 0.1], xtol=1e-13)
    np.testing.assert_allclose(hydro(*nu, mp), tau, atol=1e-9)
    assert nu[2] == pytest.approx(0.0992, abs=1e-3) and nu[0] == pytest.approx(1.8134, abs=1e-3)


# -- options, geometry --------------------------------------------------------------------------


def test_options_reach_the_model():
    base = Otter().coefficients()
    assert Otter(max_speed=2.0).coefficients()["Xu"] == pytest.approx(-24.4 * G / 2.0)
    assert Otter(T_sway=2.0).coefficients()["Yv"] == pytest.approx(base["Yv"] / 2)
    assert Otter(T_yaw=0.5).coefficients()["Nr"] == pytest.approx(base["Nr"] * 2)
    heavy = Otter(payload_mass=45.0)
    assert heavy.coefficients()["draft"] > base["draft"]
    # y_p shifts the CG off the centreline: M13 = -m_t y_g
    M = Otter(payload_position=(0.0, 0.2, 0.0)).mass_matrix()
    assert M[0, 2] == M[2, 0] == pytest.approx(-25 * 0.2)
    # and a scenario file selects it
    sc = load_scenario(scenario_dict(vessel={"model": "otter", "payload_mass": 10.0}))
    assert isinstance(sc.vessel, Otter) and sc.vessel.payload_mass == 10.0


@pytest.mark.parametrize("table, field", [
    ({"payload_mass": 50.0}, "vessel.payload_mass"),
    ({"payload_mass": -1.0}, "vessel.payload_mass"),
    ({"T_yaw": 0.0}, "vessel.T_yaw"),
    ({"munk_moment": "off"}, "vessel.munk_moment"),
    ({"params": "skjetne"}, "vessel.params"),
])
def test_bad_otter_options_name_the_field(table, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(scenario_dict(vessel={"model": "otter", **table}))


def test_geometry():
    otter = Otter().geometry()
    assert (otter.length, otter.beam, otter.mass) == (2.0, 1.08, 80.0)
    assert otter.draft == pytest.approx(0.195, abs=5e-4)                  # otter.m: 19.5 cm
    assert Otter(payload_mass=0.0).geometry().draft == pytest.approx(0.134, abs=5e-4)   # 13.4 cm
    assert otter.hulls == ((-0.395, 0.25), (0.395, 0.25))
    assert otter.lateral_area == pytest.approx(2.0 * (0.36 - otter.draft) + 1.1 * 0.23 + 0.07)
    assert otter.frontal_area == pytest.approx(0.5 * (0.36 - otter.draft) + 0.58 * 0.23 + 0.10)
    assert 0.5 < otter.lateral_area < 0.8 and 0.25 < otter.frontal_area < 0.4
    cs2 = Cybership2().geometry()
    assert (cs2.length, cs2.beam, cs2.mass) == (1.255, 0.29, 23.8)
    # G4: displacement in fresh water with C_B = 0.650 on L_pp = 82.8/88.015 L_oa
    assert cs2.draft == pytest.approx(0.0238 / (0.650 * 82.8 / 88.015 * 1.255 * 0.29), rel=1e-3)
    assert cs2.lateral_area == pytest.approx(0.13, abs=0.005)
    assert cs2.frontal_area == pytest.approx(0.045, abs=0.002)
    assert cs2.hulls == ((0.0, 0.29),)
    for kind in VESSELS:
        g = VESSELS.get(kind)().geometry()
        assert g.frontal_area < g.lateral_area < g.length * g.beam


# -- every controller tracks on the Otter (ideal actuators) ---------------------------------------

#: (controller, observer, bound on max|e_i| over the last 5 s of 20 s; measured on the ellipse
#: from e(0) = (0.1, 0.1, 0.05): 3.0e-5, 2.9e-3, 3.7e-5, 3.8e-5, 9.5e-9). The laws are tuned for
#: Cybership II but act through the model terms of mp, so they cancel the Otter's as well; ISMC
#: converges slowly here as on Cybership II.
TRACKING = [
    ("pd", "none", 1e-4),
    ("ismc", "none", 5e-3),
    ("fitsmc", "none", 1e-4),
    ("ftc_fttcs", "none", 1e-4),
    ("ptc_fttcs", "ptc_smo", 1e-7),
]


@pytest.mark.parametrize("controller, observer, bound", TRACKING, ids=[t[0] for t in TRACKING])
def test_controllers_track_on_the_otter(controller, observer, bound):
    data = scenario_dict("ellipse", controller, observer=observer, t_end=20.0, dt=1e-3,
                         log_every=10, eta0=(0.1, 2.1, 2.05), vessel={"model": "otter"})
    res = run(data)
    assert res.status == "ok"
    e = np.abs(res.array("e_x", "e_y", "e_psi"))
    assert e[0].max() == pytest.approx(0.1)                     # it starts off the reference
    late = e[res.t >= 15.0].max()
    assert late < bound, (controller, late)
    # the same law on Cybership II gives a different tau: the model terms are the Otter's
    cs2 = run({**data, "vessel": {"model": "cybership2"}})
    assert abs(res.metrics["peak_tau"]["u"] - cs2.metrics["peak_tau"]["u"]) > 1e-3 * abs(
        cs2.metrics["peak_tau"]["u"])


# -- NUMBA_DISABLE_JIT=1 -----------------------------------------------------------------------

CHILD = textwrap.dedent("""
    import json, sys
    import usvtrack as ut
    from usvtrack import _jit
    res = ut.simulate(ut.load_scenario(json.loads(sys.argv[1])))
    json.dump({"disabled": _jit.DISABLED, "u": res["u"].tolist(), "r": res["r"].tolist(),
               "tau_v": res["tau_v"].tolist()}, sys.stdout)
""")


def test_otter_runs_interpreted():
    """The Otter's kernels as plain Python give the compiled run (PTC-FTTCS + PTC-SMO, 100 steps)."""
    data = scenario_dict("ellipse", "ptc_fttcs", t_end=0.01, dt=1e-4, eta0=(0.1, 2.1, 2.05),
                         nu0=(0.5, 0.1, -0.2), vessel={"model": "otter"})
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(data)], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    interpreted = json.loads(proc.stdout)
    assert interpreted["disabled"] is True
    compiled = run(data)
    for name in ("u", "r", "tau_v"):
        np.testing.assert_allclose(interpreted[name], compiled[name], rtol=1e-12, atol=1e-12)
