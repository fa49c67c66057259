"""FITSMC: fast integral terminal sliding-mode control, the paper's ideal-case law (SPEC §4, E17–E21).

Surface (E17), with the options of ``fitsm_surface``::

    damped            s = e_dot + lambda0 e + lambda1 ∫e + lambda2 ∫sig^{q/p}(e)   (lambda0 = 1)
    paper             the same with lambda0 = 0 (undamped sliding dynamics: no convergence)
    paper_as_printed  s = e + lambda1 ∫e + lambda2 ∫sig^{q/p}(e), with the lambda0 = 0 law (unstable)

Reaching law (E19) with the error-dependent weight f(e) (E20), and the control law (E21)::

    tau = (C + D) nu + M R^T [eta_d_ddot - S(r) eta_dot - lambda0 e_dot - lambda1 e - lambda2 sig^{q/p}(e)
                              - eps (s² + f(e) e_dot²)^{alpha/2} sgn(s) - k_f |e|^beta s]

The ISMC baseline (E22–E23, :mod:`usvtrack.control.ismc`) is the same kernel with lambda2 = 0 and
the classical reaching law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import entry, kernel
from ..config import ConfigError, option
from ..model import computed_torque
from ..ops import fpow, sig, switch
from .base import CONTROLLERS, Controller, tracking_errors

SURFACES = ("damped", "paper", "paper_as_printed")


@kernel
def f_weight(e, xi_f, d_lo, d_hi):
    """f(e) of E20 for |e| = ``e`` >= 0: xi_f (D_hi/e)² above D_hi, xi_f between, xi_f (e/D_lo)² below D_lo."""
    if e > d_hi:
        return xi_f * (d_hi / e) ** 2
    if e > d_lo:
        return xi_f
    return xi_f * (e / d_lo) ** 2


@kernel
def _axis(ei, di, zi, zsi, dd_ref, ea, da, cp):
    """(commanded acceleration, s) for one axis (E17–E23)."""
    printed, lam0, lam1, lam2, qp = cp[0], cp[1], cp[2], cp[3], cp[4]
    fitsmc_reaching, eps, alpha, k_f, beta = cp[5], cp[6], cp[7], cp[8], cp[9]
    width = cp[15] if cp[14] != 0.0 else 0.0               # 0: sgn (a switch, compiled in)
    if printed != 0.0:
        s = ei + lam1 * zi + lam2 * zsi                    # paper (14) as printed
    else:
        s = di + lam0 * ei + lam1 * zi + lam2 * zsi        # E17
    if fitsmc_reaching != 0.0:                             # E19 with f(e) of E20
        weight = f_weight(ea, cp[10], cp[11], cp[12])
        reach = (-eps * fpow(s * s + weight * da * da, 0.5 * alpha) * switch(s, width)
                 - k_f * fpow(ea, beta) * s)
    else:                                                  # E22, classical
        reach = -eps * switch(s, width) - k_f * s
    return dd_ref - lam0 * di - lam1 * ei - lam2 * sig(ei, qp) + reach, s


@entry
def _law(t, x, z, ref, theta_hat, cp, mp, tau, aux):
    e1, e2, e3, d1, d2, d3 = tracking_errors(x, ref)
    terminal = z.shape[0] > 3
    zs1, zs2, zs3 = (z[3], z[4], z[5]) if terminal else (0.0, 0.0, 0.0)
    if cp[13] != 0.0:  # f_scope = "norm": |e|, |e_dot| replaced by the 2-norms for every axis
        en = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
        dn = math.sqrt(d1 * d1 + d2 * d2 + d3 * d3)
        ea1, ea2, ea3, da1, da2, da3 = en, en, en, dn, dn, dn
    else:
        ea1, ea2, ea3, da1, da2, da3 = abs(e1), abs(e2), abs(e3), abs(d1), abs(d2), abs(d3)
    a1, s1 = _axis(e1, d1, z[0], zs1, ref[6], ea1, da1, cp)
    a2, s2 = _axis(e2, d2, z[1], zs2, ref[7], ea2, da2, cp)
    a3, s3 = _axis(e3, d3, z[2], zs3, ref[8], ea3, da3, cp)
    aux[0], aux[1], aux[2] = s1, s2, s3
    tau[0], tau[1], tau[2] = computed_torque(x, a1, a2, a3, mp)   # E21 / E23


@entry
def _zdot(t, x, z, ref, tau_c, tau_a, cp, mp, dz):
    """d/dt [∫e, ∫sig^{q/p}(e)] = [e, sig^{q/p}(e)] (E17)."""
    for i in range(3):
        ei = x[i] - ref[i]
        dz[i] = ei
        if dz.shape[0] > 3:
            dz[3 + i] = sig(ei, cp[4])


@dataclass(frozen=True)
class SlidingMode(Controller):
    """Options shared by FITSMC and ISMC (SPEC §4.1–§4.2 values as defaults)."""

    law: ClassVar = _law
    zdot: ClassVar = _zdot
    model_terms: ClassVar[str] = "n"
    aux_labels: ClassVar[tuple[str, ...]] = ("s_x", "s_y", "s_psi")
    #: ``cp`` (:meth:`pack`): the surface as printed, the reaching law, the scope of f(e) and the
    #: switch pick code paths; q/p, alpha (the exponent is alpha/2) and beta are ``fpow``
    #: exponents. Compiled in, ISMC's q/p = 1 and classical reaching leave no ``pow`` in its loops
    #: (its lanes ran 0.74x the scalar batch with them: libm's pow in every lane; note 27).
    switches: ClassVar[tuple[int, ...]] = (0, 5, 13, 14)
    exponents: ClassVar[tuple[int, ...]] = (4, 7, 9)

    fitsm_surface: Literal["damped", "paper", "paper_as_printed"] = option(
        "damped", "sliding surface: damped (lambda0 > 0), paper (lambda0 = 0), paper_as_printed "
        "(s starts with e)", spec="E17, §10 #2")
    lambda0: float = option(1.0, "damping term lambda0 of the 'damped' surface", unit="1/s", gt=0.0,
                            spec="E17")
    lambda1: float = option(0.07, "integral gain lambda1 (paper c1)", unit="1/s²", ge=0.0, spec="E17")
    epsilon: float = option(15.0, "reaching gain epsilon", ge=0.0, spec="E19")
    k_f: float = option(450.0, "fast reaching gain k", ge=0.0, spec="E19")
    alpha: float = option(0.60, "reaching exponent alpha", gt=0.0, spec="E19")
    beta: float = option(0.15, "error exponent beta", ge=0.0, spec="E19")
    xi_f: float = option(0.06, "level xi of f(e)", ge=0.0, spec="E20")
    delta_lo: float = option(0.01, "lower threshold Delta_1 of f(e)", gt=0.0, spec="E20, §10 #1")
    delta_hi: float = option(0.35, "upper threshold Delta_2 of f(e)", gt=0.0, spec="E20, §10 #1")
    f_scope: Literal["componentwise", "norm"] = option(
        "componentwise", "f(e) and |e|^beta per component or on the norms of e, e_dot", spec="§4.2")
    fitsmc_switch: Literal["sign", "tanh"] = option(
        "sign", "sgn(s), or tanh(s / tanh_width) against chattering", spec="§4.2")
    tanh_width: float = option(0.01, "boundary width of the 'tanh' switch", gt=0.0, spec="§4.2")

    def fitsmc_reaching(self) -> bool:
        """Whether the law uses the reaching law E19 (else the classical one of E22)."""
        return True

    def terminal(self) -> tuple[float, float]:
        """(lambda2, q/p)."""
        return 0.0, 1.0

    def check(self):
        if self.delta_lo >= self.delta_hi:
            raise ConfigError("delta_lo", self.delta_lo, f"must be < delta_hi = {self.delta_hi:g}")

    def pack(self):
        lam2, qp = self.terminal()
        return np.array([
            self.fitsm_surface == "paper_as_printed",
            self.lambda0 if self.fitsm_surface == "damped" else 0.0,
            self.lambda1, lam2, qp,
            self.fitsmc_reaching(), self.epsilon, self.alpha, self.k_f, self.beta,
            self.xi_f, self.delta_lo, self.delta_hi, self.f_scope == "norm",
            self.fitsmc_switch == "tanh", self.tanh_width,
        ], dtype=float)


@CONTROLLERS.register
@dataclass(frozen=True)
class FITSMC(SlidingMode):
    """Fast integral terminal sliding-mode control (E17–E21)."""

    kind: ClassVar[str] = "fitsmc"
    summary: ClassVar[str] = "FITSMC, the paper's ideal-case law (E17-E21)"
    state_labels: ClassVar[tuple[str, ...]] = ("int_e_x", "int_e_y", "int_e_psi",
                                               "int_sig_e_x", "int_sig_e_y", "int_sig_e_psi")

    lambda2: float = option(0.03, "terminal integral gain lambda2 (paper c2)", ge=0.0, spec="E17")
    q: int = option(3, "terminal exponent numerator (odd, 0 < q < p)", gt=0, spec="E17, §10 #3")
    p: int = option(5, "terminal exponent denominator (odd)", gt=0, spec="E17, §10 #3")

    def check(self):
        super().check()
        if not self.q < self.p:
            raise ConfigError("q", self.q, f"must be < p = {self.p}")
        if self.q % 2 == 0 or self.p % 2 == 0:
            raise ConfigError("q" if self.q % 2 == 0 else "p", self.q if self.q % 2 == 0 else self.p,
                              "must be odd")

    def terminal(self):
        return self.lambda2, self.q / self.p
