"""Simulation: integrators, the compiled closed loop, single and batch runs."""

from .integrators import METHODS, Tableau
from .simulate import SimResult, prepare, simulate

__all__ = ["METHODS", "Tableau", "SimResult", "prepare", "simulate"]
