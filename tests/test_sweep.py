"""``usvtrack sweep``: sweep files, enumeration, reproducible samples, exports, error records,
bad sweep files and the refusal to mix results of different sweeps.

Simulations are kept short (t_end of a few tenths of a second); the numba kernels are loaded
from the on-disk cache once per process.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usvtrack.cli import main
from sweep_helpers import comparable, read_csv, store_rows  # noqa: E402
from usvtrack.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper"

#: Columns that depend on the machine's speed, not on the simulation.
FIXED = ("index", "sample", "variant", "grid", "status", "message", "wall_time_s")

SEED = 20240611
LOW = [-3.0, -2.0, -1.0]
HIGH = [3.0, 2.0, 1.0]


# ---------------------------------------------------------------------------------------------
# helpers


def short_base(directory: Path, t_end: float = 0.3) -> Path:
    """fig7a_ptc.toml (ellipse, tv2, PTC-FTTCS + PTC-SMO, dt = 1e-4) with a short t_end, written
    to ``directory/base/fig7a_short.toml``."""
    text = (PAPER / "fig7a_ptc.toml").read_text(encoding="utf-8")
    assert "t_end = 100.0" in text
    path = directory / "base" / "fig7a_short.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("t_end = 100.0", f"t_end = {t_end!r}"), encoding="utf-8")
    return path


def issue_sweep(n: int = 3, seed: int = SEED, base: str = "base/fig7a_short.toml", extra: str = "") -> str:
    """The form of the issue's example: base file + seed + n + uniform initial.eta + a Td2 grid
    + PTC-FTTCS and ISMC variants."""
    return f"""\
# the issue's example, shortened
base = "{base}"
seed = {seed}
n = {n}
{extra}
[sample."initial.eta"]
kind = "uniform"
low = {LOW}
high = {HIGH}

[grid]
"controller.Td2" = [0.05, 0.1]

[[variant]]
name = "PTC-FTTCS"
controller = {{ kind = "ptc_fttcs" }}
observer = {{ kind = "ptc_smo" }}

[[variant]]
name = "ISMC"
controller = {{ kind = "ismc" }}
observer = {{ kind = "none" }}
"""


def write_sweep(directory: Path, text: str, name: str = "sweep.toml") -> Path:
    path = directory / name
    path.write_text(text, encoding="utf-8")
    return path


def sweep(path: Path, out: Path, *args: str) -> int:
    return main(["sweep", str(path), "--out", str(out), "-q", *args])








def expected_eta(seed: int, i: int) -> list[float]:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
    return rng.uniform(LOW, HIGH).tolist()


@pytest.fixture(scope="module")
def issue_run(tmp_path_factory):
    """The issue's example (n = 3) run once with --workers 1 and the default batch size."""
    d = tmp_path_factory.mktemp("issue")
    short_base(d)
    path = write_sweep(d, issue_sweep(n=3))
    out = d / "out"
    assert sweep(path, out, "--workers", "1") == 0
    return d, path, out


# ---------------------------------------------------------------------------------------------
# enumeration and reproducible samples


def test_issue_example_run_count_and_order(issue_run):
    _, path, out = issue_run
    n = 3
    spec = load_sweep(path)
    # PTC-FTTCS: two Td2 values per sample; ISMC has no Td2, so its grid axis collapses
    assert len(spec.runs) == n * 2 + n * 1
    expected = []
    for i in range(n):
        expected += [(i, "PTC-FTTCS", 0, 0.05), (i, "PTC-FTTCS", 1, 0.1), (i, "ISMC", 0, None)]
    got = [(r.sample, r.variant, r.grid, r.values.get("controller.Td2")) for r in spec.runs]
    assert got == expected
    assert [r.index for r in spec.runs] == list(range(len(expected)))
    for r in spec.runs:
        if r.variant == "ISMC":
            assert "controller.Td2" not in r.values
        # the scenario of every run is valid and carries the run's values
        sc = spec.scenario(r)
        assert list(sc.initial.eta) == pytest.approx(r.values["initial.eta"], abs=0, rel=0)

    _, rows = read_csv(out / "runs.csv")
    assert len(rows) == len(expected)
    assert [(int(r["sample"]), r["variant"], int(r["grid"])) for r in rows] == [e[:3] for e in expected]
    assert [r["controller.Td2"] for r in rows] == ["0.05", "0.1", ""] * n
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows]


def test_samples_reproducible_from_seed_and_index(issue_run):
    _, path, out = issue_run
    spec = load_sweep(path)
    for r in spec.runs:
        assert r.values["initial.eta"] == expected_eta(SEED, r.sample)
    for i in range(spec.n):
        assert spec.sample_values(i) == {"initial.eta": expected_eta(SEED, i)}
    # the values in runs.csv are the exact draws (shared by every variant and grid point)
    _, rows = read_csv(out / "runs.csv")
    for row in rows:
        eta = [float(row[f"initial.eta[{j}]"]) for j in range(3)]
        assert eta == expected_eta(SEED, int(row["sample"]))
    # a different seed draws different values
    other = load_sweep(write_sweep(path.parent, issue_sweep(n=3, seed=SEED + 1), "other_seed.toml"))
    assert other.sample_values(0) != spec.sample_values(0)


def test_changing_n_only_appends_runs(tmp_path):
    short_base(tmp_path)
    small = load_sweep(write_sweep(tmp_path, issue_sweep(n=3), "n3.toml"))
    big = load_sweep(write_sweep(tmp_path, issue_sweep(n=5), "n5.toml"))
    assert len(small.runs) == 9 and len(big.runs) == 15
    key = lambda r: (r.index, r.sample, r.variant, r.grid, r.values)  # noqa: E731
    assert [key(r) for r in big.runs[:len(small.runs)]] == [key(r) for r in small.runs]
    for i in range(3):
        assert big.sample_values(i) == small.sample_values(i)
    assert [r.sample for r in big.runs[9:]] == [3, 3, 3, 4, 4, 4]
    # the dictionary form gives the same runs as the file
    data = {"base": str(tmp_path / "base" / "fig7a_short.toml"), "seed": SEED, "n": 3,
            "sample": {"initial.eta": {"kind": "uniform", "low": LOW, "high": HIGH}},
            "grid": {"controller.Td2": [0.05, 0.1]},
            "variant": [{"name": "PTC-FTTCS", "controller": {"kind": "ptc_fttcs"}, "observer": {"kind": "ptc_smo"}},
                        {"name": "ISMC", "controller": {"kind": "ismc"}, "observer": {"kind": "none"}}]}
    from_dict = load_sweep(data)
    assert [key(r) for r in from_dict.runs] == [key(r) for r in small.runs]
    assert from_dict.fingerprint() == small.fingerprint()
    assert big.fingerprint() != small.fingerprint()


# ---------------------------------------------------------------------------------------------
# results do not depend on how the work is split


def test_same_results_with_workers_and_batch_size(issue_run, tmp_path):
    _, path, out = issue_run
    reference = comparable(out / "runs.csv")
    for args in (["--workers", "2"], ["--workers", "1", "--batch", "1"], ["--workers", "2", "--batch", "2"]):
        other = tmp_path / ("out" + "_".join(a.strip("-") for a in args))
        assert sweep(path, other, *args) == 0
        assert comparable(other / "runs.csv") == reference, args


def test_auto_weighs_a_compile_against_the_sweeps_work_not_one_batchs(tmp_path, monkeypatch):
    """Batches last seconds (runner.BATCH_SECONDS), so "auto" is told the work of the batches like
    each one that the sweep still runs: a long sweep compiles the faster loops a batch alone
    would not pay for."""
    from usvtrack.sim import special

    asked = []
    monkeypatch.setattr(special, "use_lanes", lambda loop, p, steps=0: asked.append(steps) and False)
    monkeypatch.setattr(special, "use_specialised", lambda loop, p, steps, function="run": False)
    short_base(tmp_path, t_end=0.01)
    path = write_sweep(tmp_path, issue_sweep(n=4))     # 8 PTC-FTTCS runs and 4 ISMC runs
    assert sweep(path, tmp_path / "out", "--workers", "1", "--batch", "2") == 0
    one = asked[-1]                                     # the last batch: two runs, nothing after
    assert len(asked) == 6 and one > 0
    assert asked[0] == 3 * one and asked == sorted(asked, reverse=True)    # 12 / 2 variants / 2


# ---------------------------------------------------------------------------------------------
# exports


def _same_cell(text: str, value) -> bool:
    """A runs.csv cell against the corresponding runs.parquet value."""
    if value is None:
        return text == ""
    if isinstance(value, bool):
        return text == str(value)
    if isinstance(value, int):
        return int(text) == value
    if isinstance(value, float):
        if math.isnan(value):
            return text.lower() == "nan"
        return float(text) == value
    return text == str(value)


def test_csv_and_parquet_exist_agree_and_have_the_columns(issue_run):
    pq = pytest.importorskip("pyarrow.parquet")
    _, path, out = issue_run
    n_runs = len(load_sweep(path).runs)
    header, rows = read_csv(out / "runs.csv")
    table = pq.read_table(out / "runs.parquet")
    assert table.column_names == header
    assert table.num_rows == len(rows) == n_runs

    assert tuple(header[:len(FIXED)]) == FIXED
    values = ["initial.eta[0]", "initial.eta[1]", "initial.eta[2]", "controller.Td2"]
    assert header[len(FIXED):len(FIXED) + len(values)] == values
    for metric in ("settling_time_0.01", "settling_time_0.1", "final_error_x", "steps", "steps_per_second",
                   "observer_settling_time_0.1", "control_effort"):
        assert metric in header, metric
    assert "wall_time_s" not in header[len(FIXED):]

    indices = [int(r["index"]) for r in rows]
    assert sorted(indices) == list(range(n_runs)) and len(set(indices)) == n_runs
    assert table.column("index").to_pylist() == indices

    data = table.to_pylist()
    for row, prow in zip(rows, data):
        for col in header:
            assert _same_cell(row[col], prow[col]), (row["index"], col, row[col], prow[col])
    # ISMC has no observer: its observer metrics are empty, the PTC ones are numbers
    for prow in data:
        if prow["variant"] == "ISMC":
            assert prow["controller.Td2"] is None
            assert prow["observer_settling_time_0.1"] is None
        else:
            assert prow["controller.Td2"] in (0.05, 0.1)
        assert prow["steps"] == 3000


# ---------------------------------------------------------------------------------------------
# invalid samples are recorded, not fatal

INVALID_SAMPLE = """\
name = "bad_td2"
seed = 5
n = {n}

[base]
reference = {{ kind = "ellipse" }}
disturbance = {{ kind = "tv2" }}
controller = {{ kind = "ptc_fttcs" }}
observer = {{ kind = "ptc_smo" }}
simulation = {{ t_end = 0.2, dt = 1e-4 }}

[sample."controller.Td2"]
{dist}

[[variant]]
name = "PTC-FTTCS"

[[variant]]
name = "ISMC"
controller = {{ kind = "ismc" }}
observer = {{ kind = "none" }}
"""


def _check_error_records(path: Path, out: Path):
    spec = load_sweep(path)
    _, rows = read_csv(out / "runs.csv")
    assert len(rows) == len(spec.runs)
    n_error = 0
    for run, row in zip(spec.runs, rows):
        assert int(row["index"]) == run.index
        if run.variant == "ISMC":  # Td2 does not apply to ISMC: always ok
            assert row["controller.Td2"] == ""
            assert row["status"] == "ok", row["message"]
            continue
        td2 = run.values["controller.Td2"]
        assert float(row["controller.Td2"]) == td2
        if td2 > 0:
            assert row["status"] == "ok", row["message"]
            assert row["message"] == ""
            assert row["settling_time_0.1"] != ""
        else:
            n_error += 1
            assert row["status"] == "error"
            assert "controller.Td2" in row["message"]
            assert row["steps"] == ""
    assert 0 < n_error < len(spec.runs) / 2, "the test needs both valid and invalid samples"


def test_invalid_sampled_value_is_an_error_record(tmp_path, capsys):
    dist = 'kind = "choice"\nvalues = [0.05, -0.02, 0.1, 0.0]'
    path = write_sweep(tmp_path, INVALID_SAMPLE.format(n=8, dist=dist))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    summary = capsys.readouterr().out
    _check_error_records(path, out)
    n_err = sum(r["status"] == "error" for r in read_csv(out / "runs.csv")[1])
    assert f"{n_err} error" in summary
    # the store agrees with the export
    statuses = [row[4] for row in store_rows(out)]
    assert statuses == [r["status"] for r in read_csv(out / "runs.csv")[1]]


def test_invalid_sampled_value_from_a_scalar_normal_axis(tmp_path):
    dist = 'kind = "normal"\nmean = 0.0\nstd = 0.05'
    path = write_sweep(tmp_path, INVALID_SAMPLE.format(n=8, dist=dist))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "-q"]) == 0
    _check_error_records(path, out)


def test_scalar_uniform_sample_draws_a_float(tmp_path):
    short_base(tmp_path)
    text = """base = "base/fig7a_short.toml"\nseed = 1\nn = 2\n
[sample."controller.Td2"]\nkind = "uniform"\nlow = 0.05\nhigh = 0.2\n"""
    spec = load_sweep(write_sweep(tmp_path, text))
    for i in range(2):
        rng = np.random.default_rng(np.random.SeedSequence(1, spawn_key=(i,)))
        assert spec.sample_values(i) == {"controller.Td2": float(rng.uniform(0.05, 0.2))}


# ---------------------------------------------------------------------------------------------
# bad sweep files: exit 2, one line, no traceback, nothing written

BASE_LINE = 'base = "base/fig7a_short.toml"\n'
ETA = '[sample."initial.eta"]\nkind = "uniform"\nlow = [0.0, 0.0, 0.0]\nhigh = [1.0, 1.0, 1.0]\n'
BAD = {
    "unknown_grid_path": (BASE_LINE + '[grid]\n"controller.Tdd2" = [1]\n', ["controller.Tdd2"]),
    "unknown_sample_path": (BASE_LINE + 'n = 2\n[sample."initial.etta"]\nkind = "choice"\nvalues = [1]\n',
                            ["initial.etta"]),
    "empty_grid_axis": (BASE_LINE + '[grid]\n"controller.Td2" = []\n', ["controller.Td2"]),
    "negative_n": (BASE_LINE + "n = -3\n" + ETA, ["n = -3"]),
    "zero_n": (BASE_LINE + "n = 0\n" + ETA, ["n = 0"]),
    "float_n": (BASE_LINE + "n = 2.5\n" + ETA, ["n = 2.5"]),
    "missing_n_with_samples": (BASE_LINE + ETA, ["n = None", "required"]),
    "unknown_distribution_kind": (BASE_LINE + 'n = 2\n[sample."controller.Td2"]\nkind = "gaussian"\n'
                                  "mean = 0.1\nstd = 0.01\n", ["gaussian"]),
    "low_greater_than_high": (BASE_LINE + 'n = 2\n[sample."initial.eta"]\nkind = "uniform"\n'
                              "low = [0.0, 0.0, 0.0]\nhigh = [1.0, -1.0, 1.0]\n", ["high"]),
    "shape_mismatch": (BASE_LINE + 'n = 2\n[sample."initial.eta"]\nkind = "uniform"\n'
                       "low = [0.0, 0.0, 0.0]\nhigh = [1.0, 1.0]\n", ["initial.eta"]),
    "missing_base_file": ('base = "base/no_such_file.toml"\n', ["no_such_file.toml"]),
    "missing_base": ("seed = 1\n", ["base", "required"]),
    "unknown_top_level_key": (BASE_LINE + "sed = 3\n", ["sed"]),
    "unknown_variant_controller": (BASE_LINE + '[[variant]]\nname = "X"\ncontroller = { kind = "ismcc" }\n',
                                   ["variant[0]", "ismcc"]),
    "duplicate_variant_name": (BASE_LINE + '[[variant]]\nname = "A"\n[[variant]]\nname = "A"\n', ["A"]),
    "grid_and_sample_same_field": (BASE_LINE + "n = 2\n" + ETA + '[grid]\n"initial.eta" = [[0.0, 0.0, 0.0]]\n',
                                   ["initial.eta"]),
    "invalid_toml": (BASE_LINE + "n = = 2\n", ["sweep.toml", "invalid TOML"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_is_a_one_line_error(tmp_path, case):
    text, needles = BAD[case]
    short_base(tmp_path)
    path = write_sweep(tmp_path, text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "usvtrack", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    err = proc.stderr
    assert "Traceback" not in err and "Traceback" not in proc.stdout
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("usvtrack: error:"), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert proc.stdout == ""
    assert not out.exists(), sorted(p.name for p in out.iterdir())


def test_bad_sweep_file_into_existing_directory_writes_nothing(tmp_path, capsys):
    short_base(tmp_path)
    path = write_sweep(tmp_path, BAD["unknown_grid_path"][0])
    out = tmp_path / "out"
    out.mkdir()
    assert sweep(path, out) == 2
    err = capsys.readouterr().err
    assert err.startswith("usvtrack: error:") and err.count("\n") == 1
    assert list(out.iterdir()) == []


def test_grid_over_controller_kind_does_not_depend_on_value_order(tmp_path, capsys):
    short_base(tmp_path, t_end=0.1)
    outcomes = []
    for i, values in enumerate((["ptc_fttcs", "ismc"], ["ismc", "ptc_fttcs"])):
        path = write_sweep(tmp_path, BASE_LINE + f'[grid]\n"controller.kind" = {json.dumps(values)}\n', f"k{i}.toml")
        code = sweep(path, tmp_path / f"out{i}")
        err = capsys.readouterr().err
        assert "did you mean 'controller.kind'" not in err
        statuses = sorted(r["status"] for r in read_csv(tmp_path / f"out{i}" / "runs.csv")[1]) if code == 0 else None
        outcomes.append((code, statuses))
    assert outcomes[0] == outcomes[1]
    assert outcomes[0][0] != 0 or outcomes[0][1] == ["ok", "ok"]


# ---------------------------------------------------------------------------------------------
# resuming and refusing a changed sweep


def test_changed_sweep_is_refused_and_unchanged_rerun_is_a_noop(tmp_path, capsys):
    base = short_base(tmp_path, t_end=0.2)
    path = write_sweep(tmp_path, issue_sweep(n=2))
    out = tmp_path / "out"
    assert sweep(path, out, "--workers", "1") == 0
    rows = store_rows(out)
    csv_bytes = (out / "runs.csv").read_bytes()
    parquet_bytes = (out / "runs.parquet").read_bytes()
    saved_sweep = (out / "sweep.toml").read_text(encoding="utf-8")
    # the copy is self-contained (base resolved inline) and describes the same sweep
    assert "[base" in saved_sweep
    assert load_sweep(out / "sweep.toml").fingerprint() == load_sweep(path).fingerprint()
    assert len(rows) == 6
    capsys.readouterr()

    # unchanged rerun: nothing is computed, the rows (including their timestamps) stay
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "6 of 6 runs recorded" in summary and "0 computed" in summary
    assert store_rows(out) == rows
    assert (out / "runs.csv").read_bytes() == csv_bytes

    # comments and formatting are not part of the sweep
    path.write_text("# a comment\n" + path.read_text(encoding="utf-8").replace("n = 2", "n   =   2  # two"),
                    encoding="utf-8")
    assert sweep(path, out) == 0
    assert store_rows(out) == rows
    assert (out / "runs.csv").read_bytes() == csv_bytes
    saved_sweep = (out / "sweep.toml").read_text(encoding="utf-8")
    # the copy is self-contained (base resolved inline) and describes the same sweep
    assert "[base" in saved_sweep
    assert load_sweep(out / "sweep.toml").fingerprint() == load_sweep(path).fingerprint()
    capsys.readouterr()

    def refused(new_text: str | None = None, new_base: str | None = None):
        old_text, old_base = path.read_text(encoding="utf-8"), base.read_text(encoding="utf-8")
        if new_text is not None:
            path.write_text(new_text, encoding="utf-8")
        if new_base is not None:
            base.write_text(new_base, encoding="utf-8")
        try:
            code = sweep(path, out)
            err = capsys.readouterr().err
            assert code == 2, err
            assert err.startswith("usvtrack: error:") and err.count("\n") == 1, err
            assert "different sweep" in err
            assert str(out) in err
            assert "Traceback" not in err
            assert store_rows(out) == rows
            assert (out / "runs.csv").read_bytes() == csv_bytes
            assert (out / "runs.parquet").read_bytes() == parquet_bytes
            assert (out / "sweep.toml").read_text(encoding="utf-8") == saved_sweep
        finally:
            path.write_text(old_text, encoding="utf-8")
            base.write_text(old_base, encoding="utf-8")

    refused(new_text=issue_sweep(n=2, seed=SEED + 1))                     # another seed
    refused(new_text=issue_sweep(n=3))                                    # more samples
    refused(new_text=issue_sweep(n=2).replace("[0.05, 0.1]", "[0.05, 0.2]"))  # another grid
    refused(new_text=issue_sweep(n=2).replace('kind = "ismc"', 'kind = "fitsmc"'))  # another variant
    refused(new_base=base.read_text(encoding="utf-8").replace('kind = "tv2"', 'kind = "tv1"'))  # base changed

    # after all that the original sweep still resumes as a no-op
    assert sweep(path, out) == 0
    assert store_rows(out) == rows


def test_reordering_grid_axes_is_a_different_sweep(tmp_path, capsys):
    short_base(tmp_path, t_end=0.1)
    a = BASE_LINE + '[grid]\n"controller.Td2" = [0.05, 0.1]\n"simulation.t_end" = [0.1, 0.15]\n'
    b = BASE_LINE + '[grid]\n"simulation.t_end" = [0.1, 0.15]\n"controller.Td2" = [0.05, 0.1]\n'
    spec_a = load_sweep(write_sweep(tmp_path, a, "a.toml"))
    spec_b = load_sweep(write_sweep(tmp_path, b, "b.toml"))
    assert [r.values for r in spec_a.runs] != [r.values for r in spec_b.runs]
    path = write_sweep(tmp_path, a)
    out = tmp_path / "out"
    assert sweep(path, out) == 0
    path.write_text(b, encoding="utf-8")
    capsys.readouterr()
    assert sweep(path, out) == 2
    assert "different sweep" in capsys.readouterr().err


def test_out_directory_with_a_corrupt_store_is_a_one_line_error(tmp_path):
    short_base(tmp_path, t_end=0.1)
    path = write_sweep(tmp_path, BASE_LINE)
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.sqlite").write_text("not a database\n" * 100, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "usvtrack", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert "Traceback" not in proc.stderr
    assert proc.returncode == 2
    assert proc.stderr.startswith("usvtrack: error:") and proc.stderr.count("\n") == 1


# -- conditions and per-run seeds ---------------------------------------------------------------

COND_BASE = {"reference": {"kind": "line"}, "controller": {"kind": "pd"},
             "simulation": {"t_end": 0.2, "dt": 1e-3}}
COND_SWEEP = {"base": COND_BASE, "seed": 3, "n": 2,
              "sample": {"initial.eta": {"kind": "uniform", "low": [-1, -1, -1], "high": [1, 1, 1]}},
              "variant": [{"name": "PD", "controller": {"kind": "pd"}},
                          {"name": "PID", "controller": {"kind": "pid"}}],
              "condition": [{"name": "ideal"},
                            {"name": "noisy", "sensors": {"preset": "basin", "enabled": True},
                             "controller": {"rate": 50.0}}]}


def test_conditions_cross_every_variant_innermost():
    from usvtrack.sweep.spec import load_sweep

    spec = load_sweep(COND_SWEEP)
    names = [r.variant for r in spec.runs]
    assert names == ["PD | ideal", "PD | noisy", "PID | ideal", "PID | noisy"] * 2
    noisy = spec.scenario(spec.runs[3])
    assert noisy.controller.kind == "pid" and noisy.controller.rate == 50.0 and noisy.sensors.enabled
    assert spec.scenario(spec.runs[2]).controller.rate == "every_step"
    again = load_sweep(spec.to_dict())                  # the self-contained copy gives the same runs
    assert again.fingerprint() == spec.fingerprint()
    assert [(r.variant, r.values) for r in again.runs] == [(r.variant, r.values) for r in spec.runs]


def test_sweep_seeds_per_sample_per_run_fixed():
    from usvtrack.sweep.spec import load_sweep

    runs = list(load_sweep(COND_SWEEP).runs)
    seeds = [r.values.get("sensors.seed") for r in runs]
    assert seeds[0] is None and seeds[2] is None                   # no sensors: no seed
    assert seeds[1] == seeds[3] != seeds[5] == seeds[7]           # paired within a sample
    per_run = [r.values.get("sensors.seed") for r in load_sweep({**COND_SWEEP, "seeds": "per_run"}).runs]
    assert len({s for s in per_run if s is not None}) == 4
    fixed = load_sweep({**COND_SWEEP, "seeds": "fixed"})
    assert all("sensors.seed" not in r.values for r in fixed.runs)
    gridded = load_sweep({**COND_SWEEP, "grid": {"sensors.seed": [7]}})
    assert {r.values.get("sensors.seed") for r in gridded.runs} == {7}     # a gridded seed is kept
    other = [r.values.get("sensors.seed") for r in load_sweep({**COND_SWEEP, "seed": 4}).runs]
    assert other[1] != seeds[1]


def test_bad_conditions_are_one_line_errors():
    from usvtrack import ConfigError
    from usvtrack.sweep.spec import load_sweep

    for change, words in ((dict(condition=[]), "non-empty array"),
                          (dict(condition=[{"name": "a"}, {"name": "a"}]), "used by another condition"),
                          (dict(condition=[{"name": "a | b"}]), "without '|'"),
                          (dict(condition=[{"name": "x", "controller": {"kp": -1.0}}]), "controller.kp"),
                          (dict(seeds="random"), "per_sample")):
        with pytest.raises(ConfigError, match=words.replace("|", r"\|")):
            load_sweep({**COND_SWEEP, **change})
