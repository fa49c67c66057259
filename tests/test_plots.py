"""Figures: run_figures, paper_figures, figure_ids and the drawing helpers (short runs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import usvtrack as ut
from usvtrack import plots
from usvtrack.errors import ConfigError

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(name: str, t_end: float | None):
    sc = ut.load_scenario(PAPER / f"{name}.toml")
    if t_end is not None:
        sc = sc.updated({"simulation.t_end": t_end})
    return ut.simulate(sc)


@pytest.fixture(scope="module")
def ismc():
    return _run("fig2_ismc", 2.0)


@pytest.fixture(scope="module")
def fitsmc():
    return _run("fig2_fitsmc", 2.0)


@pytest.fixture(scope="module")
def ptc():
    # long enough for the zoom columns (t <= 0.5 s, and t <= 2 T_d1 for the observer)
    return _run("fig4b_ptc", 9.0)


@pytest.fixture(scope="module")
def diverged():
    res = _run("ablation_ptc_fixed_rho", None)
    assert res.diverged and res.t.size < 10
    return res


def _assert_png(path: Path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 5000, path


def _names(paths):
    return sorted(p.name for p in paths)


def test_run_figures_without_observer(ismc, tmp_path):
    paths = plots.run_figures(ismc, tmp_path)
    assert _names(paths) == ["control.png", "errors.png", "sliding.png", "states.png", "trajectory.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == _names(paths)    # no temporary files left
    for p in paths:
        _assert_png(p)


def test_run_figures_with_observer_png_and_pdf(ptc, tmp_path):
    paths = plots.run_figures(ptc, tmp_path, formats=("png", "pdf"))
    stems = {"trajectory", "states", "errors", "control", "observer", "sliding"}
    assert _names(paths) == sorted(f"{s}.{f}" for s in stems for f in ("png", "pdf"))
    for p in paths:
        if p.suffix == ".png":
            _assert_png(p)
        else:
            assert p.read_bytes()[:5] == b"%PDF-"


def test_run_figures_diverged_run(diverged, tmp_path):
    paths = plots.run_figures(diverged, tmp_path)
    assert {"trajectory.png", "states.png", "errors.png", "control.png", "observer.png",
            "sliding.png"} == set(_names(paths))
    for p in paths:
        _assert_png(p)


def test_divergence_is_marked(diverged):
    fig = plots.errors_figure(diverged)
    td = plots.divergence_time(diverged)
    assert td == pytest.approx(2e-4)
    ax = fig.axes[0]
    assert ax.get_xlim()[1] >= td                                   # the red line is in view
    reds = [ln for ln in ax.get_lines() if ln.get_color() == plots.DIVERGED_COLOR]
    assert reds and np.allclose(reds[0].get_xdata(), td)
    assert "diverged" in fig._suptitle.get_text()


def test_paper_figures_only_fig2(ismc, fitsmc, tmp_path):
    runs = {"fig2_ismc": ismc, "fig2_fitsmc": fitsmc}
    paths = plots.paper_figures(runs, tmp_path, only={"2"})
    expected = ["fig2a.pdf", "fig2a.png", "fig2b.pdf", "fig2b.png"]
    assert _names(paths) == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == expected
    _assert_png(tmp_path / "fig2a.png")
    assert (tmp_path / "fig2b.pdf").read_bytes()[:5] == b"%PDF-"


def test_paper_figures_skips_missing_runs_and_draws_extras(ismc, fitsmc, ptc, tmp_path):
    runs = {"fig2_ismc": ismc, "fig2_fitsmc": fitsmc, "fig4b_ptc": ptc}
    assert plots.paper_figures(runs, tmp_path, only={"4", "7"}) == []      # needs fig4*_ftc, fig7*
    paths = plots.paper_figures(runs, tmp_path, only={"6a", "extra"}, formats=("png",))
    assert _names(paths) == sorted(["fig6a.png", "error_log_fig2.png", "tau_fig2_ismc.png",
                                    "tau_fig2_fitsmc.png", "tau_fig4b_ptc.png", "sliding_fig2_ismc.png",
                                    "sliding_fig2_fitsmc.png", "sliding_fig4b_ptc.png"])
    for p in paths:
        _assert_png(p)


def test_paper_figures_other_ptc_runs_get_their_own_fig6(ptc, tmp_path):
    paths = plots.paper_figures({"fig7a_ptc": ptc}, tmp_path, only={"fig6"}, formats=("png",))
    assert _names(paths) == ["fig6a_fig7a_ptc.png", "fig6b_fig7a_ptc.png"]


def test_figure_ids():
    assert plots.figure_ids({"4"}) == {"fig4a", "fig4b"}
    assert plots.figure_ids(["4b"]) == {"fig4b"}
    assert plots.figure_ids({"fig6a", "FIG2"}) == {"fig6a", "fig2a", "fig2b"}
    assert plots.figure_ids("3, 9b") == {"fig3a", "fig3b", "fig9b"}
    assert plots.figure_ids({"extra"}) == {"extra"}
    assert plots.figure_ids(None) == set(plots.FIGURES) | {"extra"}
    assert set(plots.FIGURES) == {f"fig{n}{p}" for n in range(2, 10) for p in "ab"}
    for bad in ("10", "1", "4c", "fig", ""):
        with pytest.raises(ConfigError) as err:
            plots.figure_ids({bad})
        assert err.value.field == "--only" and "allowed" in str(err.value)


def test_bad_format_is_a_config_error(ismc, tmp_path):
    with pytest.raises(ConfigError):
        plots.run_figures(ismc, tmp_path, formats=("bmpx",))
    assert list(tmp_path.iterdir()) == []


def test_labels_and_styles(ismc, fitsmc, ptc):
    assert plots.controller_label(ismc) == "ISMC" and plots.controller_label(ptc) == "PTC-FTTCS"
    assert plots.LABELS["open_loop"] == "open loop"
    assert plots.run_style(ismc)["color"] == plots.COLORS["baseline"]
    assert plots.run_style(fitsmc)["color"] == plots.COLORS["proposed"]
    assert plots.axis_label("psi") == "ψ (rad)" and plots.axis_label("t") == "t (s)"
    assert plots.axis_label("tau_u").endswith("(N)") and plots.axis_label("nonexistent") == "nonexistent"


def test_decimate_keeps_the_first_second_and_the_envelope():
    t = np.linspace(0.0, 100.0, 100_001)
    y = np.sin(50 * t)
    y[70_000] = 5.0                                        # a spike that must survive
    td, yd = plots.decimate(t, y)
    assert td.size <= 2 * plots.MAX_POINTS + 10
    head = t < 1.0
    assert np.array_equal(td[td < 1.0], t[head])           # every sample of the first second
    assert np.all(np.diff(td) > 0) and yd.max() == 5.0 and yd.min() == pytest.approx(-1.0, abs=1e-3)
    small_t, small_y = plots.decimate(t[:100], y[:100])
    assert small_t.size == 100


def test_time_figure_zoom_and_clipping(ptc):
    fig = plots.compare_figure([ptc], ("u", "v", "r"))
    axes = fig._usvtrack_layout.axes
    assert axes.shape == (3, 2)                            # full horizon + zoom column
    assert axes[0, 1].get_xlim() == pytest.approx((0.0, plots.ZOOM_T))
    # r spikes to ~165 rad/s in the first 0.05 s: the full-horizon axes shows the tail, the zoom the spike
    assert axes[2, 0].get_ylim()[1] < 10 < axes[2, 1].get_ylim()[1]


def test_layout_has_no_overlaps(ptc, ismc, fitsmc):
    """Tick labels and y labels of neighbouring axes do not overlap after finalize."""
    for fig in (plots.states_figure(ptc), plots.observer_figure(ptc), plots.trajectory_figure([ismc, fitsmc])):
        plots.finalize(fig)
        r = fig.canvas.get_renderer()
        boxes = [ax.get_tightbbox(r) for ax in fig._usvtrack_layout.axes.flat]
        for i, a in enumerate(boxes):
            assert a.x0 >= -1 and a.x1 <= fig.bbox.width + 1 and a.y0 >= -1
            for b in boxes[i + 1:]:
                ix = min(a.x1, b.x1) - max(a.x0, b.x0)
                iy = min(a.y1, b.y1) - max(a.y0, b.y0)
                assert ix <= 1 or iy <= 1
        legend = fig.legends[0].get_window_extent(r)
        assert all(legend.y0 >= b.y1 - 1 for b in boxes)
