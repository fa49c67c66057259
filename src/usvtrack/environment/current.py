"""Ocean current: constant speed and direction, optionally varying as a first-order Gauss–Markov
process with limits (docs/environment.md N11–N14; Fossen 2021 §10.3).

The current is irrotational and horizontal: its earth-frame velocity v_c = V_c (cos β_c, sin β_c)
(β_c the direction it flows *towards*) enters the plant through the relative velocity
ν_r = ν − ν_c, ν_c = R^T(ψ) v_c (N11), with ν̇_c = −S(r) ν_c for a current constant in the earth
frame (N12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

from .._jit import kernel
from ..trig import sincos
from ..config import Component, option
from ..errors import ConfigError
from . import layout as L
from .noise import normal_pair


@kernel
def update(n, vp, ev):
    """Current speed and direction at environment update ``n`` (N13, N14) into ``ev``."""
    speed, direction = vp[L.C_SPEED], vp[L.C_DIR]
    if vp[L.MARKOV] != 0.0:
        z1, z2 = normal_pair(vp[L.SEED_LO], vp[L.SEED_HI], L.STREAM_CURRENT, n)
        if n == 0:                                     # stationary start
            dv, db = vp[L.C_STD_V] * z1, vp[L.C_STD_B] * z2
        else:                                          # exact discretisation over T_s (N13)
            dv = vp[L.C_DECAY] * ev[L.DV] + vp[L.C_GAIN_V] * z1
            db = vp[L.C_DECAY] * ev[L.DB] + vp[L.C_GAIN_B] * z2
        v = min(max(speed + dv, vp[L.C_VMIN]), vp[L.C_VMAX])   # limits on the state (N14)
        lim = vp[L.C_BLIM]
        db = min(max(db, -lim), lim)
        ev[L.DV], ev[L.DB] = v - speed, db
        speed, direction = v, direction + db
    ev[L.VC], ev[L.BC] = speed, direction
    s, c = sincos(direction)
    ev[L.VC_N], ev[L.VC_E] = speed * c, speed * s


@kernel
def body(cpsi, spsi, r, ev):
    """(u_c, v_c, u̇_c, v̇_c): the current in the body frame and its rate (N11, N12)."""
    n_, e_ = ev[L.VC_N], ev[L.VC_E]
    uc = cpsi * n_ + spsi * e_
    vc = -spsi * n_ + cpsi * e_
    return uc, vc, r * vc, -r * uc


@dataclass(frozen=True)
class Current(Component):
    """The ``[environment.current]`` table."""

    summary: ClassVar[str] = "ocean current (earth frame, towards)"

    speed: float = option(0.0, "mean current speed V_c", unit="m/s", ge=0.0)
    direction: float = option(0.0, "direction the current flows towards, earth frame (0 = north)",
                              unit="rad")
    variation: Literal["none", "gauss_markov"] = option(
        "none", "'gauss_markov': speed and direction vary as first-order Gauss–Markov processes (N13)")
    time_constant: float = option(100.0, "time constant of the Gauss–Markov processes", unit="s", gt=0.0)
    speed_std: float = option(0.05, "stationary standard deviation of the speed", unit="m/s", ge=0.0)
    direction_std: float = option(0.1, "stationary standard deviation of the direction", unit="rad", ge=0.0)
    speed_min: float = option(0.0, "lower limit of the speed", unit="m/s", ge=0.0)
    speed_max: float = option(math.inf, "upper limit of the speed", unit="m/s", ge=0.0, finite=False)
    direction_limit: float = option(math.pi, "largest deviation of the direction from its mean",
                                    unit="rad", gt=0.0, le=math.pi)

    def check(self):
        if self.variation != "none" and not self.speed_min <= self.speed <= self.speed_max:
            raise ConfigError("speed", self.speed, f"must lie within [speed_min, speed_max] = "
                              f"[{self.speed_min:g}, {self.speed_max:g}] m/s")

    @property
    def active(self) -> bool:
        return self.speed > 0.0 or self.variation != "none"

    def pack_into(self, vp, scale: float, T_s: float) -> None:
        """Write the current's parameters (Froude-scaled: speeds and times / sqrt(scale))."""
        s = math.sqrt(scale)
        markov = self.variation == "gauss_markov"
        decay = math.exp(-T_s / (self.time_constant / s))
        vp[L.CURRENT_ON], vp[L.MARKOV] = float(self.active), float(markov)
        vp[L.C_SPEED], vp[L.C_DIR] = self.speed / s, self.direction
        vp[L.C_DECAY] = decay
        vp[L.C_STD_V], vp[L.C_STD_B] = self.speed_std / s, self.direction_std
        vp[L.C_GAIN_V] = self.speed_std / s * math.sqrt(1.0 - decay**2)
        vp[L.C_GAIN_B] = self.direction_std * math.sqrt(1.0 - decay**2)
        vp[L.C_VMIN], vp[L.C_VMAX] = self.speed_min / s, self.speed_max / s
        vp[L.C_BLIM] = self.direction_limit

    def shortest_time(self, scale: float) -> float:
        """Shortest time scale of the current's processes at the vessel's scale (s)."""
        return self.time_constant / math.sqrt(scale) if self.variation != "none" else math.inf
