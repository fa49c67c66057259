"""Figures: the diagnostics of one run (``usvtrack run``) and the panels of the paper (``usvtrack reproduce``).

Everything is drawn on :class:`matplotlib.figure.Figure` objects with their own Agg canvas: no
pyplot, no display, no global state (no ``rcParams`` changes, nothing to close); every style is
set on the artists themselves. Layout is measured once per figure (:func:`finalize`) instead of a
live constrained layout, which would redo the work twice per saved format.

Style: single-column (3.5 in) or double-column (7.16 in) figures, 8-9 pt fonts, SI units on every
axis, light grid, legends outside the axes (they never cover data), 200 dpi PNG and vector PDF.
Colours by role: desired = black dashed, baseline controller (ISMC, FTC-FTTCS) = blue, proposed
controller (FITSMC, PTC-FTTCS) = vermillion, PTC-SMO estimate = dashed in its run's colour,
divergence = red vertical line.

The predefined-time runs converge within ~0.05 s of a 60-100 s horizon, so time figures of such
runs get a zoom column (``0 <= t <= 0.5 s``) next to the full horizon; the full-horizon axes then
scale to the data after the zoom window, and the zoom axes show the transient at full scale.
Dense lines are decimated with a min/max envelope (every point of the first second is kept).

Public entry points: :func:`run_figures`, :func:`paper_figures`, :func:`figure_ids`,
:data:`FIGURES`, :data:`EXTRAS`, :data:`RUN_FIGURES`, :data:`LABELS`; the figure builders
(:func:`trajectory_figure`, :func:`compare_figure`, :func:`states_figure`, :func:`errors_figure`,
:func:`control_figure`, :func:`sliding_figure`, :func:`observer_figure`, :func:`error_log_figure`,
:func:`environment_figure`,
and the generic :func:`time_figure` of :class:`Panel` s of :class:`Curve` s) return a
:class:`~matplotlib.figure.Figure` for custom use, and :func:`save_figure` writes one atomically.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullFormatter, NullLocator
from matplotlib.transforms import blended_transform_factory

from .errors import ConfigError
from .io import atomic_path

if TYPE_CHECKING:
    from .sim import SimResult

# ---------------------------------------------------------------------------------------------
# Names, captions, style

#: Display names of the controller kinds (anything else is shown as its kind).
LABELS = {
    "ismc": "ISMC",
    "fitsmc": "FITSMC",
    "ptc_fttcs": "PTC-FTTCS",
    "ftc_fttcs": "FTC-FTTCS",
    "pd": "PD",
    "open_loop": "open loop",
}

#: Paper panels (one file each, ``<id>.<fmt>``) and their captions.
FIGURES = {
    "fig2a": "x–y plane, ideal trajectory, no disturbance: desired vs ISMC vs FITSMC",
    "fig2b": "Tracking errors e_x, e_y, e_ψ vs t, ideal trajectory: ISMC vs FITSMC",
    "fig3a": "x, y, ψ vs t, ideal trajectory: desired vs ISMC vs FITSMC",
    "fig3b": "u, v, r vs t, ideal trajectory: desired ν_d vs ISMC vs FITSMC",
    "fig4a": "x–y plane, straight line, constant disturbance: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig4b": "x–y plane, straight line, time-varying disturbance tv1: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig5a": "x, y, ψ vs t, line + tv1: desired vs FTC-FTTCS vs PTC-FTTCS (fig5a_const: constant disturbance)",
    "fig5b": "u, v, r vs t, line + tv1: desired vs FTC-FTTCS vs PTC-FTTCS (fig5b_const: constant disturbance)",
    "fig6a": "PTC-SMO, line + tv1: lumped disturbance Θ_i vs estimate Θ̂_i, with d_i (fig6a_<run>: other PTC runs)",
    "fig6b": "PTC-SMO, line + tv1: observation error Θ̃_i = Θ_i − Θ̂_i vs t, T_d1 marked (fig6b_<run>: other PTC runs)",
    "fig7a": "x–y plane, ellipse, disturbance tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig7b": "x–y plane, wave, disturbance tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig8a": "x, y, ψ vs t, ellipse + tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig8b": "u, v, r vs t, ellipse + tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig9a": "x, y, ψ vs t, wave + tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
    "fig9b": "u, v, r vs t, wave + tv2: desired vs FTC-FTTCS vs PTC-FTTCS",
}

#: Extra outputs of :func:`paper_figures` (SPEC §9.2 "recommended extra outputs"), by file pattern.
EXTRAS = {
    "error_log_<figure>": "max_i |e_i(t)| on log axes for both controllers of a comparison, "
                          "levels 1e-2 and 1e-3 and (PTC) 2·T_d2 marked",
    "tau_<run>": "control inputs τ_u, τ_v, τ_r vs t (symlog when there is an initial spike)",
    "sliding_<run>": "sliding variables s_x, s_y, s_ψ vs t",
}

#: The files :func:`run_figures` writes (``observer`` and ``sliding`` only when the run has them).
RUN_FIGURES = {
    "trajectory": "x–y plane: desired vs actual",
    "states": "x, y, ψ and u, v, r vs t: desired vs actual",
    "errors": "e_x, e_y, e_ψ vs t, linear and |e| on log axes",
    "control": "τ_u, τ_v, τ_r vs t",
    "observer": "Θ_i vs Θ̂_i and Θ̃_i = Θ_i − Θ̂_i vs t, T_d1 marked",
    "sliding": "s_x, s_y, s_ψ vs t",
    "environment": "current, wind and wave loads vs t; wave elevation and its spectrum against the "
                   "target (runs with an [environment])",
}

#: Controller pairs compared in the paper: comparison id -> (baseline run, proposed run).
COMPARISONS = {
    "fig2": ("fig2_ismc", "fig2_fitsmc"),
    "fig4a": ("fig4a_ftc", "fig4a_ptc"),
    "fig4b": ("fig4b_ftc", "fig4b_ptc"),
    "fig7a": ("fig7a_ftc", "fig7a_ptc"),
    "fig7b": ("fig7b_ftc", "fig7b_ptc"),
}

BASELINE_KINDS = frozenset({"ismc", "ftc_fttcs"})
PROPOSED_KINDS = frozenset({"fitsmc", "ptc_fttcs"})
COLORS = {"baseline": "#0072B2", "proposed": "#D55E00", "other": "#009E73"}
COMPONENT_COLORS = ("#332288", "#CC6677", "#117733")   # x, y, psi in single-run figures
DESIRED_STYLE = {"color": "black", "ls": "--", "lw": 0.9, "label": "desired", "zorder": 4}
DIVERGED_COLOR = "red"
MARK_COLOR = "0.3"

WIDTH_SINGLE, WIDTH_DOUBLE = 3.5, 7.16     # in
ROW_HEIGHT = 1.15                           # in per row of stacked time axes
FONT, LABEL_FONT, SMALL_FONT = 8.0, 9.0, 7.0
DPI = 200
ZOOM_T = 0.5          # s: zoom window of the predefined-time runs
ZOOM_RATIO = 2.6      # width of a full-horizon column relative to its zoom column
KEEP_T = 1.0          # s: every sample before this time is drawn
MAX_POINTS = 4000     # per line and per segment (t < KEEP_T, t >= KEEP_T)
SPIKE_RATIO = 10.0    # symlog when max|y| exceeds the tail's max|y| by this factor

AXES = ("x", "y", "psi")
_SUB = {"x": "x", "y": "y", "psi": r"\psi"}   # mathtext
_UNITS = {"x": "m", "y": "m", "psi": "rad"}
_VEL = {"x": "u", "y": "v", "psi": "r"}
_VEL_UNITS = {"u": "m/s", "v": "m/s", "r": "rad/s"}
_ACC_UNITS = {"x": "m/s²", "y": "m/s²", "psi": "rad/s²"}


_THETA = r"\Theta"


def _sub(base: str, sub: str, accent: str = "") -> str:
    """Upright ``base_sub`` in mathtext (``accent``: ``hat``, ``tilde``)."""
    b = rf"\mathrm{{{base}}}"
    if accent:
        b = rf"\{accent}{{{b}}}"
    return rf"${b}_\mathrm{{{sub}}}$"


def _quantities() -> dict[str, tuple[str, str]]:
    # Plain text where no subscript is needed: mathtext is parsed anew for every renderer.
    q = {"t": ("t", "s")}
    for a in AXES:
        sym, v = _SUB[a], _VEL[a]
        plain = "ψ" if a == "psi" else a
        q[a] = (plain, _UNITS[a])
        q[f"{a}_d"] = (_sub(sym, "d"), _UNITS[a])
        q[v] = (v, _VEL_UNITS[v])
        q[f"{v}_d"] = (_sub(v, "d"), _VEL_UNITS[v])
        q[f"e_{a}"] = (_sub("e", sym), _UNITS[a])
        q[f"tau_{v}"] = (_sub(r"\tau", v), "N·m" if v == "r" else "N")
        q[f"d_{a}"] = (_sub("d", sym), _ACC_UNITS[a])
        q[f"theta_{a}"] = (_sub(_THETA, sym), _ACC_UNITS[a])
        q[f"theta_hat_{a}"] = (_sub(_THETA, sym, "hat"), _ACC_UNITS[a])
        q[f"theta_err_{a}"] = (_sub(_THETA, sym, "tilde"), _ACC_UNITS[a])
        q[f"s_{a}"] = (_sub("s", sym), _VEL_UNITS[v])
    return q


#: Column -> (mathtext symbol, SI unit).
QUANTITIES = _quantities()


def axis_label(column: str) -> str:
    """``"ψ (rad)"`` for ``"psi"``; the bare name for unknown columns."""
    sym, unit = QUANTITIES.get(column, (column, ""))
    return f"{sym} ({unit})" if unit else sym


def controller_label(result: SimResult) -> str:
    kind = result.scenario.controller.kind
    return LABELS.get(kind, kind)


def role(result: SimResult) -> str:
    kind = result.scenario.controller.kind
    return "baseline" if kind in BASELINE_KINDS else "proposed" if kind in PROPOSED_KINDS else "other"


def run_style(result: SimResult, **extra) -> dict:
    """Line style of a run's actual trajectory: its role's colour, solid, labelled by controller."""
    r = role(result)
    return {"color": COLORS[r], "ls": "-", "lw": 1.2, "label": controller_label(result),
            "zorder": 3 if r == "proposed" else 2} | extra


def has_observer(result: SimResult) -> bool:
    return result.scenario.observer.kind != "none" and "theta_hat_x" in result.columns


def divergence_time(result: SimResult) -> float | None:
    """Time at which a diverged run stopped (from its message, else its last sample), or ``None``."""
    if not result.diverged:
        return None
    m = re.search(r"diverged at t = ([-+0-9.eE]+)", result.message or "")
    if m:
        try:
            return float(m.group(1))
        except ValueError:
            pass
    t = result.t
    return float(t[-1]) if t.size else 0.0


# ---------------------------------------------------------------------------------------------
# Data helpers


def _minmax_indices(y: np.ndarray, start: int, stop: int, n_max: int) -> np.ndarray:
    """Indices in ``[start, stop)`` keeping the min and max of each of ``n_max // 2`` buckets."""
    n = stop - start
    if n <= n_max:
        return np.arange(start, stop)
    nb = max(1, n_max // 2)
    k = n // nb
    seg = y[start:start + nb * k].reshape(nb, k)
    finite = np.isfinite(seg)
    lo = np.where(finite, seg, np.inf).argmin(axis=1)
    hi = np.where(finite, seg, -np.inf).argmax(axis=1)
    base = start + k * np.arange(nb)
    idx = np.concatenate([base + lo, base + hi, [start, stop - 1],
                          np.arange(start + nb * k, stop)])
    return np.unique(idx)


def decimate(t: np.ndarray, y: np.ndarray, *, keep: float = KEEP_T, n_max: int = MAX_POINTS):
    """``(t, y)`` thinned to a min/max envelope of at most ~``n_max`` points before ``keep`` seconds
    and as many after (so every sample of the first second is drawn at the usual 1-10 ms logging)."""
    n = t.size
    if n <= n_max:
        return t, y
    head = int(np.searchsorted(t, t[0] + keep))
    idx = np.concatenate([_minmax_indices(y, 0, head, n_max), _minmax_indices(y, head, n, n_max)])
    return t[idx], y[idx]


def _stride_indices(t: np.ndarray, *, keep: float = KEEP_T, n_max: int = MAX_POINTS) -> np.ndarray:
    """Evenly strided indices (every sample before ``keep``) for parametric curves such as x-y."""
    n = t.size
    if n <= n_max:
        return np.arange(n)
    head = int(np.searchsorted(t, t[0] + keep))
    step_h = max(1, math.ceil(head / n_max))
    step_t = max(1, math.ceil((n - head) / n_max))
    return np.unique(np.concatenate([np.arange(0, head, step_h), np.arange(head, n, step_t), [n - 1]]))


def _window(t: np.ndarray, lo: float | None, hi: float | None) -> slice:
    i0 = 0 if lo is None else int(np.searchsorted(t, lo, side="left"))
    i1 = t.size if hi is None else int(np.searchsorted(t, hi, side="right"))
    return slice(i0, i1)


def _abs_max(y: np.ndarray) -> float:
    y = np.abs(y[np.isfinite(y)])
    return float(y.max()) if y.size else 0.0


# ---------------------------------------------------------------------------------------------
# Figure model: panels of curves vs t


@dataclass(frozen=True)
class Curve:
    """One line: samples ``y(t)`` and :meth:`matplotlib.axes.Axes.plot` keywords (``label`` included)."""

    t: np.ndarray
    y: np.ndarray
    style: Mapping = field(default_factory=dict)


@dataclass(frozen=True)
class Panel:
    """One axes of a time figure.

    ``scale``: ``"linear"``, ``"log"`` (of the positive values), ``"symlog"`` or ``"auto"``
    (symlog if the signal has an initial spike, see :data:`SPIKE_RATIO`); ``zoom_scale`` the same
    for the zoom column (default: ``scale``); ``hlines``: ``(y, label)`` reference levels.
    """

    ylabel: str
    curves: Sequence[Curve]
    scale: str = "linear"
    zoom_scale: str | None = None
    hlines: Sequence[tuple[float, str]] = ()


@dataclass(frozen=True)
class Mark:
    """A vertical line at time ``t`` on every axes, labelled once on the top row."""

    t: float
    label: str
    color: str = MARK_COLOR
    ls: str = "--"
    lw: float = 0.8
    at: str = "top"          # where the label goes: "top" or "bottom" of the axes
    extend: bool = False     # widen the time axis to show the mark (divergence after the last sample)


@dataclass
class _Layout:
    """What :func:`finalize` arranges: a grid of axes, column width ratios, the top legend and note."""

    axes: np.ndarray                  # (rows, columns) of Axes
    width_ratios: Sequence[float]
    legend: object = None
    note: object = None
    done: bool = False
    own_rows: bool = False            # each column sets its own row gaps (its rows need not align)


_PAD = 0.05    # in: gap between decorations and between the figure edge and the decorations


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def finalize(fig: Figure) -> Figure:
    """Place the axes of a figure built here so that no label, tick label, title or legend overlaps.

    One measuring pass (each axes' decorations, the legend and the note), then every gap is set
    to what its neighbours need: cheaper than a live constrained layout, which redoes the work
    twice on every draw. Idempotent; figures not built by this module are left alone.
    """
    lay: _Layout | None = getattr(fig, "_usvtrack_layout", None)
    if lay is None or lay.done:
        return fig
    renderer = fig.canvas.get_renderer()
    dpi = fig.dpi
    W, H = fig.get_size_inches() * dpi
    pad = _PAD * dpi
    A = lay.axes
    nr, nc = A.shape
    left, right = np.zeros(nc), np.zeros(nc)
    top, bottom = np.zeros((nr, nc)), np.zeros((nr, nc))
    label_gap = np.zeros((nr, nc))            # axes left edge - y label right edge
    for i in range(nr):
        for j in range(nc):
            ax = A[i, j]
            pos = ax.get_window_extent(renderer)
            tb = ax.get_tightbbox(renderer, for_layout_only=True)
            left[j] = max(left[j], pos.x0 - tb.x0)
            right[j] = max(right[j], tb.x1 - pos.x1)
            top[i, j] = tb.y1 - pos.y1
            bottom[i, j] = pos.y0 - tb.y0
            if ax.get_ylabel():
                label_gap[i, j] = pos.x0 - ax.yaxis.label.get_window_extent(renderer).x1
    if not lay.own_rows:                      # one row gap for all columns: the rows align
        top[:] = top.max(axis=1, keepdims=True)
        bottom[:] = bottom.max(axis=1, keepdims=True)
    head = pad
    for artist in (lay.note, lay.legend):
        if artist is not None:
            head += artist.get_window_extent(renderer).height + pad
    ratios = np.asarray(lay.width_ratios, float)
    widths = (W - left.sum() - right.sum() - pad * (nc + 1)) * ratios / ratios.sum()
    heights = (H - head - top.sum(axis=0) - bottom.sum(axis=0) - pad * (nr + 1)) / nr
    if widths.min() < 0.2 * dpi or heights.min() < 0.2 * dpi:   # absurd figure size: keep the defaults
        lay.done = True
        return fig
    x0 = pad + np.concatenate([[0.0], np.cumsum(left + widths + right + pad)[:-1]]) + left
    for j in range(nc):
        y = H - head
        for i in range(nr):
            y -= pad + top[i, j] + heights[j]
            A[i, j].set_position([x0[j] / W, y / H, widths[j] / W, heights[j] / H])
            y -= bottom[i, j]
    for j in range(nc):                       # align the y labels of each column
        gap = label_gap[:, j]
        if np.count_nonzero(gap > 0) > 1:
            for i in np.flatnonzero(gap > 0):
                A[i, j].yaxis.set_label_coords(-gap.max() / widths[j], 0.5)
    y = H - pad
    if lay.note is not None:
        lay.note.set_y(y / H)
        y -= lay.note.get_window_extent(renderer).height + pad
    if lay.legend is not None:
        lay.legend.set_bbox_to_anchor((0.5, y / H), transform=fig.transFigure)
    lay.done = True
    return fig


def _style_axes(ax, *, small: bool = False) -> None:
    size = SMALL_FONT if small else FONT
    ax.tick_params(which="both", direction="in", labelsize=size, width=0.6)
    ax.tick_params(which="major", length=3.0)
    ax.tick_params(which="minor", length=1.6)
    ax.grid(True, which="major", color="0.88", lw=0.5)
    ax.set_axisbelow(True)
    for sp in ax.spines.values():
        sp.set_linewidth(0.6)
    ax.xaxis.get_offset_text().set_fontsize(size)
    ax.yaxis.get_offset_text().set_fontsize(size)


def _decorate(fig: Figure, axes: np.ndarray, width_ratios: Sequence[float], *, note: str | None = None,
              ncols: int | None = None) -> None:
    """One legend above all axes (each label once), the red ``note`` on top; layout by :func:`finalize`."""
    handles: dict[str, object] = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_"):
                handles.setdefault(lab, h)
    legend = None
    if handles:
        legend = fig.legend(list(handles.values()), list(handles), loc="upper center",
                            bbox_to_anchor=(0.5, 1.0), ncols=ncols or min(len(handles), 4), fontsize=FONT,
                            frameon=False, handlelength=2.4, columnspacing=1.4, borderaxespad=0.0,
                            borderpad=0.0)
    text = fig.suptitle(note, color=DIVERGED_COLOR, fontsize=FONT, va="top") if note else None
    fig._usvtrack_layout = _Layout(np.asarray(axes).reshape(axes.shape), width_ratios, legend, text)


def _resolve_scale(scale: str, curves: Sequence[Curve], tail_from: float) -> str:
    ys = [c.y for c in curves if c.y.size]
    if scale == "log":
        return "log" if any(np.any(np.isfinite(y) & (y > 0)) for y in ys) else "linear"
    if scale == "auto":
        full = max((_abs_max(y) for y in ys), default=0.0)
        tail = max((_abs_max(c.y[_window(c.t, tail_from, None)]) for c in curves), default=0.0)
        has_tail = any(c.t.size and c.t[-1] > tail_from for c in curves)
        return "symlog" if has_tail and full > SPIKE_RATIO * max(tail, 1e-300) else "linear"
    return scale


def _linthresh(curves: Sequence[Curve], tail_from: float) -> float:
    """A power of ten just above the tail's magnitude (so the tail is drawn in the linear band)."""
    tail = max((_abs_max(c.y[_window(c.t, tail_from, None)]) for c in curves), default=0.0)
    if not tail > 0:
        full = max((_abs_max(c.y) for c in curves), default=0.0)
        tail = full * 1e-3 if full > 0 else 1.0
    return 10.0 ** math.ceil(math.log10(tail))


def _symlog_ticks(ax, linthresh: float, lo: float, hi: float) -> None:
    """At most ~7 labelled decades (0, ±10^k) on a symlog axis."""
    k0 = round(math.log10(linthresh))
    sides = [s for s, edge in ((1, hi), (-1, lo)) if s * edge > linthresh]
    k1 = max([math.ceil(math.log10(abs(edge))) for edge in (lo, hi) if abs(edge) > linthresh] + [k0])
    n_dec = (k1 - k0 + 1) * max(1, len(sides))
    step = max(1, math.ceil(n_dec / 7))
    ks = list(range(k0, k1 + 1, step))
    ticks = [0.0] + [s * 10.0 ** k for k in ks for s in (1, -1)]
    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(FuncFormatter(_pow10_label))


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _pow10_label(v, _pos=None) -> str:
    """``10³``, ``−10⁻²``, ``0`` in plain Unicode (much cheaper to draw than mathtext); ``""`` for
    values that are not ± a power of ten."""
    if v == 0:
        return "0"
    k = math.log10(abs(v))
    if abs(k - round(k)) > 1e-6:
        return ""
    return f"{'−' if v < 0 else ''}10{str(round(k)).translate(_SUPERSCRIPT)}"


def _log_ticks(axis, lo: float, hi: float) -> None:
    """Unicode decade labels on a log axis; minor ticks only when it spans few decades."""
    axis.set_major_formatter(FuncFormatter(_pow10_label))
    axis.set_minor_formatter(NullFormatter())
    if lo > 0 and hi > lo and math.log10(hi / lo) > 6:
        axis.set_minor_locator(NullLocator())


def _draw_panel(ax, panel: Panel, *, window: tuple[float, float] | None = None, scale: str,
                clip_from: float | None = None, log_t: bool = False, tail_from: float = KEEP_T,
                xbins: int = 7) -> None:
    """Draw ``panel`` on ``ax`` (restricted to ``window`` for a zoom axes)."""
    scale = _resolve_scale(scale, panel.curves, tail_from)
    lo_t, hi_t = (None, None) if window is None else window
    drawn: list[tuple[np.ndarray, np.ndarray]] = []
    for c in panel.curves:
        sl = _window(c.t, lo_t, hi_t)
        t, y = c.t[sl], c.y[sl]
        if scale == "log":
            y = np.where(y > 0, y, np.nan)
        if log_t:
            keep = t > 0
            t, y = t[keep], y[keep]
        if not t.size:
            continue
        td, yd = decimate(t, y)
        ax.plot(td, yd, **dict(c.style))
        drawn.append((t, y))
    if scale == "log":
        ax.set_yscale("log")
        finite = [y[np.isfinite(y)] for _, y in drawn]
        finite = [y for y in finite if y.size]
        if finite:                                  # stop at the double-precision noise floor
            lo = max(min(float(y.min()) for y in finite) / 2, 1e-14)
            ax.set_ylim(bottom=lo)
            _log_ticks(ax.yaxis, lo, max(float(y.max()) for y in finite))
    elif scale == "symlog":
        lt = _linthresh(panel.curves, tail_from)
        ax.set_yscale("symlog", linthresh=lt, linscale=1.0)
        ys = [y[np.isfinite(y)] for _, y in drawn]
        ys = [y for y in ys if y.size]
        if ys:
            lo = min(float(y.min()) for y in ys)
            hi = max(float(y.max()) for y in ys)
            _symlog_ticks(ax, lt, lo, hi)
    for level, text in panel.hlines:
        if scale == "log" and level <= 0:
            continue
        ax.axhline(level, color="0.45", lw=0.6, ls=":", zorder=1)
        ax.text(0.01, level, text, transform=blended_transform_factory(ax.transAxes, ax.transData),
                ha="left", va="bottom", fontsize=SMALL_FONT, color="0.3")
    if drawn:
        t_lo = min(float(t[0]) for t, _ in drawn) if lo_t is None else lo_t
        t_hi = max(float(t[-1]) for t, _ in drawn) if hi_t is None else hi_t
        if t_hi > t_lo:
            ax.set_xlim(t_lo, t_hi)
    if log_t:
        ax.set_xscale("log")
        _log_ticks(ax.xaxis, *ax.get_xlim())
    else:
        ax.xaxis.set_major_locator(_linear_locator(xbins))
    if scale == "linear":
        ax.yaxis.set_major_locator(_linear_locator(5))
        ax.ticklabel_format(axis="y", useOffset=False)
    if clip_from is not None and scale == "linear":
        _clip_to_tail(ax, drawn, clip_from)


def _linear_locator(nbins: int) -> MaxNLocator:
    """Ticks that do not depend on the axes size (so a layout measured once stays valid)."""
    return MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10])


def _clip_to_tail(ax, drawn, t_from: float) -> None:
    """Linear y-limits from the samples after ``t_from`` when the transient would dwarf them."""
    tails = [y[_window(t, t_from, None)] for t, y in drawn]
    tails = [y[np.isfinite(y)] for y in tails]
    tails = [y for y in tails if y.size]
    alls = [y[np.isfinite(y)] for _, y in drawn]
    alls = [y for y in alls if y.size]
    if not tails:
        return
    lo, hi = min(float(y.min()) for y in tails), max(float(y.max()) for y in tails)
    flo, fhi = min(float(y.min()) for y in alls), max(float(y.max()) for y in alls)
    span = hi - lo
    pad = max(0.08 * span, 0.1 * max(abs(lo), abs(hi)), 1e-300)   # a near-constant tail stays flat
    if (fhi - flo) > 1.5 * (span + 2 * pad):
        ax.set_ylim(lo - pad, hi + pad)


def _mark_axes(ax, marks: Sequence[Mark], *, label: bool) -> None:
    x0, x1 = ax.get_xlim()
    for m in marks:
        if not x0 <= m.t <= x1 * (1 + 1e-9):
            continue
        ax.axvline(m.t, color=m.color, ls=m.ls, lw=m.lw, zorder=5)
        if label:
            y, va = (0.97, "top") if m.at == "top" else (0.03, "bottom")
            frac = (ax.transData + ax.transAxes.inverted()).transform((m.t, 1.0))[0]
            ha, text = ("right", f"{m.label} ") if frac > 0.75 else ("left", f" {m.label}")
            ax.text(m.t, y, text, transform=blended_transform_factory(ax.transData, ax.transAxes),
                    ha=ha, va=va, fontsize=SMALL_FONT, color=m.color, zorder=6,
                    bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75})


def time_figure(grid: Sequence[Sequence[Panel]], *, zoom: float | None = None, marks: Sequence[Mark] = (),
                log_t: bool = False, note: str | None = None, width: float | None = None,
                row_height: float = ROW_HEIGHT) -> Figure:
    """Stacked time axes: ``grid`` is a list of rows, each a list of :class:`Panel`.

    ``zoom``: add a zoom column ``0 <= t <= zoom`` to the right of each panel column;
    ``marks``: vertical lines; ``log_t``: logarithmic time axis; ``note``: red text on top.
    """
    nrows, npc = len(grid), len(grid[0])
    per = 2 if zoom else 1
    ratios = [ZOOM_RATIO, 1.0] * npc if zoom else [1.0] * npc
    if width is None:
        width = WIDTH_SINGLE if len(ratios) == 1 else WIDTH_DOUBLE
    fig = _new_figure(width, 0.75 + nrows * row_height)
    axes = fig.subplots(nrows, len(ratios), squeeze=False, sharex="col",
                        gridspec_kw={"width_ratios": ratios, "left": 0.15, "right": 0.97, "top": 0.88,
                                     "bottom": 0.12, "wspace": 0.3, "hspace": 0.1})
    tail_from = zoom if zoom else KEEP_T
    # tick density from the (approximate) width of each column
    avail = width - 0.75 * npc - (0.4 * npc if zoom else 0.0)
    xbins = [int(np.clip(avail * r / sum(ratios) / 0.42, 2, 7)) for r in ratios]
    for i, row in enumerate(grid):
        for j, panel in enumerate(row):
            ax = axes[i, j * per]
            _style_axes(ax)
            _draw_panel(ax, panel, scale=panel.scale, clip_from=zoom, log_t=log_t, tail_from=tail_from,
                        xbins=xbins[j * per])
            ax.set_ylabel(panel.ylabel, fontsize=LABEL_FONT)
            if zoom:
                zx = axes[i, j * per + 1]
                _style_axes(zx, small=True)
                _draw_panel(zx, panel, window=(0.0, zoom), scale=panel.zoom_scale or panel.scale,
                            tail_from=tail_from, xbins=xbins[j * per + 1])
                for line in zx.get_lines():
                    line.set_label("_zoom")
                if i == 0:
                    zx.set_title(f"zoom t ≤ {zoom:g} s", fontsize=SMALL_FONT, pad=2)
    for j in range(axes.shape[1]):
        axes[-1, j].set_xlabel(axis_label("t"), fontsize=LABEL_FONT)
        for i in range(nrows - 1):
            axes[i, j].tick_params(labelbottom=False)
    for m in marks:
        if m.extend:                                   # e.g. divergence after the last sample
            for j in range(0, axes.shape[1], per):
                lo, hi = axes[0, j].get_xlim()
                if m.t > hi:
                    axes[0, j].set_xlim(lo, m.t + 0.04 * (m.t - lo))
    for m in marks:
        # every axes gets the line; the label goes once, on the top row (in the zoom if it is there)
        labelled = axes[0, 1] if zoom and m.t <= zoom else axes[0, 0]
        for ax in axes.flat:
            _mark_axes(ax, [m], label=ax is labelled)
    _decorate(fig, axes, ratios, note=note)
    return fig


# ---------------------------------------------------------------------------------------------
# Building blocks shared by the single-run and the paper figures


def _desired_curve(results: Sequence[SimResult], column: str) -> Curve | None:
    """The desired signal ``column`` from the longest run (all runs of a figure share it)."""
    res = max(results, key=lambda r: r.t.size)
    if column not in res.columns:
        return None
    return Curve(res.t, res[column], DESIRED_STYLE)


def _divergence_marks(results: Sequence[SimResult]) -> list[Mark]:
    marks = []
    for r in results:
        td = divergence_time(r)
        if td is not None:
            name = controller_label(r) if len(results) > 1 else ""
            marks.append(Mark(td, f"{name} diverged".strip(), color=DIVERGED_COLOR, ls="-", lw=1.0,
                              extend=True))
    return marks


def _divergence_note(results: Sequence[SimResult]) -> str | None:
    notes = [f"{controller_label(r)} diverged at t = {divergence_time(r):.3g} s" for r in results if r.diverged]
    return "; ".join(notes) or None


def zoom_window(results: Sequence[SimResult], panels: Sequence[Panel] = ()) -> float | None:
    """:data:`ZOOM_T` when the runs are long and a predefined-time controller is among ``results``
    or one of the ``panels`` (of ``scale="auto"``) has an initial spike; else ``None``."""
    if max(float(r.t[-1]) if r.t.size else 0.0 for r in results) <= 8 * ZOOM_T:
        return None
    fast = any(r.scenario.controller.kind == "ptc_fttcs" for r in results)
    spiky = any(p.scale == "auto" and _resolve_scale("auto", p.curves, KEEP_T) == "symlog" for p in panels)
    return ZOOM_T if fast or spiky else None


def compare_panel(results: Sequence[SimResult], column: str, *, desired: str | None = None,
                  scale: str = "linear") -> Panel:
    """``column`` vs t for each run (role colours), with the desired signal if given."""
    curves = [Curve(r.t, r[column], run_style(r)) for r in results if column in r.columns]
    if desired is not None:
        d = _desired_curve(results, desired)
        if d is not None:
            curves.insert(0, d)                  # first in the legend; drawn on top (zorder)
    return Panel(axis_label(column), curves, scale=scale)


def compare_figure(results: Sequence[SimResult], columns: Sequence[str], *, desired: bool = True,
                   scale: str = "linear", zoom: float | None | str = "auto") -> Figure:
    """Stacked ``columns`` vs t for several runs (desired ``<col>_d`` dashed black when ``desired``)."""
    results = list(results)
    grid = [[compare_panel(results, c, desired=f"{c}_d" if desired else None, scale=scale)] for c in columns]
    z = zoom_window(results, [row[0] for row in grid]) if zoom == "auto" else zoom
    return time_figure(grid, zoom=z, marks=_divergence_marks(results), note=_divergence_note(results))


def trajectory_figure(results: Sequence[SimResult], *, desired: bool = True) -> Figure:
    """x–y plane: desired path (dashed black) and each run, equal aspect, start markers; when every
    run tracks within a few per cent of the plot size, an inset magnifies the start."""
    results = list(results)
    ref = max(results, key=lambda r: r.t.size)
    curves: list[tuple[np.ndarray, np.ndarray, dict]] = []
    if desired:
        idx = _stride_indices(ref.t)
        curves.append((ref["x_d"][idx], ref["y_d"][idx], DESIRED_STYLE))
    for r in results:
        idx = _stride_indices(r.t)
        curves.append((r["x"][idx], r["y"][idx], run_style(r)))
    xs = np.concatenate([c[0] for c in curves])
    ys = np.concatenate([c[1] for c in curves])
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = (xs[ok], ys[ok]) if ok.any() else (np.zeros(1), np.zeros(1))
    x0, x1, y0, y1 = float(xs.min()), float(xs.max()), float(ys.min()), float(ys.max())
    span = max(x1 - x0, y1 - y0, 1e-9)
    box_w = WIDTH_SINGLE - 0.75
    box_h = float(np.clip(box_w * (y1 - y0 + 0.08 * span) / (x1 - x0 + 0.08 * span), 1.4, 3.0))
    fig = _new_figure(WIDTH_SINGLE, box_h + 1.0)
    ax = fig.add_subplot()
    _style_axes(ax)
    limits = _equal_limits(x0, x1, y0, y1, box_h / box_w)    # an estimate of what apply_aspect makes
    ax.margins(0.04)
    ax.set_aspect("equal", adjustable="datalim")
    ax.xaxis.set_major_locator(_linear_locator(6))
    ax.yaxis.set_major_locator(_linear_locator(6))
    _draw_xy(ax, curves, results, desired=desired, legend=True)
    ax.set_xlabel(axis_label("x"), fontsize=LABEL_FONT)
    ax.set_ylabel(axis_label("y"), fontsize=LABEL_FONT)
    if desired:
        _start_inset(ax, curves, results, limits)
    _decorate(fig, np.array([[ax]]), [1.0], note=_divergence_note(results), ncols=3)
    return fig


def _equal_limits(x0, x1, y0, y1, box_aspect: float, margin: float = 0.04) -> tuple[float, float, float, float]:
    """Limits around the box ``[x0, x1] x [y0, y1]`` with equal scales on an axes of ``box_aspect`` (h/w)."""
    span = max(x1 - x0, y1 - y0, 1e-9)
    x0, x1, y0, y1 = x0 - margin * span, x1 + margin * span, y0 - margin * span, y1 + margin * span
    w, h = x1 - x0, y1 - y0
    if h / w < box_aspect:
        extra = (box_aspect * w - h) / 2
        y0, y1 = y0 - extra, y1 + extra
    else:
        extra = (h / box_aspect - w) / 2
        x0, x1 = x0 - extra, x1 + extra
    return x0, x1, y0, y1


def _draw_xy(ax, curves, results: Sequence[SimResult], *, desired: bool, legend: bool) -> None:
    """The x-y curves and the start (and divergence) markers; ``legend``: label them."""
    def lab(text):
        return text if legend else "_"

    for x, y, style in curves:
        ax.plot(x, y, **(dict(style) | ({} if legend else {"label": "_"})))
    ref = max(results, key=lambda r: r.t.size)
    if not ref.t.size:                          # nothing logged at all
        return
    ax.plot(ref["x"][0], ref["y"][0], ls="none", marker="o", ms=4.5, mfc="white", mec="black",
            mew=0.9, label=lab("start"), zorder=6)
    dx, dy = ref["x_d"][0] - ref["x"][0], ref["y_d"][0] - ref["y"][0]
    if desired and math.hypot(dx, dy) > 1e-9:
        ax.plot(ref["x_d"][0], ref["y_d"][0], ls="none", marker="s", ms=4.0, mfc="white", mec="black",
                mew=0.9, label=lab("desired start"), zorder=6)
    for r in results:
        if r.diverged and r.t.size:
            ax.plot(r["x"][-1], r["y"][-1], ls="none", marker="x", ms=6, mew=1.4, color=DIVERGED_COLOR,
                    label=lab(f"{controller_label(r)} diverged"), zorder=7)


INSET_SIZE = 0.34     # axes fraction
INSET_LABELS = 0.10   # axes fraction taken by the inset's tick labels (on its inner sides)


def _start_inset(ax, curves, results: Sequence[SimResult], limits) -> None:
    """Magnify the start in the emptiest corner when the runs stay close to the desired path."""
    err, start = 0.0, None
    for r in results:
        e = np.hypot(r["x"] - r["x_d"], r["y"] - r["y_d"])
        e = e[np.isfinite(e)]
        if e.size:
            err = max(err, float(e.max()))
            start = (float(r["x"][0]), float(r["y"][0])) if start is None else start
    x0, x1, y0, y1 = limits
    span = max(x1 - x0, y1 - y0)
    if start is None or not 0 < err <= 0.03 * span:
        return
    h = 1.4 * err
    cx, cy = start
    pts = [np.column_stack([(x - x0) / (x1 - x0), (y - y0) / (y1 - y0)]) for x, y, _ in curves]
    pts = np.vstack(pts + [np.array([[(cx - x0) / (x1 - x0), (cy - y0) / (y1 - y0)]])] * 200)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    best = None
    m, s, lab = 0.03, INSET_SIZE, INSET_LABELS
    for right in (False, True):
        for top in (True, False):
            rx = 1 - m - s if right else m + lab * 0.6
            ry = 1 - m - s if top else m + lab * 0.4
            # the inset plus its tick labels, which face the inside of the axes
            bx0, bx1 = (rx - lab, rx + s) if right else (rx, rx + s + lab)
            by0, by1 = (ry - lab * 0.7, ry + s) if top else (ry, ry + s + lab * 0.7)
            inside = np.count_nonzero((pts[:, 0] > bx0) & (pts[:, 0] < bx1) & (pts[:, 1] > by0) & (pts[:, 1] < by1))
            if best is None or inside < best[0]:
                best = (inside, right, top, [rx, ry, s, s])
    inside, right, top, rect = best
    if inside > 0.02 * len(pts):
        return
    ins = ax.inset_axes(rect)
    _style_axes(ins, small=True)
    if not right:
        ins.yaxis.tick_right()
    if not top:
        ins.xaxis.tick_top()
    _draw_xy(ins, curves, results, desired=True, legend=False)
    ins.set_xlim(cx - h, cx + h)
    ins.set_ylim(cy - h, cy + h)
    ins.set_aspect("equal", adjustable="box")
    ins.xaxis.set_major_locator(_linear_locator(2))
    ins.yaxis.set_major_locator(_linear_locator(2))
    ins.ticklabel_format(style="sci", scilimits=(-2, 3), useOffset=False, useMathText=False)
    ins.xaxis.get_offset_text().set_fontsize(SMALL_FONT - 1)
    ins.yaxis.get_offset_text().set_fontsize(SMALL_FONT - 1)
    ax.indicate_inset_zoom(ins, edgecolor="0.45", lw=0.6)


def _components(result: SimResult, prefix: str, *, absolute: bool = False) -> list[Curve]:
    """The x, y, ψ components of ``prefix`` (one colour each; labelled unless ``absolute``)."""
    out = []
    for a, color in zip(AXES, COMPONENT_COLORS):
        y = result[f"{prefix}{a}"]
        sym, _unit = QUANTITIES[f"{prefix}{a}"]
        out.append(Curve(result.t, np.abs(y) if absolute else y,
                         {"color": color, "lw": 1.0, "label": "_" if absolute else sym}))
    return out


def errors_figure(result: SimResult) -> Figure:
    """e_x, e_y, e_ψ vs t on linear axes and |e_i| on log axes (shows convergence to 1e-6 and below)."""
    grid = [[Panel("e (m, rad)", _components(result, "e_"))],
            [Panel("|e| (m, rad)", _components(result, "e_", absolute=True), scale="log")]]
    return time_figure(grid, zoom=zoom_window([result]), marks=_divergence_marks([result]),
                       note=_divergence_note([result]), row_height=1.45)


def states_figure(result: SimResult) -> Figure:
    """x, y, ψ (left) and u, v, r (right) vs t, actual vs desired."""
    grid = [[compare_panel([result], a, desired=f"{a}_d"),
             compare_panel([result], _VEL[a], desired=f"{_VEL[a]}_d")] for a in AXES]
    return time_figure(grid, zoom=zoom_window([result]), marks=_divergence_marks([result]),
                       note=_divergence_note([result]))


def control_figure(result: SimResult) -> Figure:
    """τ_u, τ_v, τ_r vs t; symlog y when the initial spike dwarfs the rest."""
    return compare_figure([result], [f"tau_{_VEL[a]}" for a in AXES], desired=False, scale="auto")


def sliding_figure(result: SimResult) -> Figure:
    """s_x, s_y, s_ψ vs t; symlog y when the reaching phase dwarfs the rest."""
    return compare_figure([result], [f"s_{a}" for a in AXES], desired=False, scale="auto")


def _observer_zoom(result: SimResult) -> tuple[float, float | None]:
    """T_d1 and the observer's zoom window (2 T_d1, when the run is long enough for one)."""
    td1 = float(getattr(result.scenario.observer, "Td1", 1.0))
    t_end = float(result.t[-1]) if result.t.size else 0.0
    return td1, 2.0 * td1 if t_end > 8.0 * td1 else None


def _observer_panels(result: SimResult, part: str) -> list[Panel]:
    label = controller_label(result)
    color = COLORS[role(result)]
    panels = []
    for a in AXES:
        if part == "estimate":
            curves = [Curve(result.t, result[f"d_{a}"], {"color": "0.6", "lw": 0.6, "label": _sub("d", "i")}),
                      Curve(result.t, result[f"theta_{a}"], {"color": "black", "lw": 1.0, "label": _sub(_THETA, "i")}),
                      Curve(result.t, result[f"theta_hat_{a}"],
                            {"color": color, "lw": 1.2, "ls": (0, (4, 2)), "zorder": 3,
                             "label": f"{_sub(_THETA, 'i', 'hat')} (PTC-SMO, {label})"})]
            panels.append(Panel(axis_label(f"theta_{a}"), curves, zoom_scale="symlog"))
        else:
            curves = [Curve(result.t, result[f"theta_err_{a}"], {"color": color, "lw": 1.0,
                                                                    "label": f"{_sub(_THETA, 'i', 'tilde')} ({label})"})]
            panels.append(Panel(axis_label(f"theta_err_{a}"), curves, zoom_scale="symlog"))
    return panels


def observer_figure(result: SimResult, part: str = "both") -> Figure:
    """PTC-SMO: ``"estimate"`` (Θ_i, Θ̂_i, d_i), ``"error"`` (Θ̃_i) or ``"both"`` side by side; T_d1
    marked; a zoom column ``0 <= t <= 2 T_d1`` on symlog axes shows the convergence through the
    decades while the full horizon scales to the data after the zoom."""
    td1, zoom = _observer_zoom(result)
    parts = ("estimate", "error") if part == "both" else (part,)
    cols = [_observer_panels(result, p) for p in parts]
    grid = [list(row) for row in zip(*cols)]
    marks = [Mark(td1, _sub("T", "d1"))] + _divergence_marks([result])
    return time_figure(grid, zoom=zoom, marks=marks, note=_divergence_note([result]))


def error_log_figure(results: Sequence[SimResult]) -> Figure:
    """max_i |e_i(t)| of each run on log-log axes; levels 1e-2, 1e-3; 2·T_d2 of a PTC run marked."""
    results = list(results)
    curves = [Curve(r.t, np.max(np.abs(r.array("e_x", "e_y", "e_psi")), axis=1), run_style(r)) for r in results]
    marks = []
    for r in results:
        td2 = getattr(r.scenario.controller, "Td2", None)
        if r.scenario.controller.kind == "ptc_fttcs" and td2:
            marks.append(Mark(2.0 * float(td2), "2" + _sub("T", "d2"), at="bottom"))
            break
    panel = Panel(r"$\mathrm{max}_\mathrm{i}\,|\mathrm{e}_\mathrm{i}|$ (m, rad)", curves, scale="log",
                  hlines=[(1e-2, _pow10_label(1e-2)), (1e-3, _pow10_label(1e-3))])
    return time_figure([[panel]], log_t=True, marks=marks + _divergence_marks(results),
                       note=_divergence_note(results), row_height=2.0)


def elevation_spectrum(t: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch estimate S(ω) (m²·s) of an elevation record against ω (rad/s): Hann windows
    of a quarter of the record, half overlapping."""
    from scipy.signal import welch

    fs = (t.size - 1) / (t[-1] - t[0])
    f, p = welch(zeta, fs=fs, nperseg=min(t.size, max(16, t.size // 4)))
    return 2.0 * math.pi * f, p / (2.0 * math.pi)


_ENV_STYLE = {"wind": {"ls": "--", "lw": 0.9}, "wave": {"ls": "-", "lw": 0.9}}


def environment_figure(result: SimResult) -> Figure:
    """The environment of a run: the current (earth frame), the wind speed at the vessel, the wind
    (dashed) and wave (solid) loads, the wave elevation at the vessel's origin, and its Welch
    spectrum against the target spectrum (at a moving vessel the record holds the encounter
    frequencies, so the two differ)."""
    t = result.t
    colors = dict(zip(("X", "Y", "N"), COMPONENT_COLORS))

    def curve(column, label, **style):
        return Curve(t, result[column], {"lw": 1.0, "label": label} | style)

    forces = [curve(f"{src}_{a}", f"{a} {src}", color=colors[a], **_ENV_STYLE[src])
              for a in ("X", "Y") for src in ("wind", "wave")]
    moments = [curve(f"{src}_N", f"N {src}", color=colors["N"], **_ENV_STYLE[src]) for src in ("wind", "wave")]
    left = [Panel("current (m/s)", [curve("current_u", "current north", color=COMPONENT_COLORS[0]),
                                    curve("current_v", "current east", color=COMPONENT_COLORS[1])]),
            Panel("X, Y (N)", forces), Panel("N (N·m)", moments)]
    right = [Panel("wind speed (m/s)", [curve("wind_speed", "wind speed at the vessel", color="0.35")]),
             Panel("ζ (m)", [curve("wave_elevation", "ζ at the vessel", color="#005F73")])]
    fig = _new_figure(WIDTH_DOUBLE, 0.75 + 3 * ROW_HEIGHT * 1.15)
    axes = fig.subplots(3, 2, squeeze=False, gridspec_kw={"hspace": 0.1, "wspace": 0.3})
    for i, panel in enumerate(left + right):
        ax = axes[i % 3, i // 3]
        _style_axes(ax)
        _draw_panel(ax, panel, scale="linear")
        ax.set_ylabel(panel.ylabel, fontsize=LABEL_FONT)
    for ax in (axes[0, 0], axes[1, 0], axes[0, 1]):
        ax.tick_params(labelbottom=False)
    for ax in (axes[2, 0], axes[1, 1]):
        ax.set_xlabel(axis_label("t"), fontsize=LABEL_FONT)
    ax = axes[2, 1]
    _style_axes(ax)
    target = result.scenario.environment.target_spectrum()
    zeta = result["wave_elevation"]
    if target is not None and t.size > 64 and np.ptp(zeta) > 0:
        omega, psd = elevation_spectrum(t, zeta)
        wp = float(omega[np.argmax(target(np.maximum(omega, 1e-6)))])
        keep = (omega > 0) & (omega <= 3.0 * wp)
        ax.plot(omega[keep], psd[keep], color="#005F73", lw=1.0, label="Welch estimate of ζ")
        w = np.linspace(max(omega[keep].min(), 1e-3), omega[keep].max(), 400)
        ax.plot(w, target(w), **(DESIRED_STYLE | {"label": "target spectrum"}))
    ax.set_xlabel("ω (rad/s)", fontsize=LABEL_FONT)
    ax.set_ylabel("S(ω) (m²·s)", fontsize=LABEL_FONT)
    ax.yaxis.set_major_locator(_linear_locator(5))
    _decorate(fig, axes, [1.0, 1.0], note=_divergence_note([result]), ncols=4)
    fig._usvtrack_layout.own_rows = True      # the spectrum's axis needs room only on the right
    return fig


# ---------------------------------------------------------------------------------------------
# Writing


_SAVE_KW = {
    "png": {"pil_kwargs": {"compress_level": 3}},   # zlib level 3: ~2x faster, ~10 % larger
    "pdf": {"metadata": {"CreationDate": None}},     # reproducible bytes
}


def _check_formats(formats: Iterable[str]) -> tuple[str, ...]:
    formats = (formats,) if isinstance(formats, str) else tuple(formats)
    supported = FigureCanvasAgg.get_supported_filetypes()
    for fmt in formats:
        if fmt not in supported:
            raise ConfigError("formats", fmt, f"allowed: {', '.join(sorted(supported))}")
    return formats


def save_figure(fig: Figure, stem: str | Path, formats: Iterable[str] = ("png",)) -> list[Path]:
    """Write ``fig`` as ``<stem>.<fmt>`` for each format, atomically; return the paths."""
    formats = _check_formats(formats)
    finalize(fig)
    written = []
    for fmt in formats:
        path = Path(f"{stem}.{fmt}")
        kw = _SAVE_KW.get(fmt, {})
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=DPI, **kw)
        written.append(path)
    return written


def run_figures(result: SimResult, outdir: str | Path, formats: Iterable[str] = ("png",)) -> list[Path]:
    """Diagnostic figures of one run (see :data:`RUN_FIGURES`) as ``outdir/<name>.<fmt>``.

    A diverged run is plotted up to where it stopped, with the divergence time marked in red.
    """
    formats = _check_formats(formats)
    outdir = Path(outdir)
    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("trajectory", lambda: trajectory_figure([result])),
        ("states", lambda: states_figure(result)),
        ("errors", lambda: errors_figure(result)),
        ("control", lambda: control_figure(result)),
    ]
    if has_observer(result):
        jobs.append(("observer", lambda: observer_figure(result)))
    if "s_x" in result.columns:
        jobs.append(("sliding", lambda: sliding_figure(result)))
    if "wave_elevation" in result.columns:
        jobs.append(("environment", lambda: environment_figure(result)))
    written = []
    for name, make in jobs:
        written += save_figure(make(), outdir / name, formats)
    return written


# ---------------------------------------------------------------------------------------------
# Paper figures

_FIG_RE = re.compile(r"^(?:fig)?([2-9])([ab])?$")


def figure_ids(only: Collection[str] | str | None = None) -> set[str]:
    """Panel ids selected by ``only`` (``None``: every panel of :data:`FIGURES` and ``"extra"``).

    Items: ``"4"`` (panels 4a and 4b), ``"4b"``, ``"fig6a"``, ``"fig6"``, ``"extra"`` (the
    :data:`EXTRAS`); a string is split at commas. Unknown ids raise :class:`ConfigError`.
    """
    if only is None:
        return set(FIGURES) | {"extra"}
    items = only.split(",") if isinstance(only, str) else list(only)
    out: set[str] = set()
    for item in items:
        key = str(item).strip().lower()
        if key in ("extra", "extras"):
            out.add("extra")
            continue
        m = _FIG_RE.match(key)
        if not m:
            raise ConfigError("--only", item, "allowed: 2, 3, ..., 9, a panel such as 4a or 4b "
                                              "(optionally prefixed 'fig', e.g. fig6a), or extra")
        num, panel = m.groups()
        out |= {f"fig{num}{p}" for p in ((panel,) if panel else ("a", "b"))}
    return out


@dataclass(frozen=True)
class _Job:
    stem: str          # file name without extension
    group: str         # panel id of FIGURES, or "extra"
    runs: tuple[str, ...]
    make: Callable[..., Figure]


_POS, _VELS = ("x", "y", "psi"), ("u", "v", "r")


def _paper_jobs(runs: Mapping[str, SimResult]) -> list[_Job]:
    jobs: list[_Job] = []

    def pair(cid):
        return COMPARISONS[cid]

    jobs += [_Job("fig2a", "fig2a", pair("fig2"), lambda *r: trajectory_figure(r)),
             _Job("fig2b", "fig2b", pair("fig2"), lambda *r: compare_figure(r, ("e_x", "e_y", "e_psi"),
                                                                            desired=False)),
             _Job("fig3a", "fig3a", pair("fig2"), lambda *r: compare_figure(r, _POS)),
             _Job("fig3b", "fig3b", pair("fig2"), lambda *r: compare_figure(r, _VELS))]
    for fig_id, cid in (("fig4a", "fig4a"), ("fig4b", "fig4b"), ("fig7a", "fig7a"), ("fig7b", "fig7b")):
        jobs.append(_Job(fig_id, fig_id, pair(cid), lambda *r: trajectory_figure(r)))
    for num, cid, suffix in (("5", "fig4b", ""), ("5", "fig4a", "_const"), ("8", "fig7a", ""), ("9", "fig7b", "")):
        jobs.append(_Job(f"fig{num}a{suffix}", f"fig{num}a", pair(cid), lambda *r: compare_figure(r, _POS)))
        jobs.append(_Job(f"fig{num}b{suffix}", f"fig{num}b", pair(cid), lambda *r: compare_figure(r, _VELS)))
    ptc_runs = ["fig4b_ptc"] + sorted(n for n, r in runs.items() if n != "fig4b_ptc" and has_observer(r)
                                      and n.startswith("fig"))
    for name in ptc_runs:
        suffix = "" if name == "fig4b_ptc" else f"_{name}"
        jobs.append(_Job(f"fig6a{suffix}", "fig6a", (name,), lambda r: observer_figure(r, "estimate")))
        jobs.append(_Job(f"fig6b{suffix}", "fig6b", (name,), lambda r: observer_figure(r, "error")))
    for cid, names in COMPARISONS.items():
        jobs.append(_Job(f"error_log_{cid}", "extra", names, lambda *r: error_log_figure(r)))
    for name, res in runs.items():
        jobs.append(_Job(f"tau_{name}", "extra", (name,), control_figure))
        if "s_x" in res.columns:
            jobs.append(_Job(f"sliding_{name}", "extra", (name,), sliding_figure))
    return jobs


def paper_figures(runs: Mapping[str, SimResult], outdir: str | Path, only: Collection[str] | str | None = None,
                  formats: Iterable[str] = ("png", "pdf")) -> list[Path]:
    """The paper's panels (:data:`FIGURES`) and the extras (:data:`EXTRAS`) as ``outdir/<stem>.<fmt>``.

    ``runs``: run name (``fig2_ismc``, ..., ``fig7b_ptc``) -> result; a panel whose runs are
    missing is skipped. ``only``: see :func:`figure_ids` (extras are drawn when ``only`` is
    ``None`` or contains ``"extra"``). Returns the paths written.
    """
    formats = _check_formats(formats)
    wanted = figure_ids(only)
    outdir = Path(outdir)
    written: list[Path] = []
    for job in _paper_jobs(runs):
        if job.group not in wanted or not all(n in runs for n in job.runs):
            continue
        fig = job.make(*(runs[n] for n in job.runs))
        written += save_figure(fig, outdir / job.stem, formats)
    return written
