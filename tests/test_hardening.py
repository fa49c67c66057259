"""Issue #11, case by case: every reproduction of the issue, the exit-status policy, the preflight,
outputs as a set, sweeps at any n, damaged and full stores, the scheduler, the Python API.

Each case checks the documented exit status, one line naming the field or path, and that nothing
is written (or no data lost). Most run in-process (``usvtrack.cli.main``); a few need a real
process (signals, a named pipe, a second process on a store). Disk-full cases use an injected
``OSError(ENOSPC)`` everywhere, and a small tmpfs where this machine allows mounting one.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import importlib
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import usvtrack as ut
from hardening_helpers import leftovers, toml_text
from sweep_helpers import comparable
from usvtrack import preflight
from usvtrack.cli import EXIT_STATUS, main
from usvtrack.errors import (ConfigError, OutputError, ResourceError, ScenarioFileError, StoreError,
                             UnknownFieldError, UsvtrackError, UsvtrackTypeError)
from usvtrack.sim.simulate import prepare
from usvtrack.sweep import load_sweep
from usvtrack.sweep.spec import MAX_RUNS

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"name": "small", "reference": {"kind": "line"}, "controller": {"kind": "pd"},
         "simulation": {"t_end": 0.01, "dt": 0.001}}
POSIX = pytest.mark.skipif(os.name != "posix", reason="POSIX only")


def cli(capsys, *argv) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit:      # argparse's own usage errors
        code = exit.code
    out, err = capsys.readouterr()
    return code, out, err


def scenario_file(directory: Path, changes: dict | None = None, name: str = "sc.toml", **sections) -> Path:
    data = json.loads(json.dumps(SMALL))
    for key, value in (changes or {}).items():
        section, _, option = key.partition(".")
        data.setdefault(section, {})[option] = value
    data.update(sections)
    path = directory / name
    path.write_text(toml_text(data), encoding="utf-8")
    return path


def one_error_line(err: str, *needles: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("usvtrack: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def tree_bytes(directory: Path) -> dict:
    return {p.relative_to(directory).as_posix(): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a simulation starts (the checks must come first)."""
    import usvtrack.sim

    def refuse(*args, **kwargs):
        raise AssertionError("simulate() was called")

    monkeypatch.setattr(usvtrack.sim, "simulate", refuse)


def _mount(directory: Path, options: str) -> bool:
    if os.name != "posix" or os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    directory.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(directory)],
                          capture_output=True, text=True)
    return proc.returncode == 0


@pytest.fixture
def tmpfs(tmp_path):
    """A 1 MiB tmpfs (needs root; skipped elsewhere)."""
    mnt = tmp_path / "tmpfs"
    if not _mount(mnt, "size=1m"):
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture
def readonly_dir(tmp_path):
    """A directory nobody can write: a read-only tmpfs as root, a 0555 directory otherwise."""
    mnt = tmp_path / "readonly"
    if os.name == "posix" and os.geteuid() == 0:
        if not _mount(mnt, "ro,size=64k"):
            pytest.skip("cannot mount a read-only tmpfs here")
        yield mnt
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
    else:
        mnt.mkdir()
        mnt.chmod(0o555)
        yield mnt
        mnt.chmod(0o755)


# ---------------------------------------------------------------------------------------------
# 1. exit status policy


def test_help_and_readme_document_the_exit_status(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert EXIT_STATUS.strip() in text
    for code in ("0 ", "1 ", "2 ", "3 ", "130"):
        assert re.search(rf"^\s+{code}", text, re.M), code
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Exit status"):]
    for row in ("| 0 |", "| 1 |", "| 2 |", "| 3 |", "| 130 |"):
        assert row in section, row
    decisions = (ROOT / "docs" / "decisions.md").read_text(encoding="utf-8")
    assert "| Exit status |" in decisions


def test_internal_error_is_one_line_with_the_traceback_saved(tmp_path, capsys, monkeypatch):
    import tempfile

    import usvtrack.sim

    def broken(*args, **kwargs):
        return 1 / 0

    monkeypatch.setattr(usvtrack.sim, "simulate", broken)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    path = scenario_file(tmp_path)
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "internal error: ZeroDivisionError: division by zero" in lines[0]
    assert "at usvtrack/cli.py:" in lines[0] and "(cmd_run)" in lines[0]    # where, in the package
    saved = Path(re.search(r"traceback saved to (\S+?);", lines[0]).group(1))
    assert saved.parent == tmp_path and "Traceback (most recent call last)" in saved.read_text()
    assert "ZeroDivisionError" in saved.read_text()
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []

    code, out, err = cli(capsys, "--debug", "run", path, "--out", tmp_path / "out")
    assert code == 3 and "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1].startswith("usvtrack: usvtrack run: internal error")
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--debug")
    assert code == 3 and "Traceback (most recent call last)" in err


def test_ctrl_c_leaves_no_partial_set_and_keeps_the_old_one(tmp_path, capsys, monkeypatch):
    import usvtrack.progress

    path = scenario_file(tmp_path, {"simulation.t_end": 1.0})
    out = tmp_path / "out"
    assert cli(capsys, "run", path, "--out", out, "--no-plots", "-q")[0] == 0
    before = tree_bytes(out)

    def interrupt(self, done, total=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(usvtrack.progress.Progress, "to", interrupt)
    monkeypatch.setattr(importlib.import_module("usvtrack.sim.simulate"), "CHUNK", 100)
    code, _, err = cli(capsys, "run", path, "--out", out, "--no-plots", "--overwrite")
    assert code == 130 and err.strip().endswith("usvtrack: interrupted")
    assert tree_bytes(out) == before and leftovers(tmp_path) == []
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "new")
    assert code == 130 and not (tmp_path / "new").exists() and leftovers(tmp_path) == []


def stop(proc: subprocess.Popen, signum: int, timeout: float = 120.0) -> str:
    """Send ``signum`` and return the process's stderr once it exited; if it does not exit within
    ``timeout``, fail with where it was (SIGUSR1: the command prints every thread's stack)."""
    proc.send_signal(signum)
    try:
        return proc.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        masks = ""
        for status in sorted(Path(f"/proc/{proc.pid}/task").glob("*/status")):   # signals per thread
            with contextlib.suppress(OSError):
                masks += status.parent.name + ": " + " ".join(
                    line.strip() for line in status.read_text().splitlines() if line.startswith(("Sig", "Shd")))
                masks += "\n"
        proc.send_signal(signal.SIGUSR1)
        time.sleep(3.0)
        proc.kill()
        err = proc.communicate()[1]
        pytest.fail(f"no exit within {timeout:g} s of signal {signum}; its threads' signal masks:\n{masks}"
                    f"where it was:\n{err[-6000:]}")


def long_run(tmp_path: Path) -> subprocess.Popen:
    """``usvtrack run`` of a run of minutes (1e8 steps, no log), once it is writing its outputs."""
    path = scenario_file(tmp_path, {"simulation.t_end": 1e5})
    proc = subprocess.Popen([sys.executable, "-m", "usvtrack", "run", str(path), "--out", str(tmp_path / "out"),
                             "--no-log"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not leftovers(tmp_path) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert leftovers(tmp_path), "the run's temporary directory never appeared"
    return proc


@POSIX
def test_sigusr1_prints_every_threads_stack_and_the_command_carries_on(tmp_path):
    proc = long_run(tmp_path)
    proc.send_signal(signal.SIGUSR1)
    time.sleep(1.0)
    assert proc.poll() is None                                      # it carries on
    err = stop(proc, signal.SIGTERM)
    assert proc.returncode == 143 and "usvtrack: terminated" in err, err
    assert "Current thread" in err and 'File "' in err and "usvtrack" in err, err


@POSIX
def test_sigterm_cleans_up_and_exits_143(tmp_path):
    proc = long_run(tmp_path)
    out = tmp_path / "out"
    time.sleep(0.5)
    err = stop(proc, signal.SIGTERM)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "usvtrack: terminated" in err
    assert not out.exists() and leftovers(tmp_path) == []


@POSIX
def test_a_sigterm_replaced_by_another_exception_still_exits_143(tmp_path, capsys, monkeypatch):
    """A CI run once got SIGTERM while Numba dispatched its loop, and Numba raised a TypeError of
    its own in place of the signal's exception (exit 3, "internal error"): an exception that
    follows a recorded stop is the stop (exit 143, nothing written, no crash file)."""
    import usvtrack.sim as sim

    def simulate_hit_by_sigterm(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10_000):
                pass
        except KeyboardInterrupt:
            raise TypeError("_get_wrapper_address() missing 1 required positional argument: 'sig'") from None

    monkeypatch.setattr(sim, "simulate", simulate_hit_by_sigterm)
    code, out, err = cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "out")
    assert code == 143 and err.strip().endswith("usvtrack: terminated"), err
    assert "internal error" not in err and "Traceback" not in err
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []


@POSIX
def test_closed_output_pipe_is_not_a_traceback():
    proc = subprocess.Popen([sys.executable, "-m", "usvtrack", "list", "--options"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.read(20)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and proc.returncode in (0, 141), (proc.returncode, err)


# ---------------------------------------------------------------------------------------------
# 2. preflight


@pytest.mark.parametrize("changes, needles", [
    ({"simulation.dt": 5e-324}, ["simulation.dt = 5e-324", "2**53"]),
    ({"simulation.t_end": 1e12, "simulation.dt": 1e-4}, ["simulation.dt", "1e+16 steps", "2**53"]),
    ({"simulation.log_every": 10**30}, ["simulation.log_every", "2**63"]),
    ({"controller.kp": 10**400}, ["controller.kp", "too large"]),
    ({"controller.kp": float("inf")}, ["controller.kp = inf", "finite"]),
    ({"simulation.t_end": 1.00005, "simulation.dt": 1e-4}, ["simulation.t_end", "multiple of dt", "1 s or 1.0001 s"]),
    ({"metrics.settling_thresholds": [0.1, 0.01, 0.1]}, ["metrics.settling_thresholds", "distinct"]),
    ({"metrics.observer_thresholds": [1.0, 1.0000001]}, ["metrics.observer_thresholds", "'1'"]),
    ({"controller.delay": 1e9}, ["controller.delay", "queues", "commands"]),
    ({"controller.rate": 1e-320}, ["controller.rate", "2**53"]),
])
def test_unrepresentable_numbers_are_one_line_errors(tmp_path, capsys, no_simulation, changes, needles):
    path = scenario_file(tmp_path, changes)
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    assert code == 2
    one_error_line(err, *needles)
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []


def test_log_larger_than_memory_is_refused_with_the_size_and_the_fix(tmp_path, capsys, no_simulation):
    path = scenario_file(tmp_path, {"simulation.t_end": 1e5, "simulation.dt": 1e-4})
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--max-memory", "1G")
    assert code == 2
    line = one_error_line(err, "simulation.t_end = 100000 s", "1e+09 steps", "--no-log", "1 GiB")
    sc = ut.load_scenario(path)
    p = prepare(sc)
    rows, cols = p.n_steps // sc.simulation.log_every + 3, len(p.labels)
    assert f"{rows:.4g} rows x {cols} columns x 8 B" in line
    assert preflight.format_size(rows * cols * 8) in line
    # the suggested log_every is the smallest that fits the same budget
    n = int(re.search(r"log_every >= (\d+)", line).group(1))
    budget = 2**30
    def fits(k):
        return preflight.log_rows(prepare(sc.updated({"simulation.log_every": k})), max_memory=budget,
                                  formats=("csv", "mat"))

    fits(n)
    with pytest.raises(ResourceError):
        fits(n - 1)
    # and so is the suggested t_end (to the 4 digits shown)
    t_max = float(re.search(r"t_end <= ([0-9.e+]+) s", line).group(1))
    def at(t):
        return preflight.log_rows(prepare(sc.updated({"simulation.t_end": round(t / 1e-4) * 1e-4})),
                                  max_memory=budget, formats=("csv", "mat"))

    at(t_max * 0.999)
    with pytest.raises(ResourceError):
        at(t_max * 1.002)
    assert not (tmp_path / "out").exists()


def test_memory_cap_from_option_environment_and_api(tmp_path, capsys, monkeypatch):
    path = scenario_file(tmp_path)
    sc = ut.load_scenario(path)
    need = (sc.simulation.n_steps // sc.simulation.log_every + 3) * len(prepare(sc).labels) * 8
    assert cli(capsys, "run", path, "--out", tmp_path / "a", "--max-memory", str(need))[0] == 2
    assert cli(capsys, "run", path, "--out", tmp_path / "a", "--max-memory", str(3 * need), "-q")[0] == 0
    monkeypatch.setenv(preflight.CAP_VARIABLE, "1K")
    code, _, err = cli(capsys, "run", path, "--out", tmp_path / "b")
    assert code == 2 and preflight.CAP_VARIABLE in err and not (tmp_path / "b").exists()
    with pytest.raises(ResourceError, match="simulate"):
        ut.simulate(sc)
    monkeypatch.delenv(preflight.CAP_VARIABLE)
    with pytest.raises(ResourceError):
        ut.simulate(sc, max_memory=need)
    with pytest.raises(ConfigError, match="max_memory"):
        ut.simulate(sc, max_memory="lots")
    for text, size in (("8G", 8 * 2**30), ("512M", 512 * 2**20), ("1.5GiB", 3 * 2**29), ("2e9", 2 * 10**9),
                       ("100", 100)):
        assert preflight.parse_size(text) == size


def test_a_small_run_reads_no_memory_figures(monkeypatch):
    """A log under ``preflight.SMALL`` with no cap is not checked against the memory available
    (five file reads, a good part of a short run's fixed cost); a larger one is."""
    reads = []
    monkeypatch.setattr(preflight, "available_memory", lambda: reads.append(1) or 2**40)
    ut.simulate(ut.load_scenario(SMALL))
    assert reads == []
    big = ut.load_scenario(SMALL).updated({"simulation.t_end": 2000.0, "simulation.log_every": 1})
    assert preflight.log_rows(prepare(big)) == 2 * 10**6 + 3 and reads == [1]


def test_metrics_only_run_has_the_same_metrics(tmp_path, capsys):
    path = scenario_file(tmp_path, {"simulation.t_end": 0.5, "simulation.dt": 1e-4},
                         controller={"kind": "ptc_fttcs"}, observer={"kind": "ptc_smo"},
                         disturbance={"kind": "tv1"})
    sc = ut.load_scenario(path)
    logged, bare = ut.simulate(sc), ut.simulate(sc, log=False)
    strip = lambda m: {k: v for k, v in m.items() if k not in ("wall_time_s", "steps_per_second")}  # noqa: E731
    assert json.dumps(strip(bare.metrics)) == json.dumps(strip(logged.metrics))
    assert len(bare.t) == 0 and set(bare.columns) == set(logged.columns)
    code, _, _ = cli(capsys, "run", path, "--out", tmp_path / "out", "--no-log", "-q")
    assert code == 0
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"metrics.json", "scenario.toml"}
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert strip(written) == json.loads(json.dumps(ut.io.jsonable(strip(logged.metrics))))


@POSIX
@pytest.mark.parametrize("kind", ["char_device", "fifo", "directory", "huge", "deep", "long_int"])
def test_only_regular_files_of_a_sane_size_are_read(tmp_path, kind):
    if kind == "char_device":
        path = Path("/dev/zero")
    elif kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    elif kind == "directory":
        path = tmp_path / "dir.toml"
        path.mkdir()
    elif kind == "huge":
        path = tmp_path / "huge.toml"
        with open(path, "wb") as fh:
            fh.truncate(ut.scenario.MAX_FILE_BYTES + 1)       # sparse: no disk used
    elif kind == "deep":
        path = tmp_path / "deep.toml"
        path.write_text("a = " + "[" * 400 + "]" * 400 + "\n")
    else:
        path = tmp_path / "long.toml"
        path.write_text("a = " + "7" * 5000 + "\n")
    # a real process: a file that is read forever or a pipe that blocks would hang here
    proc = subprocess.run([sys.executable, "-m", "usvtrack", "run", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    one_error_line(proc.stderr, str(path))
    assert not (tmp_path / "out").exists()


@POSIX
def test_sweep_base_from_a_device_is_refused_at_once(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "/dev/urandom"\n')
    proc = subprocess.run([sys.executable, "-m", "usvtrack", "sweep", str(sweep), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    one_error_line(proc.stderr, "base", "/dev/urandom", "character device")
    assert not (tmp_path / "out").exists()


@POSIX
@pytest.mark.parametrize("target", ["/proc/usvtrack_x", "/sys/usvtrack_x", "file/sub", "readonly"])
def test_unwritable_output_is_refused_before_simulating(tmp_path, capsys, no_simulation, request, target):
    path = scenario_file(tmp_path)
    (tmp_path / "file").write_text("keep")
    readonly_dir = request.getfixturevalue("readonly_dir") if target == "readonly" else None
    out = (tmp_path / "file" / "sub" if target == "file/sub" else readonly_dir / "out" if readonly_dir
           else Path(target))
    code, _, err = cli(capsys, "run", path, "--out", out)
    assert code == 2
    one_error_line(err, str(out) if target != "file/sub" else "not a directory")
    assert (tmp_path / "file").read_text() == "keep"
    if target == "readonly":
        assert list(readonly_dir.iterdir()) == []


@POSIX
@pytest.mark.parametrize("command", ["run", "sweep", "reproduce", "report"])
@pytest.mark.parametrize("out", ["nul\x00name", "x" * 5000, "/", "/dev/null/x", ""])
def test_unusable_paths_are_one_line_errors(tmp_path, capsys, no_simulation, command, out):
    if out == "/" and command in ("sweep", "report"):
        pytest.skip("a sweep may use any writable directory as its store (it is not replaced)")
    argv = {"run": ["run", scenario_file(tmp_path), "--out", out], "reproduce": ["reproduce", "--out", out],
            "sweep": ["sweep", sweep_file(tmp_path), "--out", out], "report": ["report", out]}[command]
    code, _, err = cli(capsys, *argv)
    assert code == 2
    one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml", "sweep.toml"]   # nothing else written


# ---------------------------------------------------------------------------------------------
# 3. outputs as a set


def test_a_directory_of_another_run_is_refused_unless_overwrite(tmp_path, capsys):
    path = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert cli(capsys, "run", path, "--out", out, "--no-plots", "-q", "--format", "csv,parquet")[0] == 0
    (out / "observer.png").write_bytes(b"an old figure")          # as a run with an observer leaves
    before = tree_bytes(out)
    code, _, err = cli(capsys, "run", path, "--out", out, "--no-plots", "--format", "csv")
    assert code == 2
    one_error_line(err, "--out", "another run", "--overwrite")
    assert tree_bytes(out) == before
    assert cli(capsys, "run", path, "--out", out, "--no-plots", "--format", "csv", "--overwrite", "-q")[0] == 0
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "metrics.json", "scenario.toml"}
    assert leftovers(tmp_path) == []


def test_foreign_files_and_the_input_are_never_replaced(tmp_path, capsys):
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    path = scenario_file(tmp_path)
    for extra in ((), ("--overwrite",)):
        code, _, err = cli(capsys, "run", path, "--out", work, "--no-plots", *extra)
        assert code == 2
        one_error_line(err, "notes.txt", "not empty")
    assert {p.name: p.read_text() for p in work.iterdir()} == {"notes.txt": "mine"}
    # run D/scenario.toml --out D: the user's file (with its comments) stays
    d = tmp_path / "d"
    d.mkdir()
    text = "# my comments\n" + toml_text(SMALL)
    (d / "scenario.toml").write_text(text)
    (d / "metrics.json").write_text("{}")                         # looks like a previous run
    for extra in ((), ("--overwrite",)):
        code, _, err = cli(capsys, "run", d / "scenario.toml", "--out", d, "--no-plots", *extra)
        assert code == 2
        one_error_line(err, "input file", "scenario.toml")
        assert (d / "scenario.toml").read_text() == text


def test_new_and_empty_directories_and_created_parents(tmp_path, capsys):
    path = scenario_file(tmp_path)
    (tmp_path / "empty").mkdir()
    assert cli(capsys, "run", path, "--out", tmp_path / "empty", "--no-plots", "-q")[0] == 0
    assert (tmp_path / "empty" / "metrics.json").exists()
    bad = scenario_file(tmp_path, {"simulation.t_end": 1e5, "simulation.dt": 1e-4}, name="big.toml")
    assert cli(capsys, "run", bad, "--out", tmp_path / "a" / "b" / "c", "--max-memory", "1M")[0] == 2
    assert not (tmp_path / "a").exists()


@POSIX
def test_the_current_directory_is_not_replaced_and_links_are_followed(tmp_path, capsys, monkeypatch):
    path = scenario_file(tmp_path)
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    code, _, err = cli(capsys, "run", path, "--out", ".", "--no-plots")
    assert code == 2
    one_error_line(err, "--out .", "current directory", "subdirectory")
    assert list(here.iterdir()) == []
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    assert cli(capsys, "run", path, "--out", tmp_path / "link", "--no-plots", "-q")[0] == 0
    assert (tmp_path / "link").is_symlink() and (real / "metrics.json").is_file()


@pytest.mark.parametrize("writer", ["write_mat", "write_csv"])
def test_disk_full_in_a_writer_leaves_no_partial_set(tmp_path, capsys, monkeypatch, writer):
    import usvtrack.io

    path = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert cli(capsys, "run", path, "--out", out, "--no-plots", "-q")[0] == 0
    before = tree_bytes(out)

    def full(target, *args, **kwargs):
        Path(target).with_name(".partial.tmp").write_bytes(b"half")
        if writer == "write_csv":   # Arrow's errors carry no errno
            raise OSError("Error writing bytes to file. Detail: [errno 28] No space left on device")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target))

    monkeypatch.setattr(usvtrack.io, writer, full)
    for target, extra in ((tmp_path / "new", ()), (out, ("--overwrite",))):
        code, _, err = cli(capsys, "run", path, "--out", target, "--no-plots", *extra)
        assert code == 2
        one_error_line(err, "disk full", "nothing was written")
        assert ".tmp" not in err.split("disk full")[1].split(";")[0]   # names the final path
    assert not (tmp_path / "new").exists() and tree_bytes(out) == before and leftovers(tmp_path) == []


def test_disk_full_on_a_small_tmpfs(tmpfs, capsys, monkeypatch):
    src = scenario_file(tmpfs.parent, {"simulation.t_end": 10.0, "simulation.log_every": 1})  # ~5 MB of CSV
    code, _, err = cli(capsys, "run", src, "--out", tmpfs / "out", "--no-plots")
    assert code == 2
    one_error_line(err, "would need about", "free")                 # refused before simulating
    assert list(tmpfs.iterdir()) == []
    monkeypatch.setattr(preflight, "check_disk", lambda *a, **k: None)   # now the disk itself says so
    code, _, err = cli(capsys, "run", src, "--out", tmpfs / "out", "--no-plots")
    assert code == 2
    one_error_line(err, "disk full", "nothing was written")
    assert list(tmpfs.iterdir()) == []


def test_reproduce_refuses_a_previous_reproduction_before_any_work(tmp_path, capsys, monkeypatch):
    import usvtrack.paper

    monkeypatch.setattr(usvtrack.paper, "reproduce", lambda *a, **k: pytest.fail("reproduce() ran"))
    out = tmp_path / "paper"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / "metrics.csv").write_text("x")
    code, _, err = cli(capsys, "reproduce", "--out", out, "--only", "2")
    assert code == 2
    one_error_line(err, "another reproduction", "--overwrite")
    code, _, err = cli(capsys, "reproduce", "--out", tmp_path / "x", "--only", ",,,")
    assert code == 2
    one_error_line(err, "--only ',,,'", "names no figure")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [["run", "SC", "--format", ""], ["reproduce", "--timeseries", " , "],
                                  ["sweep", "SW", "--scheduler-timeout", "0"], ["run", "SC", "--max-memory", "-1"]])
def test_empty_or_invalid_option_values_are_usage_errors(tmp_path, capsys, argv):
    argv = [str(scenario_file(tmp_path)) if a in ("SC", "SW") else a for a in argv]
    code, out, err = cli(capsys, *argv, "--out", tmp_path / "out")
    assert code == 2 and "Traceback" not in err and err.strip().splitlines()[-1].startswith("usvtrack ")
    assert not (tmp_path / "out").exists()


def test_names_are_printed_with_control_characters_escaped(tmp_path, capsys):
    path = tmp_path / "nul.toml"
    path.write_text(toml_text(SMALL | {"name": "a\x00b\x1b[31mred"}), encoding="utf-8")
    assert "\\u0000" in path.read_text()
    code, out, err = cli(capsys, "run", path, "--out", tmp_path / "out", "--no-plots")
    assert code == 0
    assert "\x00" not in out + err and "\x1b" not in out + err
    assert "a\\x00b\\x1b[31mred: ok" in out
    assert ut.load_scenario(tmp_path / "out" / "scenario.toml").name == "a\x00b\x1b[31mred"   # kept as is


# ---------------------------------------------------------------------------------------------
# 4. sweeps at any n

SWEEP = {"name": "tiny", "seed": 3, "n": 4, "base": SMALL,
         "sample": {"initial.eta": {"kind": "uniform", "low": [-1.0, -1.0, -0.5], "high": [1.0, 1.0, 0.5]}}}


def sweep_file(directory: Path, name: str = "sweep.toml", **changes) -> Path:
    data = json.loads(json.dumps(SWEEP)) | changes
    path = directory / name
    path.write_text(toml_text(data), encoding="utf-8")
    return path


def test_huge_n_loads_in_constant_memory():
    peaks = {}
    for n in (10, 10**9, MAX_RUNS):
        tracemalloc.start()
        spec = load_sweep(json.loads(json.dumps(SWEEP)) | {"n": n})
        run = spec.runs[-1]
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert len(spec.runs) == n and run.sample == n - 1 and run.index == n - 1
        assert run.values["initial.eta"] == spec.sample_values(n - 1)["initial.eta"]
    assert peaks[MAX_RUNS] < 1.5 * peaks[10] + 200_000, peaks


def test_huge_n_starts_at_once_and_streams(tmp_path, capsys, monkeypatch):
    import usvtrack.progress

    batches = []
    add = usvtrack.progress.Progress.add

    def two_batches(self, n=1):
        batches.append(n)
        if len(batches) == 2:
            raise KeyboardInterrupt
        add(self, n)

    monkeypatch.setattr(usvtrack.progress.Progress, "add", two_batches)
    path = sweep_file(tmp_path, n=10**9)
    code, out, err = cli(capsys, "sweep", path, "--out", tmp_path / "out", "--batch", "4", "--workers", "1")
    assert code == 130
    assert "sweep interrupted: 8 of 1000000000 runs are recorded" in err and "interrupted" not in out
    con = sqlite3.connect(tmp_path / "out" / "runs.sqlite")
    assert [r[0] for r in con.execute("SELECT idx FROM runs ORDER BY idx")] == list(range(8))
    con.close()
    assert not (tmp_path / "out" / ".runs.sqlite.lock").exists()


@POSIX
def test_a_sigterm_whose_exception_is_lost_still_stops_the_sweep(tmp_path, capsys, monkeypatch):
    """Code that clears errors may lose the exception a signal raises; the request is kept, and
    the next step of progress raises it again: exit 143, the recorded runs kept (a CI sweep once
    carried on for minutes after SIGTERM)."""
    import usvtrack.sweep.runner as runner

    compute, lost = runner.compute_batch, []

    def batch_that_loses_a_sigterm(spec, indices, *rest):
        records = compute(spec, indices, *rest)
        if indices[0] == 4:
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(10_000):
                    pass
            except BaseException as err:   # noqa: BLE001 - what the lossy code does
                lost.append(type(err).__name__)
        return records

    monkeypatch.setattr(runner, "compute_batch", batch_that_loses_a_sigterm)
    path = sweep_file(tmp_path, n=10**9)
    code, out, err = cli(capsys, "sweep", path, "--out", tmp_path / "out", "--batch", "2", "--workers", "1", "-q")
    assert lost == ["Terminated"]
    assert code == 143 and "sweep interrupted: 6 of 1000000000 runs are recorded" in err, err
    assert err.strip().endswith("usvtrack: terminated") and "Traceback" not in err
    assert not (tmp_path / "out" / ".runs.sqlite.lock").exists()


@POSIX
@pytest.mark.parametrize("name, raised", [("SIGTERM", "Terminated"), ("SIGINT", "KeyboardInterrupt")])
def test_a_stop_request_stays_until_the_command_ends_and_its_cleanup_is_left_alone(name, raised):
    from usvtrack import interrupts

    signum = getattr(signal, name)
    if signum == signal.SIGINT and signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("Ctrl-C is ignored here (a background job): the command keeps that")
    interrupts.check()                                  # nothing requested: nothing raised
    with interrupts.handled():
        with pytest.raises(KeyboardInterrupt) as first:
            os.kill(os.getpid(), signum)
            for _ in range(10_000):
                pass
        with pytest.raises(KeyboardInterrupt) as again:  # lost or not, the request stays
            interrupts.check()
        assert type(first.value).__name__ == type(again.value).__name__ == raised
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            interrupts.check()                          # in the cleanup of a stop: nothing
    interrupts.check()                                  # the command has ended: nothing


@pytest.mark.parametrize("changes, needles", [
    ({"n": MAX_RUNS + 1}, ["n = 9007199254740993", "2**53"]),
    ({"n": 2**52, "grid": {"controller.kp": [1.0, 2.0, 3.0]}}, ["runs (3 per sample)", "2**53"]),
    ({"sample": {"initial.eta": {"kind": "uniform", "low": [float("nan"), 0.0, 0.0], "high": [1.0, 1.0, 1.0]}}},
     ['sample."initial.eta".low', "finite"]),
    ({"sample": {"initial.eta": {"kind": "uniform", "low": [0.0, 0.0, 0.0], "high": [float("inf"), 1.0, 1.0]}}},
     ['sample."initial.eta".high', "finite"]),
    ({"sample": {"initial.eta": {"kind": "uniform", "low": -1e308, "high": 1e308}}}, ["high - low must be finite"]),
    ({"sample": {"controller.kp": {"kind": "normal", "mean": 1.0, "std": 10**400}}}, ['sample."controller.kp".std']),
    ({"seed": 2**130}, ["seed", "2**128"]),
])
def test_bad_sweep_numbers_are_one_line_errors(tmp_path, capsys, changes, needles):
    path = sweep_file(tmp_path, **changes)
    code, _, err = cli(capsys, "sweep", path, "--out", tmp_path / "out")
    assert code == 2
    one_error_line(err, *needles)
    assert not (tmp_path / "out").exists()


def test_a_sweep_run_too_large_for_memory_is_an_error_record(tmp_path, capsys):
    path = sweep_file(tmp_path, n=1, grid={"controller.delay": [0.0, 1e9]})
    assert cli(capsys, "sweep", path, "--out", tmp_path / "out", "-q", "--workers", "1")[0] == 0
    header, rows = comparable(tmp_path / "out" / "runs.csv")
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "controller.delay = 1e+09 s queues 1e+12 commands" in rows[1]["message"]


def _count(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.5)
        try:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@POSIX
def test_a_second_process_is_told_which_process_holds_the_store(tmp_path, capsys):
    path = sweep_file(tmp_path, n=10**9)
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "usvtrack", "sweep", str(path), "--out", str(out), "--batch", "2",
                              "--workers", "1", "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while _count(out / "runs.sqlite") < 4:
            assert first.poll() is None and time.monotonic() < deadline, first.stderr.read() if first.poll() else ""
            time.sleep(0.05)
        before = _count(out / "runs.sqlite")
        code, _, err = cli(capsys, "sweep", path, "--out", out, "--workers", "1")
        assert code == 2
        one_error_line(err, "in use by another sweep", f"process {first.pid}", "wait for it")
    finally:
        first_err = stop(first, signal.SIGTERM)
    assert first.returncode == 143 and "sweep interrupted" in first_err
    assert _count(out / "runs.sqlite") >= before
    assert not (out / ".runs.sqlite.lock").exists()
    # the store is free again: a new writer takes it
    with ut.sweep.Store(out, load_sweep(path).fingerprint()) as store:
        assert store.count_done() >= before


# ---------------------------------------------------------------------------------------------
# 5. stores


@pytest.fixture
def finished(tmp_path, capsys):
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    assert cli(capsys, "sweep", path, "--out", out, "-q", "--workers", "1")[0] == 0
    return path, out


def _execute(db: Path, sql: str, args=()):
    con = sqlite3.connect(db)
    with con:
        con.execute(sql, args)
    con.execute("PRAGMA journal_mode=DELETE")
    con.close()


def damage(capsys, path: Path, out: Path, sql: str, *needles: str) -> str:
    """Damage the store with ``sql``; the sweep is then refused in one line, store unchanged."""
    db = out / "runs.sqlite"
    _execute(db, sql)
    before = md5(db)
    code, _, err = cli(capsys, "sweep", path, "--out", out)
    assert code == 2
    line = one_error_line(err, *needles)
    assert "delete" not in line.split("runs.sqlite:")[1] and md5(db) == before
    return before


def test_a_damaged_row_is_named_and_repaired_without_losing_it(finished, capsys):
    path, out = finished
    db = out / "runs.sqlite"
    good = comparable(out / "runs.csv")
    damage(capsys, path, out, "UPDATE runs SET metrics = '{bad' WHERE idx = 2", "run 2", "damaged", "--repair")
    code, _, err = cli(capsys, "report", out)
    assert code == 2
    one_error_line(err, "run 2", "damaged", "--repair")
    assert not (out / "report").exists()
    assert cli(capsys, "sweep", path, "--out", out, "--repair", "-q", "--workers", "1")[0] == 0
    con = sqlite3.connect(db)
    assert con.execute("SELECT idx, metrics FROM damaged_runs").fetchall() == [(2, "{bad")]
    con.close()
    assert comparable(out / "runs.csv") == good


def test_a_damaged_fingerprint_is_named_and_restored_from_sweep_toml(finished, capsys):
    path, out = finished
    db = out / "runs.sqlite"
    before = damage(capsys, path, out, "UPDATE meta SET value = '{bad' WHERE key = 'fingerprint'",
                    "fingerprint", "damaged", "--repair")
    copy = (out / "sweep.toml").read_text()
    (out / "sweep.toml").unlink()
    code, _, err = cli(capsys, "sweep", path, "--out", out, "--repair")
    assert code == 2
    one_error_line(err, "cannot be matched")
    assert md5(db) == before
    (out / "sweep.toml").write_text(copy)
    assert cli(capsys, "sweep", path, "--out", out, "--repair", "-q")[0] == 0
    assert cli(capsys, "sweep", path, "--out", out, "-q")[0] == 0


def test_disk_full_and_damaged_store_are_told_apart(finished, capsys, monkeypatch):
    path, out = finished
    con = sqlite3.connect(out / "runs.sqlite")
    con.execute("DELETE FROM runs WHERE idx >= 2")
    con.commit()
    con.close()

    class Full:
        """A connection on a full disk: recording runs fails as SQLite fails (SQLITE_FULL)."""

        def __init__(self, db):
            self.db = db

        def __getattr__(self, name):
            return getattr(self.db, name)

        def __enter__(self):
            return self.db.__enter__()

        def __exit__(self, *exc):
            return self.db.__exit__(*exc)

        def executemany(self, sql, rows):
            if "INTO runs" in sql:
                raise sqlite3.OperationalError("database or disk is full")
            return self.db.executemany(sql, rows)

    opened = ut.sweep.Store._open_for_writing

    def open_full(self, *args, **kwargs):
        opened(self, *args, **kwargs)
        self.db = Full(self.db)

    monkeypatch.setattr(ut.sweep.Store, "_open_for_writing", open_full)
    code, _, err = cli(capsys, "sweep", path, "--out", out, "--workers", "1")
    assert code == 2
    line = one_error_line(err, "disk full", "recorded before is kept", "resume")
    assert "damaged" not in line.split("runs.sqlite:")[1]
    monkeypatch.undo()
    (out / "runs.sqlite").write_bytes(b"SQLite format 3\x00" + b"\x07" * 5000)
    code, _, err = cli(capsys, "sweep", path, "--out", out)
    assert code == 2
    line = one_error_line(err, "damaged or not a usvtrack results store", "left as it is")
    assert "disk full" not in line and "delete" not in line.split("runs.sqlite:")[1]


def test_a_refused_changed_sweep_does_not_touch_the_store(finished, capsys):
    path, out = finished
    db = out / "runs.sqlite"
    before = db.read_bytes()
    assert before[18:20] == b"\x01\x01"                       # rollback journal, not WAL
    changed = sweep_file(path.parent, "changed.toml", seed=4)
    code, _, err = cli(capsys, "sweep", changed, "--out", out)
    assert code == 2
    one_error_line(err, "different sweep", "left as it is")
    assert db.read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["runs.csv", "runs.parquet", "runs.sqlite", "sweep.toml"]


def test_disk_full_on_a_small_tmpfs_keeps_the_store_resumable(tmpfs, tmp_path, capsys):
    path = sweep_file(tmp_path, n=150)
    reference = tmp_path / "reference"
    assert cli(capsys, "sweep", path, "--out", reference, "-q", "--batch", "5", "--workers", "1")[0] == 0
    out = tmpfs / "out"
    filler = tmpfs / "filler"
    with open(filler, "wb") as fh:
        fh.write(b"\0" * (shutil.disk_usage(tmpfs).free - 150_000))
    code, _, err = cli(capsys, "sweep", path, "--out", out, "-q", "--batch", "5", "--workers", "1")
    assert code == 2
    one_error_line(err, "disk full")
    assert "damaged" not in err
    con = sqlite3.connect(f"file:{out / 'runs.sqlite'}?mode=ro", uri=True)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    recorded = [r[0] for r in con.execute("SELECT idx FROM runs ORDER BY idx")]
    con.close()
    assert recorded == list(range(len(recorded))) and len(recorded) % 5 == 0 and 0 < len(recorded) < 150
    filler.unlink()
    assert cli(capsys, "sweep", path, "--out", out, "-q", "--batch", "5", "--workers", "1")[0] == 0
    assert comparable(out / "runs.csv") == comparable(reference / "runs.csv")


def test_the_sweep_file_is_never_overwritten(finished, capsys):
    path, out = finished
    mine = out / "sweep.toml"
    text = "# my own copy, with comments\n" + path.read_text()
    mine.write_text(text)
    assert cli(capsys, "sweep", mine, "--out", out, "-q")[0] == 0
    assert mine.read_text() == text


def test_report_replaces_its_directory_as_a_whole(finished, capsys):
    _, out = finished
    assert cli(capsys, "report", out, "-q")[0] == 0
    (out / "report" / "stale.png").write_bytes(b"old")
    assert cli(capsys, "report", out, "-q")[0] == 0
    assert "stale.png" not in {p.name for p in (out / "report").iterdir()}
    assert leftovers(out) == []


# ---------------------------------------------------------------------------------------------
# 6. scheduler


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_refused_scheduler_fails_without_waiting_for_its_timeout(tmp_path, monkeypatch):
    import distributed

    from usvtrack.sweep.runner import _connect

    monkeypatch.setattr(distributed, "Client", lambda *a, **k: pytest.fail("Client() was tried"))
    with pytest.raises(UsvtrackError, match="connection refused"):
        _connect(f"tcp://127.0.0.1:{_free_port()}", 600.0)
    with pytest.raises(UsvtrackError, match="not an address"):
        _connect("tcp://127.0.0.1", 600.0)
    path = sweep_file(tmp_path)
    # a real process with a 600 s timeout: if it waited for it, the 120 s limit would fail the test
    proc = subprocess.run([sys.executable, "-m", "usvtrack", "sweep", str(path), "--out", str(tmp_path / "out"),
                           "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--scheduler-timeout", "600"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    one_error_line(proc.stderr, "--scheduler", "connection refused")
    assert not (tmp_path / "out").exists()


def test_empty_scheduler_is_an_error(tmp_path, capsys):
    path = sweep_file(tmp_path)
    for address in ("", "  "):
        code, _, err = cli(capsys, "sweep", path, "--out", tmp_path / "out", "--scheduler", address)
        assert code == 2
        one_error_line(err, "--scheduler", "names no scheduler")
    with pytest.raises(UsvtrackError, match="names no scheduler"):
        ut.sweep.run_sweep(path, tmp_path / "out", scheduler="")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# 7. Python API


@pytest.mark.parametrize("source", [None, 5, [1, 2], b"sc.toml", 2.5, object()])
def test_load_scenario_of_a_wrong_type(source):
    with pytest.raises(UsvtrackTypeError, match="load_scenario") as info:
        ut.load_scenario(source)
    assert isinstance(info.value, TypeError)


def test_api_errors_are_usvtrack_errors_of_the_python_kind():
    sc = ut.load_scenario(SMALL)
    cases = [
        (lambda: ut.load_scenario({1: {}}), ConfigError, ValueError, "table keys must be strings"),
        (lambda: ut.load_scenario({"controller": {"kind": "pd", 3: 1}, "reference": {"kind": "line"}}),
         ConfigError, ValueError, "controller[3]"),
        (lambda: sc.updated([("controller.kp", 1.0)]), UsvtrackTypeError, TypeError, "mapping"),
        (lambda: sc.updated({("a", "b"): 1}), ConfigError, ValueError, "field paths must be strings"),
        (lambda: ut.simulate(SMALL), UsvtrackTypeError, TypeError, "load_scenario"),
        (lambda: ut.simulate(sc, progress=3), UsvtrackTypeError, TypeError, "progress"),
        (lambda: ut.simulate(sc, log="no"), UsvtrackTypeError, TypeError, "log"),
        (lambda: ut.Scenario(referenc=sc.reference, controller=sc.controller), UnknownFieldError, ValueError,
         "did you mean 'reference'"),
        (lambda: ut.Scenario(controller=sc.controller), ConfigError, ValueError, "reference"),
        (lambda: ut.control.PD(kpp=1.0), UnknownFieldError, ValueError, "did you mean 'kp'"),
        (lambda: ut.control.PD(1.0, 2.0, 3.0, 4.0, 5.0), UsvtrackTypeError, TypeError, "positional"),
        (lambda: ut.scenario.Simulation(dt=np.float32("nan")), ConfigError, ValueError, "finite"),
        (lambda: load_sweep(7), UsvtrackTypeError, TypeError, "load_sweep"),
        (lambda: load_sweep({"base": SMALL, "n": np.int64(-2)}), ConfigError, ValueError, "integer >= 1"),
    ]
    for call, kind, python_kind, needle in cases:
        with pytest.raises(kind) as info:
            call()
        assert isinstance(info.value, python_kind) and isinstance(info.value, UsvtrackError)
        assert needle in str(info.value), (needle, str(info.value))


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64, np.longdouble, np.int8, np.int16,
                                   np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64])
def test_numpy_scalars_are_numbers(dtype):
    plain = ut.load_scenario(SMALL).updated({"controller.kp": 2.0, "simulation.log_every": 2})
    numpy = ut.load_scenario(SMALL).updated({"controller.kp": dtype(2), "simulation.log_every": dtype(2),
                                             "initial.eta": np.array([0, 1, 0], dtype=dtype)})
    assert numpy.controller.kp == (2.0, 2.0, 2.0) and type(numpy.controller.kp[0]) is float
    assert numpy.simulation.log_every == 2 and type(numpy.simulation.log_every) is int
    a = ut.simulate(plain.updated({"initial.eta": [0.0, 1.0, 0.0]}))
    b = ut.simulate(numpy)
    assert np.array_equal(a.array("x", "y", "tau_u"), b.array("x", "y", "tau_u"))
    assert tomllib.loads(numpy.dumps()) == tomllib.loads(plain.updated({"initial.eta": [0.0, 1.0, 0.0]}).dumps())


def test_every_usvtrack_error_message_is_one_line():
    for err in (ScenarioFileError("a\nb"), OutputError("x\x00y"), StoreError("\x1b[2J"),
                ConfigError("a\nb", "v\n", "allowed\r")):
        text = str(err)
        assert text.isprintable(), repr(text)
