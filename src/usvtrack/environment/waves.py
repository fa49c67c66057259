"""Waves: a sea state as N harmonic components, first-order Froude–Krylov loads on the hull's box
or pontoon shape and a second-order mean drift (docs/environment.md N3–N10, N22, N23).

Component i has frequency ω_i, wave number k_i = ω_i²/g (deep water), amplitude a_i, propagation
direction β_i (towards, earth frame) and phase φ_i; at the vessel origin (x, y) its phase is
θ_i = ω_i t + φ_i − k_i (x cos β_i + y sin β_i) and the elevation ζ = Σ a_i cos θ_i (N9). Its loads
are X_i = A_X,i(ψ) sin θ_i, Y_i = A_Y,i(ψ) sin θ_i, N_i = A_N,i(ψ) cos θ_i (N22, hulls symmetric
about the centre line), tabulated over the heading ψ when the scenario is packed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from .._jit import kernel
from ..trig import cis, sincos
from ..config import Component, option
from ..errors import ConfigError
from . import layout as L
from .spectra import G, WAVE_SPECTRA, tp_minimum, wave_components, wave_directions

#: Heading grid of the load tables: 2.5° steps (linear interpolation in between).
N_PSI = 144


def _sinc(u):
    return np.sinc(u / math.pi)


def _dsinc(u):
    """d sinc(u) / du = (u cos u - sin u) / u²."""
    small = np.abs(u) < 1e-4
    us = np.where(small, 1.0, u)
    return np.where(small, -u / 3.0, (us * np.cos(us) - np.sin(us)) / us**2)


def hull_boxes(geometry) -> list[tuple[float, float]]:
    """(y offset, beam) of each hull; a beam of 0 means the vessel's beam."""
    return [(float(y), float(b) if b > 0.0 else float(geometry.beam)) for y, b in geometry.hulls]


def froude_krylov(k, beta_r, boxes, length: float, draft: float, rho: float):
    """Coefficients (A_X, A_Y, A_N) of the first-order Froude–Krylov loads per unit wave amplitude
    (N, N, N·m per m) of boxes length × beam × draft at lateral offsets y (N22):
    X = A_X sin θ0, Y = A_Y sin θ0, N = A_N cos θ0, θ0 the wave phase at the origin, ``beta_r``
    the propagation direction relative to the bow (rad, 0 = following sea)."""
    k = np.asarray(k, dtype=float)
    kx, ky = k * np.cos(beta_r), k * np.sin(beta_r)
    ux = 0.5 * kx * length
    depth = -np.expm1(-k * draft) / k                  # ∫ e^{kz} dz over the draft
    ax = ay = an = 0.0
    for y0, b in boxes:
        uy = 0.5 * ky * b
        c0, s0 = np.cos(ky * y0), np.sin(ky * y0)
        ax = ax - 2.0 * b * _sinc(uy) * np.sin(ux) * c0
        ay = ay - 2.0 * length * _sinc(ux) * np.sin(uy) * c0
        an = an + ((b * b * _dsinc(uy) * np.sin(ux) - length**2 * _dsinc(ux) * np.sin(uy)) * c0
                   - 2.0 * y0 * b * _sinc(uy) * np.sin(ux) * s0)
    scale = rho * G * depth
    return scale * ax, scale * ay, scale * an


def mean_drift(k, beta_r, amp, boxes, length: float, draft: float, rho: float):
    """Mean second-order drift (X, Y) (N) of components of amplitude ``amp`` (m) (N23)."""
    reflected = -np.expm1(-2.0 * np.asarray(k) * draft)         # 1 - e^{-2kT}
    q = 0.5 * rho * G * np.asarray(amp) ** 2 * reflected
    width = sum(b for _, b in boxes)
    c, s = np.cos(beta_r), np.sin(beta_r)
    return q * width * c * np.abs(c), q * length * s * np.abs(s)


def symmetric(boxes) -> bool:
    return sorted(boxes) == sorted((-y, b) for y, b in boxes)


@kernel
def rotate(a_n, a_e, dx, dy, cw, sw, c, s):
    """(c, s) <- (c, s) e^{j(ω T_s − k·Δr)} per component: the time step ω T_s exactly (cw, sw),
    the displacement's phase k·Δr by its series (|k·Δr| <= 1: error < 1e-11) (N2)."""
    for i in range(c.shape[0]):
        ca, sa = cis(a_n[i] * dx + a_e[i] * dy)
        rc, rs = cw[i] * ca + sw[i] * sa, sw[i] * ca - cw[i] * sa
        ci, si = c[i], s[i]
        c[i] = ci * rc - si * rs
        s[i] = si * rc + ci * rs


@kernel
def phasors(t, x, y, omega, phase, a_n, a_e, c, s):
    """(c, s) = (cos θ_i, sin θ_i), θ_i = ω_i t + φ_i − k_i·r exactly (N9)."""
    for i in range(c.shape[0]):
        th = omega[i] * t + phase[i] - a_n[i] * x - a_e[i] * y
        s[i], c[i] = sincos(th)


@kernel
def sums(x0, x1, y0, y1, n0, n1, amp, w, c, s):
    """(X, Y, N, ζ): the loads interpolated between two heading rows (weight w) and the elevation."""
    fx = fy = fn = zeta = 0.0
    for i in range(c.shape[0]):
        ci, si = c[i], s[i]
        fx += (x0[i] + w * (x1[i] - x0[i])) * si
        fy += (y0[i] + w * (y1[i] - y0[i])) * si
        fn += (n0[i] + w * (n1[i] - n0[i])) * ci
        zeta += amp[i] * ci
    return fx, fy, fn, zeta


@kernel
def update(n, t, x, y, psi, vp, ev):
    """Phasors, first-order loads, elevation and mean drift at update ``n`` (time ``t``, vessel at
    (x, y), heading ψ) into ``ev`` (N2, N9, N22, N23)."""
    m = int(vp[L.N_WAVE])
    if m == 0:
        return
    o, e, tab = int(vp[L.O_WAVE]), int(vp[L.E_WAVE]), int(vp[L.O_TABLE])
    c, s = ev[e:e + m], ev[e + m:e + 2 * m]
    a_n, a_e = vp[o + 2 * m:o + 3 * m], vp[o + 3 * m:o + 4 * m]
    dx, dy = x - ev[L.X_U], y - ev[L.Y_U]
    if n % L.REANCHOR == 0 or vp[L.K_MAX] * (abs(dx) + abs(dy)) > 1.0:
        phasors(t, x, y, vp[o:o + m], vp[o + m:o + 2 * m], a_n, a_e, c, s)
    else:
        rotate(a_n, a_e, dx, dy, vp[o + 4 * m:o + 5 * m], vp[o + 5 * m:o + 6 * m], c, s)
    npsi = int(vp[L.N_PSI])
    q = (psi - 2.0 * math.pi * math.floor(psi / (2.0 * math.pi))) / vp[L.D_PSI]
    j = min(int(q), npsi - 1)
    w = q - j
    rows = (npsi + 1) * m
    tx, ty, tn = tab + j * m, tab + rows + j * m, tab + 2 * rows + j * m
    fx, fy, fn, zeta = sums(vp[tx:tx + m], vp[tx + m:tx + 2 * m], vp[ty:ty + m], vp[ty + m:ty + 2 * m],
                            vp[tn:tn + m], vp[tn + m:tn + 2 * m], vp[o + 6 * m:o + 7 * m], w, c, s)
    ev[L.WAVE_X], ev[L.WAVE_Y], ev[L.WAVE_N], ev[L.ZETA] = fx, fy, fn, zeta
    d = int(vp[L.O_DRIFT])
    ev[L.DRIFT_X] = vp[d + j] + w * (vp[d + j + 1] - vp[d + j])
    ev[L.DRIFT_Y] = vp[d + npsi + 1 + j] + w * (vp[d + npsi + 2 + j] - vp[d + npsi + 1 + j])


@dataclass(frozen=True)
class Waves(Component):
    """The ``[environment.waves]`` table."""

    summary: ClassVar[str] = "waves (earth frame, towards)"

    spectrum: Literal["auto", "none", "jonswap", "pierson_moskowitz"] = option(
        "auto", "wave spectrum; 'auto': pierson_moskowitz when environment.sea_state >= 1, else none")
    Hs: float | Literal["auto"] = option("auto", "significant wave height (4 sqrt(m0)); 'auto': from "
                                         "environment.sea_state", unit="m", gt=0.0)
    Tp: float | Literal["auto"] = option("auto", "peak period, Tp >= 3.6 sqrt(Hs) (N7); 'auto': from "
                                         "environment.sea_state", unit="s", gt=0.0)
    gamma: float = option(3.3, "JONSWAP peak enhancement factor (DNV-RP-C205: 1 <= gamma <= 7)",
                          ge=1.0, le=7.0)
    direction: float = option(0.0, "mean direction the waves travel towards, earth frame (0 = north)",
                              unit="rad")
    spreading: float = option(0.0, "cos-2s spreading exponent s (N8); 0 = long-crested", ge=0.0, le=1000.0)
    components: int = option(100, "harmonic components (N9)", ge=1, le=5000)
    omega_range: tuple[float, ...] = option((0.5, 4.0), "component frequencies span this range times "
                                            "the peak frequency", gt=0.0)
    drift: bool = option(True, "second-order mean drift force (N23)")
    water_density: float = option(1025.0, "density of the water", unit="kg/m³", gt=0.0)

    def check(self):
        if len(self.omega_range) != 2 or not self.omega_range[0] < self.omega_range[1]:
            raise ConfigError("omega_range", list(self.omega_range), "must be [low, high] with low < high")

    def resolved(self, sea_state) -> tuple[str, float, float] | None:
        """(spectrum, Hs, Tp) at full scale, or None without waves; ConfigError if incomplete."""
        spectrum = self.spectrum
        if spectrum == "auto":
            spectrum = "pierson_moskowitz" if sea_state is not None and sea_state.Hs > 0.0 else "none"
        if spectrum == "none":
            return None
        values = []
        for name in ("Hs", "Tp"):
            value = getattr(self, name)
            if value == "auto":
                if sea_state is None:
                    raise ConfigError(name, value, f"needs environment.sea_state = 1..6 (or give {name} > 0)")
                if sea_state.Hs <= 0.0:
                    raise ConfigError(name, value, f"sea state {sea_state.code} is calm: give {name} > 0 "
                                      f"or spectrum = 'none'")
                value = getattr(sea_state, name)
            values.append(float(value))
        Hs, Tp = values
        if Tp < tp_minimum(Hs):
            raise ConfigError("Tp", self.Tp if self.Tp != "auto" else Tp,
                              f"must be >= 3.6 sqrt(Hs) = {tp_minimum(Hs):.4g} s for Hs = {Hs:g} m "
                              f"(range of the {spectrum} spectrum: Tp/sqrt(Hs) >= 3.6 s/sqrt(m), "
                              f"DNV-RP-C205 §3.5.5; steeper seas break)")
        return spectrum, Hs, Tp

    def components_at_scale(self, spectrum: str, Hs: float, Tp: float, scale: float,
                            rng: np.random.Generator):
        """(ω, a, φ, β) of the components on the vessel's scale (Froude: ω × sqrt(scale), a / scale)."""
        omega, amp, phase = wave_components(spectrum, Hs, Tp, self.gamma, self.omega_range,
                                            self.components, rng)
        beta = wave_directions(self.direction, self.spreading, self.components, rng)
        return omega * math.sqrt(scale), amp / scale, phase, beta

    def target(self, spectrum: str, Hs: float, Tp: float, scale: float):
        """The target spectrum on the vessel's scale: a function of ω (rad/s) giving S (m²·s)."""
        s = math.sqrt(scale)
        return lambda omega: WAVE_SPECTRA[spectrum](np.asarray(omega) / s, Hs, Tp, self.gamma) / scale**2 / s

    def check_geometry(self, geometry, kind: str) -> None:
        if not symmetric(hull_boxes(geometry)):
            raise ConfigError("vessel.model", kind, "the wave-load model needs hulls symmetric about "
                              "the centre line (Geometry.hulls)")
        if geometry.draft <= 0.0 or geometry.length <= 0.0 or geometry.mass <= 0.0:
            raise ConfigError("vessel.model", kind, "the wave-load model needs the vessel's length, "
                              "draft and mass (Geometry)")

    def arrays(self, omega, amp, phase, beta, geometry, T_s: float):
        """(component block, load tables, drift tables, largest wave number) of the packed parameters."""
        boxes = hull_boxes(geometry)
        k = omega**2 / G
        rho = self.water_density
        box_volume = sum(geometry.length * b * geometry.draft for _, b in boxes)
        cb = geometry.mass / rho / box_volume           # block coefficient of the boxes (N22)
        psi = np.arange(N_PSI + 1) * (2.0 * math.pi / N_PSI)
        beta_r = beta[None, :] - psi[:, None]
        ax, ay, an = froude_krylov(k[None, :], beta_r, boxes, geometry.length, geometry.draft, rho)
        tables = np.concatenate([(cb * amp * a).ravel() for a in (ax, ay, an)])
        if self.drift:
            dx, dy = mean_drift(k[None, :], beta_r, amp[None, :], boxes, geometry.length, geometry.draft, rho)
            drift = np.concatenate([dx.sum(axis=1), dy.sum(axis=1)])
        else:
            drift = np.zeros(2 * (N_PSI + 1))
        block = np.concatenate([omega, phase, k * np.cos(beta), k * np.sin(beta), np.cos(omega * T_s),
                                np.sin(omega * T_s), amp])
        return block, tables, drift, float(k.max())
