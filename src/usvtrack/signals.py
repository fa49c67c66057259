"""One analytic signal family for every reference trajectory and disturbance.

Per axis,

.. math::  s(t) = c_0 + c_1 t + \\frac{a}{t + t_0} + \\sum_k A_k \\cos(\\omega_k t + \\phi_k),

with exact first and second derivatives. Every named reference (E14) and disturbance (E15) of the
paper is a member (``sin x = cos(x - pi/2)``; ``cos^2 x = (1 + cos 2x)/2``; the hyperbolic term is the
``heading_form = "fraction"`` reading), so one compiled kernel serves all of them.

A signal is packed as a row ``[c0, c1, a, t0, A1, w1, phi1, A2, w2, phi2, ...]``; three rows (one per
axis) make a ``(3, width)`` array. Rows are padded with zero-amplitude terms to a common width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import kernel, python
from .config import Component

HEAD = 4  # c0, c1, a, t0


@dataclass(frozen=True)
class Signal:
    """One axis of the family: bias, rate, hyperbolic term ``a/(t + t0)`` and cosine terms.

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
    """

    bias: float = 0.0
    rate: float = 0.0
    hyper: tuple[float, float] = (0.0, 1.0)
    terms: tuple[tuple[float, float, float], ...] = ()

    @staticmethod
    def sine(amplitude: float, omega: float, phase: float = 0.0) -> tuple[float, float, float]:
        """The cosine term equal to ``amplitude * sin(omega t + phase)``."""
        return (amplitude, omega, phase - math.pi / 2)

    def row(self, width: int) -> np.ndarray:
        out = np.zeros(width)
        out[:HEAD] = (self.bias, self.rate, *self.hyper)
        for k, term in enumerate(self.terms):
            out[HEAD + 3 * k:HEAD + 3 * k + 3] = term
        return out

    @property
    def width(self) -> int:
        return HEAD + 3 * len(self.terms)


def pack(signals: tuple[Signal, Signal, Signal], width: int | None = None) -> np.ndarray:
    """Pack three axis signals into a ``(3, width)`` array (``width`` at least the widest)."""
    w = max(max(s.width for s in signals), width or 0)
    return np.stack([s.row(w) for s in signals])


@kernel
def evaluate(t, packed, axis, order):
    """Value and, up to ``order`` (0, 1 or 2), the first and second time derivatives of signal
    ``packed[axis]`` at time ``t`` (s); derivatives above ``order`` are returned as 0.

    Works on a scalar ``t`` when compiled and element-wise on a NumPy array through ``.py_func``.
    (The row is indexed in place: a row view would cost a reference-count round trip per call.)
    """
    c0, c1, a, t0 = packed[axis, 0], packed[axis, 1], packed[axis, 2], packed[axis, 3]
    v = c0 + c1 * t
    dv = c1 + 0.0 * t
    ddv = 0.0 * t
    if a != 0.0:
        q = 1.0 / (t + t0)
        v = v + a * q
        dv = dv - a * q * q
        ddv = ddv + 2.0 * a * q * q * q
    for k in range(HEAD, packed.shape[1] - 2, 3):
        amp = packed[axis, k]
        if amp != 0.0:
            w = packed[axis, k + 1]
            arg = w * t + packed[axis, k + 2]
            c = np.cos(arg)
            v = v + amp * c
            if order > 0:
                dv = dv - amp * w * np.sin(arg)
                ddv = ddv - amp * w * w * c
    return v, dv, ddv


def evaluate_array(packed: np.ndarray, t) -> np.ndarray:
    """Evaluate a packed ``(3, width)`` signal on times ``t``: array ``(len(t), 3, 3)`` indexed as
    ``[time, derivative order, axis]``."""
    t = np.asarray(t, dtype=float)
    out = np.empty((t.size, 3, 3))
    for axis in range(3):
        for order, values in enumerate(python(evaluate)(t, packed, axis, 2)):
            out[:, order, axis] = values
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
