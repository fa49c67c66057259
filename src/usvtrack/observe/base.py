"""The observer contract.

An observer is a frozen dataclass of options plus one compiled function with the signature of
:mod:`usvtrack._jit`: ``obs(t, x, zo, tau, op, mp, dzo)`` writes the derivative of its states ``zo``,
driven by the measured plant state ``x = [eta, nu]`` and the applied ``tau``. Its estimate of the
lumped disturbance Θ (E25) is the slice ``zo[theta_index : theta_index + 3]``; the controller
receives it at the start of every step (SPEC §8, item 5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import entry
from ..config import Component, Registry

OBSERVERS = Registry("observer", "observer", default="none")


@entry
def no_dynamics(t, x, zo, tau, op, mp, dzo):
    """``obs`` of the absent observer."""
    return


@dataclass(frozen=True)
class Observer(Component):
    """Base class of observers; see the module docstring for the contract."""

    state_labels: ClassVar[tuple[str, ...]] = ()
    theta_index: ClassVar[int] = 0
    obs: ClassVar = no_dynamics

    def pack(self) -> np.ndarray:
        return np.zeros(1)

    def kernel(self):
        return type(self).obs

    def initial_state(self, eta0, nu0) -> np.ndarray:
        return np.zeros(len(self.state_labels))

    def design(self) -> dict:
        """Options of the design model the observer fixes for the controller too
        (``input_matrix_order``, E12)."""
        return {}


@OBSERVERS.register
@dataclass(frozen=True)
class NoObserver(Observer):
    kind: ClassVar[str] = "none"
    summary: ClassVar[str] = "no observer (theta_hat = 0)"
