"""A discrete Kalman filter on a kinematic model, per axis in the earth frame (docs/sensors.md S9–S17).

State ``X = [x, x', (x''), y, y', (y''), psi, psi', (psi'')]``: each axis a constant-velocity
(white-noise acceleration) or constant-acceleration (white-noise jerk) model (Bar-Shalom, Li &
Kirubarajan, *Estimation with Applications to Tracking and Navigation*, Wiley 2001, §6.2.2 and
§6.2.3). At every control instant the filter predicts over the control period T (S11, S12) and then
takes, one scalar at a time (S13), the channels that sampled since the last instant: heading, yaw
rate, position, and the body velocity (u, v) as the rows ``[cos psi^, sin psi^]`` and
``[-sin psi^, cos psi^]`` of the earth-frame velocity (S14), with psi^ the heading estimate just
updated. The controller receives x^ = [eta^, R^T(psi^) eta_dot^] (S15).

Why this filter rather than Fossen's nonlinear passive observer (Fossen & Strand 1999): it needs no
vessel model, so it works unchanged on every vessel, controller and actuator set (the passive
observer needs M, D and the applied tau, and a bias model); its covariance says how good the
estimate is (tests check the velocity error against it); and with linear dynamics and a heading
taken as known in the velocity rows it is an exact Kalman filter, which scipy's Riccati solver can
check.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .. import sensors as sensors_mod
from .._jit import entry, kernel
from ..trig import sincos
from ..config import Auto, Vec3, option
from . import ESTIMATORS, Estimator

# -- layouts ----------------------------------------------------------------------------------
#: ep: [n, d, Phi (d*d, padded to n*n), Q (n*n), R (6 variances: x, y, psi, u, v, r)]
EP_N, EP_D, EP_F = 0, 1, 2
#: es: [instants seen, X (n), P (n*n), work W (n), work FP (n*n)]
ES_X = 1

#: Variance floor of a noise-free channel (keeps the innovation variance S > 0).
R_FLOOR = 1e-18


def layout(n: int) -> dict[str, int]:
    """Offsets into ``ep`` and ``es`` for ``n`` states."""
    return dict(Q=EP_F + n * n, R=EP_F + 2 * n * n, ep_size=EP_F + 2 * n * n + 6,
                X=ES_X, P=ES_X + n, W=ES_X + n + n * n, FP=ES_X + 2 * n + n * n,
                es_size=ES_X + 2 * n + 2 * n * n)


@kernel
def _predict(ep, es, n, d):
    """X <- F X, P <- F P F^T + Q with F = I_3 (x) Phi block diagonal (S11, S12)."""
    oq, ox, op, ow, ofp = EP_F + n * n, ES_X, ES_X + n, ES_X + n + n * n, ES_X + 2 * n + n * n
    for a in range(3):
        for i in range(d):
            acc = 0.0
            for j in range(d):
                acc += ep[EP_F + i * d + j] * es[ox + a * d + j]
            es[ow + i] = acc
        for i in range(d):
            es[ox + a * d + i] = es[ow + i]
    for a in range(3):
        for b in range(a, 3 if a == 2 else 2):     # P_a,psi = 0 for a != psi (see _update)
            # FP = Phi P_ab, then P_ab = FP Phi^T + Q_ab (and P_ba its transpose)
            for i in range(d):
                for j in range(d):
                    acc = 0.0
                    for k in range(i, d):          # Phi is upper triangular
                        acc += ep[EP_F + i * d + k] * es[op + (a * d + k) * n + b * d + j]
                    es[ofp + i * d + j] = acc
            for i in range(d):
                for j in range(d):
                    acc = ep[oq + (a * d + i) * n + b * d + j]
                    for k in range(j, d):
                        acc += es[ofp + i * d + k] * ep[EP_F + j * d + k]
                    es[op + (a * d + i) * n + b * d + j] = acc
            if b > a:
                for i in range(d):
                    for j in range(d):
                        es[op + (b * d + j) * n + a * d + i] = es[op + (a * d + i) * n + b * d + j]
    if d > 1:   # the diagonal blocks are symmetric in exact arithmetic: make them so in floats
        for a in range(3):
            for i in range(d):
                for j in range(i + 1, d):
                    v = 0.5 * (es[op + (a * d + i) * n + a * d + j] + es[op + (a * d + j) * n + a * d + i])
                    es[op + (a * d + i) * n + a * d + j] = v
                    es[op + (a * d + j) * n + a * d + i] = v


@kernel
def _update(es, n, lo, hi, i1, a1, i2, a2, z, r):
    """Scalar measurement z = a1 X[i1] + a2 X[i2] + noise of variance r (S13), for a measurement
    of the states lo..hi-1 only. The horizontal states (x, y) and the heading states never
    couple (no measurement row mixes them: the velocity rows take psi^ as known, S14), so the
    cross-covariance stays exactly zero and each update touches its own block."""
    ox, op, ow = ES_X, ES_X + n, ES_X + n + n * n
    for k in range(lo, hi):
        es[ow + k] = a1 * es[op + k * n + i1] + a2 * es[op + k * n + i2]
    s = a1 * es[ow + i1] + a2 * es[ow + i2] + r
    innovation = z - (a1 * es[ox + i1] + a2 * es[ox + i2])
    for k in range(lo, hi):
        es[ox + k] += es[ow + k] / s * innovation
    for k in range(lo, hi):
        wk = es[ow + k] / s
        for j in range(lo, hi):
            es[op + k * n + j] -= wk * es[ow + j]


@entry
def _kalman(T, ss, tau_a, ep, es, x_hat):
    """One control instant of the filter: predict over T (not at the first instant), take the
    fresh channels, clear their flags, write x^ (S11–S15)."""
    n, d = int(ep[EP_N]), int(ep[EP_D])
    orr = EP_F + 2 * n * n
    if es[0] > 0.0:
        _predict(ep, es, n, d)
    es[0] += 1.0
    ix, iy, ipsi = 0, d, 2 * d
    F = sensors_mod.FRESH
    if ss[F + 1] != 0.0:                                               # heading
        _update(es, n, ipsi, n, ipsi, 1.0, ipsi, 0.0, ss[2], ep[orr + 2])
    if ss[F + 3] != 0.0:                                               # yaw rate
        _update(es, n, ipsi, n, ipsi + 1, 1.0, ipsi + 1, 0.0, ss[5], ep[orr + 5])
    if ss[F] != 0.0:                                                   # position
        _update(es, n, 0, ipsi, ix, 1.0, ix, 0.0, ss[0], ep[orr])
        _update(es, n, 0, ipsi, iy, 1.0, iy, 0.0, ss[1], ep[orr + 1])
    if ss[F + 2] != 0.0:                                               # body velocity, S14
        s, c = sincos(es[ES_X + ipsi])
        _update(es, n, 0, ipsi, ix + 1, c, iy + 1, s, ss[3], ep[orr + 3])
        _update(es, n, 0, ipsi, ix + 1, -s, iy + 1, c, ss[4], ep[orr + 4])
    for i in range(4):
        ss[F + i] = 0.0
    psi = es[ES_X + ipsi]
    s, c = sincos(psi)
    xd, yd = es[ES_X + ix + 1], es[ES_X + iy + 1]
    x_hat[0], x_hat[1], x_hat[2] = es[ES_X + ix], es[ES_X + iy], psi
    x_hat[3], x_hat[4], x_hat[5] = c * xd + s * yd, -s * xd + c * yd, es[ES_X + ipsi + 1]   # S15


def transition(T: float, d: int) -> np.ndarray:
    """Per-axis transition matrix Phi(T) of the d-state kinematic model (S10)."""
    return np.array([[T ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(d)]
                     for i in range(d)])


def process_covariance(T: float, d: int, q: float) -> np.ndarray:
    """Per-axis discrete process noise of the continuous white-noise derivative of order d (S12):
    Q_ij = q T^(2d-1-i-j) / ((2d-1-i-j) (d-1-i)! (d-1-j)!)."""
    out = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            p = 2 * d - 1 - i - j
            out[i, j] = q * T ** p / (p * math.factorial(d - 1 - i) * math.factorial(d - 1 - j))
    return out


@ESTIMATORS.register
@dataclass(frozen=True)
class Kalman(Estimator):
    """Kinematic Kalman filter (constant velocity or acceleration per earth-frame axis)."""

    kind: ClassVar[str] = "kalman"
    summary: ClassVar[str] = ("discrete Kalman filter on a constant-velocity (or -acceleration) "
                              "model per earth-frame axis, fed by the fresh channels")
    estimate: ClassVar = _kalman

    model: Literal["constant_velocity", "constant_acceleration"] = option(
        "constant_velocity", "kinematic model per axis: white-noise acceleration or white-noise jerk")
    process_noise: Vec3 = option(
        (0.01, 0.01, 0.01), "spectral density q of the white noise driving each axis (x, y, psi): of "
        "the acceleration (constant_velocity) or of the jerk (constant_acceleration)",
        unit="m²/s³, m²/s³, rad²/s³ (or /s⁵)", ge=0.0)
    position_sigma: float | Auto = option(
        "auto", "measurement standard deviation assumed for the position ('auto': the channel's "
        "noise and quantisation, S16)", unit="m", ge=0.0)
    heading_sigma: float | Auto = option("auto", "as position_sigma, for the heading", unit="rad", ge=0.0)
    velocity_sigma: float | Auto = option("auto", "as position_sigma, for the velocity", unit="m/s", ge=0.0)
    yaw_rate_sigma: float | Auto = option("auto", "as position_sigma, for the yaw rate", unit="rad/s",
                                          ge=0.0)
    initial_velocity_sigma: float = option(0.1, "initial standard deviation of each velocity state "
                                           "(S17)", unit="m/s, rad/s", gt=0.0)
    initial_acceleration_sigma: float = option(0.1, "initial standard deviation of each acceleration "
                                               "state (constant_acceleration, S17)",
                                               unit="m/s², rad/s²", gt=0.0)

    @property
    def order(self) -> int:
        """States per axis d: 2 (position, velocity) or 3 (and acceleration)."""
        return 2 if self.model == "constant_velocity" else 3

    def bound(self, sensors) -> "Kalman":
        """A copy with the measurement variances R (x, y, psi, u, v, r) resolved (S16)."""
        variances = []
        for name, option_name in (("position", "position_sigma"), ("heading", "heading_sigma"),
                                  ("velocity", "velocity_sigma"), ("yaw_rate", "yaw_rate_sigma")):
            ch = getattr(sensors, name)
            given = getattr(self, option_name)
            var = ch.variance() if given == "auto" else (given ** 2, given ** 2)
            variances += list(var[:ch.count])
        out = copy.copy(self)            # (the options are valid already: no re-validation)
        object.__setattr__(out, "_r", tuple(max(v, R_FLOOR) for v in variances))
        return out

    def measurement_variances(self) -> tuple[float, ...]:
        r = getattr(self, "_r", None)
        if r is None:
            raise ValueError("the Kalman filter's measurement variances derive from the sensors: "
                             "use Sensors.estimator_component()")
        return r

    def pack(self, dt_control: float) -> np.ndarray:
        d = self.order
        n = 3 * d
        lay = layout(n)
        ep = np.zeros(lay["ep_size"])
        ep[EP_N], ep[EP_D] = n, d
        Phi = transition(dt_control, d)
        Q = np.zeros((n, n))
        for a, q in enumerate(self.process_noise):
            Q[a * d:(a + 1) * d, a * d:(a + 1) * d] = process_covariance(dt_control, d, q)
        ep[EP_F:EP_F + d * d] = Phi.ravel()
        ep[lay["Q"]:lay["R"]] = Q.ravel()
        ep[lay["R"]:] = self.measurement_variances()
        return ep

    def initial_state(self, eta0, nu0) -> np.ndarray:
        """X(0) from the scenario's initial state, P(0) diagonal (S17)."""
        d = self.order
        n = 3 * d
        lay = layout(n)
        es = np.zeros(lay["es_size"])
        r = self.measurement_variances()
        c, s = math.cos(eta0[2]), math.sin(eta0[2])
        rates = (c * nu0[0] - s * nu0[1], s * nu0[0] + c * nu0[1], nu0[2])
        P0 = np.zeros((n, n))
        for a, (var0, rate) in enumerate(zip((r[0], r[1], r[2]), rates)):
            es[ES_X + a * d] = eta0[a]
            es[ES_X + a * d + 1] = rate
            P0[a * d, a * d] = var0
            P0[a * d + 1, a * d + 1] = self.initial_velocity_sigma ** 2
            if d == 3:
                P0[a * d + 2, a * d + 2] = self.initial_acceleration_sigma ** 2
        es[lay["P"]:lay["W"]] = P0.ravel()
        return es


__all__ = ["Kalman", "transition", "process_covariance", "layout"]
