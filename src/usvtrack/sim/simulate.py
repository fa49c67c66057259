"""``simulate``: run one scenario through the compiled loop and return a labelled result."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING
from dataclasses import dataclass, field

import numpy as np

from .. import environment as env_mod
from .. import preflight
from .. import sensors as sensors_mod
from .. import signals
from .._jit import (ADOT_SIG, ALLOC_SIG, EST_SIG, FORCES_SIG, HYDRO_SIG, LAW_SIG, MATRICES_SIG,
                    OBS_SIG, OSTEP_SIG, ZDOT_SIG, compiled)
from ..metrics import initial_error, summarize
from ..model import body_velocity
from ..observe import NoObserver
from ..observe.base import no_step
from . import kernel as K
from .integrators import METHODS

if TYPE_CHECKING:
    from ..scenario import Scenario

PLANT_LABELS = ("x", "y", "psi", "u", "v", "r")
TAU_LABELS = ("tau_u", "tau_v", "tau_r")
TAU_C_LABELS = ("tau_c_u", "tau_c_v", "tau_c_r")
REF_LABELS = ("x_d", "y_d", "psi_d", "x_d_dot", "y_d_dot", "psi_d_dot",
              "x_d_ddot", "y_d_ddot", "psi_d_ddot")
D_LABELS = ("d_x", "d_y", "d_psi")
THETA_LABELS = ("theta_x", "theta_y", "theta_psi")
MODEL_TERMS = ("none", "n", "matrices")

#: Steps per call of the compiled loop: between calls the progress display updates and Ctrl-C is seen.
CHUNK = 250_000


@dataclass(frozen=True)
class Prepared:
    """A scenario turned into the arrays and compiled functions the loop takes.

    ``S``, ``P`` and ``Q`` are the state, parameter and signal tuples of :func:`kernel.run` (names
    in ``kernel.S_NAMES`` ...), ``I`` its integer layout, ``functions`` the component kernels in
    its argument order.
    """

    scenario: Scenario
    S: tuple[np.ndarray, ...]
    P: tuple[np.ndarray, ...]
    Q: tuple[np.ndarray, ...]
    I: np.ndarray
    n_steps: int
    h: float
    tableau: tuple[np.ndarray, np.ndarray]
    functions: tuple
    state_labels: tuple[str, ...]
    labels: tuple[str, ...]
    #: ``(j, i, value)`` of the entries ``P[j][i]`` that specialised loops compile in (switches
    #: and table exponents: :func:`usvtrack.sim.special.compiled_in`)
    fixed: tuple = ()

    @property
    def nzc(self) -> int:
        return int(self.I[K.I_NZC])

    @property
    def nzo(self) -> int:
        return int(self.I[K.I_NZO])

    @property
    def naux(self) -> int:
        return int(self.I[K.I_NAUX])

    @property
    def theta_index(self) -> int:
        return int(self.I[K.I_THETA])

    @property
    def x0(self) -> np.ndarray:
        """The initial continuous state [xp, xa, z, zo]."""
        return np.concatenate(self.S[:4])

    def fresh_state(self) -> tuple[np.ndarray, ...]:
        """A copy of the initial state tuple (the loop advances its argument in place)."""
        return tuple(a.copy() for a in self.S)


def prepare(scenario: Scenario, *, width: int | None = None) -> Prepared:
    """Kernel inputs of ``scenario`` (``width``: common width of the packed signal arrays)."""
    vessel, act, ctrl, obs = scenario.vessel, scenario.actuators, scenario.controller, scenario.observer
    sensors, env, sim = scenario.sensors, scenario.environment, scenario.simulation
    est = sensors.estimator_component()
    eta0, nu0 = np.array(scenario.initial.eta), np.array(scenario.initial.nu)
    xp0 = np.concatenate([eta0, nu0])
    m, delay = scenario.control_timing()
    law, zdot = ctrl.kernels()
    if law is None:
        raise TypeError(f"controller {type(ctrl).__name__} defines no law")
    allocate, adot, forces = act.kernels()
    ostep = obs.step_kernel()
    hull = type(vessel)   # (a dispatcher read through an instance would bind as a method)
    functions = (compiled(hull.hydro, HYDRO_SIG), compiled(hull.matrices, MATRICES_SIG),
                 compiled(allocate, ALLOC_SIG), compiled(adot, ADOT_SIG), compiled(forces, FORCES_SIG),
                 compiled(type(est).estimate, EST_SIG), compiled(law, LAW_SIG), compiled(zdot, ZDOT_SIG),
                 compiled(obs.kernel(), OBS_SIG), compiled(ostep or no_step, OSTEP_SIG))
    ncmd = len(act.command_labels)
    nbuf = delay // m + 1
    I = np.zeros(K.I_SIZE, dtype=np.int64)
    I[K.I_NZC], I[K.I_NZO], I[K.I_NXA] = len(ctrl.state_labels), len(obs.state_labels), len(act.state_labels)
    I[K.I_NCMD], I[K.I_NAUX], I[K.I_THETA] = ncmd, len(ctrl.aux_labels), obs.theta_index
    I[K.I_M], I[K.I_DELAY], I[K.I_NBUF], I[K.I_LOG_EVERY] = m, delay, nbuf, sim.log_every
    # an observer with its own discrete step is discrete-time even in the ideal loop (T = dt)
    I[K.I_SAMPLED], I[K.I_SENSORS] = scenario.sampled or ostep is not None, sensors.enabled
    I[K.I_ESTIMATOR] = sensors.enabled and est.kind != "none"
    I[K.I_ENV], I[K.I_IDEAL_ACT] = env.enabled, act.ideal
    I[K.I_MODEL] = MODEL_TERMS.index(ctrl.model_terms)
    I[K.I_OSTEP] = ostep is not None
    I[K.I_LOG_CMD] = not act.ideal
    Q = (scenario.reference.pack(width), scenario.disturbance.pack(width))
    I[K.I_DIST] = not signals.is_zero(Q[1])
    S = (xp0, act.initial_state(vessel), ctrl.initial_state(eta0, nu0), obs.initial_state(eta0, nu0),
         xp0.copy(), np.zeros(9), np.zeros(3), np.zeros(3), np.zeros(ncmd), np.zeros(2),
         np.zeros(nbuf * K.queue_row(ncmd)), sensors.initial_state(xp0), est.initial_state(eta0, nu0),
         env.initial_state(vessel), np.zeros(3))
    S = tuple(np.ascontiguousarray(a, dtype=float) for a in S)
    T = m * sim.dt
    P = (vessel.pack(**obs.design()), act.pack(vessel), ctrl.pack_for(T, act.tau_box(vessel)),
         obs.pack(), sensors.pack(sim.dt), est.pack(T), env.pack(vessel, sim.dt), scenario.metrics.pack())
    P = tuple(np.ascontiguousarray(np.atleast_1d(a), dtype=float) for a in P)
    from .special import compiled_in
    fixed = compiled_in((vessel, act, ctrl, obs, sensors, est, env, scenario.metrics), P)
    t = METHODS[sim.method]
    state_labels = PLANT_LABELS + act.state_labels + ctrl.state_labels + obs.state_labels
    labels = K.log_labels(I, state_labels, ctrl.aux_labels, act.command_labels,
                          sensors_mod.MEASURED_LABELS, est.labels, env_mod.LOG_LABELS)
    return Prepared(scenario=scenario, S=S, P=P, Q=Q, I=I, n_steps=sim.n_steps, h=sim.dt,
                    tableau=(np.vstack([t.a, t.b]), t.c.copy()), functions=functions,
                    state_labels=state_labels, labels=labels, fixed=fixed)


@dataclass
class SimResult:
    """The outcome of one simulation.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario that was run.
    columns : dict of str to ndarray
        Logged time series by name (SI units, psi unwrapped); also reachable as ``result["x"]``.
    metrics : dict
        Run metrics (:mod:`usvtrack.metrics`) plus ``diverged``, ``status``, ``message``,
        ``steps``, ``wall_time_s`` and ``steps_per_second``.
    status : str
        ``"ok"`` or ``"diverged"``.
    message : str
        Empty, or where and why the run diverged.
    """

    scenario: Scenario
    columns: dict[str, np.ndarray]
    metrics: dict
    status: str = "ok"
    message: str = ""
    steps: int = 0
    wall_time: float = 0.0
    state_labels: tuple[str, ...] = field(default=(), repr=False)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}") from None

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    @property
    def diverged(self) -> bool:
        return self.status == "diverged"

    def array(self, *names: str) -> np.ndarray:
        """Columns stacked as an ``(n_samples, len(names))`` array."""
        return np.column_stack([self[n] for n in names])


def _divergence_message(status: int, step: int, index: int, labels, h: float, max_state) -> str:
    name = labels[index] if index < len(labels) else f"state[{index}]"
    what = "became non-finite" if status == K.NON_FINITE else f"exceeded max_state = {max_state:g}"
    return (f"diverged at t = {(step + 1) * h:.6g} s (step {step + 1}): state {name!r} {what}; "
            f"data kept up to t = {step * h:.6g} s")


def simulate(scenario: Scenario, *, progress: Callable[[int, int], None] | None = None,
             loop: str | None = None, log: bool = True,
             max_memory: int | str | None = None) -> SimResult:
    """Simulate ``scenario`` and return its :class:`SimResult`.

    Parameters
    ----------
    scenario : Scenario
        What to run (see :func:`usvtrack.load_scenario`).
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` between chunks of the compiled loop.
    loop : {"auto", "specialised", "lanes", "generic"}, optional
        Which compiled loop runs (:mod:`usvtrack.sim.special`); the result is the same.
    log : bool
        ``False``: metrics only, no time series (the columns are empty).
    max_memory : int or str, optional
        Cap on the memory the run may plan to use (bytes, or ``"8G"``); see :mod:`usvtrack.preflight`.

    Raises
    ------
    ResourceError
        Before any work, if the log would not fit in memory (:func:`usvtrack.preflight.log_rows`).
    """
    from . import special

    preflight.check_arguments(scenario, progress, log)
    preflight.check_scenario(scenario, max_memory)
    p = prepare(scenario)
    rows = preflight.log_rows(p, log=bool(log), max_memory=max_memory)
    sim = scenario.simulation
    if special.use_specialised(loop, p, p.n_steps):
        fast = special.single(p)
        run = lambda *args: fast(*args[:-len(special.COMPONENTS)])  # noqa: E731
    else:
        run = K.loop()
    n = p.n_steps
    log_array = np.zeros((rows, len(p.labels)))
    I = p.I
    if not log:
        I = I.copy()
        I[K.I_LOG_EVERY] = 0                 # metrics only, no log
    acc = scenario.metrics.accumulator()
    S = p.fresh_state()
    AB, c = p.tableau
    W, KW = K.work_arrays(c.size, p.I)
    row, k, status, bad = 0, 0, K.OK, 0
    start = time.perf_counter()
    while k < n:
        k1 = min(n, k + CHUNK)
        status, k_stop, bad, row = run(S, k, k1, n, 0.0, p.h, AB, c, p.P, p.Q, I, sim.max_state,
                                       log_array, row, acc, W, KW, *p.functions)
        if status != K.OK:
            k = k_stop
            break
        k = k1
        if progress is not None:
            progress(k, n)
    wall = time.perf_counter() - start
    diverged = status != K.OK
    message = _divergence_message(status, k, bad, p.state_labels, p.h, sim.max_state) if diverged else ""
    columns = assemble(log_array[:row], p)
    metrics = finish_metrics(scenario, p, acc, diverged, message, k, wall)
    return SimResult(scenario=scenario, columns=columns, metrics=metrics,
                     status="diverged" if diverged else "ok", message=message, steps=k,
                     wall_time=wall, state_labels=p.state_labels)


def finish_metrics(scenario: Scenario, p: Prepared, acc: np.ndarray, diverged: bool, message: str,
                   steps: int, wall: float) -> dict:
    """The metrics dictionary of a finished run (shared by single runs and batches)."""
    metrics = summarize(acc, scenario.metrics, p.h, observer=not isinstance(scenario.observer, NoObserver),
                        diverged=diverged)
    metrics["initial_error"] = initial_error(scenario)
    metrics |= {"diverged": diverged, "status": "diverged" if diverged else "ok", "message": message,
                "steps": int(steps), "wall_time_s": wall,
                "steps_per_second": steps / wall if wall > 0 else float("nan")}
    return metrics


def assemble(log: np.ndarray, p: Prepared) -> dict[str, np.ndarray]:
    """Named time series from the raw log, with the derived columns (errors, nu_d of E13)."""
    raw = dict(zip(p.labels, log.T))
    out: dict[str, np.ndarray] = {name: raw[name] for name in ("t", *PLANT_LABELS, "x_d", "y_d", "psi_d")}
    deta_d = np.column_stack([raw["x_d_dot"], raw["y_d_dot"], raw["psi_d_dot"]])
    nu_d = body_velocity(raw["psi_d"], deta_d)                                   # E13
    out |= {"u_d": nu_d[:, 0], "v_d": nu_d[:, 1], "r_d": nu_d[:, 2]}
    out |= {f"e_{a}": raw[a] - raw[f"{a}_d"] for a in ("x", "y", "psi")}        # E16
    out |= {name: raw[name] for name in (*TAU_LABELS, *TAU_C_LABELS, *D_LABELS, *THETA_LABELS)}
    extra = p.state_labels[6:]
    out |= {name: raw[name] for name in (*extra, *p.scenario.controller.aux_labels)}
    if p.nzo:
        o = len(p.state_labels) - p.nzo + p.theta_index
        for axis, est in zip(("x", "y", "psi"), p.state_labels[o:o + 3]):
            out[f"theta_err_{axis}"] = raw[f"theta_{axis}"] - raw[est]
    out |= {name: raw[name] for name in REF_LABELS[3:]}
    known = set(out)
    out |= {name: raw[name] for name in p.labels if name not in known}
    return out
