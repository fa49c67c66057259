"""The vessel contract: a hull is a component with a mass matrix and compiled hydrodynamics.

A vessel module defines a frozen dataclass deriving from :class:`Vessel`, registered in
:data:`VESSELS` under its ``model`` name, with

* ``mass_matrix()`` -> M (3x3: surge, sway, yaw; rigid body plus added mass);
* ``pack_coefficients()`` -> the vessel's own coefficient vector, stored after the common head of
  ``mp`` (layout in :mod:`usvtrack.model`);
* two compiled kernels (``@entry``, signatures in :mod:`usvtrack._jit`):
  ``hydro(u, v, r, mp) -> C(nu) nu + D(nu) nu`` at the velocity relative to the water, used by the
  plant at every Runge–Kutta stage, and ``matrices(u, v, r, mp, out)`` -> C(nu), D(nu), which the
  loop evaluates at the controller's state at every control instant for the laws;
* ``geometry()`` -> main dimensions (used by the environment and in the docs).

Every controller and observer works on every vessel: they see the vessel only through ``mp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from ..config import Component, Registry, Vec3, option
from ..model import B_ORDER, DECOUPLED, pack_head

VESSELS = Registry("vessel", "vessel model", kind_key="model", default="cybership2")


@dataclass(frozen=True)
class Geometry:
    """Main dimensions of a hull (m, m², kg): what the environment's force models need."""

    length: float            # length overall L_oa (m)
    beam: float              # beam B (m)
    draft: float             # draft T (m)
    mass: float              # displacement mass (kg)
    frontal_area: float      # projected frontal area above water A_FW (m²)
    lateral_area: float      # projected lateral area above water A_LW (m²)
    hulls: tuple[tuple[float, float], ...] = ((0.0, 0.0),)   # (y offset, beam) of each hull (m)


@dataclass(frozen=True)
class Vessel(Component):
    """Base of vessel components; see the module docstring for the contract.

    The options ``actuation`` and ``tau_max`` describe the *ideal* actuators (``[actuators]
    kind = "ideal"``, the paper's setting) and are shared by every vessel.
    """

    hydro: ClassVar = None
    matrices: ClassVar = None
    switches: ClassVar[tuple[int, ...]] = (B_ORDER, DECOUPLED)

    actuation: Literal["full", "underactuated"] = option(
        "full", "'underactuated' sets tau_v = 0 after the control law (ideal actuators)", spec="§2.3")
    tau_max: Vec3 = option((math.inf,) * 3, "per-axis saturation |tau_i| <= tau_max_i of the ideal "
                           "actuators (inf: none)", unit="N, N, N·m", gt=0.0, finite=False, spec="§2.3")

    def mass_matrix(self) -> np.ndarray:
        """M (3x3), kg, kg·m and kg·m²."""
        raise NotImplementedError

    def pack_coefficients(self) -> np.ndarray:
        """The vessel's own coefficients, stored at ``mp[HEAD:]``."""
        raise NotImplementedError

    def pack(self, input_matrix_order: str = "R_Minv") -> np.ndarray:
        """The model vector ``mp`` read by every kernel."""
        return np.concatenate([pack_head(self.mass_matrix(), input_matrix_order),
                               np.asarray(self.pack_coefficients(), dtype=float)])

    def pack_at(self, nu, input_matrix_order: str = "R_Minv") -> np.ndarray:
        """``mp`` with the model terms at the velocity ``nu`` filled in, as the loop fills them at
        a control instant (for calling a law outside the loop)."""
        from .._jit import python
        from ..model import C_HAT, N_HAT

        mp = self.pack(input_matrix_order)
        cls = type(self)
        mp[N_HAT:N_HAT + 3] = python(cls.hydro)(*nu, mp)
        out = np.zeros(18)
        python(cls.matrices)(*nu, mp, out)
        mp[C_HAT:C_HAT + 18] = out
        return mp

    def geometry(self) -> Geometry:
        raise NotImplementedError

    def thrusters(self):
        """The class of this vessel's ``[actuators] kind = "thrusters"`` (None: none modelled)."""
        return None

    def check_positive_mass(self, field: str, value):
        from ..errors import ConfigError

        M = self.mass_matrix()
        if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0.0:
            raise ConfigError(field, value, "gives a mass matrix M that is not positive definite")
