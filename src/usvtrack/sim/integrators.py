"""Explicit Runge–Kutta methods as validated Butcher tableaus (SPEC §9.1).

One compiled stepper integrates every tableau; adding a method means adding a table here.
The control is held constant over each step (zero-order hold), so a method's order is its order
for the closed loop only where the control is smooth in time between steps; see the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Tableau:
    """An explicit Runge–Kutta method.

    Parameters
    ----------
    name : str
        Name used in scenario files (``simulation.method``).
    a : list of list of float
        Strictly lower-triangular coupling coefficients (s x s).
    b : list of float
        Weights (s), summing to 1.
    c : list of float
        Nodes (s), ``c[0] = 0`` and ``c[i] = sum(a[i])``.
    order : int
        Classical order of accuracy.
    """

    name: str
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: int
    doc: str = field(default="", compare=False)

    def __post_init__(self):
        a, b, c = (np.asarray(v, dtype=float) for v in (self.a, self.b, self.c))
        s = b.size
        if a.shape != (s, s) or c.shape != (s,):
            raise ValueError(f"{self.name}: a must be {s}x{s} and c of length {s}")
        if np.any(np.triu(a) != 0.0):
            raise ValueError(f"{self.name}: a must be strictly lower triangular (explicit method)")
        if not np.isclose(b.sum(), 1.0) or not np.allclose(a.sum(axis=1), c) or c[0] != 0.0:
            raise ValueError(f"{self.name}: weights must sum to 1 and c[i] = sum(a[i]), c[0] = 0")
        for name, v in (("a", a), ("b", b), ("c", c)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    @property
    def stages(self) -> int:
        return self.b.size


METHODS: dict[str, Tableau] = {t.name: t for t in (
    Tableau("euler", [[0.0]], [1.0], [0.0], 1, "explicit Euler"),
    Tableau("heun", [[0, 0], [1, 0]], [0.5, 0.5], [0, 1], 2, "Heun's method (explicit trapezoid)"),
    Tableau("rk4", [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
            [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0, 0.5, 0.5, 1], 4, "classical 4th-order Runge–Kutta"),
)}


def method_names() -> tuple[str, ...]:
    return tuple(METHODS)
