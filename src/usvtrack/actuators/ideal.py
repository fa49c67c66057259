"""Ideal actuators (the paper's loop): the hull gets the commanded tau at once, limited only by the
vessel's ``actuation`` and ``tau_max`` options (SPEC §2.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import entry
from .base import ACTUATORS, Actuators


@entry
def allocate(tau_c, x, ap, cmd, tau_a):
    """tau_a = cmd = tau_c with tau_v = 0 if underactuated, clipped to ±tau_max (SPEC §2.3)."""
    limited = 0.0
    for i in range(3):
        v = tau_c[i]
        if i == 1 and ap[0] == 1.0:
            v = 0.0
        lim = ap[1 + i]
        if v > lim:
            v = lim
            limited = 1.0
        elif v < -lim:
            v = -lim
            limited = 1.0
        tau_a[i] = v
        cmd[i] = v
    return limited


@entry
def forces(xa, cmd, x, ap, tau):
    """tau = the held command."""
    tau[0], tau[1], tau[2] = cmd[0], cmd[1], cmd[2]
    return 0.0


@ACTUATORS.register
@dataclass(frozen=True)
class Ideal(Actuators):
    """Instant, unlimited actuation (except ``vessel.tau_max`` and ``vessel.actuation``)."""

    kind: ClassVar[str] = "ideal"
    summary: ClassVar[str] = "the paper's loop: tau applied at once (vessel.tau_max, vessel.actuation)"
    command_labels: ClassVar[tuple[str, ...]] = ("X_c", "Y_c", "N_c")
    allocate: ClassVar = allocate
    forces: ClassVar = forces
    switches: ClassVar[tuple[int, ...]] = (0,)        # underactuated

    def pack(self, vessel) -> np.ndarray:
        return np.array([vessel.actuation == "underactuated", *vessel.tau_max], dtype=float)

    def tau_box(self, vessel) -> np.ndarray:
        """``vessel.tau_max``, with tau_v = 0 if underactuated."""
        box = np.array(vessel.tau_max, dtype=float)
        if vessel.actuation == "underactuated":
            box[1] = 0.0
        return box

    @property
    def ideal(self) -> bool:
        return True
