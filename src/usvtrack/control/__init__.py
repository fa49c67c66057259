"""Controllers, one module per law, registered under their scenario ``kind``."""

from .base import CONTROLLERS, Controller, tracking_errors
from .fitsmc import FITSMC
from .ftc_fttcs import FTCFTTCS
from .ismc import ISMC
from .open_loop import OpenLoop
from .pd import PD
from .ptc_fttcs import PTCFTTCS

__all__ = ["CONTROLLERS", "Controller", "tracking_errors", "OpenLoop", "PD", "ISMC", "FITSMC",
           "PTCFTTCS", "FTCFTTCS"]
