"""The Maritime Robotics Otter USV in 3 DOF (docs/vessels.md, V1–V16).

The surge, sway and yaw rows and columns of Fossen's 6-DOF Otter model, MSS toolbox
``CRAFT/USV/models/otter.m`` (revision 2026-04-20, payload inertia about the total CG; Fossen,
*Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., Wiley 2021): rigid body
with payload, added mass, C_RB in the linear-velocity-independent form, C_A(nu_r), linear damping
from time constants, nonlinear yaw damping and the cross-flow drag of strip theory with Hoerner's
2-D drag coefficient. Everything is evaluated at the velocity relative to the water, which is
what the loop passes (the loop adds the current's d(nu_c)/dt itself, V1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import entry, kernel
from ..config import Vec3, option
from ..model import B_ORDER, DECOUPLED, HEAD
from ..actuators.otter import OtterThrusters
from .base import VESSELS, Geometry, Vessel

# -- main data of otter.m (SI). Citations: otter.m lines of MSS commit 736a3d1 ------------------
G = 9.81                 # acceleration of gravity (m/s²), otter.m l. 90
RHO = 1025.0             # density of sea water (kg/m³), otter.m l. 91 and crossFlowDrag.m
LENGTH = 2.0             # L (m), l. 92
BEAM = 1.08              # B (m), l. 93
HULL_MASS = 55.0         # m, hull without payload (kg), l. 94
HULL_CG = (0.2, 0.0, -0.2)   # CG of the hull w.r.t. the CO midships on the centreline (m), l. 95
R44, R55, R66 = 0.4 * BEAM, 0.25 * LENGTH, 0.25 * LENGTH   # radii of gyration (m), l. 96–98
B_PONT = 0.25            # beam of one pontoon (m), l. 104
Y_PONT = 0.395           # centreline to a pontoon's waterline-area centre (m), l. 105
CB_PONT = 0.4            # block coefficient of one pontoon (-), l. 107
BOLLARD_PULL = 24.4      # total bollard pull of the two propellers (kgf), l. 136, 202
MAX_PAYLOAD = 45.0       # otter.m l. 32 (kg)
STRIPS = 20              # strips of the cross-flow integral, crossFlowDrag.m

#: Hoerner's 2-D cross-flow drag coefficient C_D against B/(2T), as digitised in MSS ``Hoerner.m``
#: from Hoerner (1965), *Fluid-Dynamic Drag*, via Leite et al. (1998), Appl. Ocean Res. 20.
HOERNER_B_2T = (0.0108623, 0.176606, 0.353025, 0.451863, 0.472838, 0.492877, 0.493252, 0.558473,
                0.646401, 0.833589, 0.988002, 1.30807, 1.63918, 1.85998, 2.31288, 2.59998,
                3.00877, 3.45075, 3.7379, 4.00309)
HOERNER_CD = (1.96608, 1.96573, 1.89756, 1.78718, 1.58374, 1.27862, 1.21082, 1.08356, 0.998631,
              0.87959, 0.828415, 0.759941, 0.691442, 0.657076, 0.630693, 0.596186, 0.586846,
              0.585909, 0.559877, 0.559315)

# Above-water geometry, estimated (docs/vessels.md, G1–G3)
PONTOON_DEPTH = 0.36     # keel to pontoon top (m)
BOX = (1.1, 0.58, 0.23)  # central hull box above the pontoon tops: length, width, height (m)
SUPERSTRUCTURE = (0.07, 0.10)   # lateral, frontal area of frame, mast, antennas, camera (m²)

# Layout of the vessel's own coefficients in mp (after the common head)
MASS = HEAD          # m_t, total mass (kg)                                         (V2)
XG = HEAD + 1        # x_g of the total CG (m)                                       (V2)
YG = HEAD + 2        # y_g of the total CG (m)                                       (V2)
A11 = HEAD + 3       # -X_udot (kg)                                                  (V5)
A22 = HEAD + 4       # -Y_vdot (kg)                                                  (V5)
MUNK = HEAD + 5      # 1: C_A couples to yaw; 0: cancelled (otter.m's option)         (V8)
DU = HEAD + 6        # -X_u (kg/s)                                                   (V10)
DV = HEAD + 7        # -Y_v (kg/s)                                                   (V10)
DR = HEAD + 8        # -N_r (kg·m²/s)                                                (V10)
KR = HEAD + 9        # nonlinear yaw-damping factor 10 (s/rad)                       (V11)
KCF = HEAD + 10      # 1/2 rho T C_D dx: cross-flow weight per strip (kg/m)          (V14)
LCF = HEAD + 11      # hull length of the strip integral (m)                         (V14)
NSTRIP = HEAD + 12   # number of strips (20)                                         (V14)
SIZE = 13


def hoerner(b_over_2t: float) -> float:
    """Hoerner's 2-D cross-flow drag coefficient at B/(2T), linearly interpolated (V13)."""
    if b_over_2t > HOERNER_B_2T[-1]:
        return HOERNER_CD[-1]
    return float(np.interp(b_over_2t, HOERNER_B_2T, HOERNER_CD))


@kernel
def _terms(u, v, r, mp):
    """The entries of C(nu) (V7, V8) and D(nu) (V11, V15), as a tuple
    (c12, c13, c23, d11, d22, d23, d33); C is skew-symmetric and D symmetric."""
    m, xg, yg, f = mp[MASS], mp[XG], mp[YG], mp[MUNK]
    c12 = -m * r                                             # V7
    c13 = -m * xg * r - f * mp[A22] * v                      # V7 + V8
    c23 = -m * yg * r + f * mp[A11] * u                      # V7 + V8
    # cross-flow sums S_j = sum_i |v + x_i r| x_i^j over the strips (V15)
    n = int(mp[NSTRIP])
    length = mp[LCF]
    dx = length / n
    s0, s1, s2 = 0.0, 0.0, 0.0
    for i in range(n + 1):
        x = -0.5 * length + i * dx
        w = abs(v + x * r)
        s0 += w
        s1 += w * x
        s2 += w * x * x
    k = mp[KCF]
    d11 = mp[DU]                                             # V11
    d22 = mp[DV] + k * s0                                    # V11 + V15
    d23 = k * s1                                             # V15
    d33 = mp[DR] * (1.0 + mp[KR] * abs(r)) + k * s2          # V11 + V15
    return c12, c13, c23, d11, d22, d23, d33


@entry
def hydro(u, v, r, mp):
    """C(nu) nu + D(nu) nu (V16) at the velocity relative to the water, N, N, N·m.

    The rows are summed like :func:`usvtrack.model.cd_apply` sums them from ``matrices``, so the
    two agree to the last bit.
    """
    c12, c13, c23, d11, d22, d23, d33 = _terms(u, v, r, mp)
    x = 0.0 * u + c12 * v + c13 * r
    x = x + d11 * u + 0.0 * v + 0.0 * r
    y = -c12 * u + 0.0 * v + c23 * r
    y = y + 0.0 * u + d22 * v + d23 * r
    n = -c13 * u - c23 * v + 0.0 * r
    n = n + 0.0 * u + d23 * v + d33 * r
    return x, y, n


@entry
def matrices(u, v, r, mp, out):
    """C(nu) into ``out[0:9]`` and D(nu) into ``out[9:18]``, row-major (V7, V8, V11, V15)."""
    c12, c13, c23, d11, d22, d23, d33 = _terms(u, v, r, mp)
    out[0], out[1], out[2] = 0.0, c12, c13
    out[3], out[4], out[5] = -c12, 0.0, c23
    out[6], out[7], out[8] = -c13, -c23, 0.0
    out[9], out[10], out[11] = d11, 0.0, 0.0
    out[12], out[13], out[14] = 0.0, d22, d23
    out[15], out[16], out[17] = 0.0, d23, d33


@VESSELS.register
@dataclass(frozen=True)
class Otter(Vessel):
    """Maritime Robotics Otter USV, 3 DOF of Fossen's 6-DOF model (MSS ``otter.m``)."""

    kind: ClassVar[str] = "otter"
    summary: ClassVar[str] = "Maritime Robotics Otter USV, 3 DOF of MSS otter.m (L = 2.0 m, 55 kg + payload)"
    hydro: ClassVar = hydro
    matrices: ClassVar = matrices
    switches: ClassVar[tuple[int, ...]] = (B_ORDER, DECOUPLED, MUNK)

    payload_mass: float = option(25.0, "payload mass m_p (otter.m input mp, 0-45 kg)", unit="kg",
                                 ge=0.0, le=MAX_PAYLOAD, spec="docs/vessels.md V2")
    payload_position: Vec3 = option((0.05, 0.0, -0.35), "payload location r_p w.r.t. the CO midships "
                                    "(otter.m input rp; z_p acts only in heave/roll/pitch)",
                                    unit="m, m, m", spec="docs/vessels.md V2")
    max_speed: float = option(6 * 0.5144, "maximum forward speed U_max, sets X_u = -24.4 g / U_max",
                              unit="m/s", gt=0.0, spec="docs/vessels.md V10")
    T_sway: float = option(1.0, "time constant in sway, sets Y_v = -M22 / T_sway", unit="s", gt=0.0,
                           spec="docs/vessels.md V10")
    T_yaw: float = option(1.0, "time constant in yaw, sets N_r = -M33 / T_yaw", unit="s", gt=0.0,
                          spec="docs/vessels.md V10")
    munk_moment: Literal["keep", "cancel"] = option(
        "keep", "'cancel' zeroes C_A's yaw row and column (the lines otter.m leaves commented out)",
        spec="docs/vessels.md V8")

    def coefficients(self) -> dict[str, float]:
        """The derived model quantities of V2–V13 (SI units)."""
        mp = self.payload_mass
        m_t = HULL_MASS + mp
        rg_hull, rp = np.array(HULL_CG), np.array(self.payload_position)
        rg = (HULL_MASS * rg_hull + mp * rp) / m_t                        # V2
        r_hull, r_pay = rg_hull - rg, rp - rg
        Ig_zz = (HULL_MASS * R66 ** 2 + HULL_MASS * (r_hull[0] ** 2 + r_hull[1] ** 2)
                 + mp * (r_pay[0] ** 2 + r_pay[1] ** 2))                   # V3
        Iz = Ig_zz + m_t * (rg[0] ** 2 + rg[1] ** 2)                       # V4
        nabla_hull = HULL_MASS / RHO
        Xudot = -2.7 * RHO * nabla_hull ** (5.0 / 3.0) / LENGTH ** 2      # V5 (Söding 1982)
        Yvdot = -1.5 * HULL_MASS                                           # V5
        Nrdot = -1.7 * Ig_zz                                               # V5
        M22 = m_t - Yvdot
        M33 = Iz - Nrdot
        draft = (m_t / RHO) / (2.0 * CB_PONT * B_PONT * LENGTH)            # V12
        Cd = hoerner(B_PONT / (2.0 * draft))                               # V13
        return dict(m=m_t, xg=float(rg[0]), yg=float(rg[1]), zg=float(rg[2]), Ig_zz=Ig_zz, Iz=Iz,
                    Xudot=Xudot, Yvdot=Yvdot, Nrdot=Nrdot,
                    Xu=-BOLLARD_PULL * G / self.max_speed,                 # V10
                    Yv=-M22 / self.T_sway, Nr=-M33 / self.T_yaw,           # V10
                    draft=draft, Cd_2D=Cd)

    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A (V4–V6), kg, kg·m, kg·m²."""
        c = self.coefficients()
        m, xg, yg = c["m"], c["xg"], c["yg"]
        return np.array([[m - c["Xudot"], 0.0, -m * yg],
                         [0.0, m - c["Yvdot"], m * xg],
                         [-m * yg, m * xg, c["Iz"] - c["Nrdot"]]])

    def pack_coefficients(self) -> np.ndarray:
        c = self.coefficients()
        out = np.zeros(SIZE)
        out[MASS - HEAD], out[XG - HEAD], out[YG - HEAD] = c["m"], c["xg"], c["yg"]
        out[A11 - HEAD], out[A22 - HEAD] = -c["Xudot"], -c["Yvdot"]
        out[MUNK - HEAD] = 1.0 if self.munk_moment == "keep" else 0.0
        out[DU - HEAD], out[DV - HEAD], out[DR - HEAD] = -c["Xu"], -c["Yv"], -c["Nr"]
        out[KR - HEAD] = 10.0                                              # V11, otter.m l. 240
        out[KCF - HEAD] = 0.5 * RHO * c["draft"] * c["Cd_2D"] * LENGTH / STRIPS   # V14
        out[LCF - HEAD], out[NSTRIP - HEAD] = LENGTH, STRIPS
        return out

    def thrusters(self):
        """Two fixed propellers, T = k n|n| (docs/actuators.md)."""
        return OtterThrusters

    def geometry(self) -> Geometry:
        """Main dimensions (otter.m) and estimated above-water areas (docs/vessels.md G1–G3)."""
        draft = self.coefficients()["draft"]
        freeboard = PONTOON_DEPTH - draft                                  # G1
        box_l, box_w, box_h = BOX
        lateral = LENGTH * freeboard + box_l * box_h + SUPERSTRUCTURE[0]   # G2
        frontal = 2 * B_PONT * freeboard + box_w * box_h + SUPERSTRUCTURE[1]   # G3
        return Geometry(length=LENGTH, beam=BEAM, draft=draft, mass=HULL_MASS + self.payload_mass,
                        frontal_area=frontal, lateral_area=lateral,
                        hulls=((-Y_PONT, B_PONT), (Y_PONT, B_PONT)))


__all__ = ["Otter", "hydro", "matrices", "hoerner", "HOERNER_B_2T", "HOERNER_CD", "SIZE"]
