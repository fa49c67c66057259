"""FTC-FTTCS: the fixed-time baseline "from [32]" — a RECONSTRUCTION (SPEC §7, E40–E42).

The paper compares against the fixed-time non-singular terminal sliding-mode law of Er & Li (2022),
whose text could not be retrieved; neither the paper nor SPEC knows its exact surface or gains.
SPEC §7 substitutes a standard fixed-time non-singular terminal sliding mode (FxNTSM):

    s_f = eps2 + kappa1 phi_a(eps1) + kappa2 sig^b(eps1),   0 < a < 1 < b              (E40)
    phi_a: sig^a outside |x| <= phi0, a C¹ quadratic patch inside (no singularity)     (E41)
    tau = B^{-1} [eta_d_ddot - kappa1 phi_a'(eps1) eps2 - kappa2 b |eps1|^{b-1} eps2
                  - c1 sig^{p_f}(s_f) - c2 sig^{g_f}(s_f) - c3 tanh(s_f/phi1) (- theta_hat)]  (E42)

Its fixed-time bounds (reaching <= 1/(c1 (1 - p_f)) + 1/(c2 (g_f - 1)), sliding <= 1/(kappa1 (1 - a))
+ 1/(kappa2 (b - 1))) hold only while c3 exceeds the lumped disturbance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import entry, kernel
from ..config import ConfigError, option
from ..model import apply_b_inv
from ..ops import fpow, sig
from ..trig import tanh
from .base import CONTROLLERS, Controller, tracking_errors


@kernel
def phi(x, a, phi0):
    """(phi_a(x), phi_a'(x)) of E41."""
    ax = abs(x)
    if ax > phi0:
        return sig(x, a), a * fpow(ax, a - 1.0)
    l1 = (2.0 - a) * phi0 ** (a - 1.0)
    l2 = (a - 1.0) * phi0 ** (a - 2.0)
    return l1 * x + l2 * x * ax, l1 + 2.0 * l2 * ax


@kernel
def _axis(e1, e2, dd_ref, theta_hat, cp):
    """(w, s_f) for one axis, tau = B^-1 w (E40–E42)."""
    a, b, kap1, kap2, p_f, g_f = cp[0], cp[1], cp[2], cp[3], cp[4], cp[5]
    c1, c2, c3, phi0, phi1, use_obs = cp[6], cp[7], cp[8], cp[9], cp[10], cp[11]
    ph, dph = phi(e1, a, phi0)
    s = e2 + kap1 * ph + kap2 * sig(e1, b)                                     # E40
    w = (dd_ref - kap1 * dph * e2 - kap2 * b * fpow(abs(e1), b - 1.0) * e2
         - c1 * sig(s, p_f) - c2 * sig(s, g_f) - c3 * tanh(s / phi1)
         - use_obs * theta_hat)                                                # E42
    return w, s


@entry
def _law(t, x, z, ref, theta_hat, cp, mp, tau, aux):
    e1, e2, e3, d1, d2, d3 = tracking_errors(x, ref)
    w1, s1 = _axis(e1, d1, ref[6], theta_hat[0], cp)
    w2, s2 = _axis(e2, d2, ref[7], theta_hat[1], cp)
    w3, s3 = _axis(e3, d3, ref[8], theta_hat[2], cp)
    aux[0], aux[1], aux[2] = s1, s2, s3
    tau[0], tau[1], tau[2] = apply_b_inv(x[2], w1, w2, w3, mp)


@CONTROLLERS.register
@dataclass(frozen=True)
class FTCFTTCS(Controller):
    """Fixed-time NTSM tracking baseline (E40–E42); a reconstruction, see the module docstring."""

    kind: ClassVar[str] = "ftc_fttcs"
    summary: ClassVar[str] = "FTC-FTTCS fixed-time baseline (E40-E42, RECONSTRUCTED: [32] unavailable)"
    exponents: ClassVar[tuple[int, ...]] = (0, 1, 4, 5)    # a, b, p_f, g_f (E40–E42)
    law: ClassVar = _law
    aux_labels: ClassVar[tuple[str, ...]] = ("s_x", "s_y", "s_psi")
    estimate_option: ClassVar[str] = "ftc_use_observer"

    a: float = option(0.5, "exponent a of phi_a (0 < a < 1)", gt=0.0, lt=1.0, spec="E40")
    b: float = option(1.5, "exponent b (b > 1)", gt=1.0, spec="E40")
    kappa1: float = option(1.0, "surface gain kappa1", gt=0.0, spec="E40")
    kappa2: float = option(1.0, "surface gain kappa2", gt=0.0, spec="E40")
    p_f: float = option(0.5, "reaching exponent p_f (0 < p_f < 1)", gt=0.0, lt=1.0, spec="E42")
    g_f: float = option(1.5, "reaching exponent g_f (g_f > 1)", gt=1.0, spec="E42")
    c1: float = option(2.0, "reaching gain c1", ge=0.0, spec="E42")
    c2: float = option(2.0, "reaching gain c2", ge=0.0, spec="E42")
    c3: float = option(6.0, "robust gain c3 (must exceed |Θ_i| for the fixed-time bound)", ge=0.0,
                       spec="E42")
    phi0: float = option(0.01, "half-width of the non-singular patch of phi_a", gt=0.0, spec="E41")
    phi1: float = option(0.01, "tanh boundary width", gt=0.0, spec="E42")
    ftc_use_observer: bool = option(False, "subtract the PTC-SMO estimate theta_hat", spec="§7")

    def check(self):
        if self.c1 == 0.0 and self.c2 == 0.0 and self.c3 == 0.0:
            raise ConfigError("c1", self.c1, "c1, c2 and c3 cannot all be 0")

    def needs_estimate(self) -> bool:
        return self.ftc_use_observer

    def fixed_time_bounds(self) -> tuple[float, float]:
        """(reaching, sliding) time bounds in s (SPEC §7), valid while c3 >= |Θ_i|."""
        reach = 1 / (self.c1 * (1 - self.p_f)) + 1 / (self.c2 * (self.g_f - 1)) if self.c1 and self.c2 else math.inf
        slide = 1 / (self.kappa1 * (1 - self.a)) + 1 / (self.kappa2 * (self.b - 1))
        return reach, slide

    def pack(self):
        return np.array([self.a, self.b, self.kappa1, self.kappa2, self.p_f, self.g_f, self.c1,
                         self.c2, self.c3, self.phi0, self.phi1, self.ftc_use_observer], dtype=float)
