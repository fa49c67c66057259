"""``usvtrack bench`` and ``usvtrack tune`` (docs/benchmark.md): a tuning problem with a known
optimum, leaderboard ranks against the metrics of leaderboard.csv and runs.csv, a diverging
controller ranked last, a user class from a file, SIGKILL and resume, one-line errors, and the
HTML leaderboard rendered in a real headless browser."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from usvtrack import load_scenario
from usvtrack.bench import run_tune
from usvtrack.bench.leaderboard import read_csv
from usvtrack.cli import main
from sweep_helpers import read_csv as read_runs, store_records, wait_for_rows  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "custom_controller.py"
CHROMIUM = Path("/usr/bin/chromium")

#: Station keeping from initial position offsets only (nu spread 0): with computed-torque PD each
#: axis obeys e'' + kd e' + kp e = 0 from e(0) = e0, e'(0) = 0 (docs/controllers.md).
HOLD = """\
name = "hold"
seed = 7
[base]
vessel = { model = "cybership2" }
simulation = { dt = 0.01, log_every = 10 }
[seeds]
n = 2
eta = [0.5, 0.5, 0.2]
nu = [0.0, 0.0, 0.0]
[tune]
effort_weight = 0.0
saturation_weight = 0.0
seeds = 2
validation_seeds = 2
[[task]]
name = "hold"
t_end = 20.0
transient = 5.0
reference = { kind = "constant" }
[[condition]]
name = "ideal"
[[controller]]
name = "PD"
controller = { kind = "pd" }
"""

#: A tiny benchmark: two tasks, two conditions, three controllers, one of which diverges
#: (kp = 1e6 1/s²: omega_n dt = 10 is far outside RK4's stability region).
TINY = """\
name = "tiny"
seed = 11
[base]
vessel = { model = "cybership2" }
simulation = { dt = 0.01, log_every = 10 }
[seeds]
n = 2
[ranking]
primary = "rms_error"
[[task]]
name = "hold"
t_end = 8.0
transient = 3.0
reference = { kind = "constant" }
[[task]]
name = "circle"
t_end = 10.0
transient = 4.0
reference = { kind = "circle", radius = 3.0, speed = 0.2 }
[[condition]]
name = "ideal"
[[condition]]
name = "sampled"
"controller.rate" = 20.0
[[controller]]
name = "PD"
controller = { kind = "pd" }
[[controller]]
name = "PID"
controller = { kind = "pid" }
[[controller]]
name = "PD-huge"
controller = { kind = "pd", kp = 1.0e6, kd = 2.0e3 }
"""
N_TINY = 3 * 2 * 2 * 2

#: Longer runs (killable part-way): 2 controllers x 2 tasks x 6 seeds, 15000 steps each.
KILL = TINY.replace("dt = 0.01", "dt = 0.002").replace("n = 2", "n = 6").replace(
    "t_end = 8.0", "t_end = 30.0").replace("t_end = 10.0", "t_end = 30.0")
KILL_ARGS = ("--conditions", "ideal", "--controllers", "PD,PID", "--batch", "1", "--workers", "1", "-q")
N_KILL = 2 * 2 * 6


def _response(t: float, zeta: float) -> float:
    """e(t)/e0 of e'' + 2 zeta e' + e = 0, e(0) = 1, e'(0) = 0 (omega_n = 1)."""
    if zeta < 1.0:
        wd = math.sqrt(1.0 - zeta * zeta)
        return math.exp(-zeta * t) * (math.cos(wd * t) + zeta / wd * math.sin(wd * t))
    if zeta == 1.0:
        return math.exp(-t) * (1.0 + t)
    s = math.sqrt(zeta * zeta - 1.0)
    l1, l2 = -zeta + s, -zeta - s
    return (l2 * math.exp(l1 * t) - l1 * math.exp(l2 * t)) / (l2 - l1)


def _itae(zeta: float, horizon: float) -> float:
    """∫_0^T t |e(t)| dt / e0 for omega_n = 1 (scipy quadrature)."""
    return quad(lambda t: t * abs(_response(t, zeta)), 0.0, horizon, limit=400)[0]


def _one_line_error(capsys, *fragments):
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    for f in fragments:
        assert f in err, err
    return err


# ---------------------------------------------------------------------------------------------
# Tuning


def test_tune_finds_the_itae_optimal_damping(tmp_path):
    """J = 2 ITAE / T² (no effort, no saturation term) of every axis and seed is e0_i/kp times the
    same function of zeta = kd / (2 sqrt(kp)): the optimal kd is 2 zeta* with zeta* the ITAE-optimal
    damping of the initial-condition response (0.752 for T = 20 s, computed here by quadrature)."""
    suite = tmp_path / "hold.toml"
    suite.write_text(HOLD, encoding="utf-8")
    out = tmp_path / "tuned"
    run_tune(suite, out, controller="pd", params=["kd"], budget=20, quiet=True)

    zeta = minimize_scalar(lambda z: _itae(z, 20.0), bounds=(0.3, 1.5), method="bounded",
                           options={"xatol": 1e-8}).x
    assert zeta == pytest.approx(0.7524, abs=1e-3)
    s = json.loads((out / "tuning.json").read_text())
    assert s["params"]["kd"] == pytest.approx(2.0 * zeta, rel=0.01)
    assert s["cost_tuned"] <= s["cost_default"]
    # the cost ratio default (zeta = 1) / tuned is the ratio of the ITAE integrals
    assert s["cost_default"] / s["cost_tuned"] == pytest.approx(_itae(1.0, 20.0) / _itae(zeta, 20.0), rel=0.01)
    # held-out seeds (other initial offsets): the optimum does not depend on e0, so it is better there too
    assert s["validation_seeds"] == [2, 4]
    assert s["validation_cost_tuned"] < s["validation_cost_default"]

    best = tomllib.loads((out / "best.toml").read_text())
    assert best["controller"]["kind"] == "pd"
    assert best["controller"]["kd"] == pytest.approx([s["params"]["kd"]] * 3)
    history = read_csv(out / "history.csv")
    assert len(history) == 20 and history[0]["kd"] == pytest.approx(2.0)
    assert np.all(np.diff([h["best_cost"] for h in history]) <= 0)
    assert min(h["cost"] for h in history) == pytest.approx(s["cost_tuned"])
    assert (out / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    val = read_csv(out / "validation.csv")
    assert {r["set"] for r in val} == {"training", "held-out"}


# ---------------------------------------------------------------------------------------------
# The benchmark


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny suite benchmarked once: (suite file, output directory)."""
    d = tmp_path_factory.mktemp("bench")
    path = d / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    out = d / "out"
    assert main(["bench", str(path), "--out", str(out), "-q"]) == 0
    return path, out


def _k1(row: dict, tag: str, weight: float) -> float:
    """K1 of one run from the per-axis RMS errors of runs.csv."""
    rx, ry, rpsi = (float(row[f"rms_error_after_{tag}_{a}"]) for a in ("x", "y", "psi"))
    return math.sqrt(rx * rx + ry * ry + (weight * rpsi) ** 2)


def test_leaderboard_agrees_with_the_metrics(tiny):
    path, out = tiny
    _, runs = read_runs(out / "runs.csv")
    assert len(runs) == N_TINY
    cells = read_csv(out / "leaderboard" / "leaderboard.csv")
    assert len(cells) == 3 * 2 * 2
    weight = 0.5 * 1.255            # ℓ = L/2 of Cybership II (L = 1.255 m, Skjetne et al. 2004)
    transient = {"hold": "3s", "circle": "4s"}
    for c in cells:
        rows = [r for r in runs if r["variant"].startswith(f"{c['controller']}/{c['condition']}/{c['task']}/")]
        assert len(rows) == c["seeds"] == 2
        if c["controller"] == "PD-huge":
            assert all(r["status"] == "diverged" for r in rows) and c["failed_seeds"] == 2
            assert math.isnan(c["rms_error"])
            continue
        assert all(r["status"] == "ok" for r in rows) and c["failed_seeds"] == 0
        k1 = np.mean([_k1(r, transient[c["task"]], weight) for r in rows])
        assert c["rms_error"] == pytest.approx(k1, rel=1e-12)
    # ranks within each (condition, task): by the primary metric, the diverging controller last
    for cond in ("ideal", "sampled"):
        for task in ("hold", "circle"):
            group = [c for c in cells if c["condition"] == cond and c["task"] == task]
            ok = sorted((c for c in group if not c["failed_seeds"]), key=lambda c: c["rms_error"])
            assert [c["rank"] for c in ok] == [1.0, 2.0]
            best = ok[0]["rms_error"]
            assert [c["score"] for c in ok] == pytest.approx([100.0, 100.0 * best / ok[1]["rms_error"]])
            huge = next(c for c in group if c["controller"] == "PD-huge")
            assert huge["rank"] == 3.0 and huge["score"] == 0.0
    # standings: rank sum and mean score over the cells, the diverging controller last
    standings = [s for s in read_csv(out / "leaderboard" / "standings.csv") if s["scope"] == "all"]
    assert [s["place"] for s in standings] == [1.0, 2.0, 3.0]
    assert standings[-1]["controller"] == "PD-huge" and standings[-1]["failed_cells"] == 4
    for s in standings:
        mine = [c for c in cells if c["controller"] == s["controller"]]
        assert s["rank_sum"] == pytest.approx(sum(c["rank"] for c in mine))
        assert s["score"] == pytest.approx(np.mean([c["score"] for c in mine]))
    assert [s["rank_sum"] for s in standings] == sorted(s["rank_sum"] for s in standings)
    md = (out / "leaderboard" / "leaderboard.md").read_text()
    assert "| 3 | PD-huge |" in md and "failed (2/2)" in md


@pytest.fixture
def user_file(tmp_path, monkeypatch):
    """A copy of examples/custom_controller.py, its registration undone afterwards (other tests list
    the registered kinds)."""
    from usvtrack.control import CONTROLLERS

    monkeypatch.setattr(CONTROLLERS, "_classes", dict(CONTROLLERS._classes))
    mine = tmp_path / "my_controller.py"
    shutil.copy(EXAMPLE, mine)
    return mine


def test_user_class_from_a_file(tiny, user_file, tmp_path, capsys):
    path, _ = tiny
    mine = user_file
    out = tmp_path / "user"
    rc = main(["bench", str(path), "--out", str(out), "--tasks", "hold", "--conditions", "ideal",
               "--controllers", f"PD,{mine}:ExampleBackstepping", "-q"])
    assert rc == 0, capsys.readouterr().err
    cells = read_csv(out / "leaderboard" / "leaderboard.csv")
    assert {c["controller"] for c in cells} == {"PD", "example_backstepping"}
    user = next(c for c in cells if c["controller"] == "example_backstepping")
    assert user["failed_seeds"] == 0 and 0.0 < user["rms_error"] < 0.5 and user["rank"] in (1.0, 2.0)
    suite = tomllib.loads((out / "suite.toml").read_text())
    assert suite["name"] == "tiny"


def test_a_user_file_loaded_by_bench_still_runs_as_a_script(tmp_path):
    """A user file imported by ``bench`` and then run as a script, and the other way round: Numba's
    disk cache of the file's law must not carry the module name of one into the other (it raised
    ``ModuleNotFoundError: usvtrack_user_...``)."""
    mine = tmp_path / "my_controller.py"
    shutil.copy(EXAMPLE, mine)
    via_bench = ("import sys; from pathlib import Path; import usvtrack as ut; "
                 "from usvtrack.bench.suite import load_class; "
                 "load_class(sys.argv[1] + ':ExampleBackstepping'); "
                 "sc = ut.load_scenario({'reference': {'kind': 'ellipse'}, "
                 "'controller': {'kind': 'example_backstepping'}, "
                 "'observer': {'kind': 'ptc_smo'}, 'simulation': {'t_end': 0.01, 'dt': 1e-4}}); "
                 "print(ut.simulate(sc).status)")
    for command in ([sys.executable, "-c", via_bench, str(mine)], [sys.executable, str(mine)],
                    [sys.executable, "-c", via_bench, str(mine)]):
        done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert done.returncode == 0, done.stderr[-2000:]
        assert done.stdout.startswith("ok"), done.stdout


def test_same_results_with_one_worker_and_dask(tiny, tmp_path):
    """The store and the leaderboard do not depend on the threads or on Dask (in-process cluster)."""
    distributed = pytest.importorskip("distributed")
    path, out = tiny
    expected = store_records(out)
    one = tmp_path / "one"
    assert main(["bench", str(path), "--out", str(one), "--workers", "1", "--batch", "3", "-q"]) == 0
    assert store_records(one) == expected
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        dask = tmp_path / "dask"
        assert main(["bench", str(path), "--out", str(dask), "--scheduler", cluster.scheduler_address, "-q"]) == 0
    assert store_records(dask) == expected
    for d in (one, dask):
        assert read_csv(d / "leaderboard" / "leaderboard.csv") == read_csv(out / "leaderboard" / "leaderboard.csv")


def test_bench_tune_same_budget_then_rank(tiny, tmp_path):
    """``--tune N``: every controller tuned with N evaluations per condition, the tuned gains used in
    the runs and shown; a rerun reuses the tunings and the store."""
    path, _ = tiny
    out = tmp_path / "tuned"
    args = ["bench", str(path), "--out", str(out), "--tasks", "hold", "--conditions", "ideal",
            "--controllers", "PD,PID", "--seeds", "1", "--tune", "8", "-q"]
    assert main(args) == 0
    summaries = {n: json.loads((out / "tune" / n / "ideal" / "tuning.json").read_text()) for n in ("PD", "PID")}
    for s in summaries.values():
        assert s["evaluations"] == 8 and s["cost_tuned"] <= s["cost_default"]
    cells = {c["controller"]: c for c in read_csv(out / "leaderboard" / "leaderboard.csv")}
    for name, s in summaries.items():             # the benchmark ran the tuned gains (seed 0 = the training seed)
        assert cells[name]["cost"] == pytest.approx(s["cost_tuned"], rel=1e-9)
    assert "Tuned parameters" in (out / "leaderboard" / "leaderboard.md").read_text()
    stamp = (out / "tune" / "PD" / "ideal" / "tuning.json").stat().st_mtime_ns
    assert main(args) == 0
    assert (out / "tune" / "PD" / "ideal" / "tuning.json").stat().st_mtime_ns == stamp


def test_bench_and_tune_leave_the_loop_to_the_policy(tiny, tmp_path, monkeypatch):
    """No loop is forced (issue #12: the fastest path without being asked): bench's batches take
    the policy's "auto", and a tuning weighs a compile of the specialised loop against all of its
    evaluations (``repeats``: the batches like this one still to come), validation against one."""
    import usvtrack.sim.batch as batch
    from usvtrack.sim import special
    from usvtrack.sim.simulate import prepare

    calls, original = [], batch._kernel
    monkeypatch.setattr(batch, "_kernel", lambda group, loop, repeats=1: calls.append((loop, repeats))
                        or original(group, loop, repeats))
    assert main(["bench", str(tiny[0]), "--out", str(tmp_path / "o"), "--tasks", "hold", "--conditions", "ideal",
                 "--controllers", "PD", "--seeds", "1", "-q"]) == 0
    assert calls and set(calls) == {(None, 1)}

    calls.clear()
    suite = tmp_path / "hold.toml"
    suite.write_text(HOLD, encoding="utf-8")
    run_tune(suite, tmp_path / "tuned", controller="pd", params=["kd"], budget=6, quiet=True)
    assert set(calls) == {(None, 6), (None, 1)}      # one candidate per batch (Brent); validation once
    assert calls.count((None, 1)) == 1

    steps = []                                # lanes compiled by an earlier test would take this group
    monkeypatch.setattr(special, "use_lanes", lambda loop, p, steps=0: False)
    monkeypatch.setattr(special, "use_specialised", lambda loop, p, n, *_: steps.append(n) or False)
    run = {"reference": {"kind": "line"}, "controller": {"kind": "pd"}, "simulation": {"t_end": 0.1, "dt": 1e-3}}
    group = [prepare(load_scenario(run)), prepare(load_scenario(run))]
    original(group, None, 5)
    assert steps == [5 * 2 * group[0].n_steps]


def _bench_command(path: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "usvtrack", "bench", str(path), "--out", str(out), *KILL_ARGS]


@pytest.mark.skipif(os.name != "posix", reason="needs POSIX signals")
def test_sigkill_then_resume(tmp_path):
    path = tmp_path / "kill.toml"
    path.write_text(KILL, encoding="utf-8")
    ref = tmp_path / "reference"
    assert main(["bench", str(path), "--out", str(ref), *KILL_ARGS]) == 0
    expected = store_records(ref)
    assert len(expected) == N_KILL

    out = tmp_path / "killed"
    proc = subprocess.Popen(_bench_command(path, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        wait_for_rows(proc, out / "runs.sqlite", 3, N_KILL, 180.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    partial = store_records(out)
    assert 0 < len(partial) < N_KILL
    assert {i: expected[i] for i in partial} == partial
    assert not (out / "leaderboard").exists()

    done = subprocess.run(_bench_command(path, out), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert store_records(out) == expected               # every run once, values of the uninterrupted run
    assert read_csv(out / "leaderboard" / "leaderboard.csv") == read_csv(ref / "leaderboard" / "leaderboard.csv")


# ---------------------------------------------------------------------------------------------
# One-line errors, nothing written

BAD_SUITES = [
    ("colour = 1\n" + TINY, "colour"),
    (TINY.replace('t_end = 8.0\ntransient = 3.0', 't_end = 8.0\ntransient = 9.0'), "task[0].transient"),
    (TINY.replace("t_end = 8.0\n", ""), "task[0].t_end"),
    (TINY.replace('name = "circle"', 'name = "hold"'), "task[1].name"),
    (TINY.replace('primary = "rms_error"', 'primary = "rms"'), "ranking.primary"),
    (TINY.replace('"controller.rate" = 20.0', 'kontroller = 1'), "condition[1].kontroller"),
    (TINY.replace('controller = { kind = "pid" }', 'controller = { kind = "pidd" }'), "controller[1].controller.kind = 'pidd'"),
    (TINY.replace("n = 2", "n = 0"), "seeds.n"),
    (TINY.replace("kp = 1.0e6", "kp = -1.0"), "controller[2].controller.kp = -1.0"),
    (TINY.replace("kp = 1.0e6", "kx = 1.0"), "controller[2].controller.kx"),
]


@pytest.mark.parametrize("text, field", BAD_SUITES)
def test_bad_suite_one_line_nothing_written(text, field, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["bench", str(path), "--out", str(out), "-q"]) == 2
    _one_line_error(capsys, field)
    assert not out.exists()


BAD_TUNE = [
    (["--params", "kq"], ["kq", "kp"]),
    (["--params", "kp,kp"], ["kp", "twice"]),
    (["--params", "kp[3]"], ["kp[3]", "out of range"]),
    (["--params", "kp", "--bounds", "kp=5:1"], ["--bounds", "kp=5:1", "low < high"]),
    (["--params", "kp", "--bounds", "kp=-1:2"], ["--bounds", "kp=-1:2", "low > 0"]),
    (["--params", "kp", "--bounds", "kp=a:2"], ["--bounds", "kp=a:2", "numbers"]),
    (["--params", "kp", "--bounds", "kd=1:2"], ["--bounds", "kd", "tuned: kp"]),
    (["--params", "kp", "--bounds", "kp=1:2:cubic"], ["--bounds", "cubic", "log or lin"]),
    (["--tasks", "holdd"], ["--tasks", "holdd", "hold"]),
]


@pytest.mark.parametrize("args, fragments", BAD_TUNE)
def test_bad_params_and_bounds_one_line_nothing_written(args, fragments, tmp_path, capsys):
    path = tmp_path / "hold.toml"
    path.write_text(HOLD, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["tune", str(path), "--controller", "pd", "--out", str(out), "--budget", "3", "-q", *args]) == 2
    _one_line_error(capsys, *fragments)
    assert not out.exists()


def test_bad_bench_selection(tiny, user_file, tmp_path, capsys):
    path, _ = tiny
    for args, fragment in ((["--conditions", "seaa"], "seaa"), (["--controllers", "nope"], "nope"),
                           (["--controllers", f"{user_file}:Nope"], "Nope")):
        out = tmp_path / "out"
        assert main(["bench", str(path), "--out", str(out), "-q", *args]) == 2
        _one_line_error(capsys, fragment)
        assert not out.exists()


# ---------------------------------------------------------------------------------------------
# The HTML leaderboard in a real browser


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium (/usr/bin/chromium)")
def test_leaderboard_html_in_headless_chromium(tiny, tmp_path):
    from PIL import Image

    html = tiny[1] / "leaderboard" / "leaderboard.html"
    # offline: no http(s) resources, figures inlined
    text = html.read_text()
    assert "http://" not in text and "https://" not in text
    flags = ["--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}"]
    shot = tmp_path / "out.png"
    subprocess.run([str(CHROMIUM), *flags, f"--screenshot={shot}", "--window-size=1200,2000", html.as_uri()],
                   capture_output=True, timeout=120, check=True)
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (2000, 1200, 3)
    non_white = np.mean(np.any(img < 245, axis=2))
    assert 0.03 < non_white < 0.9
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50            # text, tables and coloured figures
    dom = subprocess.run([str(CHROMIUM), *flags, "--dump-dom", html.as_uri()], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert dom.count("<table") == 1 + 1 + 2                     # leaderboard, tasks, one per condition
    figures = dom.count('<img src="data:image/png;base64,')
    assert figures == 2 + 2 + 6                                 # heat maps, paths per task, bars
    for name in ("PD-huge", "PID", "circle", "sampled"):
        assert name in dom


# ---------------------------------------------------------------------------------------------
# The benchmark's references (docs/benchmark.md T1-T10)

REFERENCE_TASKS = {
    "circle": {"kind": "circle", "radius": 3.0, "speed": 0.2, "start": [1.0, -2.0, 0.5]},
    "circle_port": {"kind": "circle", "radius": 2.0, "speed": 0.3, "turn": "port"},
    "lemniscate": {"kind": "lemniscate", "amplitude": 3.0, "period": 140.0},
    "box": {"kind": "waypoints", "points": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.5, 0.3], [0.0, 0.5, 0.0]],
            "move": [20.0, 30.0, 20.0], "hold": 5.0},
    "zigzag": {"kind": "zigzag", "speed": 0.2, "amplitude": 0.349066, "leg": 30.0, "turn": 15.0, "course": 0.4},
    "line": {"kind": "line", "heading_form": "tangent", "time_scale": 2.0},
    "ellipse": {"kind": "ellipse", "heading_form": "tangent", "time_scale": 0.4},
    "wave": {"kind": "wave", "heading_form": "tangent", "time_scale": 0.3},
}


def _reference(table):
    from usvtrack.scenario import Scenario

    return Scenario.from_dict({"reference": table, "controller": {"kind": "pd"}}).reference


@pytest.mark.parametrize("name", list(REFERENCE_TASKS))
def test_reference_derivatives_and_tangent_heading(name):
    """eta_d_dot and eta_d_ddot against central differences (h = 1e-4 s); a heading along the path
    is the direction of the velocity (T3), continuous."""
    ref = _reference(REFERENCE_TASKS[name])
    t = np.linspace(0.5, 139.5, 2000)
    h = 1e-4
    eta, deta, ddeta = (np.asarray(a) for a in ref.evaluate(t))
    ep, dp, _ = (np.asarray(a) for a in ref.evaluate(t + h))
    em, dm, _ = (np.asarray(a) for a in ref.evaluate(t - h))
    assert np.allclose(deta, (ep - em) / (2 * h), rtol=1e-6, atol=1e-7)
    assert np.allclose(ddeta, (dp - dm) / (2 * h), rtol=1e-5, atol=1e-6)
    if name != "box":
        along = np.arctan2(deta[:, 1], deta[:, 0])
        assert np.allclose(np.angle(np.exp(1j * (eta[:, 2] - along))), 0.0, atol=1e-9)
        assert np.max(np.abs(np.diff(eta[:, 2]))) < 0.05          # no wrapping jumps


def test_reference_shapes():
    """Circle (T6): on the circle, at speed U, from the start pose; lemniscate (T7): |x| <= A,
    |y| <= A/2; box (T8): every set point held; zigzag (T9): speed U, legs at course +- a."""
    t = np.linspace(0.0, 120.0, 4001)
    eta, deta, _ = (np.asarray(a) for a in _reference(REFERENCE_TASKS["circle"]).evaluate(t))
    assert np.allclose(eta[0], [1.0, -2.0, 0.5], atol=1e-12)
    centre = np.array([1.0, -2.0]) - 3.0 * np.array([math.cos(0.5 - math.pi / 2), math.sin(0.5 - math.pi / 2)])
    assert np.allclose(np.hypot(*(eta[:, :2] - centre).T), 3.0, atol=1e-12)
    assert np.allclose(np.hypot(deta[:, 0], deta[:, 1]), 0.2, atol=1e-12)
    assert np.allclose(deta[:, 2], 0.2 / 3.0, atol=1e-12)                  # starboard: psi increases
    eta, deta, _ = (np.asarray(a) for a in _reference(REFERENCE_TASKS["circle_port"]).evaluate(t))
    assert np.allclose(deta[:, 2], -0.3 / 2.0, atol=1e-12)
    eta, _, _ = (np.asarray(a) for a in _reference(REFERENCE_TASKS["lemniscate"]).evaluate(t))
    assert np.max(np.abs(eta[:, 0])) <= 3.0 + 1e-12 and np.max(np.abs(eta[:, 1])) <= 1.5 + 1e-12
    assert np.max(np.abs(eta[:, 1])) == pytest.approx(1.5, rel=1e-3)
    box = _reference(REFERENCE_TASKS["box"])
    holds = [(0.0, 5.0), (25.0, 30.0), (60.0, 65.0), (85.0, 90.0)]
    for (a, b), p in zip(holds, REFERENCE_TASKS["box"]["points"]):
        eta, deta, _ = (np.asarray(x) for x in box.evaluate(np.linspace(a, b, 11)))
        assert np.allclose(eta, p, atol=1e-12) and np.allclose(deta, 0.0, atol=1e-12)
    z = REFERENCE_TASKS["zigzag"]
    eta, deta, _ = (np.asarray(x) for x in _reference(z).evaluate(np.array([5.0, 30.0, 60.0, 90.0])))
    assert np.allclose(np.hypot(deta[:, 0], deta[:, 1]), 0.2, atol=1e-12)      # on the legs
    course = z["course"]
    assert np.allclose(eta[:, 2] - course, [0.349066, -0.349066, 0.349066, -0.349066], atol=1e-9)
