"""``simulate``: run one scenario through the compiled loop and return a labelled result."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING
from dataclasses import dataclass, field

import numpy as np

from .._jit import LAW_SIG, OBS_SIG, ZDOT_SIG, compiled
from ..metrics import initial_error, summarize
from ..model import body_velocity
from ..observe import NoObserver
from . import kernel as K
from .integrators import METHODS

if TYPE_CHECKING:
    from ..scenario import Scenario

PLANT_LABELS = ("x", "y", "psi", "u", "v", "r")
TAU_LABELS = ("tau_u", "tau_v", "tau_r")
REF_LABELS = ("x_d", "y_d", "psi_d", "x_d_dot", "y_d_dot", "psi_d_dot",
              "x_d_ddot", "y_d_ddot", "psi_d_ddot")
D_LABELS = ("d_x", "d_y", "d_psi")
THETA_LABELS = ("theta_x", "theta_y", "theta_psi")

#: Steps per call of the compiled loop: between calls the progress display updates and Ctrl-C is seen.
CHUNK = 250_000


@dataclass(frozen=True)
class Prepared:
    """A scenario turned into the arrays and compiled functions the loop takes."""

    scenario: Scenario
    x0: np.ndarray
    n_steps: int
    h: float
    tableau: tuple[np.ndarray, np.ndarray]
    mp: np.ndarray
    rp: np.ndarray
    dp: np.ndarray
    cp: np.ndarray
    op: np.ndarray
    nzc: int
    nzo: int
    theta_index: int
    naux: int
    functions: tuple
    mpar: np.ndarray
    state_labels: tuple[str, ...]
    aux_labels: tuple[str, ...]

    @property
    def nx(self) -> int:
        return self.x0.size


def prepare(scenario: Scenario, *, width: int | None = None) -> Prepared:
    """Kernel inputs of ``scenario`` (``width``: common width of the packed signal arrays)."""
    ctrl, obs, sim = scenario.controller, scenario.observer, scenario.simulation
    eta0, nu0 = np.array(scenario.initial.eta), np.array(scenario.initial.nu)
    x0 = np.concatenate([eta0, nu0, ctrl.initial_state(eta0, nu0), obs.initial_state(eta0, nu0)])
    law, zdot = ctrl.kernels()
    if law is None:
        raise TypeError(f"controller {type(ctrl).__name__} defines no law")
    functions = (compiled(law, LAW_SIG), compiled(zdot, ZDOT_SIG), compiled(obs.kernel(), OBS_SIG))
    t = METHODS[sim.method]
    return Prepared(
        scenario=scenario, x0=x0, n_steps=sim.n_steps, h=sim.dt,
        tableau=(np.vstack([t.a, t.b]), t.c.copy()),
        mp=scenario.vessel.pack(**obs.design()), rp=scenario.reference.pack(width),
        dp=scenario.disturbance.pack(width), cp=np.atleast_1d(ctrl.pack()).astype(float),
        op=np.atleast_1d(obs.pack()).astype(float), nzc=len(ctrl.state_labels),
        nzo=len(obs.state_labels), theta_index=obs.theta_index, naux=len(ctrl.aux_labels),
        functions=functions, mpar=scenario.metrics.pack(),
        state_labels=PLANT_LABELS + ctrl.state_labels + obs.state_labels,
        aux_labels=ctrl.aux_labels)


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


def simulate(scenario: Scenario, *, progress: Callable[[int, int], None] | None = None) -> SimResult:
    """Simulate ``scenario`` and return its :class:`SimResult`.

    Parameters
    ----------
    scenario : Scenario
        What to run (see :func:`usvtrack.load_scenario`).
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` between chunks of the compiled loop.
    """
    p = prepare(scenario)
    sim = scenario.simulation
    run = K.loop()
    n, log_every = p.n_steps, sim.log_every
    log = np.zeros((n // log_every + 3, K.log_columns(p.nx, p.naux)))
    acc = scenario.metrics.accumulator()
    xp, z, zo = np.split(p.x0.copy(), [6, 6 + p.nzc])
    law, zdot, obs = p.functions
    AB, c = p.tableau
    work = K.workspace(c.size, p.nzc, p.nzo, p.naux)
    row, k, status, bad = 0, 0, K.OK, 0
    start = time.perf_counter()
    while k < n:
        k1 = min(n, k + CHUNK)
        status, k_stop, bad, row = run(xp, z, zo, k, k1, n, 0.0, p.h, AB, c, p.mp, p.rp, p.dp, p.cp,
                                       p.op, p.theta_index, law, zdot, obs, log, log_every, row,
                                       acc, p.mpar, sim.max_state, *work)
        if status != K.OK:
            k = k_stop
            break
        k = k1
        if progress is not None:
            progress(k, n)
    wall = time.perf_counter() - start
    diverged = status != K.OK
    message = _divergence_message(status, k, bad, p.state_labels, p.h, sim.max_state) if diverged else ""
    columns = assemble(log[:row], p)
    metrics = summarize(acc, scenario.metrics, p.h, observer=not isinstance(scenario.observer, NoObserver),
                        diverged=diverged)
    metrics["initial_error"] = initial_error(scenario)
    metrics |= {"diverged": diverged, "status": "diverged" if diverged else "ok", "message": message,
                "steps": int(k), "wall_time_s": wall,
                "steps_per_second": k / wall if wall > 0 else float("nan")}
    return SimResult(scenario=scenario, columns=columns, metrics=metrics,
                     status="diverged" if diverged else "ok", message=message, steps=k,
                     wall_time=wall, state_labels=p.state_labels)


def raw_labels(p: Prepared) -> tuple[str, ...]:
    """Names of the log columns written by the kernel."""
    return ("t", *p.state_labels, *TAU_LABELS, *REF_LABELS, *D_LABELS, *THETA_LABELS, *p.aux_labels)


def assemble(log: np.ndarray, p: Prepared) -> dict[str, np.ndarray]:
    """Named time series from the raw log, with the derived columns (errors, nu_d of E13)."""
    raw = dict(zip(raw_labels(p), log.T))
    out: dict[str, np.ndarray] = {name: raw[name] for name in ("t", *PLANT_LABELS, "x_d", "y_d", "psi_d")}
    deta_d = np.column_stack([raw["x_d_dot"], raw["y_d_dot"], raw["psi_d_dot"]])
    nu_d = body_velocity(raw["psi_d"], deta_d)                                   # E13
    out |= {"u_d": nu_d[:, 0], "v_d": nu_d[:, 1], "r_d": nu_d[:, 2]}
    out |= {f"e_{a}": raw[a] - raw[f"{a}_d"] for a in ("x", "y", "psi")}        # E16
    out |= {name: raw[name] for name in (*TAU_LABELS, *D_LABELS, *THETA_LABELS)}
    extra = p.state_labels[6:]
    out |= {name: raw[name] for name in (*extra, *p.aux_labels)}
    if p.nzo:
        o = 6 + p.nzc + p.theta_index
        for axis, est in zip(("x", "y", "psi"), p.state_labels[o:o + 3]):
            out[f"theta_err_{axis}"] = raw[f"theta_{axis}"] - raw[est]
    out |= {name: raw[name] for name in REF_LABELS[3:]}
    return out
