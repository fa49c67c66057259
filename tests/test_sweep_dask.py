"""``usvtrack sweep --scheduler``: a real Dask scheduler and worker (subprocesses on 127.0.0.1)
compute the same results as a local run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from usvtrack.cli import main  # noqa: E402
from sweep_helpers import comparable, store_rows  # noqa: E402

pytestmark = pytest.mark.skipif(os.name != "posix", reason="process groups are POSIX")


SWEEP = """\
name = "dask"
seed = 4
n = 4

[base]
reference = { kind = "ellipse" }
disturbance = { kind = "tv2" }
controller = { kind = "ptc_fttcs" }
observer = { kind = "ptc_smo" }
simulation = { t_end = 0.3, dt = 1e-4 }

[sample."initial.eta"]
kind = "uniform"
low = [-2.0, -2.0, -1.0]
high = [2.0, 2.0, 1.0]

[sample."controller.rho"]
kind = "choice"
values = [0.5, 1.0, -1.0]

[grid]
"controller.Td2" = [0.05, 0.1]

[[variant]]
name = "PTC-FTTCS"

[[variant]]
name = "ISMC"
controller = { kind = "ismc" }
observer = { kind = "none" }
"""


def _dask_cli(name: str) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    if exe.exists():
        return [str(exe), name]
    return [sys.executable, "-m", f"distributed.cli.dask_{name}"]


def _stop(proc: subprocess.Popen):
    """Terminate the process group of ``proc`` (SIGTERM, then SIGKILL)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
    try:  # whatever is left of the group (nanny, worker process)
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, request):
    """(address, directory) of a scheduler with one single-threaded worker."""
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    procs: list[subprocess.Popen] = []
    logs = []

    def finalize():
        for p in reversed(procs):
            _stop(p)
        for fh in logs:
            fh.close()

    request.addfinalizer(finalize)

    def spawn(argv, log_name):
        log = open(d / log_name, "w")
        logs.append(log)
        p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=d, start_new_session=True)
        procs.append(p)
        return p

    scheduler = spawn([*_dask_cli("scheduler"), "--host", "127.0.0.1", "--port", "0",
                       "--scheduler-file", str(sched_file), "--no-dashboard"], "scheduler.log")
    deadline = time.monotonic() + 60
    address = None
    while address is None:
        if scheduler.poll() is not None:
            pytest.fail("the Dask scheduler exited:\n" + (d / "scheduler.log").read_text())
        if time.monotonic() > deadline:
            pytest.fail("the Dask scheduler did not write its scheduler file:\n" + (d / "scheduler.log").read_text())
        try:
            address = json.loads(sched_file.read_text())["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            time.sleep(0.1)
    assert address.startswith("tcp://127.0.0.1:")

    spawn([*_dask_cli("worker"), "--scheduler-file", str(sched_file), "--nworkers", "1", "--nthreads", "1",
           "--no-dashboard", "--local-directory", str(d / "worker-space")], "worker.log")
    with distributed.Client(address, timeout="30s") as client:
        client.wait_for_workers(1, timeout=60)
        assert sum(client.nthreads().values()) == 1
    return address, d






@pytest.fixture(scope="module")
def local(cluster):
    _, d = cluster
    path = d / "dask.toml"
    path.write_text(SWEEP, encoding="utf-8")
    out = d / "local"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "-q"]) == 0
    header, rows = comparable(out / "runs.csv")
    # 4 samples x (2 PTC grid points + 1 ISMC); some PTC samples have an invalid rho
    assert len(rows) == 12
    statuses = {r["status"] for r in rows}
    assert statuses == {"ok", "error"}, statuses
    return path, (header, rows)


def run_on_cluster(address: str, path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "usvtrack", "sweep", str(path), "--out", str(out),
                           "--scheduler", address, "-q", *extra],
                          capture_output=True, text=True, timeout=300, cwd=path.parent)


@pytest.mark.parametrize("extra", [(), ("--batch", "1", "--workers", "3")], ids=["default", "batch1"])
def test_dask_results_equal_local(cluster, local, extra):
    address, d = cluster
    path, reference = local
    out = d / ("on_dask" + "_".join(extra))
    proc = run_on_cluster(address, path, out, *extra)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    header, rows = comparable(out / "runs.csv")
    assert sorted(int(r["index"]) for r in rows) == list(range(len(rows)))
    assert (header, rows) == reference

    # rerunning against the cluster is a no-op
    before = store_rows(out)
    again = run_on_cluster(address, path, out, *extra)
    assert again.returncode == 0, again.stderr
    assert store_rows(out) == before
    assert comparable(out / "runs.csv") == reference


def test_unreachable_scheduler_is_a_one_line_error_that_writes_nothing(tmp_path):
    import socket

    with socket.socket() as s:  # a port on which nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = tmp_path / "dask.toml"
    path.write_text(SWEEP, encoding="utf-8")
    out = tmp_path / "out"
    proc = run_on_cluster(f"tcp://127.0.0.1:{port}", path, out)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("usvtrack: error:") and "--scheduler" in lines[0]
    assert not out.exists(), sorted(p.name for p in out.iterdir())
