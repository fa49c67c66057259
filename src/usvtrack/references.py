"""Reference trajectories eta_d(t) with analytic derivatives (SPEC §3.1, E13–E14).

Every reference is a member of the signal family of :mod:`usvtrack.signals`; ``pack()`` gives the
``(3, width)`` array the compiled loop evaluates. Units: x, y in m, psi in rad, t in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .config import Component, Registry, Vec3, option
from .signals import Signal, SignalComponent

REFERENCES = Registry("reference", "reference trajectory")

AXES = ("x", "y", "psi")
HeadingForm = Literal["linear", "fraction"]


@dataclass(frozen=True)
class Reference(SignalComponent):
    """Base: a desired pose eta_d(t) = (x_d, y_d, psi_d) in m, m, rad."""

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """eta_d, eta_d_dot, eta_d_ddot on times ``t`` (s), each of shape ``(len(t), 3)``."""
        out = self.derivatives(t)
        return out[:, 0], out[:, 1], out[:, 2]


def _heading(form: str, rate: float, offset: float) -> Signal:
    """psi_d = rate t + offset ("linear") or rate/(t + offset) ("fraction"), SPEC §3.1 note."""
    if form == "linear":
        return Signal(bias=offset, rate=rate)
    return Signal(hyper=(rate, offset))


@REFERENCES.register
@dataclass(frozen=True)
class Ideal(Reference):
    """Figs 2–3: eta_d = [15 sin(0.1t) + 0.15, 0.35t, sin(0.63t) + 0.1] (E14)."""

    kind: ClassVar[str] = "ideal"
    summary: ClassVar[str] = "Figs 2-3: [15 sin(0.1t)+0.15, 0.35t, sin(0.63t)+0.1]"

    def signals(self):
        return (Signal(bias=0.15, terms=(Signal.sine(15.0, 0.1),)),
                Signal(rate=0.35),
                Signal(bias=0.1, terms=(Signal.sine(1.0, 0.63),)))


@REFERENCES.register
@dataclass(frozen=True)
class Line(Reference):
    """Figs 4–6: eta_d = [0.05 pi t, 0.05 pi t, 0.2t + 2] (E14)."""

    kind: ClassVar[str] = "line"
    summary: ClassVar[str] = "Figs 4-6: [0.05 pi t, 0.05 pi t, 0.2t+2]"

    heading_form: HeadingForm = option("linear", "psi_d = 0.2t + 2 or 0.2/(t + 2)", spec="§3.1 heading_form")

    def signals(self):
        speed = 0.05 * math.pi
        return Signal(rate=speed), Signal(rate=speed), _heading(self.heading_form, 0.2, 2.0)


@REFERENCES.register
@dataclass(frozen=True)
class Ellipse(Reference):
    """Figs 7a, 8: eta_d = [10 sin(0.02 pi t), 2 cos(0.02 pi t), 0.1t + 2] (E14)."""

    kind: ClassVar[str] = "ellipse"
    summary: ClassVar[str] = "Figs 7a, 8: [10 sin(0.02 pi t), 2 cos(0.02 pi t), 0.1t+2]"

    heading_form: HeadingForm = option("linear", "psi_d = 0.1t + 2 or 0.1/(t + 2)", spec="§3.1 heading_form")

    def signals(self):
        w = 0.02 * math.pi
        return (Signal(terms=(Signal.sine(10.0, w),)), Signal(terms=((2.0, w, 0.0),)),
                _heading(self.heading_form, 0.1, 2.0))


@REFERENCES.register
@dataclass(frozen=True)
class Wave(Reference):
    """Figs 7b, 9: eta_d = [t, 10 sin(0.02 pi t), 0] (E14)."""

    kind: ClassVar[str] = "wave"
    summary: ClassVar[str] = "Figs 7b, 9: [t, 10 sin(0.02 pi t), 0]"

    def signals(self):
        return Signal(rate=1.0), Signal(terms=(Signal.sine(10.0, 0.02 * math.pi),)), Signal()


@REFERENCES.register
@dataclass(frozen=True)
class Constant(Reference):
    """Hold a pose (station keeping)."""

    kind: ClassVar[str] = "constant"
    summary: ClassVar[str] = "hold a constant pose eta_d = eta"

    eta: Vec3 = option((0.0, 0.0, 0.0), "pose to hold", unit="m, m, rad")

    def signals(self):
        return tuple(Signal(bias=v) for v in self.eta)


@dataclass(frozen=True)
class Term(Component):
    """One cosine term ``amplitude * cos(omega t + phase)`` on one axis."""

    axis: Literal["x", "y", "psi"] = option("x", "axis the term acts on")
    amplitude: float = option(0.0, "amplitude (unit of the axis)")
    omega: float = option(0.0, "angular frequency", unit="rad/s")
    phase: float = option(0.0, "phase", unit="rad")


def harmonic_signals(bias, rate, terms) -> tuple[Signal, Signal, Signal]:
    """Per-axis signals ``bias + rate t + sum amplitude cos(omega t + phase)``."""
    return tuple(Signal(bias=bias[i], rate=rate[i],
                        terms=tuple((k.amplitude, k.omega, k.phase) for k in terms if k.axis == a))
                 for i, a in enumerate(AXES))


@REFERENCES.register
@dataclass(frozen=True)
class Harmonic(Reference):
    """General reference: per axis bias + rate t + sum of cosines."""

    kind: ClassVar[str] = "harmonic"
    summary: ClassVar[str] = "general: bias + rate*t + sum amplitude*cos(omega t + phase), per axis"

    bias: Vec3 = option((0.0, 0.0, 0.0), "constant part", unit="m, m, rad")
    rate: Vec3 = option((0.0, 0.0, 0.0), "linear rate", unit="m/s, m/s, rad/s")
    terms: tuple[Term, ...] = option((), "cosine terms: [[reference.terms]] tables with axis, "
                                     "amplitude, omega (rad/s), phase (rad)")

    def signals(self):
        return harmonic_signals(self.bias, self.rate, self.terms)


__all__ = ["REFERENCES", "Reference", "Ideal", "Line", "Ellipse", "Wave", "Constant", "Harmonic",
           "Term"]
