"""The 3-DOF Cybership II model (SPEC §2, E4–E13) and its compiled terms.

State: ``eta = (x, y, psi)`` in the earth (NED) frame (m, m, rad) and ``nu = (u, v, r)`` in the body
frame (m/s, m/s, rad/s); input ``tau = (X, Y, N)`` (N, N, N·m); environmental disturbance ``d(t)``,
an earth-frame acceleration (m/s², m/s², rad/s²) that enters as ``delta = M R^T(psi) d`` (E10).

The plant integrated by the simulator, the model terms used by the controllers and the lumped
disturbance Θ (E25/E43) all come from the kernels of this module, so changing a coefficient changes
all of them. The kernels are written on scalars so that they also evaluate element-wise on NumPy
arrays through ``.py_func`` (used for post-processing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from ._jit import kernel, python
from .config import Component, Registry, Vec3, option
from .errors import ConfigError, UnknownFieldError

VESSELS = Registry("vessel", "vessel model", kind_key="model", default="cybership2")

# ---------------------------------------------------------------------------------------------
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

# ---------------------------------------------------------------------------------------------
# Packed layout of the vessel parameter vector ``mp`` passed to every kernel.

M_ = 0          # M, row-major 3x3 (E6, E7)
MINV = 9        # M^-1, row-major 3x3
DAMP = 18       # Xu, Xuu, Xuuu, Yv, Yvv, Yrv, Yr, Yvr, Yrr, Nv, Nvv, Nrv, Nr, Nvr, Nrr (E8)
C13 = 33        # c13_form: 0 standard, 1 paper_table1 (E7)
ACT = 34        # actuation: 0 full, 1 underactuated (SPEC §2.3)
TAU_MAX = 35    # per-axis saturation (inf: none)
B_ORDER = 38    # input matrix: 0 B = R M^-1, 1 B = M^-1 R (E12)
MP_SIZE = 39

_DAMP_ORDER = ("Xu", "Xuu", "Xuuu", "Yv", "Yvv", "Yrv", "Yr", "Yvr", "Yrr",
               "Nv", "Nvv", "Nrv", "Nr", "Nvr", "Nrr")
INPUT_MATRIX_ORDERS = ("R_Minv", "Minv_R")


def mass_matrix(c: dict[str, float]) -> np.ndarray:
    """M of E6/E7 from a coefficient dictionary (kg, kg·m)."""
    m11 = c["m"] - c["Xudot"]
    m22 = c["m"] - c["Yvdot"]
    m23 = c["m"] * c["xg"] - c["Yrdot"]
    m32 = c["m"] * c["xg"] - c["Nvdot"]
    m33 = c["Iz"] - c["Nrdot"]
    return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m32, m33]])


@VESSELS.register
@dataclass(frozen=True)
class Cybership2(Component):
    """Cybership II, 1:70 scale supply ship model, 3 DOF (SPEC §2; Skjetne et al. 2004)."""

    kind: ClassVar[str] = "cybership2"
    summary: ClassVar[str] = "Cybership II 3-DOF model (m = 23.8 kg, L = 1.255 m)"

    params: Literal["paper_table2", "skjetne", "paper_literal_signs"] = option(
        "paper_table2", "parameter set", spec="§2.2 model_params")
    overrides: dict[str, float] = option({}, "per-coefficient values replacing the set's "
                                         "(names: " + ", ".join(COEFFICIENTS) + ")", spec="§2.2")
    c13_form: Literal["standard", "paper_table1"] = option(
        "standard", "Coriolis term c13: -m22 v - m23 r, or the paper's -m11 v - m23 r", spec="E7")
    actuation: Literal["full", "underactuated"] = option(
        "full", "'underactuated' sets tau_v = 0 after the control law", spec="§2.3")
    tau_max: Vec3 = option((math.inf,) * 3, "per-axis saturation |tau_i| <= tau_max_i (inf: none)",
                           unit="N, N, N·m", gt=0.0, finite=False, spec="§2.3")

    def check(self):
        for name in self.overrides:
            if name not in COEFFICIENTS:
                raise UnknownFieldError.make(f"overrides.{name}", self.overrides[name],
                                             COEFFICIENTS, "model coefficient")
        eig = np.linalg.eigvalsh(0.5 * (self.mass_matrix() + self.mass_matrix().T))
        if eig.min() <= 0.0:
            raise ConfigError("overrides", self.overrides,
                              "gives a mass matrix M that is not positive definite")

    def coefficients(self) -> dict[str, float]:
        """Every coefficient after overrides (SI units)."""
        return PARAMETER_SETS[self.params] | self.overrides

    def mass_matrix(self) -> np.ndarray:
        """M (E6/E7), kg and kg·m and kg·m²."""
        return mass_matrix(self.coefficients())

    def pack(self, input_matrix_order: str = "R_Minv") -> np.ndarray:
        """Packed parameter vector ``mp`` read by every kernel."""
        c = self.coefficients()
        M = self.mass_matrix()
        mp = np.zeros(MP_SIZE)
        mp[M_:M_ + 9] = M.ravel()
        mp[MINV:MINV + 9] = np.linalg.inv(M).ravel()
        mp[DAMP:DAMP + 15] = [c[k] for k in _DAMP_ORDER]
        mp[C13] = ("standard", "paper_table1").index(self.c13_form)
        mp[ACT] = ("full", "underactuated").index(self.actuation)
        mp[TAU_MAX:TAU_MAX + 3] = self.tau_max
        mp[B_ORDER] = INPUT_MATRIX_ORDERS.index(input_matrix_order)
        return mp


# ---------------------------------------------------------------------------------------------
# Kernels (scalars in, tuples out)


@kernel
def rot(psi, a, b, c):
    """R(psi) (a, b, c): body to earth frame (E4)."""
    cp, sp = np.cos(psi), np.sin(psi)
    return cp * a - sp * b, sp * a + cp * b, c


@kernel
def rot_t(psi, a, b, c):
    """R^T(psi) (a, b, c): earth to body frame (E4, E9)."""
    cp, sp = np.cos(psi), np.sin(psi)
    return cp * a + sp * b, -sp * a + cp * b, c


@kernel
def skew(r, a, b, c):
    """S(r) (a, b, c) (E9)."""
    return -r * b, r * a, 0.0 * c


@kernel
def matvec(mp, off, a, b, c):
    """The 3x3 matrix stored row-major at ``mp[off:off+9]`` times (a, b, c)."""
    return (mp[off] * a + mp[off + 1] * b + mp[off + 2] * c,
            mp[off + 3] * a + mp[off + 4] * b + mp[off + 5] * c,
            mp[off + 6] * a + mp[off + 7] * b + mp[off + 8] * c)


@kernel
def coriolis_damping(u, v, r, mp):
    """(C(nu) + D(nu)) nu (E6–E8), in N, N, N·m."""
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
    return (c13 * r + d11 * u,
            c23 * r + d22 * v + d23 * r,
            -c13 * u - c23 * v + d32 * v + d33 * r)


@kernel
def plant_rhs(x, tau, d, mp, dx):
    """Write (eta_dot, nu_dot) of E4/E5 with delta = M R^T d (E10) into ``dx[0:6]``.

    ``M^-1 delta = R^T d``, so the disturbance needs no multiplication by M.
    """
    psi, u, v, r = x[2], x[3], x[4], x[5]
    dx[0], dx[1], dx[2] = rot(psi, u, v, r)                              # E4
    n1, n2, n3 = coriolis_damping(u, v, r, mp)
    a1, a2, a3 = matvec(mp, MINV, tau[0] - n1, tau[1] - n2, tau[2] - n3)  # E5
    w1, w2, w3 = rot_t(psi, d[0], d[1], d[2])                            # E10
    dx[3], dx[4], dx[5] = a1 + w1, a2 + w2, a3 + w3


@kernel
def apply_b(psi, a, b, c, mp):
    """B(psi) (a, b, c), with B = R M^-1 (default) or M^-1 R (E12)."""
    if mp[B_ORDER] == 0.0:
        p, q, s = matvec(mp, MINV, a, b, c)
        return rot(psi, p, q, s)
    p, q, s = rot(psi, a, b, c)
    return matvec(mp, MINV, p, q, s)


@kernel
def apply_b_inv(psi, a, b, c, mp):
    """B^-1(psi) (a, b, c) = M R^T (default) or R^T M (E12)."""
    if mp[B_ORDER] == 0.0:
        p, q, s = rot_t(psi, a, b, c)
        return matvec(mp, M_, p, q, s)
    p, q, s = matvec(mp, M_, a, b, c)
    return rot_t(psi, p, q, s)


@kernel
def computed_torque(x, a1, a2, a3, mp):
    """tau = (C + D) nu + M R^T (a - S(r) eta_dot), which gives eta_ddot = a + d(t).

    The model-cancelling structure shared by the PD, ISMC and FITSMC laws (E21, E23).
    """
    psi, u, v, r = x[2], x[3], x[4], x[5]
    e1, e2, e3 = rot(psi, u, v, r)
    s1, s2, s3 = skew(r, e1, e2, e3)
    n1, n2, n3 = coriolis_damping(u, v, r, mp)
    p, q, s = rot_t(psi, a1 - s1, a2 - s2, a3 - s3)
    m1, m2, m3 = matvec(mp, M_, p, q, s)
    return n1 + m1, n2 + m2, n3 + m3


@kernel
def limit_tau(tau, mp):
    """Apply the actuation option and the per-axis saturation to ``tau`` in place (SPEC §2.3)."""
    if mp[ACT] == 1.0:
        tau[1] = 0.0
    for i in range(3):
        lim = mp[TAU_MAX + i]
        if tau[i] > lim:
            tau[i] = lim
        elif tau[i] < -lim:
            tau[i] = -lim


@kernel
def lumped_disturbance(x, dx, tau, mp, theta):
    """Θ := eta_ddot - B tau (E25), from the plant derivative ``dx`` at state ``x``.

    eta_ddot = R nu_dot + R S(r) nu; this is E43 exactly, whatever the model.
    """
    psi, r = x[2], x[5]
    a1, a2, a3 = rot(psi, dx[3], dx[4], dx[5])
    s1, s2, s3 = skew(r, dx[0], dx[1], dx[2])
    b1, b2, b3 = apply_b(psi, tau[0], tau[1], tau[2], mp)
    theta[0], theta[1], theta[2] = a1 + s1 - b1, a2 + s2 - b2, a3 + s3 - b3


def body_velocity(psi, deta):
    """nu = R^T(psi) eta_dot for arrays: the desired body velocity nu_d of E13 when given psi_d."""
    return np.stack(python(rot_t)(psi, deta[..., 0], deta[..., 1], deta[..., 2]), axis=-1)


__all__ = ["Cybership2", "VESSELS", "PARAMETER_SETS", "COEFFICIENTS", "mass_matrix", "plant_rhs",
           "coriolis_damping", "body_velocity"]
