"""Run metrics, accumulated inside the compiled loop at every integration step.

Metrics are updated at each step (not from the decimated log), so settling times are exact to one
step and a Monte-Carlo sweep needs no time series at all. Definitions (e = eta - eta_d, SI units):

* ``rms_error_after_Ts`` / ``max_error_after_Ts``: per axis, over samples with t >= T (``after``).
* ``settling_time``: for each threshold eps, inf{t : max_i |e_i(t')| < eps for all t' >= t}
  (SPEC §9.2); ``None`` if the error is above eps at the end (or the run diverged).
* ``observer_settling_time``: the same on ||Θ - theta_hat||_inf (only with an observer).
* ``peak_tau``, ``peak_tau_after_Ts``: max |tau_i| of the applied tau; ``control_effort``:
  ∫ ||tau||² dt (N² s); ``tau_total_variation``: sum over steps of |tau_i(k) - tau_i(k-1)|;
  ``peak_tau_commanded``: max |tau_c,i| of the controller's command; ``energy``: ∫ |tau^T nu| dt (J,
  the mechanical work of the applied tau on the hull's velocity over ground);
  ``saturated_fraction``: the share of time with the allocation limiting tau_c or an actuator at a
  limit.
* ``iae``, ``itae``: per axis, ∫ |e_i| dt and ∫ t |e_i| dt over the whole run (m·s, m·s², rad·s,
  rad·s²; rectangle rule on the integration steps, docs/benchmark.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._jit import kernel
from .config import Component, option
from .errors import ConfigError

# Accumulator layout
N_AFTER = 0
SUM_E2 = 1          # 3
MAX_E = 4           # 3
PEAK_TAU = 7        # 3
PEAK_TAU_AFTER = 10  # 3
EFFORT = 13
TV = 14             # 3
TAU_PREV = 17       # 3
HAVE_PREV = 20
T_LAST = 21
FINAL_E = 22        # 3
OBS_MAX_AFTER = 25
PEAK_TAU_C = 26     # 3
ENERGY = 29
SAT_TIME = 30
APPLIED_TIME = 31
IAE = 32            # 3
ITAE = 35           # 3
SETTLE = 38         # last violation times: settling thresholds, then observer thresholds
AXES = ("x", "y", "psi")
TAU_AXES = ("u", "v", "r")


@dataclass(frozen=True)
class MetricsSpec(Component):
    """The ``[metrics]`` table: windows and thresholds of the run metrics."""

    switches: ClassVar[tuple[int, ...]] = (1, 2)      # the numbers of thresholds (loop counts)

    after: float = option(5.0, "start of the window of the *_after_* metrics", unit="s", ge=0.0,
                          spec="§9.2")
    settling_thresholds: tuple[float, ...] = option(
        (0.1, 0.01, 0.001), "thresholds eps of settling_time on max_i |e_i|", gt=0.0, spec="§9.2")
    observer_thresholds: tuple[float, ...] = option(
        (1.0, 0.1), "thresholds of observer_settling_time on ||Θ - theta_hat||_inf", gt=0.0,
        spec="§9.2")

    def check(self):
        for name in ("settling_thresholds", "observer_thresholds"):
            keys = [f"{thr:g}" for thr in getattr(self, name)]   # the keys of the metrics dictionary
            if len(set(keys)) < len(keys):
                twice = next(k for k in keys if keys.count(k) > 1)
                raise ConfigError(name, getattr(self, name), f"must be distinct (two give the key {twice!r}; "
                                  "keys have 6 significant digits)")

    def pack(self) -> np.ndarray:
        """``mpar = [after, n_e, n_o, e thresholds..., observer thresholds...]``."""
        return np.array([self.after, len(self.settling_thresholds), len(self.observer_thresholds),
                         *self.settling_thresholds, *self.observer_thresholds], dtype=float)

    def accumulator(self) -> np.ndarray:
        """A fresh accumulator (last violation times start as NaN: never violated)."""
        acc = np.zeros(SETTLE + len(self.settling_thresholds) + len(self.observer_thresholds))
        acc[SETTLE:] = np.nan
        acc[OBS_MAX_AFTER] = 0.0
        return acc

    def keys(self) -> dict[str, str]:
        tag = f"{self.after:g}s"
        return {"rms": f"rms_error_after_{tag}", "max": f"max_error_after_{tag}",
                "peak_after": f"peak_tau_after_{tag}", "obs_max": f"observer_max_error_after_{tag}"}


@kernel
def _put(acc, i, cond, value):
    """acc[i] = value if cond (else unchanged)."""
    if cond:
        acc[i] = value


@kernel
def put_select(acc, i, cond, value):
    """:func:`_put` without a branch: the form the lock-step lanes bind (a loop over lanes whose
    updates are selects vectorises; a scalar loop runs faster with the branch)."""
    acc[i] = value if cond else acc[i]


@kernel
def accumulate(acc, mpar, t, h, e1, e2, e3, tau, applied, obs_err, tau_c, x, saturated, live):
    """Update ``acc`` with the sample at time ``t``; ``applied``: tau is held over [t, t + h);
    ``obs_err < 0`` means no observer; ``tau_c`` the commanded tau, ``x`` the true state,
    ``saturated``: an actuator or the allocation is at a limit; ``live``: the sample counts (a
    lock-step lane that has stopped passes False).

    Every entry is updated through :func:`_put` (``acc[i] = value`` where the condition holds):
    a branch in the scalar loops; the lock-step lanes bind :func:`put_select` in its place, a
    select, so that their loop over the lanes vectorises. The values are the same either way. The
    settling thresholds, then the observer's, fill the accumulator's tail
    (:meth:`MetricsSpec.accumulator`)."""
    ne = int(mpar[1])
    late = live & (t >= mpar[0])
    applied = live & applied
    _put(acc, T_LAST, live, t)
    _put(acc, FINAL_E, live, e1)
    _put(acc, FINAL_E + 1, live, e2)
    _put(acc, FINAL_E + 2, live, e3)
    emax = max(abs(e1), abs(e2), abs(e3))
    for j in range(acc.shape[0] - SETTLE):     # settling, then observer thresholds
        above = (emax >= mpar[3 + j]) if j < ne else (obs_err >= 0.0) & (obs_err >= mpar[3 + j])
        _put(acc, SETTLE + j, live & above, t)
    _put(acc, N_AFTER, late, acc[N_AFTER] + 1.0)
    _put(acc, SUM_E2, late, acc[SUM_E2] + e1 * e1)
    _put(acc, SUM_E2 + 1, late, acc[SUM_E2 + 1] + e2 * e2)
    _put(acc, SUM_E2 + 2, late, acc[SUM_E2 + 2] + e3 * e3)
    _put(acc, MAX_E, late, max(acc[MAX_E], abs(e1)))
    _put(acc, MAX_E + 1, late, max(acc[MAX_E + 1], abs(e2)))
    _put(acc, MAX_E + 2, late, max(acc[MAX_E + 2], abs(e3)))
    _put(acc, OBS_MAX_AFTER, late & (obs_err >= 0.0), max(acc[OBS_MAX_AFTER], obs_err))
    _put(acc, EFFORT, applied, acc[EFFORT] + (tau[0] * tau[0] + tau[1] * tau[1] + tau[2] * tau[2]) * h)
    had_prev = acc[HAVE_PREV] != 0.0
    for i in range(3):
        a = abs(tau[i])
        _put(acc, PEAK_TAU + i, applied, max(acc[PEAK_TAU + i], a))
        _put(acc, PEAK_TAU_AFTER + i, applied & late, max(acc[PEAK_TAU_AFTER + i], a))
        _put(acc, TV + i, applied & had_prev, acc[TV + i] + abs(tau[i] - acc[TAU_PREV + i]))
        _put(acc, TAU_PREV + i, applied, tau[i])
        _put(acc, PEAK_TAU_C + i, applied, max(acc[PEAK_TAU_C + i], abs(tau_c[i])))
    _put(acc, HAVE_PREV, applied, 1.0)
    _put(acc, ENERGY, applied, acc[ENERGY] + abs(tau[0] * x[3] + tau[1] * x[4] + tau[2] * x[5]) * h)
    a1, a2, a3 = abs(e1) * h, abs(e2) * h, abs(e3) * h
    _put(acc, IAE, applied, acc[IAE] + a1)
    _put(acc, IAE + 1, applied, acc[IAE + 1] + a2)
    _put(acc, IAE + 2, applied, acc[IAE + 2] + a3)
    _put(acc, ITAE, applied, acc[ITAE] + t * a1)
    _put(acc, ITAE + 1, applied, acc[ITAE + 1] + t * a2)
    _put(acc, ITAE + 2, applied, acc[ITAE + 2] + t * a3)
    _put(acc, APPLIED_TIME, applied, acc[APPLIED_TIME] + h)
    _put(acc, SAT_TIME, applied & saturated, acc[SAT_TIME] + h)


def _settling(last_violation: float, t_last: float, h: float, valid: bool):
    if not valid:
        return None
    if math.isnan(last_violation):
        return 0.0
    if last_violation >= t_last:
        return None
    return float(last_violation + h)


def summarize(acc: np.ndarray, spec: MetricsSpec, h: float, *, observer: bool, diverged: bool) -> dict:
    """Metrics dictionary (JSON-ready) from an accumulator."""
    keys = spec.keys()
    n = acc[N_AFTER]
    axes = lambda values: {a: float(v) for a, v in zip(AXES, values)}  # noqa: E731
    taus = lambda values: {a: float(v) for a, v in zip(TAU_AXES, values)}  # noqa: E731
    t_last = acc[T_LAST]
    ne = len(spec.settling_thresholds)
    out = {
        keys["rms"]: axes(np.sqrt(acc[SUM_E2:SUM_E2 + 3] / n)) if n else axes([math.nan] * 3),
        keys["max"]: axes(acc[MAX_E:MAX_E + 3]) if n else axes([math.nan] * 3),
        "settling_time": {f"{thr:g}": _settling(acc[SETTLE + j], t_last, h, not diverged)
                          for j, thr in enumerate(spec.settling_thresholds)},
        "final_error": axes(acc[FINAL_E:FINAL_E + 3]),
        "peak_tau": taus(acc[PEAK_TAU:PEAK_TAU + 3]),
        keys["peak_after"]: taus(acc[PEAK_TAU_AFTER:PEAK_TAU_AFTER + 3]) if n else taus([math.nan] * 3),
        "control_effort": float(acc[EFFORT]),
        "tau_total_variation": taus(acc[TV:TV + 3]),
        "peak_tau_commanded": taus(acc[PEAK_TAU_C:PEAK_TAU_C + 3]),
        "energy": float(acc[ENERGY]),
        "saturated_fraction": float(acc[SAT_TIME] / acc[APPLIED_TIME]) if acc[APPLIED_TIME] > 0 else 0.0,
        "iae": axes(acc[IAE:IAE + 3]),
        "itae": axes(acc[ITAE:ITAE + 3]),
    }
    if observer:
        out["observer_settling_time"] = {
            f"{thr:g}": _settling(acc[SETTLE + ne + j], t_last, h, not diverged)
            for j, thr in enumerate(spec.observer_thresholds)}
        out[keys["obs_max"]] = float(acc[OBS_MAX_AFTER]) if n else math.nan
    return out


def initial_error(scenario) -> dict:
    """e(0) = eta(0) - eta_d(0) per axis and its 2-norm (m and rad mixed, as in SPEC §9.2)."""
    e = np.asarray(scenario.initial.eta) - scenario.reference.evaluate([0.0])[0][0]
    return {**{a: float(v) for a, v in zip(AXES, e)}, "norm": float(np.linalg.norm(e))}


def flatten(metrics: dict, sep: str = "_") -> dict:
    """Nested keys joined by ``sep``: ``{"settling_time": {"0.01": 1}}`` -> ``{"settling_time_0.01": 1}``."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            for sub, v in flatten(value, sep).items():
                out[f"{key}{sep}{sub}"] = v
        else:
            out[key] = value
    return out
