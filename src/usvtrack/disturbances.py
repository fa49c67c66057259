"""Environmental disturbances d(t) (SPEC §3.2, E15).

d(t) is an earth-frame acceleration (m/s², m/s², rad/s²) entering the plant as
delta = M R^T(psi) d (E10). The paper's captions call it Θ; in usvtrack Θ is the lumped term of
E25/E43, which contains d. Every disturbance is a member of the signal family of
:mod:`usvtrack.signals`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .config import Registry, Vec3, option
from .references import Term, harmonic_signals
from .signals import Signal, SignalComponent

DISTURBANCES = Registry("disturbance", "disturbance", default="none")


@dataclass(frozen=True)
class Disturbance(SignalComponent):
    """Base: d(t) in m/s², m/s², rad/s²."""

    def evaluate(self, t) -> np.ndarray:
        """d on times ``t`` (s), shape ``(len(t), 3)``."""
        return self.derivatives(t)[:, 0]


@DISTURBANCES.register
@dataclass(frozen=True)
class NoDisturbance(Disturbance):
    kind: ClassVar[str] = "none"
    summary: ClassVar[str] = "d = 0 (Figs 2-3)"

    def signals(self):
        return Signal(), Signal(), Signal()


@DISTURBANCES.register
@dataclass(frozen=True)
class Const(Disturbance):
    kind: ClassVar[str] = "const"
    summary: ClassVar[str] = "constant d = [5, 5, 5] (Fig 4a)"

    value: Vec3 = option((5.0, 5.0, 5.0), "constant disturbance", unit="m/s², m/s², rad/s²", spec="E15")

    def signals(self):
        return tuple(Signal(bias=v) for v in self.value)


OffsetForm = Literal["minus2", "square", "half"]


def _captioned(amplitude: float, omega: float, form: str, has_t: bool = True) -> Signal:
    """``amplitude cos(omega t)`` followed by the caption's trailing "2" read as ``form`` (SPEC §3.2):
    ``"minus2"``: - 2; ``"square"``: cos²; ``"half"``: / 2. ``has_t=False`` freezes t (cos(0.3 pi))."""
    if not has_t:
        c = math.cos(omega)
        value = {"minus2": amplitude * c - 2.0, "square": amplitude * c * c, "half": amplitude * c / 2}[form]
        return Signal(bias=value)
    if form == "minus2":
        return Signal(bias=-2.0, terms=((amplitude, omega, 0.0),))
    if form == "square":  # A cos²(wt) = A/2 + A/2 cos(2wt)
        return Signal(bias=amplitude / 2, terms=((amplitude / 2, 2 * omega, 0.0),))
    return Signal(terms=((amplitude / 2, omega, 0.0),))


@dataclass(frozen=True)
class _Captioned(Disturbance):
    """[A cos(0.1 pi t) "2", B cos(0.1 pi t), 3 cos(0.3 pi t) "2"] of the paper's captions (E15)."""

    amplitudes: ClassVar[tuple[float, float]] = (0.0, 0.0)

    dist_offset_form: OffsetForm = option("minus2", "reading of the caption's trailing '2'", spec="§3.2")
    dist_third_has_t: bool = option(True, "read 3 cos(0.3 pi) as 3 cos(0.3 pi t)", spec="§3.2")

    def signals(self):
        w = 0.1 * math.pi
        a, b = self.amplitudes
        return (_captioned(a, w, self.dist_offset_form),
                Signal(terms=((b, w, 0.0),)),
                _captioned(3.0, 0.3 * math.pi, self.dist_offset_form, self.dist_third_has_t))


@DISTURBANCES.register
@dataclass(frozen=True)
class TV1(_Captioned):
    kind: ClassVar[str] = "tv1"
    summary: ClassVar[str] = "Fig 4b-6: [24 cos(0.1 pi t) - 2, 20 cos(0.1 pi t), 3 cos(0.3 pi t) - 2]"
    amplitudes: ClassVar[tuple[float, float]] = (24.0, 20.0)


@DISTURBANCES.register
@dataclass(frozen=True)
class TV2(_Captioned):
    kind: ClassVar[str] = "tv2"
    summary: ClassVar[str] = "Figs 7-9: [200 cos(0.1 pi t) - 2, 200 cos(0.1 pi t), 3 cos(0.3 pi t) - 2]"
    amplitudes: ClassVar[tuple[float, float]] = (200.0, 200.0)


@DISTURBANCES.register
@dataclass(frozen=True)
class Harmonic(Disturbance):
    """General disturbance: per axis bias + sum amplitude cos(omega t + phase)."""

    kind: ClassVar[str] = "harmonic"
    summary: ClassVar[str] = "general: bias + sum amplitude*cos(omega t + phase), per axis"

    bias: Vec3 = option((0.0, 0.0, 0.0), "constant part", unit="m/s², m/s², rad/s²")
    terms: tuple[Term, ...] = option((), "cosine terms: [[disturbance.terms]] tables with axis, "
                                     "amplitude, omega (rad/s), phase (rad)")

    def signals(self):
        return harmonic_signals(self.bias, (0.0, 0.0, 0.0), self.terms)


__all__ = ["DISTURBANCES", "Disturbance", "NoDisturbance", "Const", "TV1", "TV2", "Harmonic"]
