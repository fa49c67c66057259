"""PTC-SMO: the paper's predefined-time sliding-mode disturbance observer (SPEC §5, E24–E29).

Design model x1 = eta, x2 = eta_dot, x2_dot = B tau + Θ (E24). States x2_hat (paper Δ1) and
theta_hat (paper Δ2); error e_o = x2 - x2_hat (E26). Tanh form (E28, the paper's (22), default)::

    x2_hat_dot    = B tau + theta_hat + alpha1 (|e|^{1/2} + alpha3² |e|^{3/2}) tanh(beta2' e)
    theta_hat_dot = alpha2 (beta1 tanh(beta2 e) + 4 alpha3² e + 3 alpha3² beta1 |e|^{3/2} tanh(beta2 e))

(third term "ured": 3 alpha3⁴ |e| e). Sign form (E27): tanh(beta2' e), beta1 tanh(beta2 e) -> sgn(e).
Gains alpha1 = 8 gamma, alpha2 = gamma, alpha3 = 6.9 gamma / ((gamma - k) T_d1) (E29), unless given.

``discretization = "implicit"`` makes the observer discrete-time, advanced once per control period
T by the implicit (backward) Euler step of E27/E28 with the measurement at the end of the period
(docs/implicit.md I9–I11): per axis one scalar monotone equation (I10) for the new error
e_o, solved in the compiled loop; in the sign form its Sign term gives an exact dead zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import entry, kernel, python
from ..config import AUTO, Auto, ConfigError, option
from ..implicit import solve_innovation
from ..model import apply_b, rot
from ..ops import sgn
from ..trig import tanh
from .base import OBSERVERS, Observer


#: Layout of ``op`` (:meth:`PTCSMO.pack`): the gains, the slopes, the switches (the third term,
#: the sign form, and whether the slope of x2_hat_dot is beta2's, so one tanh serves both terms).
OP_A1, OP_A2, OP_A3SQ, OP_BETA1, OP_BETA2, OP_SLOPE1, OP_URED, OP_SIGN, OP_SAME_SLOPE = range(9)


@kernel
def _axis(e, bt, theta_hat, op):
    """(x2_hat_dot, theta_hat_dot) for one axis (E27/E28)."""
    a1, a2, a3sq, beta1, beta2, slope1, ured, sign_form = (op[0], op[1], op[2], op[3], op[4], op[5],
                                                          op[6], op[7])
    ae = abs(e)
    rt = math.sqrt(ae)
    if sign_form != 0.0:               # E27
        s1 = sgn(e)
        s2 = s1
        g = 1.0
    else:                              # E28
        s2 = tanh(beta2 * e)
        s1 = s2 if op[OP_SAME_SLOPE] != 0.0 else tanh(slope1 * e)
        g = beta1
    dx2 = bt + theta_hat + a1 * (rt + a3sq * ae * rt) * s1
    if ured != 0.0:
        third = 3.0 * a3sq * a3sq * ae * e
    else:
        third = 3.0 * a3sq * g * ae * rt * s2
    return dx2, a2 * (g * s2 + 4.0 * a3sq * e + third)


@entry
def _obs(t, x, zo, tau, op, mp, dzo):
    psi = x[2]
    x1, x2, x3 = rot(psi, x[3], x[4], x[5])                     # x2 = eta_dot = R nu (E24)
    b1, b2, b3 = apply_b(psi, tau[0], tau[1], tau[2], mp)       # B tau (E12)
    p1, q1 = _axis(x1 - zo[0], b1, zo[3], op)                   # e_o = x2 - x2_hat (E26)
    p2, q2 = _axis(x2 - zo[1], b2, zo[4], op)
    p3, q3 = _axis(x3 - zo[2], b3, zo[5], op)
    dzo[0], dzo[1], dzo[2], dzo[3], dzo[4], dzo[5] = p1, p2, p3, q1, q2, q3


@kernel
def _implicit_axis(x2_next, x2_hat, theta_hat, bt, T, op):
    """(x2_hat, theta_hat) at the end of the period for one axis (docs/implicit.md I9–I11)."""
    a1, a2, a3sq, beta1, beta2, slope1, ured, sign_form = (op[0], op[1], op[2], op[3], op[4], op[5],
                                                          op[6], op[7])
    e_pred = x2_next - x2_hat - T * (bt + theta_hat)                    # I9
    A1, A2 = T * a1, T * T * a2
    r = abs(e_pred)
    if sign_form != 0.0:
        if r <= A2:                                                     # I11: dead zone of Sign
            return x2_next, theta_hat + e_pred / T
        r -= A2
    u = solve_innovation(r, A1, A2, a3sq, beta1, beta2, slope1, ured, sign_form)   # I10
    e = sgn(e_pred) * u * u
    dx2, dtheta = _axis(e, 0.0, 0.0, op)                                # E27/E28 at the new error
    return x2_next - e, theta_hat + T * dtheta                          # I11


@entry
def _ostep(t, T, x, zo, tau, op, mp, zo_next):
    psi = x[2]
    x1, x2, x3 = rot(psi, x[3], x[4], x[5])                     # measured eta_dot at t + T (E24)
    b1, b2, b3 = apply_b(psi, tau[0], tau[1], tau[2], mp)       # B tau at the end state (I9)
    zo_next[0], zo_next[3] = _implicit_axis(x1, zo[0], zo[3], b1, T, op)
    zo_next[1], zo_next[4] = _implicit_axis(x2, zo[1], zo[4], b2, T, op)
    zo_next[2], zo_next[5] = _implicit_axis(x3, zo[2], zo[5], b3, T, op)


_STEPS = {"explicit": None, "implicit": _ostep}


@OBSERVERS.register
@dataclass(frozen=True)
class PTCSMO(Observer):
    """Predefined-time sliding-mode observer of the lumped disturbance Θ (E24–E29)."""

    kind: ClassVar[str] = "ptc_smo"
    summary: ClassVar[str] = "PTC-SMO, the paper's predefined-time disturbance observer (E24-E29)"
    state_labels: ClassVar[tuple[str, ...]] = ("x2_hat_x", "x2_hat_y", "x2_hat_psi",
                                               "theta_hat_x", "theta_hat_y", "theta_hat_psi")
    theta_index: ClassVar[int] = 3
    obs: ClassVar = _obs
    switches: ClassVar[tuple[int, ...]] = (OP_URED, OP_SIGN, OP_SAME_SLOPE)

    gamma: float = option(2.0, "gain base gamma", gt=0.0, spec="E29, Table 3")
    k: float = option(1.0, "constant k of alpha3 (0 <= k < gamma)", ge=0.0, spec="E29, Table 3")
    Td1: float = option(1.0, "predefined observer convergence time T_d1", unit="s", gt=0.0,
                        spec="E29, Table 3")
    beta1: float = option(1200.0, "gain of the tanh terms of theta_hat_dot", gt=0.0, spec="E28, Table 3")
    beta2: float = option(5.870, "tanh slope |beta2| (the paper prints -5.870)", gt=0.0,
                          spec="E28, Table 3")
    beta2_sign: Literal[1, -1] = option(1, "sign of beta2 (-1 reproduces the printed value: diverges)",
                                        spec="§5.4, §10 #10")
    L_hat: float = option(2000.0, "assumed bound on |dΘ/dt| (informational: alpha2 beta1 should exceed it)",
                          gt=0.0, spec="Table 3, §10 #26")
    smo_third_term: Literal["paper", "ured"] = option(
        "paper", "third term of theta_hat_dot: 3 alpha3² |e|^{3/2} (paper) or 3 alpha3⁴ |e| e (URED)",
        spec="E27, §10 #8")
    smo_delta1_tanh_slope: Literal["beta2", "paper"] = option(
        "beta2", "tanh slope in x2_hat_dot: beta2, or 1 as printed", spec="E28, §10 #9")
    smo_gain_reading: Literal["literal", "sqrt"] = option(
        "literal", "E29 as printed, or with the square roots the extraction may have lost",
        spec="E29, §10 #11")
    smo_form: Literal["tanh", "sign"] = option("tanh", "tanh-smoothed (E28) or sign (E27) observer",
                                               spec="E27, E28")
    input_matrix_order: Literal["R_Minv", "Minv_R"] = option(
        "R_Minv", "B = R M^-1 (physical) or M^-1 R (paper §3); used by observer, controller and Θ",
        spec="E12, §10 #13")
    alpha1: float | Auto = option(AUTO, "gain alpha1 ('auto': E29)", gt=0.0, spec="E29")
    alpha2: float | Auto = option(AUTO, "gain alpha2 ('auto': E29)", gt=0.0, spec="E29")
    alpha3: float | Auto = option(AUTO, "gain alpha3 ('auto': E29)", gt=0.0, spec="E29")
    discretization: Literal["explicit", "implicit"] = option(
        "explicit", "'explicit': E27/E28 integrated by the loop (with a rate: one Runge-Kutta step "
        "per period, measurement held); 'implicit': discrete-time, the implicit Euler step with the "
        "measurement at the end of each control period (every_step: T = dt)",
        spec="docs/implicit.md I9-I11")

    def step_kernel(self):
        return _STEPS[self.discretization]

    def check(self):
        if self.k >= self.gamma and AUTO in (self.alpha3,):
            raise ConfigError("k", self.k, f"must be < gamma = {self.gamma:g} (alpha3 of E29)")

    def gains(self) -> tuple[float, float, float]:
        """(alpha1, alpha2, alpha3) after E29 and explicit values."""
        g, k, td1 = self.gamma, self.k, self.Td1
        if self.smo_gain_reading == "literal":
            auto = (8.0 * g, g, 6.9 * g / ((g - k) * td1))
        else:
            auto = (math.sqrt(8.0 * g), g, 6.9 * math.sqrt(g) / ((math.sqrt(g) - math.sqrt(k)) * td1))
        return tuple(a if v == AUTO else v for v, a in zip((self.alpha1, self.alpha2, self.alpha3), auto))

    def pack(self):
        a1, a2, a3 = self.gains()
        beta2 = self.beta2_sign * self.beta2
        slope1 = beta2 if self.smo_delta1_tanh_slope == "beta2" else 1.0
        return np.array([a1, a2, a3 * a3, self.beta1, beta2, slope1, self.smo_third_term == "ured",
                         self.smo_form == "sign", slope1 == beta2], dtype=float)

    def initial_state(self, eta0, nu0):
        """x2_hat(0) = R(psi0) nu0, theta_hat(0) = 0 (SPEC §3.3)."""
        return np.array([*python(rot)(eta0[2], *nu0), 0.0, 0.0, 0.0])

    def design(self):
        return {"input_matrix_order": self.input_matrix_order}

