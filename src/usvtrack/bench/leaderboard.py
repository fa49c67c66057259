"""The leaderboard of a benchmark: ``DIR/leaderboard/`` with leaderboard.md, leaderboard.html
(self-contained: figures inlined as base64 PNG), leaderboard.csv (one row per controller, condition
and task: every metric, the rank and the score of the cell), standings.csv (the order overall and
per condition) and the figures as PNG: a controller x task heat map per condition, the paths of
every controller per task (seed 0, one panel per condition), and bars per metric.

The directory is written as a whole (:class:`usvtrack.io.OutputSet`), replacing the previous one.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import OutputSet, atomic_path, write_text
from ..sweep.report import Bullets, Heading, Image, Para, Table, render_html, render_markdown
from .score import METRICS, TITLES, UNITS, Cell, Standing, standings

LEADERBOARD_DIR = "leaderboard"
DPI = 130
#: Metrics drawn as bars (one figure each).
BAR_METRICS = ("rms_error", "itae", "settling_time", "control_effort", "tv", "saturated_fraction")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
          "#bcbd22", "#17becf", "#393b79", "#637939")


@dataclass
class Board:
    """Everything the leaderboard shows."""

    title: str
    description: str
    primary: str
    entries: list[str]
    conditions: list[str]
    tasks: list[str]
    cells: list[Cell]
    overall: list[Standing]
    by_condition: dict[str, list[Standing]]
    notes: list[str]
    paths: dict              # (entry, condition, task) -> (x, y) arrays of seed 0; "reference" entries
    setup: list[list[str]]   # rows of the task table
    tuned: dict              # (entry, condition) -> {label: value}


def build(title: str, description: str, primary: str, entries: list[str], conditions: list[str],
          tasks: list[str], cells: list[Cell], *, notes=(), paths=None, setup=(), tuned=None) -> Board:
    overall = standings(cells, entries)
    by_condition = {c: standings([x for x in cells if x.condition == c], entries) for c in conditions}
    return Board(title, description, primary, entries, conditions, tasks, cells, overall, by_condition,
                 list(notes), dict(paths or {}), [list(r) for r in setup], dict(tuned or {}))


def _g(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}"


def _cell_text(c: Cell, primary: str) -> str:
    if c.failed:
        return f"failed ({c.failed}/{c.n})"
    return _g(c.value(primary))


# ---------------------------------------------------------------------------------------------
# Tables


def cells_rows(board: Board) -> tuple[list[str], list[list]]:
    """leaderboard.csv: one row per cell."""
    header = ["controller", "condition", "task", "seeds", "failed_seeds", "rank", "score",
              *[f"{m}" for m in METRICS]]
    rows = []
    for c in sorted(board.cells, key=lambda c: (board.conditions.index(c.condition), board.tasks.index(c.task), c.rank)):
        rows.append([c.entry, c.condition, c.task, c.n, c.failed, c.rank, c.score,
                     *[c.value(m) for m in METRICS]])
    return header, rows


def standing_rows(board: Board) -> tuple[list[str], list[list]]:
    """standings.csv: the order overall (condition "all") and per condition."""
    header = ["scope", "place", "controller", "rank_sum", "score", "cells", "failed_cells"]
    rows = [["all", s.place, s.entry, s.rank_sum, s.score, s.cells, s.failed_cells] for s in board.overall]
    for c, st in board.by_condition.items():
        rows += [[c, s.place, s.entry, s.rank_sum, s.score, s.cells, s.failed_cells] for s in st]
    return header, rows


def _csv_text(header, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(["" if isinstance(v, float) and not math.isfinite(v) else (repr(v) if isinstance(v, float) else v)
                    for v in r])
    return buf.getvalue()


def blocks(board: Board, images: list[Image]) -> list:
    place = {c: {s.entry: s.place for s in st} for c, st in board.by_condition.items()}
    out: list = [Heading(board.title, 1)]
    if board.description:
        out.append(Para(board.description))
    out.append(Para(f"Primary metric: **{TITLES[board.primary]}** ({UNITS[board.primary] or '-'}); "
                    "per task and condition the mean over the seeds. Ranked within each task and "
                    "condition (a controller that diverged on any seed ranks last there), then "
                    "ordered by the **rank sum** over all cells; the **score** is the mean over the "
                    "cells of 100 · best / value (0 where it failed). Definitions: docs/benchmark.md."))
    out += [Heading("Leaderboard"),
            Table(["place", "controller", "rank sum", "score", "failed cells",
                   *[f"place: {c}" for c in board.conditions]],
                  [[str(s.place), s.entry, _g(s.rank_sum, 4), f"{s.score:.1f}", f"{s.failed_cells}/{s.cells}",
                    *[str(place[c][s.entry]) for c in board.conditions]] for s in board.overall])]
    if board.notes:
        out.append(Bullets(board.notes))
    if board.setup:
        out += [Heading("Tasks"), Table(["task", "reference", "horizon", "transient window", "seeds"], board.setup)]
    for c in board.conditions:
        out.append(Heading(f"Condition `{c}`: {TITLES[board.primary]} ({UNITS[board.primary]})", 3))
        lookup = {(x.entry, x.task): x for x in board.cells if x.condition == c}
        order = [s.entry for s in board.by_condition[c]]
        out.append(Table(["place", "controller", *board.tasks, "rank sum", "score"],
                         [[str(i + 1), e, *[_cell_text(lookup[(e, t)], board.primary) if (e, t) in lookup else "—"
                                            for t in board.tasks],
                           _g(board.by_condition[c][i].rank_sum, 4), f"{board.by_condition[c][i].score:.1f}"]
                          for i, e in enumerate(order)]))
    if board.tuned:
        out += [Heading("Tuned parameters"),
                Table(["controller", "condition", "parameters"],
                      [[e, c, ", ".join(f"{k} = {_g(v, 4)}" for k, v in values.items())]
                       for (e, c), values in board.tuned.items()])]
    out.append(Heading("Figures"))
    out += images
    return out


# ---------------------------------------------------------------------------------------------
# Figures


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def fig_heatmap(board: Board, condition: str) -> bytes:
    from matplotlib.figure import Figure

    order = [s.entry for s in board.by_condition[condition]]
    lookup = {(x.entry, x.task): x for x in board.cells if x.condition == condition}
    score = np.full((len(order), len(board.tasks)), np.nan)
    for i, e in enumerate(order):
        for j, t in enumerate(board.tasks):
            if (e, t) in lookup:
                score[i, j] = lookup[(e, t)].score
    fig = Figure(figsize=(1.15 * len(board.tasks) + 3.2, 0.42 * len(order) + 1.6))
    ax = fig.add_axes([2.6 / fig.get_figwidth(), 0.9 / fig.get_figheight(),
                       1 - 3.1 / fig.get_figwidth(), 1 - 1.35 / fig.get_figheight()])
    im = ax.imshow(score, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    ax.set_xticks(range(len(board.tasks)), board.tasks, rotation=30, ha="right")
    ax.set_yticks(range(len(order)), order)
    for i, e in enumerate(order):
        for j, t in enumerate(board.tasks):
            c = lookup.get((e, t))
            if c is not None:
                ax.text(j, i, "div" if c.failed else _g(c.value(board.primary), 2), ha="center", va="center",
                        fontsize=7.5, color="black")
    ax.set_title(f"{condition}: {TITLES[board.primary]} ({UNITS[board.primary]}); colour = score", fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02)
    return _png(fig)


def fig_paths(board: Board, task: str) -> bytes:
    from matplotlib.figure import Figure

    n = len(board.conditions)
    fig = Figure(figsize=(4.2 * n, 4.6))
    axes = fig.subplots(1, n, squeeze=False)[0]
    fig.subplots_adjust(left=0.06, right=0.98, top=0.88, bottom=0.22, wspace=0.25)
    lines = []
    for ax, c in zip(axes, board.conditions):
        ref = board.paths.get(("reference", c, task))
        if ref is not None:
            lines.append(ax.plot(ref[1], ref[0], "k--", lw=1.6, label="reference")[0] if ax is axes[0] else None)
            if ax is not axes[0]:
                ax.plot(ref[1], ref[0], "k--", lw=1.6)
        for k, e in enumerate(board.entries):
            p = board.paths.get((e, c, task))
            if p is None:
                continue
            h = ax.plot(p[1], p[0], color=COLORS[k % len(COLORS)], lw=1.0, alpha=0.85, label=e)[0]
            if ax is axes[0]:
                lines.append(h)
        ax.set_title(c, fontsize=10)
        ax.set_xlabel("y (m, east)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("x (m, north)")
    handles = [h for h in lines if h is not None]
    fig.legend(handles, [h.get_label() for h in handles], loc="lower center", ncol=min(6, len(handles)),
               fontsize=8, frameon=False)
    fig.suptitle(f"{task}: paths of seed 0 (x up = north)", fontsize=11)
    return _png(fig)


def fig_bars(board: Board, metric: str) -> bytes:
    from matplotlib.figure import Figure

    entries = [s.entry for s in board.overall]
    n_c = len(board.conditions)
    fig = Figure(figsize=(max(6.0, 0.75 * len(entries) + 2.0), 4.2))
    ax = fig.add_axes([0.1, 0.32, 0.88, 0.58])
    width = 0.8 / n_c
    positive = True
    for k, c in enumerate(board.conditions):
        values = []
        for e in entries:
            v = [x.value(metric) for x in board.cells if x.entry == e and x.condition == c]
            v = [a for a in v if math.isfinite(a)]
            values.append(float(np.median(v)) if v else np.nan)
            positive = positive and (not v or min(v) > 0)
        ax.bar(np.arange(len(entries)) + (k - (n_c - 1) / 2) * width, values, width, label=c,
               color=COLORS[k % len(COLORS)])
    if positive and metric != "saturated_fraction":
        ax.set_yscale("log")
    ax.set_xticks(range(len(entries)), entries, rotation=30, ha="right", fontsize=8)
    unit = UNITS[metric]
    ax.set_ylabel(f"{TITLES[metric]}" + (f" ({unit})" if unit else ""))
    ax.set_title(f"{TITLES[metric]}: median over the tasks of the mean over seeds (failed cells left out)",
                 fontsize=9)
    ax.legend(fontsize=8, ncol=n_c, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    return _png(fig)


def images(board: Board) -> list[Image]:
    out = [Image(f"heatmap_{c}.png", f"Heat map {c}",
                 f"Condition {c}: {TITLES[board.primary]} of every controller (rows, in the order of this "
                 f"condition) on every task (columns); colour: the cell score (100 = best), "
                 "'div': diverged or failed on a seed.", fig_heatmap(board, c)) for c in board.conditions]
    out += [Image(f"paths_{t}.png", f"Paths {t}", f"Task {t}: the path of every controller for seed 0 "
                  "under each condition, and the reference (dashed).", fig_paths(board, t))
            for t in board.tasks if any(k[2] == t for k in board.paths)]
    out += [Image(f"bars_{m}.png", f"Bars {m}", f"{TITLES[m]} per controller and condition.", fig_bars(board, m))
            for m in BAR_METRICS]
    return out


def write(board: Board, directory: Path) -> list[Path]:
    """Write ``directory/leaderboard/`` as a whole; return the files."""
    out = Path(directory) / LEADERBOARD_DIR
    imgs = images(board)
    bl = blocks(board, imgs)
    names = ["leaderboard.md", "leaderboard.html", "leaderboard.csv", "standings.csv"] + [i.name for i in imgs]
    with OutputSet(out, owned=_owned, marker=None, overwrite=True, what="a leaderboard") as outputs:
        for img in imgs:
            with atomic_path(outputs.path / img.name) as tmp:
                tmp.write_bytes(img.png)
        write_text(outputs.path / "leaderboard.md", render_markdown(bl))
        write_text(outputs.path / "leaderboard.html", render_html(bl, board.title))
        write_text(outputs.path / "leaderboard.csv", _csv_text(*cells_rows(board)))
        write_text(outputs.path / "standings.csv", _csv_text(*standing_rows(board)))
    return [out / n for n in names]


def _owned(name: str) -> bool:
    return name.endswith((".png", ".md", ".html", ".csv", ".tmp"))


def read_csv(path: Path) -> list[dict]:
    """Rows of a leaderboard CSV as dictionaries (numbers as floats where they parse)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            try:
                r[k] = float(v) if v != "" else math.nan
            except ValueError:
                pass
    return rows


__all__ = ["Board", "build", "write", "read_csv", "cells_rows", "standing_rows", "LEADERBOARD_DIR"]
