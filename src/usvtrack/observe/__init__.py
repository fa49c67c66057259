"""Disturbance observers, registered under their scenario ``kind``."""

from .base import OBSERVERS, NoObserver, Observer
from .ptc_smo import PTCSMO

__all__ = ["OBSERVERS", "Observer", "NoObserver", "PTCSMO"]
