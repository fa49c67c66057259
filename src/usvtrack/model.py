"""The 3-DOF maneuvering model shared by every vessel (SPEC §2, E4–E13) and its compiled terms.

State: ``eta = (x, y, psi)`` in the earth (NED) frame (m, m, rad) and ``nu = (u, v, r)`` in the body
frame (m/s, m/s, rad/s); input ``tau = (X, Y, N)`` (N, N, N·m). The paper's environmental
disturbance ``d(t)`` is an earth-frame acceleration (m/s², m/s², rad/s²) that enters as
``delta = M R^T(psi) d`` (E10). A vessel (:mod:`usvtrack.vessels`) supplies its mass matrix M and
its hydrodynamics ``C(nu_r) nu_r + D(nu_r) nu_r``; everything else here is the same for every hull:
kinematics (E4), the input matrix B (E12), the computed-torque structure of the laws (E21, E23),
the lumped disturbance Θ (E25/E43) and the plant derivative (E5, with a current as in
docs/environment.md).

The model vector ``mp`` that every kernel receives starts with a head common to all vessels::

    mp[M_:M_+9]       M, row-major (kg, kg·m, kg·m²)
    mp[MINV:MINV+9]   M^-1
    mp[B_ORDER]       input matrix: 0 B = R M^-1, 1 B = M^-1 R (E12)
    mp[N_HAT:+3]      C(nu^) nu^ + D(nu^) nu^ at the controller's state nu^   } refreshed by the loop
    mp[C_HAT:+9]      C(nu^), row-major                                       } at every control
    mp[D_HAT:+9]      D(nu^), row-major                                       } instant
    mp[DECOUPLED]     1 when M and M^-1 decouple surge from sway and yaw, else 0
    mp[HEAD:]         the vessel's own coefficients

The kernels are written on scalars; their plain-Python functions (``.py_func``) serve set-up code
on scalars too. The rotations take their sine and cosine from :mod:`usvtrack.trig` (scalars only),
so array post-processing uses NumPy (:func:`body_velocity`).
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .trig import sincos

M_ = 0
MINV = 9
B_ORDER = 18
N_HAT = 19
C_HAT = 22
D_HAT = 31
DECOUPLED = 40
HEAD = 41

INPUT_MATRIX_ORDERS = ("R_Minv", "Minv_R")


def pack_head(M: np.ndarray, input_matrix_order: str = "R_Minv") -> np.ndarray:
    """The common head of ``mp`` for mass matrix ``M`` (model-term slots zero)."""
    mp = np.zeros(HEAD)
    Minv = np.linalg.inv(M)
    mp[M_:M_ + 9] = M.ravel()
    mp[MINV:MINV + 9] = Minv.ravel()
    mp[B_ORDER] = INPUT_MATRIX_ORDERS.index(input_matrix_order)
    mp[DECOUPLED] = float(all(A[0, 1] == A[0, 2] == A[1, 0] == A[2, 0] == 0.0 for A in (M, Minv)))
    return mp


# ---------------------------------------------------------------------------------------------
# Kernels (scalars in, tuples out)


@kernel
def rot(psi, a, b, c):
    """R(psi) (a, b, c): body to earth frame (E4)."""
    sp, cp = sincos(psi)
    return cp * a - sp * b, sp * a + cp * b, c


@kernel
def rot_t(psi, a, b, c):
    """R^T(psi) (a, b, c): earth to body frame (E4, E9)."""
    sp, cp = sincos(psi)
    return cp * a + sp * b, -sp * a + cp * b, c


@kernel
def skew(r, a, b, c):
    """S(r) (a, b, c) (E9)."""
    return -r * b, r * a, 0.0 * c


@kernel
def matvec(mp, off, a, b, c):
    """M (``off = M_``) or M^-1 (``off = MINV``), stored row-major at ``mp[off:off+9]``, times
    (a, b, c). Where surge is decoupled (``mp[DECOUPLED]``: a hull symmetric about its centre plane
    with y_g = 0, as Cybership II's M of E6 and the Otter's of docs/vessels.md V4–V6) the four zero
    entries are not multiplied: the same value but for the sign of a zero, and a vessel's
    specialised loops have the switch compiled in."""
    if mp[DECOUPLED] != 0.0:
        return (mp[off] * a,
                mp[off + 4] * b + mp[off + 5] * c,
                mp[off + 7] * b + mp[off + 8] * c)
    return (mp[off] * a + mp[off + 1] * b + mp[off + 2] * c,
            mp[off + 3] * a + mp[off + 4] * b + mp[off + 5] * c,
            mp[off + 6] * a + mp[off + 7] * b + mp[off + 8] * c)


@kernel
def cd_apply(mp, a, b, c):
    """(C(nu^) + D(nu^)) (a, b, c) with the matrices of the last control instant (N, N, N·m).

    Each row is one running sum over C's then D's entries, so that with (a, b, c) = nu^ it repeats
    the arithmetic of the vessels' own ``hydro`` kernels term by term.
    """
    out0 = mp[C_HAT] * a + mp[C_HAT + 1] * b + mp[C_HAT + 2] * c
    out0 = out0 + mp[D_HAT] * a + mp[D_HAT + 1] * b + mp[D_HAT + 2] * c
    out1 = mp[C_HAT + 3] * a + mp[C_HAT + 4] * b + mp[C_HAT + 5] * c
    out1 = out1 + mp[D_HAT + 3] * a + mp[D_HAT + 4] * b + mp[D_HAT + 5] * c
    out2 = mp[C_HAT + 6] * a + mp[C_HAT + 7] * b + mp[C_HAT + 8] * c
    out2 = out2 + mp[D_HAT + 6] * a + mp[D_HAT + 7] * b + mp[D_HAT + 8] * c
    return out0, out1, out2


@kernel
def accelerations(x, tau, n1, n2, n3, mp, dx):
    """Write (eta_dot, nu_dot) of E4/E5 into ``dx[0:6]`` for hydrodynamic forces n = C nu + D nu
    (without the disturbance: :func:`disturb`)."""
    psi, u, v, r = x[2], x[3], x[4], x[5]
    dx[0], dx[1], dx[2] = rot(psi, u, v, r)                              # E4
    dx[3], dx[4], dx[5] = matvec(mp, MINV, tau[0] - n1, tau[1] - n2, tau[2] - n3)  # E5


@kernel
def disturb(psi, d, dx):
    """Add the paper's disturbance to nu_dot in ``dx[3:6]``: it enters as delta = M R^T d (E10), and
    ``M^-1 delta = R^T d`` needs no multiplication by M. The loop skips it where d is identically
    zero (``0 * x`` is not folded away in IEEE arithmetic)."""
    w1, w2, w3 = rot_t(psi, d[0], d[1], d[2])                            # E10
    dx[3], dx[4], dx[5] = dx[3] + w1, dx[4] + w2, dx[5] + w3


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

    The model-cancelling structure shared by the PD, ISMC and FITSMC laws (E21, E23). ``x`` is the
    state the controller sees; (C + D) nu is the vessel's, evaluated there by the loop (``mp[N_HAT]``).
    """
    psi, r = x[2], x[5]
    e1, e2, e3 = rot(psi, x[3], x[4], r)
    s1, s2, s3 = skew(r, e1, e2, e3)
    p, q, s = rot_t(psi, a1 - s1, a2 - s2, a3 - s3)
    m1, m2, m3 = matvec(mp, M_, p, q, s)
    return mp[N_HAT] + m1, mp[N_HAT + 1] + m2, mp[N_HAT + 2] + m3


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
    cp, sp = np.cos(psi), np.sin(psi)          # arrays: NumPy's sine and cosine (rot_t takes scalars)
    return np.stack((cp * deta[..., 0] + sp * deta[..., 1], -sp * deta[..., 0] + cp * deta[..., 1],
                     deta[..., 2]), axis=-1)


__all__ = ["rot", "rot_t", "skew", "matvec", "cd_apply", "accelerations", "disturb", "apply_b",
           "apply_b_inv", "computed_torque", "lumped_disturbance", "body_velocity", "pack_head",
           "M_", "MINV", "B_ORDER", "N_HAT", "C_HAT", "D_HAT", "DECOUPLED", "HEAD", "INPUT_MATRIX_ORDERS"]
