"""The sea around the boat: current, wind and waves as forces on the vessel (docs/environment.md).

Contract with the compiled loop (:mod:`usvtrack.sim.kernel`):

* ``evaluate(t, x, vp, ev, out)`` at every Runge–Kutta stage writes into ``out``:
  ``out[NU_C:NU_C+3]`` the current's velocity in the body frame nu_c (m/s, m/s, rad/s),
  ``out[DNU_C:DNU_C+3]`` its time derivative along the motion (m/s², m/s², rad/s²),
  ``out[TAU:TAU+3]`` the environmental generalized force on the hull (N, N, N·m), and
  ``out[LOG:]`` the logged quantities named by ``LOG_LABELS``;
* ``advance(k, h, x, vp, ev)`` after every accepted integration step (discrete-time processes);
* ``vp`` the packed parameters, ``ev`` the environment's state (both from the ``[environment]``
  component, layout in :mod:`.layout`), ``x`` the plant state [eta, nu].

Timing (N1): every ``M`` integration steps (the sample period T_s = M h) an *update* advances the
discrete processes — wave phasors, loads and elevation, gusts, the Gauss–Markov current — computes
the wind loads at the vessel's velocity and heading, and holds them (zero-order hold) until the
next; the first update runs at the first evaluation (t = 0). At every stage the current is rotated
into the body frame at the stage's heading (it enters the hydrodynamics through ν_r). Updates
depend on the step index only, so chunked runs, threads and Dask workers see the same sea. The
loop starts at t = 0 (``t0 = 0``).
"""

from __future__ import annotations

from .._jit import entry, kernel
from ..trig import cis_tiny, sincos
from . import current as current_mod
from . import layout as L
from . import waves as waves_mod
from . import wind as wind_mod
from .component import Environment, Resolved
from .current import Current
from .seastates import SEA_STATES
from .waves import Waves
from .wind import Wind

NU_C, DNU_C, TAU, LOG = 0, 3, 6, 9
LOG_LABELS = ("current_u", "current_v", "wind_X", "wind_Y", "wind_N", "wave_X", "wave_Y", "wave_N",
              "wave_elevation", "wind_speed")
OUT_SIZE = LOG + len(LOG_LABELS)

#: Largest heading change (rad) since the last update that the stages rotate by a series.
_SERIES_LIMIT = 0.1


@kernel
def update(n, x, vp, ev):
    """Environment update ``n`` (time n T_s) at the plant state ``x`` (N1)."""
    t = n * vp[L.T_S]
    psi = x[2]
    spsi, cpsi = sincos(psi)
    current_mod.update(n, vp, ev)
    wind_mod.update(n, t, cpsi, spsi, x[3], x[4], vp, ev)
    waves_mod.update(n, t, x[0], x[1], psi, vp, ev)
    ev[L.X_U], ev[L.Y_U], ev[L.PSI_U] = x[0], x[1], psi
    ev[L.COS_PSI], ev[L.SIN_PSI] = cpsi, spsi
    ev[L.COUNT] = n + 1
    ev[L.READY] = 1.0


@kernel
def heading(psi, ev):
    """(cos ψ, sin ψ) by rotating the held heading of the last update through ψ − ψ_u (N1)."""
    d = psi - ev[L.PSI_U]
    if abs(d) > _SERIES_LIMIT:
        s, c = sincos(psi)
        return c, s
    cd, sd = cis_tiny(d)
    cu, su = ev[L.COS_PSI], ev[L.SIN_PSI]
    return cu * cd - su * sd, su * cd + cu * sd


@entry
def evaluate(t, x, vp, ev, out):
    """Environment at time ``t`` and state ``x`` into ``out`` (see the module docstring)."""
    if ev[L.READY] == 0.0:
        update(0, x, vp, ev)
    uc = vc = duc = dvc = 0.0
    if vp[L.CURRENT_ON] != 0.0:
        cpsi, spsi = heading(x[2], ev)
        uc, vc, duc, dvc = current_mod.body(cpsi, spsi, x[5], ev)
    wx, wy, wn, vw = ev[L.WIND_X], ev[L.WIND_Y], ev[L.WIND_N], ev[L.WIND_V]
    fx, fy = ev[L.WAVE_X] + ev[L.DRIFT_X], ev[L.WAVE_Y] + ev[L.DRIFT_Y]
    fn = ev[L.WAVE_N]
    out[NU_C], out[NU_C + 1], out[NU_C + 2] = uc, vc, 0.0
    out[DNU_C], out[DNU_C + 1], out[DNU_C + 2] = duc, dvc, 0.0                  # N12
    out[TAU], out[TAU + 1], out[TAU + 2] = wx + fx, wy + fy, wn + fn
    out[LOG], out[LOG + 1] = ev[L.VC_N], ev[L.VC_E]
    out[LOG + 2], out[LOG + 3], out[LOG + 4] = wx, wy, wn
    out[LOG + 5], out[LOG + 6], out[LOG + 7] = fx, fy, fn
    out[LOG + 8], out[LOG + 9] = ev[L.ZETA], vw


@entry
def advance(k, h, x, vp, ev):
    """After step ``k`` (state ``x`` at t_{k+1}): the update due at step k + 1, if any (N1)."""
    m = int(vp[L.M])
    if (k + 1) % m == 0:
        update((k + 1) // m, x, vp, ev)


__all__ = ["Environment", "Resolved", "Current", "Wind", "Waves", "SEA_STATES", "evaluate", "advance",
           "NU_C", "DNU_C", "TAU", "LOG", "LOG_LABELS", "OUT_SIZE"]
