"""Open loop: a constant tau, to exercise the plant alone."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import entry
from ..config import Vec3, option
from .base import CONTROLLERS, Controller


@entry
def _law(t, x, z, ref, theta_hat, cp, mp, tau, aux):
    tau[0], tau[1], tau[2] = cp[0], cp[1], cp[2]


@CONTROLLERS.register
@dataclass(frozen=True)
class OpenLoop(Controller):
    """tau(t) = constant."""

    kind: ClassVar[str] = "open_loop"
    summary: ClassVar[str] = "constant tau (no feedback)"
    law: ClassVar = _law

    tau: Vec3 = option((0.0, 0.0, 0.0), "constant control", unit="N, N, N·m")

    def pack(self):
        return np.array(self.tau, dtype=float)
