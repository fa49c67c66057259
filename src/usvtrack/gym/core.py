"""The engine behind the Gymnasium environments: N boats stepped one control period per call.

:class:`Fleet` keeps the states of N runs stacked (row r of every state array is boat r, as
:func:`usvtrack.sim.batch.step_batch` takes them), advances every boat by one control period with
the compiled batch stepper (the agent's action enters as the external tau of the control instant,
``I[I_EXT]``), then computes observations, rewards and episode ends in one compiled pass
(:func:`observe`). The single environment is a fleet of one, so the vector environment and N
single environments run the same code on the same numbers. Definitions: docs/gym.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numba
import numpy as np

from .. import rng, signals
from .. import sensors as sensors_mod
from .._jit import compiled, entry, float64, int64, kernel
from ..trig import sincos
from ..errors import ConfigError
from ..sim import buffer
from ..sim import kernel as K
from ..sim.simulate import prepare

if TYPE_CHECKING:
    from ..scenario import Scenario

#: The scenario used when none is given (docs/gym.md, "Default scenario").
DEFAULT_SCENARIO = Path(__file__).with_name("tracking.toml")

OBS_ERROR, OBS_NU, OBS_PREVIEW = 0, 3, 6
# layout of the configuration vector of :func:`observe`
C_CORRIDOR, C_VBOUND, C_WEIGHTS, C_EFFORT, C_NPREV, C_DTPREV, C_THETA, C_THETA_INDEX, C_STEP_BOUND = (
    0, 1, 4, 7, 8, 9, 10, 11, 12)
C_SIZE = 13


@kernel
def wrap(a):
    """An angle in [-pi, pi) (rad)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@entry
def observe(xp, zo, k, h, m, n_total, rp, cfg, low, high, action, status, obs, reward,
            terminated, truncated):
    """Observation, reward and episode end of every boat r after its step (docs/gym.md G1–G4).

    ``xp`` (R, 6) plant states, ``zo`` (R, nzo) observer states, ``k`` (R,) steps done, ``h`` the
    integration step (s), ``m`` steps per control period, ``n_total`` steps of an episode,
    ``rp`` (R, 3, w) packed references, ``cfg`` the configuration vector, ``low``/``high`` the
    observation bounds (values are clipped to them), ``action`` (R, 3) the normalised actions,
    ``status`` (R, 3) the stepper's status. Writes ``obs``, ``reward``, ``terminated`` and
    ``truncated``.
    """
    R = xp.shape[0]
    n_prev = int(cfg[C_NPREV])
    theta_on = cfg[C_THETA] != 0.0
    th0 = int(cfg[C_THETA_INDEX])
    for r in range(R):
        t = k[r] * h
        x, y, psi = xp[r, 0], xp[r, 1], xp[r, 2]
        sp, cp = sincos(psi)
        xd = signals.evaluate(t, rp[r], 0, 0)[0]
        yd = signals.evaluate(t, rp[r], 1, 0)[0]
        psid = signals.evaluate(t, rp[r], 2, 0)[0]
        ex, ey = x - xd, y - yd
        e1 = cp * ex + sp * ey                                      # G1: R^T(psi) (p - p_d)
        e2 = -sp * ex + cp * ey
        e3 = wrap(psi - psid)
        obs[r, OBS_ERROR], obs[r, OBS_ERROR + 1], obs[r, OBS_ERROR + 2] = e1, e2, e3
        for i in range(3):
            obs[r, OBS_NU + i] = xp[r, 3 + i]
        for j in range(n_prev):                                     # G2: preview
            tj = t + (j + 1) * cfg[C_DTPREV]
            dx = signals.evaluate(tj, rp[r], 0, 0)[0] - x
            dy = signals.evaluate(tj, rp[r], 1, 0)[0] - y
            o = OBS_PREVIEW + 3 * j
            obs[r, o] = cp * dx + sp * dy
            obs[r, o + 1] = -sp * dx + cp * dy
            obs[r, o + 2] = wrap(signals.evaluate(tj, rp[r], 2, 0)[0] - psi)
        if theta_on:
            o = OBS_PREVIEW + 3 * n_prev
            for i in range(3):
                obs[r, o + i] = zo[r, th0 + i]
        for i in range(obs.shape[1]):
            v = obs[r, i]
            obs[r, i] = low[i] if v < low[i] else (high[i] if v > high[i] else v)
        out = status[r, 0] != K.OK or math.hypot(ex, ey) > cfg[C_CORRIDOR]          # G3
        for i in range(3):
            v = xp[r, 3 + i]
            if not math.isfinite(v) or abs(v) > cfg[C_VBOUND + i]:
                out = True
        terminated[r] = out
        truncated[r] = (not out) and k[r] >= n_total
        if out:                                                      # G4
            remaining = (n_total - k[r]) // m
            reward[r] = -cfg[C_STEP_BOUND] * (remaining + 1)
        else:
            effort = action[r, 0] ** 2 + action[r, 1] ** 2 + action[r, 2] ** 2
            reward[r] = -(cfg[C_WEIGHTS] * abs(e1) + cfg[C_WEIGHTS + 1] * abs(e2)
                          + cfg[C_WEIGHTS + 2] * abs(e3)) - cfg[C_EFFORT] * effort


_mat, _vec, _cube = float64[:, ::1], float64[::1], float64[:, :, ::1]


@kernel
def begin_step(action, active, scale, ext, act, k, k1, m):
    """The external tau ``ext = action * scale`` (G6), ``act = action``, and the step targets
    ``k1 = k + m`` of the active boats (``k`` for the others)."""
    for r in range(k.shape[0]):
        for i in range(3):
            ext[r, i] = action[r, i] * scale[i]
            act[r, i] = action[r, i]
        k1[r] = k[r] + m if active[r] else k[r]


@kernel
def end_step(k, k1):
    for r in range(k.shape[0]):
        k[r] = k1[r]


#: The arrays of a fleet, in buffer order: floats, then integers (``Fleet._pack``).
FLOATS = (("S", len(K.S_NAMES), 2), ("P", len(K.P_NAMES), 2), ("Q", len(K.Q_NAMES), 3),
          ("W", len(K.W_NAMES), 2), ("KW", 4, 3), ("_log", 0, 2), ("ACC", 0, 2), ("hs", 0, 1),
          ("max_state", 0, 1), ("AB", 0, 2), ("c", 0, 1), ("scale", 0, 1), ("action", 0, 2),
          ("obs", 0, 2), ("reward", 0, 1), ("cfg", 0, 1), ("low", 0, 1), ("high", 0, 1))
INTS = (("k", 0, 1), ("k1", 0, 1), ("totals", 0, 1), ("I", 0, 1), ("status", 0, 2))

#: One environment step of a fleet in one compiled call: the specialised batch stepper and the
#: observation, every array a view of two buffers (docs/gym.md, "Vector environment").
_STEP_SOURCE = '''"""Generated by usvtrack.gym: one fleet step of {loop} on two buffers. Do not edit."""
import sys

from usvtrack.gym import core as _G

step_batch = sys.modules["{loop}"].step_batch
begin_step, end_step, observe = _G.begin_step, _G.end_step, _G.observe


def fast(f, lf, i, li, action, active, terminated, truncated, h, m, n_total):
{views}
    begin_step(action, active, scale, S[14], act, k, k1, m)
    step_batch(S, k, k1, totals, hs, AB, c, P, Q, I, max_state, ACC, status, W, KW, log)
    end_step(k, k1)
    observe(S[0], S[3], k, h, m, n_total, Q[0], cfg, low, high, act, status, obs, reward,
            terminated, truncated)
'''


def _unpacking(groups, buf: str, lay: str) -> list[str]:
    """Lines that rebuild the named arrays (tuples for groups of several) from one buffer."""
    ndims = [nd for _, count, nd in groups for _ in range(max(count, 1))]
    v = buffer.view_sources(buf, lay, ndims)
    lines, j = [], 0
    for name, count, _ in groups:
        local = {"_log": "log", "action": "act"}.get(name, name)
        if count:
            lines.append(f"    {local} = ({', '.join(v[j:j + count])},)")
            j += count
        else:
            lines.append(f"    {local} = {v[j]}")
            j += 1
    return lines


def _step_source(loop: str) -> str:
    views = _unpacking(FLOATS, "f", "lf") + _unpacking(INTS, "i", "li")
    return _STEP_SOURCE.format(loop=loop, views="\n".join(views))


_step_loaded: dict[str, object] = {}


def _step_kernel(p):
    """The compiled one-call fleet step over the specialised stepper of prepared run ``p`` (a
    generated module beside the specialised loops, cached on disk like them)."""
    from numba import types

    from ..sim import special

    special.stepper(p)
    loop = f"usvtrack_loop_{special.key(p.functions, special.structure(p))}"
    name = loop.replace("usvtrack_loop_", "usvtrack_fleet_")
    fn = _step_loaded.get(name)
    if fn is None:
        mod = special.import_generated(name, _step_source(loop))
        mod.fast = entry(mod.fast)
        bvec, ivec = types.boolean[::1], int64[::1]
        sig = types.void(_vec, ivec, ivec, ivec, _mat, bvec, bvec, bvec, float64, int64, int64)
        fn = _step_loaded[name] = compiled(mod.fast, sig, frozen=True)
    return fn


def _observe_kernel():
    from numba import types

    bvec = types.boolean[::1]
    sig = types.void(_mat, _mat, int64[::1], float64, int64, int64, _cube, _vec, _vec, _vec, _mat,
                     int64[:, ::1], _mat, _vec, bvec, bvec)
    return compiled(observe, sig, frozen=True)


@dataclasses.dataclass(frozen=True)
class Options:
    """The keyword options of the environments (docs/gym.md, "Arguments")."""

    residual: bool = False
    control_rate: float | None = None
    action_scale: tuple[float, float, float] | None = None
    preview: int = 3
    preview_dt: float = 1.0
    observe_estimate: bool = False
    reward_weights: tuple[float, float, float] = (1.0, 1.0, 0.5)
    effort_weight: float = 0.01
    corridor: float = 5.0
    velocity_bound: tuple[float, float, float] = (3.0, 3.0, 3.0)
    theta_bound: float = 50.0
    initial_spread: tuple[float, float, float, float] = (0.5, 0.2, 0.1, 0.05)
    loop: str | None = None

    def __post_init__(self):
        def vec3(name, positive=True, n=3):
            value = getattr(self, name)
            try:
                out = tuple(float(v) for v in value)
            except TypeError:
                out = (float(value),) * n
            if len(out) != n or not all(math.isfinite(v) and (v > 0 if positive else v >= 0) for v in out):
                raise ConfigError(name, value, f"must be {n} finite numbers {'> 0' if positive else '>= 0'}")
            object.__setattr__(self, name, out)

        if self.action_scale is not None:
            vec3("action_scale")
        vec3("reward_weights", positive=False)
        vec3("velocity_bound")
        vec3("initial_spread", positive=False, n=4)
        for name in ("preview_dt", "corridor", "theta_bound"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(name, v, "must be a finite number > 0")
        if not (isinstance(self.effort_weight, (int, float)) and math.isfinite(self.effort_weight)
                and self.effort_weight >= 0):
            raise ConfigError("effort_weight", self.effort_weight, "must be a finite number >= 0")
        if isinstance(self.preview, bool) or not isinstance(self.preview, int) or self.preview < 0:
            raise ConfigError("preview", self.preview, "must be an integer >= 0")
        if self.control_rate is not None and not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ConfigError("control_rate", self.control_rate, "must be a finite number > 0 (Hz)")


def load(scenario) -> Scenario:
    """A scenario from a path, a mapping or a Scenario (None: :data:`DEFAULT_SCENARIO`)."""
    from ..scenario import Scenario, load_scenario

    if scenario is None:
        scenario = DEFAULT_SCENARIO
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path, Mapping)):
        return load_scenario(scenario)
    raise ConfigError("scenario", scenario, "must be a scenario file path, a mapping or a Scenario")


def episode_scenario(base, opts: Options):
    """The scenario one episode runs: sampled at the control rate; the controller is the base
    controller (``residual``) or a zero open-loop law, to which the action is added."""
    from ..control import OpenLoop

    ctrl = base.controller
    rate = opts.control_rate if opts.control_rate is not None else ctrl.rate
    if rate == "every_step":
        raise ConfigError("controller.rate", rate,
                          "the environment steps one control period at a time: give controller.rate "
                          "(Hz) in the scenario or control_rate=... to the environment")
    if not opts.residual:
        ctrl = OpenLoop(rate=rate, delay=ctrl.delay)
    else:
        ctrl = ctrl.replace(rate=float(rate))
    sc = dataclasses.replace(base, controller=ctrl)
    if opts.observe_estimate and not sc.observer.state_labels:
        raise ConfigError("observe_estimate", True, "needs an observer: set observer.kind in the scenario")
    return sc


class Fleet:
    """N boats of one scenario, stepped together (see the module docstring).

    Parameters
    ----------
    scenario : path, mapping or Scenario, optional
    n : int
        Number of boats.
    options : Options
    """

    def __init__(self, scenario, n: int, options: Options):
        from ..sim import special
        from .. import _jit
        from ..sim.batch import step_kernel, work_batch

        self.options = opts = options
        self.base = load(scenario)
        self.scenario = sc = episode_scenario(self.base, opts)
        p = prepare(sc)
        self.n = n
        self.m = int(p.I[K.I_M])
        self.h = p.h
        self.period = self.m * p.h
        self.n_total = p.n_steps - p.n_steps % self.m          # whole control periods
        if self.n_total == 0:
            raise ConfigError("simulation.t_end", sc.simulation.t_end,
                              f"must hold at least one control period ({self.period:g} s)")
        self.steps = self.n_total // self.m
        self.I = p.I.copy()
        self.I[K.I_EXT] = 1
        self.I[K.I_LOG_EVERY] = 0
        self.AB, self.c = p.tableau
        self.W, self.KW, self._log = work_batch(n, self.c.size, self.I)
        stack = lambda a: np.ascontiguousarray(np.repeat(a[None], n, axis=0))  # noqa: E731
        self.S = tuple(stack(a) for a in p.S)
        self.P = tuple(stack(a) for a in p.P)
        self.Q = tuple(stack(a) for a in p.Q)
        self.ACC = stack(sc.metrics.accumulator())
        self._acc0 = sc.metrics.accumulator()
        self.seeds = np.zeros((n, 2), dtype=np.int64)        # sensors.seed, environment.seed
        self._S0 = tuple(a.copy() for a in p.S)
        self.k = np.zeros(n, dtype=np.int64)
        self.k1 = np.zeros(n, dtype=np.int64)
        self.totals = np.full(n, self.n_total, dtype=np.int64)
        self.hs = np.full(n, p.h)
        self.max_state = np.full(n, sc.simulation.max_state)
        self.status = np.zeros((n, 3), dtype=np.int64)
        self.action = np.zeros((n, 3))
        self.scale = self._scale(sc)
        self.theta_index = p.theta_index
        self._functions = p.functions
        use_special = not _jit.DISABLED and special.choice(opts.loop or _default_loop()) != "generic"
        fake = dataclasses.replace(p, I=self.I)
        self._fast = self._stepper = None
        if use_special:                # one compiled call per step
            self._fast = _step_kernel(fake)
        else:                          # the general stepper (NUMBA_DISABLE_JIT, loop "generic")
            self._stepper = step_kernel()
        self._components = p.functions
        self._observe = _observe_kernel()
        self.low, self.high = self._bounds(sc, opts)
        self.cfg = self._config(opts)
        self._estimator = sc.sensors.estimator_component()
        self._sp0 = p.P[4].copy()
        self._quick = self._check_quick()
        dim = self.low.size
        self.obs = np.zeros((n, dim))
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self._everyone = np.ones(n, dtype=bool)
        self._pack()

    def _pack(self) -> None:
        """Move the arrays of :data:`FLOATS` and :data:`INTS` into two buffers (the attributes
        become views of them): the one-call step passes 4 arrays instead of some 60."""
        for groups, dtype, names in ((FLOATS, np.float64, ("_f", "_lf")), (INTS, np.int64, ("_i", "_li"))):
            arrays = []
            for name, count, _ in groups:
                value = getattr(self, name)
                arrays += list(value) if count else [value]
            buf, lay, views = buffer.pack(arrays, dtype)
            setattr(self, names[0], buf)
            setattr(self, names[1], lay)
            j = 0
            for name, count, _ in groups:
                if count:
                    setattr(self, name, tuple(views[j:j + count]))
                    j += count
                else:
                    setattr(self, name, views[j])
                    j += 1

    # -- set-up --------------------------------------------------------------------------------

    def _scale(self, sc) -> np.ndarray:
        if self.options.action_scale is not None:
            return np.array(self.options.action_scale)
        tau_max = np.array(sc.vessel.tau_max, dtype=float)
        if sc.actuators.ideal and np.isfinite(tau_max).all():
            return tau_max
        raise ConfigError("action_scale", None,
                          "give action_scale = (X, Y, N) in N, N, N·m: vessel.tau_max is not finite "
                          f"({list(sc.vessel.tau_max)}), so there is no vessel limit to scale the action to")

    def _bounds(self, sc, opts: Options) -> tuple[np.ndarray, np.ndarray]:
        """Observation bounds (docs/gym.md, observation table)."""
        horizon = sc.simulation.t_end + opts.preview * opts.preview_dt
        t = np.linspace(0.0, horizon, 4001)
        ref = signals.evaluate_array(self.Q[0][0], t)
        speed = float(np.hypot(ref[:, 1, 0], ref[:, 1, 1]).max())
        reach = opts.corridor + speed * opts.preview * opts.preview_dt
        hi = [opts.corridor, opts.corridor, math.pi, *opts.velocity_bound]
        hi += [reach, reach, math.pi] * opts.preview
        if opts.observe_estimate:
            hi += [opts.theta_bound] * 3
        high = np.array(hi)
        return -high, high

    def _config(self, opts: Options) -> np.ndarray:
        cfg = np.zeros(C_SIZE)
        cfg[C_CORRIDOR] = opts.corridor
        cfg[C_VBOUND:C_VBOUND + 3] = opts.velocity_bound
        cfg[C_WEIGHTS:C_WEIGHTS + 3] = opts.reward_weights
        cfg[C_EFFORT] = opts.effort_weight
        cfg[C_NPREV] = opts.preview
        cfg[C_DTPREV] = opts.preview_dt
        cfg[C_THETA] = opts.observe_estimate
        cfg[C_THETA_INDEX] = self.theta_index
        w = np.array(opts.reward_weights)
        cfg[C_STEP_BOUND] = w @ [opts.corridor, opts.corridor, math.pi] + 3.0 * opts.effort_weight
        return cfg

    # -- episodes ------------------------------------------------------------------------------

    def reset_row(self, r: int, rng: np.random.Generator) -> None:
        """Start a new episode for boat ``r``, drawing from ``rng``: the initial state (uniform
        around the scenario's ``[initial]``, docs/gym.md G5) and the seeds of the sensors and of
        the environment."""
        from ..scenario import Initial

        base = self.scenario
        spread = self.options.initial_spread
        u = rng.uniform(-1.0, 1.0, size=6)
        seeds = rng.integers(0, 2**31 - 1, size=2)
        half = np.array([spread[0], spread[0], spread[1], spread[2], spread[2], spread[3]])
        x0 = np.concatenate([base.initial.eta, base.initial.nu]) + half * u
        self.seeds[r] = seeds
        if self._quick:
            self._quick_rows(r, x0, seeds)
        else:
            sc = dataclasses.replace(
                base, initial=Initial(eta=tuple(x0[:3]), nu=tuple(x0[3:])),
                sensors=base.sensors.replace(seed=int(seeds[0])),
                environment=base.environment.replace(seed=int(seeds[1])))
            p = prepare(sc)
            for dst, src in zip(self.S, p.S):
                dst[r] = src
            for dst, src in zip(self.P, p.P):
                dst[r] = src
        self.ACC[r] = self._acc0
        self.k[r] = 0
        self.status[r] = 0
        self.action[r] = 0.0

    def _quick_rows(self, r: int, x0: np.ndarray, seeds) -> None:
        """The rows of :func:`prepare` that depend on the initial state and the seeds, from the
        components directly (checked against prepare at construction: :meth:`_check_quick`)."""
        sc = self.scenario
        eta0, nu0 = x0[:3], x0[3:]
        for j, a in enumerate(self._S0):
            self.S[j][r] = a
        self.S[0][r] = x0
        self.S[4][r] = x0
        self.S[2][r] = sc.controller.initial_state(eta0, nu0)
        self.S[3][r] = sc.observer.initial_state(eta0, nu0)
        self.S[11][r] = sc.sensors.initial_state(x0)
        self.S[12][r] = self._estimator.initial_state(eta0, nu0)
        # the sensors' packed parameters depend on the seed only through their key
        # (``sensors.KEY``); a disabled environment packs to zeros whatever the seed
        self.P[4][r] = self._sp0
        self.P[4][r, sensors_mod.KEY:sensors_mod.KEY + 4] = rng.key_halves(int(seeds[0]), "sensors")
        if sc.environment.enabled:
            self.P[6][r] = sc.environment.replace(seed=int(seeds[1])).pack(sc.vessel, self.h)

    def _check_quick(self) -> bool:
        """Whether :meth:`_quick_rows` gives what :func:`prepare` gives (else resets use prepare)."""
        from ..scenario import Initial

        x0 = np.array([0.3, -0.2, 0.1, 0.05, -0.02, 0.01])
        sc = dataclasses.replace(self.scenario, initial=Initial(eta=tuple(x0[:3]), nu=tuple(x0[3:])),
                                 sensors=self.scenario.sensors.replace(seed=7),
                                 environment=self.scenario.environment.replace(seed=8))
        p = prepare(sc)
        self._quick_rows(0, x0, (7, 8))
        same = all(np.array_equal(a[0], b, equal_nan=True) for a, b in zip(self.S, p.S))
        same = same and all(np.array_equal(a[0], b, equal_nan=True) for a, b in zip(self.P, p.P))
        return same

    def step(self, action: np.ndarray, active: np.ndarray | None = None) -> None:
        """Advance the boats (``active``: a mask, default all) by one control period with the
        normalised ``action`` (n, 3); then :attr:`obs`, :attr:`reward`, :attr:`terminated` and
        :attr:`truncated` hold the outcome of every boat (for a boat not stepped: of its state)."""
        active = self._everyone if active is None else np.ascontiguousarray(active, dtype=bool)
        threads = numba.get_num_threads()
        if self.n == 1:              # one boat: waking the thread pool costs more than the boat
            numba.set_num_threads(1)
        try:
            if self._fast is not None:
                self._fast(self._f, self._lf, self._i, self._li, np.ascontiguousarray(action, dtype=float),
                           active, self.terminated, self.truncated, self.h, self.m, self.n_total)
                return
            np.multiply(action, self.scale, out=self.S[14])          # the external tau (G6)
            np.copyto(self.action, action)
            np.add(self.k, self.m, out=self.k1)
            np.copyto(self.k1, self.k, where=~active)
            self._stepper(self.S, self.k, self.k1, self.totals, self.hs, self.AB, self.c, self.P,
                          self.Q, self.I, self.max_state, self.ACC, self.status, self.W, self.KW,
                          self._log, *self._components)
        finally:
            if self.n == 1:
                numba.set_num_threads(threads)
        np.copyto(self.k, self.k1)
        self.observe()

    def observe(self) -> None:
        """Fill :attr:`obs`, :attr:`reward`, :attr:`terminated` and :attr:`truncated` from the
        current states."""
        self._observe(self.S[0], self.S[3], self.k, self.h, self.m, self.n_total, self.Q[0],
                      self.cfg, self.low, self.high, self.action, self.status, self.obs,
                      self.reward, self.terminated, self.truncated)

    def time(self) -> np.ndarray:
        """Time of every boat (s)."""
        return self.k * self.h

    def info(self, r: int) -> dict:
        """Diagnostics of boat ``r`` (docs/gym.md, "Info")."""
        return {"t": float(self.k[r] * self.h), "tau": self.S[7][r].copy(),
                "tau_c": self.S[6][r].copy()}


def _default_loop() -> str:
    import os

    return os.environ.get("USVTRACK_LOOP") or "specialised"


__all__ = ["Fleet", "Options", "observe", "DEFAULT_SCENARIO", "load", "episode_scenario"]
