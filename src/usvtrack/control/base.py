"""The controller contract.

A controller is a frozen dataclass of options plus two compiled functions with the signatures of
:mod:`usvtrack._jit`:

* ``law(t, x, z, ref, theta_hat, cp, mp, tau, aux)`` writes the control ``tau`` (N, N, N·m) and the
  diagnostic outputs ``aux`` (for example the sliding variable);
* ``zdot(t, x, z, ref, cp, mp, dz)`` writes the derivative of the controller's own states ``z``
  (integrals of the error, ...), integrated together with the plant.

``cp = pack()`` is the controller's parameter vector. The law is evaluated once per step and held
over the step (zero-order hold, SPEC §9.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import entry, kernel
from ..config import Component, Registry
from ..model import rot

CONTROLLERS = Registry("controller", "controller")


@entry
def no_states(t, x, z, ref, cp, mp, dz):
    """``zdot`` of a controller without states."""
    return


@kernel
def tracking_errors(x, ref):
    """e = eta - eta_d and e_dot = R(psi) nu - eta_d_dot (E16, E30): a 6-tuple."""
    d1, d2, d3 = rot(x[2], x[3], x[4], x[5])
    return (x[0] - ref[0], x[1] - ref[1], x[2] - ref[2],
            d1 - ref[3], d2 - ref[4], d3 - ref[5])


@dataclass(frozen=True)
class Controller(Component):
    """Base class of controllers; see the module docstring for the contract.

    Class attributes
    ----------------
    state_labels : tuple of str
        Names of the controller states (columns of the time series).
    aux_labels : tuple of str
        Names of the diagnostic outputs written by ``law``.
    law, zdot
        The compiled functions.
    """

    state_labels: ClassVar[tuple[str, ...]] = ()
    aux_labels: ClassVar[tuple[str, ...]] = ()
    law: ClassVar = None
    zdot: ClassVar = no_states

    def pack(self) -> np.ndarray:
        """Parameter vector ``cp`` for the compiled law."""
        raise NotImplementedError

    def kernels(self):
        """``(law, zdot)``."""
        cls = type(self)
        return cls.law, cls.zdot

    def needs_estimate(self) -> bool:
        """Whether the law uses the observer's estimate theta_hat."""
        return False

    def initial_state(self, eta0, nu0) -> np.ndarray:
        """Initial controller state (zeros: integrals start at 0, SPEC §3.3)."""
        return np.zeros(len(self.state_labels))
