"""Real-time controller objects: the simulator's control instant, one call per sample.

A :class:`Controller` holds one controller (with its observer and, where the scenario has sensors,
its estimator) as the compiled loop runs it in sampled-data mode: each :meth:`Controller.step` is
one control instant of :func:`usvtrack.sim.kernel.control_step` — advance the controller and
observer states over the last period, estimate, fill the model terms, evaluate the law, allocate,
queue the command behind the delay. It is the same compiled code as the simulator's (the
specialised loop of :mod:`usvtrack.sim.special` when JIT is on), so the law on the boat and the law
in a simulation or a sweep are the same machine code. Memory is fixed at construction; a step
creates no NumPy array (docs/realtime.md).

::

    ctrl = Controller.from_scenario(load_scenario("boat.toml"))
    while True:
        cmd = ctrl.step(t, [x, y, psi, u, v, r])   # at the scenario's control rate
        send(cmd.tau)                             # or cmd.cmd: the actuator commands

The ideal loop of the paper (``controller.rate = "every_step"``, no delay, no sensors) integrates
the controller and observer states together with the plant inside the Runge–Kutta stages; no
object that sees only samples can do that, so :meth:`Controller.from_scenario` runs such a scenario
at ``rate = 1/simulation.dt`` (the sampled configuration closest to it) and says so in
:attr:`Controller.scenario`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numba import types

from . import sensors as sensors_mod
from . import signals
from ._jit import compiled, entry, float64, int64, kernel, mat, vec
from .errors import UsvtrackError
from .sim import buffer
from .sim import kernel as K

if TYPE_CHECKING:
    from .scenario import Scenario

#: Names of the measurement entries, in the order of the length-6 array.
MEASUREMENT = ("x", "y", "psi", "u", "v", "r")
#: Measurement entries of each sensor channel (:data:`usvtrack.sensors.CHANNELS` order).
CHANNEL_ENTRIES = ((0, 1), (2,), (3, 4), (5,))
_CHANNEL_FIRST = tuple(e[0] for e in CHANNEL_ENTRIES)
_CHANNEL_SIZE = tuple(len(e) for e in CHANNEL_ENTRIES)
#: Components of ``kernel.control_step`` among ``special.COMPONENTS`` (no actuator dynamics).
_CONTROL_COMPONENTS = ("hydro", "matrices", "allocate", "estimate", "law", "zdot", "obs", "ostep")
#: Entries of the state tuple that make up :attr:`Controller.state`.
_STATE_PARTS = ("z", "zo", "xhat", "refh", "tauc", "taua", "cmd", "flags", "queue", "sensors",
                "estimator")

OK, BAD_TIME, BAD_MEASUREMENT, BAD_REFERENCE = 0, 1, 2, 3


class InputError(UsvtrackError, ValueError):
    """A measurement, reference or state given to a real-time controller that it cannot use.

    The message is one line naming the argument, the value received and what is allowed; the
    controller's state is unchanged.
    """

    def __init__(self, name: str, value, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        text = repr(value) if not isinstance(value, np.ndarray) else np.array2string(
            value, max_line_width=10_000, threshold=12)
        text = " ".join(text.split())
        if len(text) > 80:
            text = text[:77] + "..."
        super().__init__(f"{name} = {text}: {allowed}")


@kernel
def load_inputs(t, y, fresh, ref_in, from_scenario, rp, ref, xp, ss, sensing):
    """Validate the inputs of one control instant, then write them into the controller's state.

    ``y`` the measurement (entries of channels with ``fresh[ch] = 0`` are ignored), ``ref_in`` the
    caller's reference (used if ``from_scenario == 0``, else the reference signal ``rp`` is
    evaluated at ``t``). Returns ``(code, index)``: ``OK``, or what is non-finite (nothing written).
    """
    if not math.isfinite(t):
        return BAD_TIME, 0
    for ch in range(4):
        if fresh[ch] != 0.0 or sensing == 0:
            for j in range(2 if ch == 0 or ch == 2 else 1):
                i = (0, 2, 3, 5)[ch] + j
                if not math.isfinite(y[i]):
                    return BAD_MEASUREMENT, i
    if from_scenario == 0:
        for i in range(9):
            if not math.isfinite(ref_in[i]):
                return BAD_REFERENCE, i
        for i in range(9):
            ref[i] = ref_in[i]
    else:
        for i in range(3):
            v, dv, ddv = signals.evaluate(t, rp, i, 2)
            ref[i] = v
            ref[3 + i] = dv
            ref[6 + i] = ddv
    if sensing != 0:
        for ch in range(4):
            if fresh[ch] != 0.0:
                for j in range(2 if ch == 0 or ch == 2 else 1):
                    i = (0, 2, 3, 5)[ch] + j
                    ss[i] = y[i]
            ss[sensors_mod.FRESH + ch] = fresh[ch]
    else:
        for i in range(6):
            xp[i] = y[i]
    return OK, 0


@entry
def _load(t, y, fresh, ref_in, from_scenario, rp, ref, xp, ss, sensing):
    """:func:`load_inputs` for the general path."""
    return load_inputs(t, y, fresh, ref_in, from_scenario, rp, ref, xp, ss, sensing)


_LOAD_SIG = types.UniTuple(int64, 2)(float64, vec, vec, vec, int64, mat, vec, vec, vec, int64)


class Command:
    """What one :meth:`Controller.step` returns. The same object is returned by every step of a
    controller and its arrays are overwritten by the next step: copy what you keep.

    Attributes
    ----------
    t : float
        Time of the control instant (s).
    tau : ndarray (3,)
        The generalized force the actuators are asked to produce (N, N, N·m): the law's command
        after allocation (with ideal actuators: ``vessel.actuation`` and ``vessel.tau_max``).
    tau_c : ndarray (3,)
        The law's command before allocation (N, N, N·m).
    cmd : ndarray (ncmd,)
        The actuator commands, named by :attr:`Controller.command_labels` (ideal actuators:
        ``X_c, Y_c, N_c``, equal to ``tau``).
    aux : ndarray
        The law's diagnostic outputs (sliding variables ...), named by :attr:`Controller.aux_labels`.
    """

    __slots__ = ("t", "tau", "tau_c", "cmd", "aux")

    def __init__(self, tau, tau_c, cmd, aux):
        self.t = math.nan
        self.tau, self.tau_c, self.cmd, self.aux = tau, tau_c, cmd, aux

    def __repr__(self) -> str:
        return f"Command(t={self.t:g}, tau={self.tau.tolist()}, cmd={self.cmd.tolist()})"


class Controller:
    """A controller, its observer and estimator, stepped one control instant at a time.

    Build it with :meth:`from_scenario` or :meth:`from_components`. Call :meth:`step` once per
    control period T (:attr:`period`): the n-th call is the control instant n of the simulator's
    loop (integration step ``k = n m``), and the discretisation uses the nominal period T whatever
    the wall clock says.

    Attributes
    ----------
    scenario : Scenario
        The sampled-data scenario the controller runs (``simulate(ctrl.scenario)`` is the same loop
        with the simulated plant).
    period : float
        Control period T (s).
    """

    def __init__(self, scenario: "Scenario", *, loop: str | None = None, reference: bool = True):
        from . import _jit
        from .sim import special
        from .sim.simulate import prepare

        if not scenario.sampled:
            raise InputError("scenario.controller.rate", scenario.controller.rate,
                             "a real-time controller needs a sampled-data scenario (a rate, a "
                             "delay or sensors); use Controller.from_scenario")
        self.scenario = scenario
        self._prepared = p = prepare(scenario)
        self._m = int(p.I[K.I_M])
        self.period = self._m * p.h
        self._I = p.I.copy()
        W, KW = K.work_arrays(p.tableau[1].size, self._I)
        # every array lives in one buffer: the fast path passes it as one argument
        one = [*p.S, *p.P, *W, np.zeros(6), np.ones(len(sensors_mod.CHANNELS)), np.zeros(9),
               np.zeros(9), p.tableau[1]]
        two = [*KW, p.tableau[0], p.Q[0]]
        self._buf, self._lay, views = buffer.pack(one + two)
        nS, nP, nW = len(p.S), len(p.P), len(W)
        self._S = tuple(views[:nS])
        self._P = tuple(views[nS:nS + nP])
        self._W = tuple(views[nS + nP:nS + nP + nW])
        self._y, self._fresh, self._ref_in, self._ref, self._c = views[nS + nP + nW:len(one)]
        self._KW = tuple(views[len(one):len(one) + 4])
        self._AB, self._rp = views[len(one) + 4:]
        self._ref_parts = (self._ref_in[0:3], self._ref_in[3:6], self._ref_in[6:9])
        # an array measurement is a fresh sample of every channel the scenario measures
        self._all_fresh = np.array([float(ch.enabled) for ch in p.scenario.sensors.channels()])
        self._sensing = int(p.I[K.I_SENSORS])
        self._has_reference = reference
        self._k = 0
        self._fast = None
        self._components: tuple = ()
        if not _jit.DISABLED and special.choice(loop) != "generic":
            self._fast = _fast_kernel(p)
        else:
            self._load = compiled(_load, _LOAD_SIG, frozen=True)
            self._kernel = K.controller_kernel()
            named = dict(zip(special.COMPONENTS, p.functions))
            self._components = tuple(named[n] for n in _CONTROL_COMPONENTS)
        Wd = dict(zip(K.W_NAMES, self._W))
        self._command = Command(Wd["taua_new"], Wd["tau_c"], Wd["cmd_new"], Wd["aux"])
        self.command_labels = scenario.actuators.command_labels
        self.aux_labels = scenario.controller.aux_labels

    # -- construction ----------------------------------------------------------------------------

    @classmethod
    def from_scenario(cls, scenario: "Scenario | Mapping | str", *, rate: float | None = None,
                      loop: str | None = None) -> "Controller":
        """The controller (with observer and estimator) of a scenario, at its control rate.

        Parameters
        ----------
        scenario : Scenario, mapping or path
            As :func:`usvtrack.load_scenario` takes it.
        rate : float, optional
            Control rate (Hz), overriding ``controller.rate``. A scenario in the ideal loop
            (``rate = "every_step"``, no delay, no sensors) runs at ``1 / simulation.dt``.
        loop : {"specialised", "generic"}, optional
            The specialised control instant (every component inlined; compiled once per
            combination and cached on disk) or the general one (about 0.4 ms per call: each
            call passes the component kernels). Default: specialised, or ``USVTRACK_LOOP``.
        """
        from .scenario import Scenario, load_scenario

        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if rate is not None:
            sc = sc.updated({"controller.rate": float(rate)})
        elif not sc.sampled:
            sc = sc.updated({"controller.rate": 1.0 / sc.simulation.dt})
        return cls(sc, loop=loop or _default_loop())

    @classmethod
    def from_components(cls, controller, observer=None, *, rate: float, delay: float = 0.0,
                        vessel=None, actuators=None, sensors=None, reference=None,
                        dt: float | None = None, method: str = "rk4", initial=None,
                        loop: str | None = None) -> "Controller":
        """A controller from components (:mod:`usvtrack.control`, :mod:`usvtrack.observe`, ...).

        Parameters
        ----------
        controller, observer
            Components; ``controller.rate`` and ``controller.delay`` are set from ``rate`` (Hz)
            and ``delay`` (s).
        vessel, actuators, sensors : components, optional
            Default: Cybership II, ideal actuators, no sensors.
        reference : Reference, optional
            The reference the controller tracks when :meth:`step` is given no ``eta_d``; without
            one every step must give ``eta_d``.
        dt : float, optional
            The time resolution of the delay and of the observer's discretisation (s); default
            ``1 / rate`` (the delay must then be a multiple of the period).
        method : str
            Runge–Kutta method of the observer and controller-state discretisation.
        initial : Initial, optional
            Initial pose and velocity, from which the controller and observer states start.
        """
        from .references import Constant
        from .scenario import Initial, Scenario, Simulation

        h = float(dt) if dt is not None else 1.0 / rate
        kwargs = dict(reference=reference or Constant(),
                      controller=controller.replace(rate=float(rate), delay=float(delay)),
                      simulation=Simulation(t_end=h, dt=h, method=method),
                      initial=initial or Initial())
        for name, value in (("observer", observer), ("vessel", vessel), ("actuators", actuators),
                            ("sensors", sensors)):
            if value is not None:
                kwargs[name] = value
        return cls(Scenario(**kwargs), loop=loop or _default_loop(), reference=reference is not None)

    # -- one control instant ---------------------------------------------------------------------

    def step(self, t: float, measurement, eta_d=None, eta_d_dot=None, eta_d_ddot=None) -> Command:
        """The command of the control instant at time ``t``.

        Parameters
        ----------
        t : float
            Time (s) of the instant (the reference's time base).
        measurement : array (6,) or mapping
            ``[x, y, psi, u, v, r]`` as measured (m, m, rad, m/s, m/s, rad/s), or a mapping by
            those names. With sensors, the channels in the mapping (``position`` = x and y,
            ``heading`` = psi, ``velocity`` = u and v, ``yaw_rate`` = r) are fresh samples and the
            others keep their held values; an array is all channels fresh.
        eta_d, eta_d_dot, eta_d_ddot : array (3,), optional
            The reference pose and its derivatives (m, rad; m/s, rad/s; m/s², rad/s²) for this
            instant; a missing derivative is zero. Without ``eta_d`` the scenario's reference is
            evaluated at ``t``.

        Returns
        -------
        Command
            The same object at every call, overwritten in place.

        Raises
        ------
        InputError
            A measurement of the wrong shape or with non-finite values, a non-finite time or
            reference; the controller's state is unchanged.
        """
        self._read_measurement(measurement)
        if eta_d is None:
            if not self._has_reference:
                raise InputError("eta_d", None, "this controller has no reference: give eta_d")
            from_scenario = 1
        else:
            from_scenario = 0
            parts = self._ref_parts        # (no zip: a step creates no object that outlives a call)
            _fill(parts[0], eta_d, "eta_d")
            _fill(parts[1], eta_d_dot, "eta_d_dot")
            _fill(parts[2], eta_d_ddot, "eta_d_ddot")
        t = float(t)
        if self._fast is not None:      # validation, reference and control instant: one call
            code, index = self._fast(self._k, t, self.period, from_scenario, self._sensing,
                                     self._buf, self._lay, self._I)
            if code != OK:
                self._reject(code, index, t)
        else:
            code, index = self._load(t, self._y, self._fresh, self._ref_in, from_scenario, self._rp,
                                     self._ref, self._S[0], self._S[11], self._sensing)
            if code != OK:
                self._reject(code, index, t)
            self._kernel(self._k, t, self.period, self._S, self._P, self._W, self._KW, self._I,
                         self._AB, self._c, self._ref, *self._components)
        self._k += self._m
        self._command.t = t
        return self._command

    def _read_measurement(self, measurement) -> None:
        y, fresh = self._y, self._fresh
        if type(measurement) is np.ndarray:
            if measurement.shape != (6,):
                raise InputError("measurement", measurement,
                                 f"must have shape (6,) ([x, y, psi, u, v, r]), not {measurement.shape}")
            try:
                np.copyto(y, measurement, casting="same_kind")
            except TypeError:
                raise InputError("measurement", measurement, "must be real numbers") from None
            np.copyto(fresh, self._all_fresh)
        elif isinstance(measurement, Mapping):
            self._read_mapping(measurement)
        else:
            try:
                n = len(measurement)
            except TypeError:
                raise InputError("measurement", measurement,
                                 "must be an array of 6 numbers [x, y, psi, u, v, r] or a mapping "
                                 "by those names") from None
            if n != 6:
                raise InputError("measurement", measurement,
                                 f"must have 6 entries ([x, y, psi, u, v, r]), not {n}")
            for i in range(6):
                y[i] = _number(measurement[i], "measurement", measurement)
            np.copyto(fresh, self._all_fresh)

    def _read_mapping(self, measurement: Mapping) -> None:
        # while-loops over indices: a for-loop would create an iterator object at every step
        y, fresh = self._y, self._fresh
        known = 0
        ch = 0
        while ch < 4:
            first, count = _CHANNEL_FIRST[ch], _CHANNEL_SIZE[ch]
            given = (MEASUREMENT[first] in measurement) + (count == 2 and MEASUREMENT[first + 1] in measurement)
            known += given
            if given == count:
                y[first] = _number(measurement[MEASUREMENT[first]], "measurement", measurement)
                if count == 2:
                    y[first + 1] = _number(measurement[MEASUREMENT[first + 1]], "measurement", measurement)
                fresh[ch] = 1.0
            elif given or not self._sensing:
                entries = CHANNEL_ENTRIES[ch]
                missing = next(MEASUREMENT[i] for i in entries if MEASUREMENT[i] not in measurement)
                names = " and ".join(MEASUREMENT[i] for i in entries)
                what = (f"channel {sensors_mod.CHANNELS[ch]!r} needs {names}" if self._sensing
                        else "without sensors every entry x, y, psi, u, v, r is needed")
                raise InputError("measurement", dict(measurement), f"missing {missing!r}: {what}")
            else:
                fresh[ch] = 0.0
            ch += 1
        if known != len(measurement):
            unknown = next(key for key in measurement if key not in MEASUREMENT)
            raise InputError("measurement", dict(measurement),
                             f"unknown entry {unknown!r} (allowed: {', '.join(MEASUREMENT)})")

    def _reject(self, code: int, index: int, t: float):
        if code == BAD_TIME:
            raise InputError("t", t, "must be finite")
        if code == BAD_MEASUREMENT:
            raise InputError("measurement", self._y.copy(),
                             f"entry {MEASUREMENT[index]!r} is not finite")
        name = ("eta_d", "eta_d_dot", "eta_d_ddot")[index // 3]
        raise InputError(name, self._ref_in[3 * (index // 3):3 * (index // 3) + 3].copy(),
                         "must be finite")

    # -- state ---------------------------------------------------------------------------------

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Names of the entries of :attr:`state`."""
        sc = self.scenario
        sizes = dict(zip(K.S_NAMES, (a.size for a in self._S)))
        named = {
            "z": sc.controller.state_labels, "zo": sc.observer.state_labels,
            "xhat": tuple(f"{n}_held" for n in MEASUREMENT),
            "refh": tuple(f"{n}_held" for n in ("x_d", "y_d", "psi_d", "x_d_dot", "y_d_dot",
                                                 "psi_d_dot", "x_d_ddot", "y_d_ddot", "psi_d_ddot")),
            "tauc": ("tau_c_u", "tau_c_v", "tau_c_r"), "taua": ("tau_u", "tau_v", "tau_r"),
            "cmd": tuple(sc.actuators.command_labels), "flags": ("limited", "t_last"),
        }
        out: list[str] = []
        for part in _STATE_PARTS:
            out += named.get(part) or [f"{part}[{i}]" for i in range(sizes[part])]
        return (*out, "k")

    @property
    def state(self) -> np.ndarray:
        """Everything the controller carries from one instant to the next, as a copy: controller
        and observer states, the values held since the last instant, the active command, the
        command queue, sensor and estimator states, and the step counter ``k`` (names:
        :attr:`state_labels`). Assign an array of the same size to restore it (warm start)."""
        S = dict(zip(K.S_NAMES, self._S))
        return np.concatenate([*(S[n] for n in _STATE_PARTS), [float(self._k)]])

    @state.setter
    def state(self, value) -> None:
        size = len(self.state_labels)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError("state", value, f"must be {size} numbers (see state_labels)") from None
        if arr.shape != (size,):
            raise InputError("state", value, f"must have shape ({size},) (see state_labels), not {arr.shape}")
        # the held measurement of a channel that is off is NaN by design (docs/sensors.md)
        held = np.array([label.startswith("sensors[") for label in self.state_labels])
        bad = np.flatnonzero(~np.isfinite(arr) & ~(held & np.isnan(arr)))
        if bad.size:
            raise InputError("state", value, f"entry {self.state_labels[bad[0]]!r} is not finite")
        k = arr[-1]
        if k < 0 or k != round(k) or round(k) % self._m:
            raise InputError("state", value, f"entry 'k' = {k:g} must be a multiple of {self._m} "
                             "(integration steps per control period)")
        S = dict(zip(K.S_NAMES, self._S))
        off = 0
        for name in _STATE_PARTS:
            n = S[name].size
            S[name][:] = arr[off:off + n]
            off += n
        self._k = int(round(k))

    def reset(self, x0=None) -> None:
        """Back to the initial state; with ``x0 = [x, y, psi, u, v, r]`` the controller and
        observer states start from that state instead of the scenario's ``[initial]``."""
        if x0 is None:
            fresh = self._prepared.fresh_state()
        else:
            from .scenario import Initial
            from .sim.simulate import prepare

            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (6,) or not np.isfinite(x0).all():
                raise InputError("x0", x0, "must be 6 finite numbers [x, y, psi, u, v, r]")
            sc = dataclasses.replace(self.scenario, initial=Initial(eta=tuple(x0[:3]), nu=tuple(x0[3:])))
            fresh = prepare(sc).S
        for dst, src in zip(self._S, fresh):
            dst[:] = src
        self._P[0][:] = self._prepared.P[0]
        self._k = 0

    @property
    def k(self) -> int:
        """Integration steps done: the next instant is step ``k`` of the simulator's loop."""
        return self._k


def _number(value, name, whole) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(name, whole, "entries must be real numbers") from None


def _fill(dst: np.ndarray, value, name: str) -> None:
    """``dst[:] = value`` (3 numbers; None: zeros) without creating arrays for ndarray input."""
    if value is None:
        dst.fill(0.0)
    elif type(value) is np.ndarray:
        if value.shape != (3,):
            raise InputError(name, value, f"must have shape (3,), not {value.shape}")
        np.copyto(dst, value, casting="same_kind")
    else:
        try:
            n = len(value)
        except TypeError:
            raise InputError(name, value, "must be 3 numbers") from None
        if n != 3:
            raise InputError(name, value, f"must be 3 numbers, not {n}")
        for i in range(3):
            dst[i] = _number(value[i], name, value)


#: The wrapper around a specialised control instant: the arrays as views of one buffer, the
#: inputs validated and loaded, then the control instant (one call from Python, few arguments).
_FAST_SOURCE = '''"""Generated by usvtrack.realtime: the control instant of {loop} on one buffer. Do not edit."""
import sys

from usvtrack import realtime as _R

control_step = sys.modules["{loop}"].control_step
load_inputs = _R.load_inputs


def fast(k, t, T, from_scenario, sensing, buf, lay, I):
    S = ({S},)
    P = ({P},)
    W = ({W},)
    y, fresh, ref_in, ref, c = {inputs}
    KW = ({KW},)
    AB, rp = {two}
    code, index = load_inputs(t, y, fresh, ref_in, from_scenario, rp, ref, S[0], S[11], sensing)
    if code != 0:
        return code, index
    control_step(k, t, T, S, P, W, KW, I, AB, c, ref)
    return 0, 0
'''
_FAST_SIG = types.UniTuple(int64, 2)(int64, float64, float64, int64, int64, vec, int64[::1], int64[::1])


def _fast_source(loop: str) -> str:
    nS, nP, nW = len(K.S_NAMES), len(K.P_NAMES), len(K.W_NAMES)
    v = buffer.view_sources("buf", "lay", [1] * (nS + nP + nW + 5) + [2] * 6)
    a, b, c = nS, nS + nP, nS + nP + nW
    return _FAST_SOURCE.format(
        loop=loop, S=", ".join(v[:a]), P=", ".join(v[a:b]), W=", ".join(v[b:c]),
        inputs=", ".join(v[c:c + 5]), KW=", ".join(v[c + 5:c + 9]), two=", ".join(v[c + 9:]))


_fast_loaded: dict[str, object] = {}


def _fast_kernel(p):
    """The compiled one-buffer wrapper of the specialised control instant of prepared run ``p``
    (a small generated module beside the specialised loops, cached on disk like them)."""
    from .sim import special

    special.controller(p)                          # the specialised module, compiled
    loop = f"usvtrack_loop_{special.key(p.functions, special.structure(p))}"
    name = loop.replace("usvtrack_loop_", "usvtrack_realtime_")
    fn = _fast_loaded.get(name)
    if fn is not None:
        return fn
    mod = special.import_generated(name, _fast_source(loop))
    mod.fast = entry(mod.fast)
    fn = _fast_loaded[name] = compiled(mod.fast, _FAST_SIG, frozen=True)
    return fn


def _default_loop() -> str:
    import os

    return os.environ.get("USVTRACK_LOOP") or "specialised"


__all__ = ["Controller", "Command", "InputError", "MEASUREMENT"]
