"""Wind: mean speed and direction, NORSOK gusts, and the loads from wind coefficients
(docs/environment.md N15–N21; Fossen 2021 §10.1; MSS blendermann94.m).

The relative wind u_rw = u − u_w, v_rw = v − v_w (the wind's body-frame velocity (u_w, v_w), the
vessel's velocity over ground) has the speed V_rw and the angle of attack γ_rw = −atan2(v_rw, u_rw)
(0: wind on the bow, ±π: on the stern, +π/2: from port) (N17); the loads are
X = q C_X(γ) A_FW, Y = q C_Y(γ) A_LW, N = q C_N(γ) A_LW L_oa with q = ½ ρ_a V_rw² (N18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import kernel
from ..trig import sincos
from ..config import Component, option
from ..errors import ConfigError
from . import layout as L

#: Blendermann (1994) wind-load parameters (C_Dt, C_Dl,AF(0), C_Dl,AF(π), δ) per ship type, as
#: tabulated in Fossen (2021) §10.1.2 and MSS blendermann94.m (the roll factor κ is not used in
#: 3 DOF; the drilling vessel's ranges are averaged as MSS does).
BLENDERMANN = {
    "car_carrier": (0.95, 0.55, 0.60, 0.80),
    "cargo_vessel_loaded": (0.85, 0.65, 0.55, 0.40),
    "cargo_vessel_container_on_deck": (0.85, 0.55, 0.50, 0.40),
    "container_ship_loaded": (0.90, 0.55, 0.55, 0.40),
    "destroyer": (0.85, 0.60, 0.65, 0.65),
    "diving_support_vessel": (0.90, 0.60, 0.80, 0.55),
    "drilling_vessel": (1.00, 0.85, 0.925, 0.10),
    "ferry": (0.90, 0.45, 0.50, 0.80),
    "fishing_vessel": (0.95, 0.70, 0.70, 0.40),
    "lng_tanker": (0.70, 0.60, 0.65, 0.50),
    "offshore_supply_vessel": (0.90, 0.55, 0.80, 0.55),
    "passenger_liner": (0.90, 0.40, 0.40, 0.80),
    "research_vessel": (0.85, 0.55, 0.65, 0.60),
    "speed_boat": (0.90, 0.55, 0.60, 0.60),
    "tanker_loaded": (0.70, 0.90, 0.55, 0.40),
    "tanker_in_ballast": (0.70, 0.75, 0.55, 0.40),
    "tender": (0.85, 0.55, 0.55, 0.65),
}
#: The Blendermann ship type of ``ship_type = "auto"``, by vessel model (others: speed_boat).
DEFAULT_SHIP_TYPE = {"cybership2": "offshore_supply_vessel", "otter": "speed_boat"}
ShipType = Literal["auto", "car_carrier", "cargo_vessel_loaded", "cargo_vessel_container_on_deck",
                   "container_ship_loaded", "destroyer", "diving_support_vessel", "drilling_vessel",
                   "ferry", "fishing_vessel", "lng_tanker", "offshore_supply_vessel", "passenger_liner",
                   "research_vessel", "speed_boat", "tanker_loaded", "tanker_in_ballast", "tender"]
COEFFICIENT_MODELS = ("simple", "blendermann")


@kernel
def coefficients(sg, cg, vp):
    """(C_X, C_Y, C_N) at the relative wind angle γ given by sin γ, cos γ (N19, N20)."""
    c = L.W_COEF
    if vp[L.W_KIND] == 0.0:                            # simple (N19)
        return -vp[c] * cg, vp[c + 1] * sg, vp[c + 2] * 2.0 * sg * cg
    cdt, bow, stern, delta, af_al, sl = vp[c], vp[c + 1], vp[c + 2], vp[c + 3], vp[c + 4], vp[c + 5]
    cdl_af = bow if cg >= 0.0 else stern               # Blendermann (N20)
    s2 = 2.0 * sg * cg
    den = 1.0 - 0.5 * delta * (1.0 - cdl_af * af_al / cdt) * s2 * s2
    cy = cdt * sg / den
    return -cdl_af * cg / den, cy, (sl - 0.18 * (math.atan2(abs(sg), cg) - 0.5 * math.pi)) * cy


@kernel
def loads(cpsi, spsi, u, v, vp, ev):
    """Wind loads (X, Y, N) (N, N, N·m) on the hull at heading (cos ψ, sin ψ) and velocity over
    ground (u, v), with the held gust (N17, N18); also returns the wind speed V_w (m/s)."""
    vw = max(vp[L.W_SPEED] + ev[L.GUST], 0.0)
    wn, we = vw * vp[L.W_TO], vw * vp[L.W_TO + 1]      # earth frame, blowing towards
    u_rw = u - (cpsi * wn + spsi * we)
    v_rw = v - (-spsi * wn + cpsi * we)
    q = u_rw * u_rw + v_rw * v_rw
    if q == 0.0:
        return 0.0, 0.0, 0.0, vw
    vr = math.sqrt(q)
    cx, cy, cn = coefficients(-v_rw / vr, u_rw / vr, vp)
    return vp[L.W_QF] * q * cx, vp[L.W_QL] * q * cy, vp[L.W_QL] * vp[L.W_LOA] * q * cn, vw


@kernel
def update_gust(n, t, vp, ev):
    """Gust speed u_g(t) = sum a_i cos(ω_i t + φ_i) at update ``n`` (time ``t``) into ``ev`` (N16);
    the phasors advance by a rotation through ω_i T_s, exactly re-evaluated every REANCHOR updates."""
    m = int(vp[L.N_GUST])
    if m == 0:
        return
    o, e = int(vp[L.O_GUST]), int(vp[L.E_GUST])
    omega, amp, phase = vp[o:o + m], vp[o + m:o + 2 * m], vp[o + 2 * m:o + 3 * m]
    cw, sw = vp[o + 3 * m:o + 4 * m], vp[o + 4 * m:o + 5 * m]
    c, s = ev[e:e + m], ev[e + m:e + 2 * m]
    total = 0.0
    if n % L.REANCHOR == 0:
        for i in range(m):
            s[i], c[i] = sincos(omega[i] * t + phase[i])
    else:
        for i in range(m):
            ci, si = c[i], s[i]
            c[i] = ci * cw[i] - si * sw[i]
            s[i] = si * cw[i] + ci * sw[i]
    for i in range(m):
        total += amp[i] * c[i]
    ev[L.GUST] = total


@kernel
def update(n, t, cpsi, spsi, u, v, vp, ev):
    """Gusts and the held wind loads at update ``n`` (N16-N18)."""
    update_gust(n, t, vp, ev)
    if vp[L.WIND_ON] != 0.0:
        ev[L.WIND_X], ev[L.WIND_Y], ev[L.WIND_N], ev[L.WIND_V] = loads(cpsi, spsi, u, v, vp, ev)


@dataclass(frozen=True)
class Wind(Component):
    """The ``[environment.wind]`` table."""

    summary: ClassVar[str] = "wind (earth frame, from)"

    speed: float | Literal["auto"] = option(
        "auto", "mean wind speed at 10 m (1-hour mean); 'auto': from environment.sea_state, else 0",
        unit="m/s", ge=0.0)
    direction: float = option(0.0, "direction the wind comes from, earth frame (0 = from north)",
                              unit="rad")
    gusts: Literal["none", "norsok"] = option("none", "gusts: 'norsok' = harmonic sum of the NORSOK "
                                              "N-003 spectrum with seeded phases (N15, N16)")
    gust_components: int = option(50, "harmonic components of the gusts", ge=1, le=1000)
    coefficients: Literal["blendermann", "simple"] = option(
        "blendermann", "wind coefficients: Blendermann (1994) per ship type (N20), or the smooth "
        "C_X = -c_x cos γ, C_Y = c_y sin γ, C_N = c_n sin 2γ (N19)")
    ship_type: ShipType = option("auto", "Blendermann ship type; 'auto': offshore_supply_vessel for "
                                 "cybership2, speed_boat otherwise")
    centroid: float = option(0.0, "s_L / L_oa: centroid of the lateral above-water area ahead of the "
                             "origin, as a fraction of L_oa (Blendermann)", ge=-0.5, le=0.5)
    c_x: float = option(0.7, "c_x of the simple coefficients (Fossen 2021: 0.50-0.90)", ge=0.0)
    c_y: float = option(0.825, "c_y of the simple coefficients (0.70-0.95)", ge=0.0)
    c_n: float = option(0.125, "c_n of the simple coefficients (0.05-0.20)", ge=0.0)
    air_density: float = option(1.224, "density of air (20 °C, as MSS)", unit="kg/m³", gt=0.0)

    def resolved_speed(self, sea_state) -> float:
        """The mean wind speed (m/s, full scale): given, or from the sea state."""
        if self.speed != "auto":
            return float(self.speed)
        return sea_state.wind if sea_state is not None else 0.0

    def ship(self, vessel_kind: str) -> str:
        """The Blendermann ship type for vessel model ``vessel_kind``."""
        if self.ship_type != "auto":
            return self.ship_type
        return DEFAULT_SHIP_TYPE.get(vessel_kind, "speed_boat")

    def check_geometry(self, speed: float, geometry, kind: str) -> None:
        if speed > 0.0 and (geometry.frontal_area <= 0.0 or geometry.lateral_area <= 0.0):
            raise ConfigError("wind.speed", speed, f"needs the vessel's above-water areas, but vessel "
                              f"{kind!r} has frontal_area = {geometry.frontal_area:g} m², lateral_area = "
                              f"{geometry.lateral_area:g} m²")

    def pack_into(self, vp, speed: float, scale: float, geometry, kind: str) -> None:
        """Write the wind's parameters; ``speed`` is the resolved full-scale mean speed (m/s)."""
        to = self.direction + math.pi
        vp[L.WIND_ON] = float(speed > 0.0)
        vp[L.W_SPEED] = speed / math.sqrt(scale)
        vp[L.W_TO], vp[L.W_TO + 1] = math.cos(to), math.sin(to)
        half_rho = 0.5 * self.air_density
        vp[L.W_QF], vp[L.W_QL] = half_rho * geometry.frontal_area, half_rho * geometry.lateral_area
        vp[L.W_LOA] = geometry.length
        vp[L.W_KIND] = float(COEFFICIENT_MODELS.index(self.coefficients))
        c = L.W_COEF
        if self.coefficients == "simple":
            vp[c:c + 3] = self.c_x, self.c_y, self.c_n
        else:
            cdt, bow, stern, delta = BLENDERMANN[self.ship(kind)]
            af_al = geometry.frontal_area / geometry.lateral_area if speed > 0.0 else 0.0
            vp[c:c + 6] = cdt, bow, stern, delta, af_al, self.centroid

    def gust_arrays(self, speed: float, scale: float, T_s: float, rng: np.random.Generator):
        """The packed gust components (Froude-scaled: ω × sqrt(scale), amplitude / sqrt(scale))."""
        from .spectra import gust_components

        if self.gusts == "none" or speed <= 0.0:
            return np.zeros(0)
        omega, amp, phase = gust_components(speed, self.gust_components, rng)
        s = math.sqrt(scale)
        omega, amp = omega * s, amp / s
        return np.concatenate([omega, amp, phase, np.cos(omega * T_s), np.sin(omega * T_s)])

    def shortest_time(self, speed: float, scale: float) -> float:
        """Period of the fastest gust component at the vessel's scale (s)."""
        from .spectra import GUST_BAND

        if self.gusts == "none" or speed <= 0.0:
            return math.inf
        return 1.0 / (GUST_BAND[1] * math.sqrt(scale))
