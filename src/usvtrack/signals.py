"""One analytic signal family for every reference trajectory and disturbance.

Per axis,

.. math::  s(t) = c_0 + c_1 t + \\frac{a}{t + t_0} + \\sum_k A_k \\cos(\\omega_k t + \\phi_k)
           + \\sum_j h_j S\\Big(\\frac{t - t_j}{T_j}\\Big) + \\sum_l g_l T_l P\\Big(\\frac{t - t_l}{T_l}\\Big),

with exact first and second derivatives. Every named reference (E14) and disturbance (E15) of the
paper is a member (``sin x = cos(x - pi/2)``; ``cos^2 x = (1 + cos 2x)/2``; the hyperbolic term is the
``heading_form = "fraction"`` reading), so one compiled kernel serves all of them. ``S`` is the
minimum-jerk smooth step from 0 to 1 over ``[t_j, t_j + T_j]`` and ``P`` its integral, a smooth
change of slope by ``g_l`` (docs/benchmark.md T1, T2): moves between set points and paths of straight
legs with rounded corners.

The heading row may instead be the direction of the path's velocity (``tangent``, docs/benchmark.md
T3-T5): psi_d = atan2(y_d_dot, x_d_dot) on the branch within pi of the row's own signal (the *guide*
heading), with exact derivatives from the path's first three derivatives.

A signal is packed as a row ``[c0, c1, a, t0, n_cos, n_step, n_ramp, tangent, A1, w1, phi1, ...,
h1, t1, T1, ..., g1, t1, T1, ...]`` (the cosine, step and ramp triples in that order); three rows
(one per axis) make a ``(3, width)`` array. Rows are padded with zeros to a common width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import kernel
from .config import Component
from .trig import sin, sincos

A_HYPER, N_COS, N_STEP, N_RAMP, TANGENT = 2, 4, 5, 6, 7
HEAD = 8  # c0, c1, a, t0, n_cos, n_step, n_ramp, tangent


@dataclass(frozen=True)
class Signal:
    """One axis of the family: bias, rate, hyperbolic term ``a/(t + t0)``, cosine terms, smooth
    steps and smooth ramps.

    Parameters
    ----------
    bias : float
        c0, in the unit of the signal.
    rate : float
        c1, unit per second.
    hyper : tuple of float
        ``(a, t0)`` with ``t0 > 0``; ``a = 0`` switches the term off.
    terms : tuple of (amplitude, omega, phase)
        Cosine terms; omega in rad/s, phase in rad.
    steps : tuple of (height, start, duration)
        Smooth steps ``height * S((t - start) / duration)`` (docs/benchmark.md T1); duration > 0 s.
    ramps : tuple of (slope, start, duration)
        Smooth changes of slope ``slope * duration * P((t - start) / duration)`` (T2): the rate
        grows by ``slope`` (unit/s) over the duration.
    tangent : bool
        Heading row only: the signal is the direction of the path velocity (T3), on the branch
        within pi of this row's own value (the guide heading).
    """

    bias: float = 0.0
    rate: float = 0.0
    hyper: tuple[float, float] = (0.0, 1.0)
    terms: tuple[tuple[float, float, float], ...] = ()
    steps: tuple[tuple[float, float, float], ...] = ()
    ramps: tuple[tuple[float, float, float], ...] = ()
    tangent: bool = False

    @staticmethod
    def sine(amplitude: float, omega: float, phase: float = 0.0) -> tuple[float, float, float]:
        """The cosine term equal to ``amplitude * sin(omega t + phase)``."""
        return (amplitude, omega, phase - math.pi / 2)

    def row(self, width: int) -> np.ndarray:
        out = np.zeros(width)
        out[:HEAD] = (self.bias, self.rate, *self.hyper, len(self.terms), len(self.steps),
                      len(self.ramps), float(self.tangent))
        for k, term in enumerate((*self.terms, *self.steps, *self.ramps)):
            out[HEAD + 3 * k:HEAD + 3 * k + 3] = term
        return out

    @property
    def width(self) -> int:
        return HEAD + 3 * (len(self.terms) + len(self.steps) + len(self.ramps))


def pack(signals: tuple[Signal, Signal, Signal], width: int | None = None) -> np.ndarray:
    """Pack three axis signals into a ``(3, width)`` array (``width`` at least the widest)."""
    w = max(max(s.width for s in signals), width or 0)
    return np.stack([s.row(w) for s in signals])


def counts(packed: np.ndarray) -> tuple:
    """Per axis of a packed signal: (tangent heading, hyperbolic term, cosine, step and ramp
    terms, shared first cosine), the entries that fix the code paths of its evaluation (the first
    two are 0 or 1; the last is :func:`shares`)."""
    rows = np.asarray(packed, dtype=float)
    return tuple((int(row[TANGENT] != 0.0), int(row[A_HYPER] != 0.0), int(row[N_COS]),
                  int(row[N_STEP]), int(row[N_RAMP]), share)
                 for row, share in zip(rows, shares(rows)))


def shares(packed: np.ndarray) -> tuple[int, ...]:
    """Per axis: the first axis whose first cosine term has the same frequency and phase as this
    axis's (a value of both that another axis shares), else -1. The paper's disturbances E15 drive
    surge and sway at one frequency: their sine and cosine are computed once per time
    (:func:`first_term`), as a hand-written loop would. A tangent heading row shares nothing."""
    rows = np.asarray(packed, dtype=float)
    key = [(row[HEAD + 1], row[HEAD + 2]) if row[N_COS] > 0 and row[TANGENT] == 0.0 else None
           for row in rows]
    return tuple(next(j for j in range(len(rows)) if key[j] == key[i])
                 if key[i] is not None and key.count(key[i]) > 1 else -1 for i in range(len(rows)))


def counts_of(Q) -> tuple:
    """:func:`counts` of each packed signal of a run's ``Q`` (reference, disturbance)."""
    return tuple(counts(q) for q in Q)


def is_zero(packed: np.ndarray) -> bool:
    """Whether a packed signal is identically zero (every row: no bias, rate, hyperbolic term,
    tangent heading, and every term's amplitude, height or slope zero)."""
    for row in np.asarray(packed, dtype=float):
        n = int(row[N_COS] + row[N_STEP] + row[N_RAMP])
        if row[0] != 0.0 or row[1] != 0.0 or row[2] != 0.0 or row[TANGENT] != 0.0:
            return False
        if np.any(row[HEAD:HEAD + 3 * n:3] != 0.0):
            return False
    return True


@kernel
def _clamp(u):
    """u clipped to [0, 1] (scalars and arrays)."""
    return np.minimum(np.maximum(u, 0.0), 1.0)


@kernel
def _row(t, packed, axis, order):
    """Value, first and second derivative of the family member ``packed[axis]`` (T1, T2 and the
    terms of the module docstring); the derivatives of cosine, step and ramp terms only for
    ``order > 0``."""
    return counted(t, packed, axis, order, packed[axis, A_HYPER] != 0.0, int(packed[axis, N_COS]),
                   int(packed[axis, N_STEP]), int(packed[axis, N_RAMP]), False, 0.0, 0.0)


@kernel
def first_term(t, packed, axis):
    """The sine and cosine of the first cosine term's argument of ``packed[axis]`` at ``t``, as
    :func:`counted` computes them (for the axes that share it: :func:`shares`)."""
    return sincos(packed[axis, HEAD + 1] * t + packed[axis, HEAD + 2])


@kernel
def counted(t, packed, axis, order, hyperbolic, n_cos, n_step, n_ramp, given, s_given, c_given):
    """:func:`_row` with the row's term counts given, and whether its hyperbolic term is there
    (constants in a specialised loop, :mod:`usvtrack.sim.special`, where the code of absent terms
    vanishes: the lock-step lanes, which select where a scalar loop branches, would otherwise
    compute the term's division in every lane and discard it). ``given``: the first cosine term's
    sine and cosine are ``s_given``, ``c_given`` (:func:`first_term`, shared with another axis)."""
    c0, c1, a, t0 = packed[axis, 0], packed[axis, 1], packed[axis, 2], packed[axis, 3]
    v = c0 + c1 * t
    dv = c1 + 0.0 * t
    ddv = 0.0 * t
    if hyperbolic:
        q = 1.0 / (t + t0)
        v = v + a * q
        dv = dv - a * q * q
        ddv = ddv + 2.0 * a * q * q * q
    k0 = HEAD
    k1 = k0 + 3 * n_cos
    for k in range(k0, k1, 3):
        amp = packed[axis, k]
        if amp != 0.0:
            w = packed[axis, k + 1]
            if given and k == k0:
                s, c = s_given, c_given
            else:
                s, c = sincos(w * t + packed[axis, k + 2])
            v = v + amp * c
            if order > 0:
                dv = dv - amp * w * s
                ddv = ddv - amp * w * w * c
    k2 = k1 + 3 * n_step
    for k in range(k1, k2, 3):                  # smooth steps (T1)
        h = packed[axis, k]
        if h != 0.0:
            T = packed[axis, k + 2]
            u = _clamp((t - packed[axis, k + 1]) / T)
            v = v + h * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
            if order > 0:
                dv = dv + h * 30.0 * u * u * (1.0 - u) * (1.0 - u) / T
                ddv = ddv + h * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T)
    k3 = k2 + 3 * n_ramp
    for k in range(k2, k3, 3):                  # smooth ramps (T2)
        g = packed[axis, k]
        if g != 0.0:
            T = packed[axis, k + 2]
            s = (t - packed[axis, k + 1]) / T
            u = _clamp(s)
            v = v + g * T * (u * u * u * u * (2.5 - 3.0 * u + u * u) + np.maximum(s - 1.0, 0.0))
            if order > 0:
                dv = dv + g * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
                ddv = ddv + g * 30.0 * u * u * (1.0 - u) * (1.0 - u) / T
    return v, dv, ddv


@kernel
def _row_jerk(t, packed, axis):
    """Third time derivative of the family member ``packed[axis]``."""
    a, t0 = packed[axis, 2], packed[axis, 3]
    j = 0.0 * t
    if a != 0.0:
        q = 1.0 / (t + t0)
        j = j - 6.0 * a * q * q * q * q
    k0 = HEAD
    k1 = k0 + 3 * int(packed[axis, N_COS])
    for k in range(k0, k1, 3):
        amp = packed[axis, k]
        if amp != 0.0:
            w = packed[axis, k + 1]
            j = j + amp * w * w * w * sin(w * t + packed[axis, k + 2])
    k2 = k1 + 3 * int(packed[axis, N_STEP])
    for k in range(k1, k2, 3):
        h = packed[axis, k]
        if h != 0.0:
            T = packed[axis, k + 2]
            u = _clamp((t - packed[axis, k + 1]) / T)
            inside = (u * (1.0 - u) > 0.0) * 1.0
            j = j + inside * h * 60.0 * (1.0 - 6.0 * u + 6.0 * u * u) / (T * T * T)
    k3 = k2 + 3 * int(packed[axis, N_RAMP])
    for k in range(k2, k3, 3):
        g = packed[axis, k]
        if g != 0.0:
            T = packed[axis, k + 2]
            u = _clamp((t - packed[axis, k + 1]) / T)
            j = j + g * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T)
    return j


@kernel
def _tangent(t, packed, order):
    """psi_d as the direction of the path velocity (T3) and its derivatives (T4, T5)."""
    guide = _row(t, packed, 2, 0)[0]
    _, dx, ddx = _row(t, packed, 0, 1)
    _, dy, ddy = _row(t, packed, 1, 1)
    sg, cg = sincos(guide)
    v = guide + np.arctan2(cg * dy - sg * dx, cg * dx + sg * dy)
    speed2 = dx * dx + dy * dy
    cross = dx * ddy - dy * ddx
    dv = 0.0 * t
    ddv = 0.0 * t
    if order > 0:
        dv = cross / speed2
        jx, jy = _row_jerk(t, packed, 0), _row_jerk(t, packed, 1)
        ddv = ((dx * jy - dy * jx) * speed2 - 2.0 * cross * (dx * ddx + dy * ddy)) / (speed2 * speed2)
    return v, dv, ddv


@kernel
def evaluate(t, packed, axis, order):
    """Value and, up to ``order`` (0, 1 or 2), the first and second time derivatives of signal
    ``packed[axis]`` at time ``t`` (s); derivatives above ``order`` are returned as 0. A heading
    row (``axis = 2``) marked ``tangent`` is the direction of the velocity of rows 0 and 1 (T3).

    Written on scalars (:func:`evaluate_array` for arrays of times); the row is indexed in place
    (a row view would cost a reference-count round trip per call).
    """
    if axis == 2 and packed[2, TANGENT] != 0.0:
        return _tangent(t, packed, order)
    return _row(t, packed, axis, order)


def evaluate_array(packed: np.ndarray, t) -> np.ndarray:
    """Evaluate a packed ``(3, width)`` signal on times ``t``: array ``(len(t), 3, 3)`` indexed as
    ``[time, derivative order, axis]``."""
    t = np.asarray(t, dtype=float).ravel()
    packed = np.ascontiguousarray(packed, dtype=float)
    out = np.empty((t.size, 3, 3))
    for i, ti in enumerate(t.tolist()):        # the compiled scalar kernel, time by time
        for axis in range(3):
            out[i, :, axis] = evaluate(ti, packed, axis, 2)
    return out


@dataclass(frozen=True)
class SignalComponent(Component):
    """A component described by one family member per axis: the base of references and
    disturbances."""

    def signals(self) -> tuple[Signal, Signal, Signal]:
        raise NotImplementedError

    def pack(self, width: int | None = None) -> np.ndarray:
        """``(3, width)`` array for the kernels."""
        return pack(self.signals(), width)

    def derivatives(self, t) -> np.ndarray:
        """``(len(t), 3, 3)`` array of value, first and second derivative (axis 1) per axis."""
        return evaluate_array(self.pack(), t)
