"""Cybership II, the 1:70 supply-ship model of NTNU's marine cybernetics lab (SPEC §2, E6–E8).

Parameter sets of SPEC §2.2; the hydrodynamics are Skjetne, Smogeli & Fossen (2004):
C(nu) of E7 (with the ``c13_form`` reading) and the polynomial damping D(nu) of E8.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import entry, kernel
from ..actuators.cybership2 import Cybership2Thrusters
from ..config import option
from ..errors import UnknownFieldError
from ..model import B_ORDER, DECOUPLED, HEAD, M_
from .base import VESSELS, Geometry, Vessel

# Parameter sets (SPEC §2.2). Names: X_{|u|u} -> "Xuu", Y_{|r|v} -> "Yrv", X_{\dot u} -> "Xudot".

#: Coefficient names in the order of SPEC §2.2's table.
COEFFICIENTS = ("m", "Iz", "xg", "Xudot", "Yvdot", "Yrdot", "Nvdot", "Nrdot",
                "Xu", "Xuu", "Xuuu", "Yv", "Yvv", "Yr", "Nv", "Nvv",
                "Yrv", "Yvr", "Yrr", "Nr", "Nrv", "Nvr", "Nrr")

_SKJETNE = dict(m=23.8, Iz=1.76, xg=0.046, Xudot=-2.0, Yvdot=-10.0, Yrdot=0.0, Nvdot=0.0, Nrdot=-1.0,
                Xu=-0.72253, Xuu=-1.32742, Xuuu=-5.86643, Yv=-0.88965, Yvv=-36.47287, Yr=-7.250,
                Nv=0.03130, Nvv=3.95645, Yrv=-0.805, Yvr=-0.845, Yrr=-3.450, Nr=-1.900, Nrv=0.130,
                Nvr=0.080, Nrr=-0.750)

#: Parameter sets of SPEC §2.2 (values in SI units: kg, kg·m², m, and the hydrodynamic
#: derivatives in the units that make E7/E8 give kg and N·s/m etc.).
PARAMETER_SETS: dict[str, dict[str, float]] = {
    # Table 2 of the paper with three signs restored; the coefficients it omits from Skjetne et al.
    "paper_table2": _SKJETNE | dict(Xu=-0.7225, Xuu=-1.3274, Xuuu=-5.8664, Yv=-0.8612,
                                    Yvv=-36.2823, Yr=0.1079, Nv=0.1052, Nvv=5.0437),
    # Skjetne, Smogeli & Fossen (2004), as in MarWaltz/TUD_RL FossenCS2.py.
    "skjetne": dict(_SKJETNE),
}
# Table 2 exactly as printed (negative sway damping; not recommended).
PARAMETER_SETS["paper_literal_signs"] = PARAMETER_SETS["paper_table2"] | dict(Xudot=2.0, Yv=0.8612,
                                                                            Yvv=36.2823)

# Layout of the vessel's own coefficients in mp (after the common head)
C13 = HEAD            # c13_form: 0 standard, 1 paper_table1 (E7)
DAMP = HEAD + 1       # Xu, Xuu, Xuuu, Yv, Yvv, Yrv, Yr, Yvr, Yrr, Nv, Nvv, Nrv, Nr, Nvr, Nrr (E8)
_DAMP_ORDER = ("Xu", "Xuu", "Xuuu", "Yv", "Yvv", "Yrv", "Yr", "Yvr", "Yrr",
               "Nv", "Nvv", "Nrv", "Nr", "Nvr", "Nrr")


def mass_matrix(c: dict[str, float]) -> np.ndarray:
    """M of E6/E7 from a coefficient dictionary (kg, kg·m)."""
    m11 = c["m"] - c["Xudot"]
    m22 = c["m"] - c["Yvdot"]
    m23 = c["m"] * c["xg"] - c["Yrdot"]
    m32 = c["m"] * c["xg"] - c["Nvdot"]
    m33 = c["Iz"] - c["Nrdot"]
    return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m32, m33]])


@kernel
def _terms(u, v, r, mp):
    """The nonzero entries of C(nu) (c13, c23) and D(nu) (d11, d22, d23, d32, d33) of E7, E8."""
    m11, m22, m23, m32 = mp[M_], mp[M_ + 4], mp[M_ + 5], mp[M_ + 7]
    if mp[C13] == 0.0:
        c13 = -m22 * v - 0.5 * (m23 + m32) * r        # E7, standard
    else:
        c13 = -m11 * v - m23 * r                       # E7, paper Table 1 as printed
    c23 = m11 * u
    Xu, Xuu, Xuuu = mp[DAMP], mp[DAMP + 1], mp[DAMP + 2]
    Yv, Yvv, Yrv, Yr, Yvr, Yrr = mp[DAMP + 3], mp[DAMP + 4], mp[DAMP + 5], mp[DAMP + 6], mp[DAMP + 7], mp[DAMP + 8]
    Nv, Nvv, Nrv, Nr, Nvr, Nrr = mp[DAMP + 9], mp[DAMP + 10], mp[DAMP + 11], mp[DAMP + 12], mp[DAMP + 13], mp[DAMP + 14]
    au, av, ar = np.abs(u), np.abs(v), np.abs(r)
    d11 = -Xu - Xuu * au - Xuuu * u * u                # E8
    d22 = -Yv - Yvv * av - Yrv * ar
    d23 = -Yr - Yvr * av - Yrr * ar
    d32 = -Nv - Nvv * av - Nrv * ar
    d33 = -Nr - Nvr * av - Nrr * ar
    return c13, c23, d11, d22, d23, d32, d33


@kernel
def coriolis_damping(u, v, r, mp):
    """(C(nu) + D(nu)) nu (E6–E8), in N, N, N·m."""
    c13, c23, d11, d22, d23, d32, d33 = _terms(u, v, r, mp)
    return (c13 * r + d11 * u,
            c23 * r + d22 * v + d23 * r,
            -c13 * u - c23 * v + d32 * v + d33 * r)


@entry
def hydro(u, v, r, mp):
    """C(nu) nu + D(nu) nu (E6–E8), N, N, N·m."""
    return coriolis_damping(u, v, r, mp)


@entry
def matrices(u, v, r, mp, out):
    """C(nu) into ``out[0:9]`` and D(nu) into ``out[9:18]``, row-major (E7, E8)."""
    c13, c23, d11, d22, d23, d32, d33 = _terms(u, v, r, mp)
    for i in range(18):
        out[i] = 0.0
    out[2], out[5], out[6], out[7] = c13, c23, -c13, -c23
    out[9], out[13], out[14], out[16], out[17] = d11, d22, d23, d32, d33


@VESSELS.register
@dataclass(frozen=True)
class Cybership2(Vessel):
    """Cybership II, 1:70 scale supply ship model, 3 DOF (SPEC §2; Skjetne et al. 2004)."""

    kind: ClassVar[str] = "cybership2"
    summary: ClassVar[str] = "Cybership II 3-DOF model (m = 23.8 kg, L = 1.255 m)"
    hydro: ClassVar = hydro
    matrices: ClassVar = matrices
    switches: ClassVar[tuple[int, ...]] = (B_ORDER, DECOUPLED, C13)

    params: Literal["paper_table2", "skjetne", "paper_literal_signs"] = option(
        "paper_table2", "parameter set", spec="§2.2 model_params")
    overrides: dict[str, float] = option({}, "per-coefficient values replacing the set's "
                                         "(names: " + ", ".join(COEFFICIENTS) + ")", spec="§2.2")
    c13_form: Literal["standard", "paper_table1"] = option(
        "standard", "Coriolis term c13: -m22 v - m23 r, or the paper's -m11 v - m23 r", spec="E7")

    def check(self):
        for name in self.overrides:
            if name not in COEFFICIENTS:
                raise UnknownFieldError.make(f"overrides.{name}", self.overrides[name],
                                             COEFFICIENTS, "model coefficient")
        self.check_positive_mass("overrides", self.overrides)

    def coefficients(self) -> dict[str, float]:
        """Every coefficient after overrides (SI units)."""
        return PARAMETER_SETS[self.params] | self.overrides

    def mass_matrix(self) -> np.ndarray:
        """M (E6/E7), kg and kg·m and kg·m²."""
        return mass_matrix(self.coefficients())

    def pack_coefficients(self) -> np.ndarray:
        c = self.coefficients()
        return np.array([("standard", "paper_table1").index(self.c13_form),
                         *(c[k] for k in _DAMP_ORDER)], dtype=float)

    def thrusters(self):
        """Main propellers with rudders and a bow thruster (docs/actuators.md)."""
        return Cybership2Thrusters

    def geometry(self) -> Geometry:
        """L_oa, B (Skjetne et al. 2004); draft and above-water areas estimated in
        docs/vessels.md (G4-G6)."""
        # G4: displacement in fresh water, C_B = 0.650 on L_pp = 0.9407 L_oa (MSS "GNC Supply1")
        draft = self.coefficients()["m"] / 1000.0 / (0.650 * 82.8 / 88.015 * 1.255 * 0.29)
        return Geometry(length=1.255, beam=0.29, draft=draft, mass=self.coefficients()["m"],
                        frontal_area=0.29 * 0.12 + 0.010,                       # G6
                        lateral_area=0.905 * 0.08 + 0.35 * 0.12 + 0.012,        # G5
                        hulls=((0.0, 0.29),))
