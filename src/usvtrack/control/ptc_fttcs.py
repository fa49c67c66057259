"""PTC-FTTCS: the paper's predefined-time fast trajectory-tracking controller (SPEC §6, E30–E38).

Errors eps1 = eta - eta_d, eps2 = eta_dot - eta_d_dot (E30). Per axis, with k = pi / (2 T_d2 rho),

    s_p = eps2 + k (|eps1|^{1-rho} + |eps1|^{1+rho}) sat(eps1)                           (E34)
    tau = B^{-1} { eta_d_ddot - theta_hat - k G(eps1) eps2
                   - k (|s_p|^{1-rho} + |s_p|^{1+rho}) sat(s_p) - xi_d sat(s_p) }          (E37)

with sat of width xi_b (E0), G the bracket of E35 ("paper") or the exact derivative E36, and the
exponent rho switched from 0.5 to 1 where |eps1| < delta_rho (E38). Convergence within 2 T_d2 is
claimed (E39); SPEC §6.5 explains why it holds only in the practical sense.

``discretization = "implicit"`` computes each control sample from the implicit (consistent) form
of the same sliding dynamics instead (docs/implicit.md, I2–I8): per axis, the discrete surface
s = eps2 + sigma_T(eps1) (I4) is driven to the value the exact predefined-time step gives (I5),
through the scalar monotone equation (I6) for the next position error, and the command is
projected onto the admissible tau box in the metric M^-1 (I8). It needs the control period T and
the box, which :meth:`PTCFTTCS.pack_for` packs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import entry, kernel
from ..config import option
from ..implicit import dead_zone, project_box, pt_constant, pt_step, solve_sliding, surface
from ..model import apply_b_inv
from ..ops import fpow, neg_pow, sat
from .base import CONTROLLERS, Controller, tracking_errors


@kernel
def _surface(e1, e2, rho, td2, xi_b):
    """s_p of E34 for one axis, and k = pi / (2 T_d2 rho)."""
    k = math.pi / (2.0 * td2 * rho)
    a = abs(e1)
    return e2 + k * (fpow(a, 1.0 - rho) + fpow(a, 1.0 + rho)) * sat(e1, xi_b), k


#: Layout of ``cp`` (:meth:`PTCFTTCS.pack`): T_d2, the exponents, the layer widths, the switches.
CP_TD2, CP_RHO, CP_RHO_SW, CP_XI_B, CP_XI_D, CP_DELTA_RHO, CP_EXACT, CP_SWITCHING, CP_COMPENSATE = range(9)


@kernel
def _command(e1, e2, dd_ref, theta_hat, s, k, rho, cp):
    """w of E37 for one axis at the surface value ``s`` of exponent ``rho`` (E35–E37)."""
    xi_b, xi_d, exact, compensate = cp[CP_XI_B], cp[CP_XI_D], cp[CP_EXACT], cp[CP_COMPENSATE]
    a = abs(e1)
    if exact != 0.0 and a <= xi_b:                               # E36, inside the boundary layer
        g = ((2.0 - rho) * fpow(a, 1.0 - rho) + (2.0 + rho) * fpow(a, 1.0 + rho)) / xi_b
    else:                                                        # E35
        g = (1.0 - rho) * neg_pow(e1, rho) + (1.0 + rho) * fpow(a, rho)
    sa = abs(s)
    sat_s = sat(s, xi_b)
    return (dd_ref - compensate * theta_hat - k * g * e2
            - k * (fpow(sa, 1.0 - rho) + fpow(sa, 1.0 + rho)) * sat_s - xi_d * sat_s)   # E37


@kernel
def _axis(e1, e2, dd_ref, theta_hat, cp):
    """(w, s_p, rho) for one axis, tau = B^-1 w (E34–E38). Each exponent has its own evaluation
    of E37 (not one evaluation at the switched exponent): where the exponents are compiled in
    (:func:`usvtrack.sim.special.compiled_in`), each then has the powers of its exponent alone,
    and lock-step lanes, which compute both sides of the switch, compute no general power."""
    td2, rho, rho_sw, xi_b = cp[CP_TD2], cp[CP_RHO], cp[CP_RHO_SW], cp[CP_XI_B]
    s, k = _surface(e1, e2, rho, td2, xi_b)
    if cp[CP_SWITCHING] != 0.0 and s != 0.0 and abs(e1) < cp[CP_DELTA_RHO]:   # E38
        s, k = _surface(e1, e2, rho_sw, td2, xi_b)
        return _command(e1, e2, dd_ref, theta_hat, s, k, rho_sw, cp), s, rho_sw
    return _command(e1, e2, dd_ref, theta_hat, s, k, rho, cp), s, rho


@entry
def _law(t, x, z, ref, theta_hat, cp, mp, tau, aux):
    e1, e2, e3, d1, d2, d3 = tracking_errors(x, ref)
    w1, s1, r1 = _axis(e1, d1, ref[6], theta_hat[0], cp)
    w2, s2, r2 = _axis(e2, d2, ref[7], theta_hat[1], cp)
    w3, s3, r3 = _axis(e3, d3, ref[8], theta_hat[2], cp)
    aux[0], aux[1], aux[2], aux[3], aux[4], aux[5] = s1, s2, s3, r1, r2, r3
    tau[0], tau[1], tau[2] = apply_b_inv(x[2], w1, w2, w3, mp)


#: Layout of the implicit law's entries after the 9 of :meth:`PTCFTTCS.pack`.
CP_T, CP_C_FULL, CP_C_HALF, CP_BOX = 9, 10, 11, 12


@kernel
def _implicit_axis(e1, e2, cp):
    """(a, s) for one axis: the error acceleration eps1'' held over the next period and the
    discrete surface at the sample (docs/implicit.md I4–I7)."""
    rho, xi_d = cp[CP_RHO], cp[CP_XI_D]
    T, c_full, c_half = cp[CP_T], cp[CP_C_FULL], cp[CP_C_HALF]
    s = e2 + surface(e1, T, rho, c_half)                               # I4
    s_next = dead_zone(pt_step(s, rho, c_full), T * xi_d)              # I5
    p = solve_sliding(e1 + 0.5 * T * (s_next + e2), rho, c_half)       # I6: eps1 at the next sample
    return 2.0 * (p - e1 - T * e2) / (T * T), s                        # I7


@entry
def _law_implicit(t, x, z, ref, theta_hat, cp, mp, tau, aux):
    e1, e2, e3, d1, d2, d3 = tracking_errors(x, ref)
    a1, s1 = _implicit_axis(e1, d1, cp)
    a2, s2 = _implicit_axis(e2, d2, cp)
    a3, s3 = _implicit_axis(e3, d3, cp)
    comp, rho = cp[CP_COMPENSATE], cp[CP_RHO]
    t1, t2, t3 = apply_b_inv(x[2], a1 + ref[6] - comp * theta_hat[0], a2 + ref[7] - comp * theta_hat[1],
                             a3 + ref[8] - comp * theta_hat[2], mp)              # I7: B tau = w
    tau[0], tau[1], tau[2], _ = project_box(t1, t2, t3, cp[CP_BOX], cp[CP_BOX + 1], cp[CP_BOX + 2],
                                            mp)                                   # I8
    aux[0], aux[1], aux[2], aux[3], aux[4], aux[5] = s1, s2, s3, rho, rho, rho


_LAWS = {"explicit": _law, "implicit": _law_implicit}


@CONTROLLERS.register
@dataclass(frozen=True)
class PTCFTTCS(Controller):
    """Predefined-time tracking control (E30–E38); pair it with the PTC-SMO observer."""

    kind: ClassVar[str] = "ptc_fttcs"
    summary: ClassVar[str] = "PTC-FTTCS, the paper's predefined-time tracking law (E30-E38)"
    law: ClassVar = _law
    aux_labels: ClassVar[tuple[str, ...]] = ("s_x", "s_y", "s_psi", "rho_x", "rho_y", "rho_psi")
    estimate_option: ClassVar[str] = "ptc_compensate"
    switches: ClassVar[tuple[int, ...]] = (CP_EXACT, CP_SWITCHING, CP_COMPENSATE)
    exponents: ClassVar[tuple[int, ...]] = (CP_RHO, CP_RHO_SW)

    Td2: float = option(0.05, "predefined time T_d2 of the tracking loop", unit="s", gt=0.0,
                        spec="§6.6, Table 3")
    rho: float = option(0.5, "exponent rho (paper m) away from eps1 = 0", gt=0.0, le=1.0, spec="E38")
    rho_switched: float = option(1.0, "exponent rho where |eps1| < delta_rho", gt=0.0, le=1.0,
                                 spec="E38")
    xi_b: float = option(0.06, "width of the sat boundary layer", gt=0.0, spec="§6.1, §10 #16")
    xi_d: float = option(0.06, "robust gain: bound on the observation error", ge=0.0,
                         spec="E37, §10 #16")
    delta_rho: float = option(1e-3, "threshold on |eps1| of the rho switch", gt=0.0, spec="E38, §10 #18")
    sp_derivative: Literal["paper", "exact"] = option(
        "paper", "surface derivative: the paper's (E35) or the exact one (E36)", spec="§6.2, §10 #17")
    rho_switch: Literal["paper", "off"] = option(
        "paper", "switch rho near eps1 = 0 (E38), or keep rho fixed", spec="E38, §10 #17")
    ptc_compensate: bool = option(True, "subtract the observer estimate theta_hat in the law",
                                  spec="E37, §10 #15")
    discretization: Literal["explicit", "implicit"] = option(
        "explicit", "'explicit': E37 evaluated at each sample (the paper's law); 'implicit': each "
        "sample from the implicit form of the sliding dynamics, exact predefined-time steps, the "
        "command projected onto the tau box (xi_b, delta_rho, rho_switch, sp_derivative unused)",
        spec="docs/implicit.md I2-I8")

    def needs_estimate(self) -> bool:
        return self.ptc_compensate

    def kernels(self):
        return _LAWS[self.discretization], type(self).zdot

    def pack_for(self, T, tau_box):
        """``pack()``; the implicit law also gets T and c = tan(pi T / (2 T_d2)) for the steps T
        and T/2 (I1) and the tau box (I8)."""
        if self.discretization == "explicit":
            return self.pack()
        return np.concatenate([self.pack(), [T, pt_constant(T, self.Td2), pt_constant(0.5 * T, self.Td2)],
                               np.asarray(tau_box, dtype=float)])

    def pack(self):
        return np.array([self.Td2, self.rho, self.rho_switched, self.xi_b, self.xi_d,
                         self.delta_rho, self.sp_derivative == "exact", self.rho_switch == "paper",
                         self.ptc_compensate], dtype=float)
