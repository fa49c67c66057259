"""ISMC: the conventional integral sliding-mode baseline of the ideal case (SPEC §4.4, E22–E23).

The paper only says "conventional integral sliding mode, same parameters"; SPEC reconstructs it as

    s_I = e_dot + lambda0 e + lambda1 ∫e,     s_I_dot = -eps sgn(s_I) - k_f s_I,

i.e. FITSMC without the terminal term and with the classical reaching law, sharing FITSMC's kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from ..config import option
from .base import CONTROLLERS
from .fitsmc import SlidingMode


@CONTROLLERS.register
@dataclass(frozen=True)
class ISMC(SlidingMode):
    """Integral sliding-mode control (E22–E23), same gains as FITSMC."""

    kind: ClassVar[str] = "ismc"
    summary: ClassVar[str] = "ISMC baseline of the ideal case (E22-E23, reconstructed)"
    state_labels: ClassVar[tuple[str, ...]] = ("int_e_x", "int_e_y", "int_e_psi")

    ismc_reaching: Literal["classical", "fitsmc"] = option(
        "classical", "reaching law: -eps sgn(s) - k_f s, or FITSMC's E19 (with lambda2 = 0)",
        spec="E22")

    def fitsmc_reaching(self) -> bool:
        return self.ismc_reaching == "fitsmc"
