"""Cybership II model (SPEC §2): mass matrix, skew-symmetry of C, passivity, kernels vs the naive model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import naive
from conftest import run, scenario_dict
from usvtrack import ConfigError, load_scenario
from usvtrack.model import accelerations, disturb, lumped_disturbance
from usvtrack.vessels.cybership2 import COEFFICIENTS, PARAMETER_SETS, Cybership2, coriolis_damping


def plant_rhs(x, tau, d, mp, dx):
    """The plant derivative as the loop computes it (no current): E4, E5, E10."""
    accelerations(x, tau, *coriolis_damping(x[3], x[4], x[5], mp), mp, dx)
    disturb(x[2], d, dx)

#: Physically meaningful envelope for the 1.255 m model ship: |u| <= 2 m/s, |v| <= 1 m/s,
#: |r| <= 1 rad/s.
#:
#: Where D stops being dissipative (searched numerically on circles |(v, r)| = 1e-6 ... 1e4 with
#: 20001 directions each; u decouples, d11(u) u^2 >= 0.7225 u^2 for every u):
#: * paper_table2: nowhere. nu^T D(nu) nu / |(v, r)|^2 >= 0.850 for all (v, r) searched (minimum
#:   at nu -> 0, direction ~ sway); the cubic terms only add (their minimum over directions is
#:   positive), so D is dissipative on the whole state space, not just on the envelope.
#: * skjetne: NOT dissipative near nu = 0: with Y_r = -7.25, N_v = 0.0313 the linear part has
#:   nu^T D nu < 0 in a sway-yaw cone for |(v, r)| < ~0.35 (min ratio -2.25 at nu -> 0).
#: * paper_literal_signs: Y_v > 0, Y_|v|v > 0: negative sway damping for any small v.
U_MAX, V_MAX, R_MAX = 2.0, 1.0, 1.0

DAMPING = ("Xu", "Xuu", "Xuuu", "Yv", "Yvv", "Yrv", "Yr", "Yvr", "Yrr",
           "Nv", "Nvv", "Nrv", "Nr", "Nvr", "Nrr")

velocity = st.tuples(st.floats(-U_MAX, U_MAX), st.floats(-V_MAX, V_MAX), st.floats(-R_MAX, R_MAX))
finite = st.floats(-50.0, 50.0)


def mp_of(**options) -> np.ndarray:
    return Cybership2(**options).pack()


# -- mass matrix ------------------------------------------------------------------------------


@pytest.mark.parametrize("params", [p for p in PARAMETER_SETS if p != "paper_literal_signs"])
def test_mass_matrix_symmetric_positive_definite(params):
    M = Cybership2(params=params).mass_matrix()
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 1.0          # kg; smallest is ~ m33 = 2.76
    assert M[0, 1] == M[0, 2] == M[1, 0] == M[2, 0] == 0.0


def test_derived_mass_values_paper_table2():
    M = Cybership2().mass_matrix()
    assert M[0, 0] == pytest.approx(25.8, abs=1e-12)
    assert M[1, 1] == pytest.approx(33.8, abs=1e-12)
    assert M[1, 2] == pytest.approx(1.0948, abs=1e-12)
    assert M[2, 1] == pytest.approx(1.0948, abs=1e-12)
    assert M[2, 2] == pytest.approx(2.76, abs=1e-12)


def test_literal_signs_set():
    """Table 2 as printed: m11 = 21.8 (M stays positive definite), but sway damping is negative."""
    M = Cybership2(params="paper_literal_signs").mass_matrix()
    assert M[0, 0] == pytest.approx(21.8)
    mp = mp_of(params="paper_literal_signs")
    nu = np.array([0.0, 0.05, 0.0])
    assert float(nu @ np.array(coriolis_damping(*nu, mp))) < 0.0


@pytest.mark.parametrize("params", list(PARAMETER_SETS))
def test_parameter_sets_match_spec_table(params):
    """The package's parameter sets equal the values typed in from SPEC §2.2 (naive.PARAMS)."""
    assert set(PARAMETER_SETS[params]) == set(COEFFICIENTS)
    assert PARAMETER_SETS[params] == naive.PARAMS[params]
    np.testing.assert_allclose(Cybership2(params=params).mass_matrix(), naive.Model(params).M,
                               rtol=0, atol=1e-15)


# -- C(nu) skew-symmetric, D(nu) dissipative ----------------------------------------------------


@given(nu=st.tuples(finite, finite, finite))
def test_coriolis_does_no_work(nu):
    """nu^T C(nu) nu = 0: the kernel with every damping coefficient zeroed gives C(nu) nu alone."""
    nu = np.array(nu)
    mp = mp_of(overrides={k: 0.0 for k in DAMPING})
    c_nu = np.array(coriolis_damping(*nu, mp))
    scale = max(1.0, float(np.abs(nu).max())) ** 3 * 40.0
    assert abs(float(nu @ c_nu)) <= 1e-13 * scale
    C = naive.Model().C(nu)
    np.testing.assert_array_equal(C, -C.T)
    np.testing.assert_allclose(c_nu, C @ nu, rtol=1e-13, atol=1e-12)


@given(nu=velocity)
def test_damping_dissipative_in_envelope(nu):
    """nu^T D(nu) nu >= 0.72 |nu|^2 in the envelope (paper_table2); from the kernel, since
    nu^T (C + D) nu = nu^T D nu."""
    nu = np.array(nu)
    mp = mp_of()
    work = float(nu @ np.array(coriolis_damping(*nu, mp)))
    assert work >= 0.72 * float(nu @ nu) - 1e-12
    assert work == pytest.approx(float(nu @ naive.Model().D(nu) @ nu), rel=1e-12, abs=1e-14)


def test_damping_not_dissipative_for_skjetne_near_rest():
    """Documented in the envelope comment: the Skjetne set's linear damping is indefinite."""
    mp = mp_of(params="skjetne")
    nu = np.array([0.0, 0.0587, -0.0809]) * 0.1
    assert float(nu @ np.array(coriolis_damping(*nu, mp))) < 0.0


def test_open_loop_energy_never_increases():
    """tau = 0, d = 0: the kinetic energy 1/2 nu^T M nu is non-increasing step by step."""
    res = run(scenario_dict("constant", "open_loop", t_end=20.0, dt=1e-3, log_every=1,
                            eta0=(1.0, -2.0, 0.5), nu0=(1.5, -0.8, 0.9),
                            controller_options={"tau": [0.0, 0.0, 0.0]}))
    assert res.status == "ok"
    nu = res.array("u", "v", "r")
    M = Cybership2().mass_matrix()
    energy = 0.5 * np.einsum("ni,ij,nj->n", nu, M, nu)
    assert energy[0] == pytest.approx(naive.Model().energy([1.5, -0.8, 0.9]), rel=1e-15)
    increase = np.diff(energy)
    assert np.all(increase <= 1e-12 * energy[:-1])
    assert energy[-1] < 1e-2 * energy[0]           # and it is dissipated


# -- kernels against the naive model -------------------------------------------------------------


@given(x=st.tuples(finite, finite, st.floats(-10, 10), *(st.floats(-3, 3),) * 3),
       tau=st.tuples(*(st.floats(-1e3, 1e3),) * 3), d=st.tuples(*(st.floats(-200, 200),) * 3))
@pytest.mark.parametrize("params", list(PARAMETER_SETS))
def test_plant_kernel_matches_naive(params, x, tau, d):
    x, tau, d = np.array(x), np.array(tau), np.array(d)
    mp = mp_of(params=params)
    dx = np.zeros(6)
    plant_rhs(x, tau, d, mp, dx)
    deta, dnu = naive.Model(params).rhs(x[:3], x[3:], tau, d)
    np.testing.assert_allclose(dx[:3], deta, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(dx[3:], dnu, rtol=1e-11, atol=1e-10)
    # the lumped disturbance of E25 equals the closed form E43
    theta = np.zeros(3)
    lumped_disturbance(x, dx, tau, mp, theta)
    np.testing.assert_allclose(theta, naive.Model(params).lumped(x[:3], x[3:], tau, d),
                               rtol=1e-10, atol=1e-9)


# -- overrides -------------------------------------------------------------------------------------


def test_override_changes_the_model():
    base, changed = Cybership2(), Cybership2(overrides={"Xu": -2.0})
    assert changed.coefficients()["Xu"] == -2.0
    assert changed.coefficients()["Yv"] == base.coefficients()["Yv"]
    u = 0.3
    f0 = coriolis_damping(u, 0.0, 0.0, base.pack())[0]
    f1 = coriolis_damping(u, 0.0, 0.0, changed.pack())[0]
    assert f1 - f0 == pytest.approx((2.0 - 0.7225) * u, rel=1e-12)
    # and the simulation sees it: lower steady surge speed under the same thrust
    data = scenario_dict("constant", "open_loop", t_end=40.0, dt=1e-2, log_every=100,
                         controller_options={"tau": [2.0, 0.0, 0.0]})
    u_base = run(data)["u"][-1]
    u_changed = run({**data, "vessel": {"overrides": {"Xu": -2.0}}})["u"][-1]
    assert u_changed < u_base - 0.01
    # mass overrides reach M (and the packed M^-1)
    heavy = Cybership2(overrides={"m": 30.0})
    assert heavy.mass_matrix()[0, 0] == pytest.approx(32.0)
    np.testing.assert_allclose(heavy.pack()[9:18].reshape(3, 3) @ heavy.mass_matrix(), np.eye(3),
                               atol=1e-14)


@pytest.mark.parametrize("overrides", [{"Xudot": 30.0}, {"Xudot": 23.8}, {"Iz": -5.0},
                                       {"Yvdot": 40.0}])
def test_non_positive_definite_mass_rejected(overrides):
    with pytest.raises(ConfigError, match="positive definite"):
        Cybership2(overrides=overrides)
    with pytest.raises(ConfigError, match="vessel.overrides"):
        load_scenario(scenario_dict(vessel={"overrides": overrides}))


def test_unknown_override_name_rejected():
    with pytest.raises(ConfigError, match="did you mean 'Xuu'"):
        Cybership2(overrides={"Xuuv": 1.0})


def test_surge_decoupling_is_read_from_the_mass_matrix():
    """mp[DECOUPLED] is 1 where M (and so M^-1) has no surge-sway or surge-yaw entry: Cybership II
    and the Otter with its payload on the centre line; 0 for an Otter loaded off it (y_g != 0)."""
    from usvtrack.model import DECOUPLED
    from usvtrack.vessels.otter import Otter

    assert Cybership2().pack()[DECOUPLED] == 1.0
    assert Otter().pack()[DECOUPLED] == 1.0
    off = Otter(payload_position=(0.05, 0.2, -0.35))
    assert off.mass_matrix()[0, 2] != 0.0 and off.pack()[DECOUPLED] == 0.0


@given(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3), st.sampled_from([0.0, 0.2]))
def test_matvec_is_the_matrix_product_with_and_without_decoupling(v, y_payload):
    """Both paths of ``matvec`` give M v and M^-1 v (the decoupled one skips exact zeros only)."""
    from usvtrack._jit import python
    from usvtrack.model import DECOUPLED, MINV, M_, matvec
    from usvtrack.vessels.otter import Otter

    vessel = Otter(payload_position=(0.05, y_payload, -0.35))
    mp, M = vessel.pack(), vessel.mass_matrix()
    for off, A in ((M_, M), (MINV, np.linalg.inv(M))):
        got = np.array(python(matvec)(mp, off, *v))
        np.testing.assert_allclose(got, A @ np.array(v), rtol=1e-12, atol=1e-9)
        full = mp.copy()
        full[DECOUPLED] = 0.0            # the general path gives the same values
        assert np.array_equal(np.array(python(matvec)(full, off, *v)), got)
