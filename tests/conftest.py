"""Shared fixtures and helpers of the usvtrack test suite."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
PAPER = ROOT / "scenarios" / "paper"

if str(TESTS) not in sys.path:  # `import naive` from any test module
    sys.path.insert(0, str(TESTS))

# Deterministic property tests: the same examples on every run, no deadline (first calls of
# compiled kernels include their compilation).
settings.register_profile("usvtrack", derandomize=True, deadline=None, max_examples=200,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("usvtrack")

#: Metrics that depend on the machine's speed, not on the simulation.
TIMING_KEYS = ("wall_time_s", "steps_per_second")


def scenario_dict(reference: str = "line", controller: str = "pd", disturbance: str = "none",
                  observer: str | None = None, *, t_end: float = 0.5, dt: float = 1e-3,
                  method: str = "rk4", log_every: int = 1, eta0=None, nu0=None,
                  controller_options: dict | None = None, **sections) -> dict:
    """A short scenario as the nested dictionary of a scenario file.

    ``controller="ptc_fttcs"`` adds the PTC-SMO observer unless ``observer`` is given.
    Extra keyword arguments are whole tables (``vessel={"params": "skjetne"}``).
    """
    if observer is None:
        observer = "ptc_smo" if controller == "ptc_fttcs" else "none"
    data = {
        "reference": {"kind": reference},
        "disturbance": {"kind": disturbance},
        "controller": {"kind": controller, **(controller_options or {})},
        "observer": {"kind": observer},
        "simulation": {"t_end": t_end, "dt": dt, "method": method, "log_every": log_every},
    }
    if eta0 is not None or nu0 is not None:
        data["initial"] = {"eta": list(eta0 if eta0 is not None else (0.0, 0.0, 0.0)),
                           "nu": list(nu0 if nu0 is not None else (0.0, 0.0, 0.0))}
    data.update(sections)
    return data


@pytest.fixture
def short_scenario():
    """The :func:`scenario_dict` builder."""
    return scenario_dict


@pytest.fixture(scope="session")
def paper_dir() -> Path:
    return PAPER


def run(data_or_scenario):
    """Simulate a scenario given as a dictionary (or a Scenario)."""
    import usvtrack as ut

    sc = data_or_scenario if isinstance(data_or_scenario, ut.Scenario) else ut.load_scenario(data_or_scenario)
    return ut.simulate(sc)


def state(result) -> np.ndarray:
    """(n, 6) array [x, y, psi, u, v, r] of a SimResult."""
    return result.array("x", "y", "psi", "u", "v", "r")


def strip_timing(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


def same_metrics(a: dict, b: dict) -> bool:
    """Bit-identical metrics (NaN equals NaN), ignoring timing."""
    def eq(x, y):
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            return True
        return type(x) is type(y) and x == y

    return eq(strip_timing(a), strip_timing(b))


def fit_order(dts, errors) -> float:
    """Slope of log(error) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])
