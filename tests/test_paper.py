"""The paper's controllers on its scenarios (issue #3 expectations), the shipped scenario files,
`usvtrack reproduce` and the claims logic."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import usvtrack as ut
from usvtrack import paper
from usvtrack.cli import main, options_markdown

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


def short(name: str, **changes) -> ut.SimResult:
    return ut.simulate(paper.paper_scenario(name).updated(changes))


# -- shipped files ---------------------------------------------------------------------------

def test_every_paper_run_is_shipped_and_reloads():
    names = {p.stem for p in PAPER.glob("*.toml")}
    grouped = {r for runs, _ in paper.GROUPS.values() for r in runs}
    assert grouped == names
    for name in sorted(names):
        sc = ut.load_scenario(PAPER / f"{name}.toml")
        assert sc.name == name
        assert ut.load_scenario(__import__("tomllib").loads(sc.dumps())).to_dict() == sc.to_dict()
    # the package carries the same files as the repository
    packaged = {p.name[:-5] for p in paper.scenario_dir().iterdir() if p.name.endswith(".toml")}
    assert packaged == names


def test_matrix_matches_spec_3_4():
    expect = {"fig2_ismc": ("ideal", "none", "ismc", "none"), "fig2_fitsmc": ("ideal", "none", "fitsmc", "none"),
              "fig4a_ftc": ("line", "const", "ftc_fttcs", "none"), "fig4a_ptc": ("line", "const", "ptc_fttcs", "ptc_smo"),
              "fig4b_ftc": ("line", "tv1", "ftc_fttcs", "none"), "fig4b_ptc": ("line", "tv1", "ptc_fttcs", "ptc_smo"),
              "fig7a_ftc": ("ellipse", "tv2", "ftc_fttcs", "none"), "fig7a_ptc": ("ellipse", "tv2", "ptc_fttcs", "ptc_smo"),
              "fig7b_ftc": ("wave", "tv2", "ftc_fttcs", "none"), "fig7b_ptc": ("wave", "tv2", "ptc_fttcs", "ptc_smo")}
    for name, kinds in expect.items():
        sc = paper.paper_scenario(name)
        assert (sc.reference.kind, sc.disturbance.kind, sc.controller.kind, sc.observer.kind) == kinds
        assert sc.initial.eta == (0.0, 0.0, 0.0) and sc.initial.nu == (0.0, 0.0, 0.0)   # SPEC §3.3
        assert sc.simulation.dt == (1e-3 if kinds[2] in ("ismc", "fitsmc") else 1e-4)    # SPEC §9.1
        assert sc.simulation.t_end == {"ideal": 60, "line": 60, "ellipse": 100, "wave": 100}[kinds[0]]


def test_unknown_paper_run_is_a_config_error():
    with pytest.raises(ut.ConfigError, match="no such paper run"):
        paper.paper_scenario("fig11")


def test_scenario_reference_doc_is_current():
    assert (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8") == options_markdown()


# -- issue #3 expectations (SPEC Appendix A) -------------------------------------------------

@pytest.mark.parametrize("name", ["fig4b_ptc", "fig7a_ptc"])
def test_ptc_converges_within_2_td2_and_observer_within_2_s(name):
    res = short(name, **{"simulation.t_end": 3.0})
    assert res.status == "ok"
    e = np.abs(res.array("e_x", "e_y", "e_psi")).max(axis=1)
    assert res.metrics["settling_time"]["0.01"] < 2 * 0.05          # before 2 T_d2 ...
    assert e[res.t >= 0.1].max() < 1e-2                              # ... and stays there
    assert res.metrics["observer_settling_time"]["0.1"] < 2.0
    err = np.abs(res.array("theta_err_x", "theta_err_y", "theta_err_psi")).max(axis=1)
    assert err[res.t >= 2.0].max() < 0.1


def test_ftc_without_observer_fails_only_under_time_varying_disturbance():
    const = short("fig4a_ftc", **{"simulation.t_end": 10.0})
    tv1 = short("fig4b_ftc", **{"simulation.t_end": 20.0})
    assert max(const.metrics["max_error_after_5s"].values()) < 2e-3
    assert max(tv1.metrics["max_error_after_5s"].values()) > 1.0


def test_fixed_rho_with_paper_derivative_reports_divergence(capsys, tmp_path):
    code = main(["run", str(PAPER / "ablation_ptc_fixed_rho.toml"), "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 1
    assert "diverged at t = " in err and "Traceback" not in err
    assert (tmp_path / "o" / "timeseries.csv").exists()


def test_negative_beta2_diverges():
    res = ut.simulate(paper.paper_scenario("ablation_smo_beta2_negative"))
    assert res.diverged and "theta_hat" in res.message


# -- claims logic ----------------------------------------------------------------------------

def _m(settle, obs=None, rms=1e-6, mx=1e-6):
    out = {"settling_time": dict(zip(("0.1", "0.01", "0.001"), settle)),
           "rms_error_after_5s": {"x": rms, "y": rms, "psi": rms},
           "max_error_after_5s": {"x": mx, "y": mx, "psi": mx}, "diverged": False, "message": ""}
    if obs is not None:
        out["observer_settling_time"] = dict(zip(("1", "0.1"), obs))
        out["observer_max_error_after_5s"] = 0.01
    return out


def test_claim_verdicts():
    m = {"fig4b_ptc": _m((0.02, 0.03, 0.13), (0.13, 0.95)),
         "fig7a_ptc": _m((0.02, 0.2, None), (0.2, 1.5)),
         "fig4a_ptc": _m((0.02, 0.03, 0.05), (0.1, 0.9))}
    claims = {(c.claim, c.verdict) for c in paper.evaluate_claims(m)}
    verdicts = {claim: verdict for claim, verdict in claims}
    td = [v for k, v in verdicts.items() if "2 T_d2" in k]
    assert sorted(td) == sorted([paper.PRACTICAL, paper.FAILS, paper.HOLDS])
    obs = [v for k, v in verdicts.items() if "T_d1" in k]
    assert sorted(obs) == sorted([paper.HOLDS + " (to 0.1, not to 0)", paper.PRACTICAL,
                                  paper.HOLDS + " (to 0.1, not to 0)"])


# -- `usvtrack reproduce` --------------------------------------------------------------------

def test_reproduce_only_figure_2(tmp_path):
    out = tmp_path / "paper"
    assert main(["reproduce", "--out", str(out), "--only", "2", "--jobs", "1", "-q"]) == 0
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert {"fig2a.png", "fig2a.pdf", "fig2b.png", "fig2b.pdf"} <= set(figures)
    assert not any(f.startswith("fig4") for f in figures)
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert {r["run"] for r in rows} == {"fig2_ismc", "fig2_fitsmc"}
    assert {r["controller"] for r in rows} == {"ismc", "fitsmc"}
    assert float(rows[0]["settling_time_0.1"]) > 0
    assert (out / "scenarios" / "fig2_fitsmc.toml").exists()
    assert not (out / "claims.md").exists()          # claims need the whole matrix


def test_reproduce_rejects_unknown_figure(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--only", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usvtrack: error:") and "10" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
