"""Checks before any work: what a run would need (steps, memory, disk), against what there is.

Everything here runs before a simulation starts or a file is written, so that a run that cannot
finish is refused at once, with one line saying how much it would need and what to change,
instead of failing after hours (or allocating without bound). The checks:

* the arguments of :func:`usvtrack.simulate` have the right types;
* the arrays sized by options (the command queue of a control ``delay``) fit in memory;
* the log — ``n_steps // log_every + 3`` rows of ``len(prepare(scenario).labels)`` float64
  columns, the layout of :func:`usvtrack.sim.simulate.simulate` — fits in the memory available
  (``/proc/meminfo`` MemAvailable, and the cgroup limit of a container) and under an optional cap
  (``max_memory``, ``usvtrack run --max-memory``, or the environment variable
  ``USVTRACK_MAX_MEMORY``), with the overhead of assembling and writing it;
* the files a run writes fit on the disk of the output directory.

Sizes are computed on Python integers, so no product can overflow.
"""

from __future__ import annotations

import math
import os
import re
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import ConfigError, ResourceError, UsvtrackTypeError, _show

if TYPE_CHECKING:
    from .scenario import Scenario
    from .sim.simulate import Prepared

#: Environment variable with a cap on the memory a run plans to use (e.g. ``8G``).
CAP_VARIABLE = "USVTRACK_MAX_MEMORY"
#: Share of the available memory a run may plan to use (the rest is the process, figures, the OS).
MEMORY_SHARE = 0.8
#: Peak memory of a run relative to its log (float64 rows x columns): simulate() adds the
#: derived columns of ``assemble`` (errors, nu_d, theta_err); writing a format adds the copies
#: its writer makes (Arrow copies every column it writes). Measured with peak RSS on a 64 MB log
#: (40 columns): simulate 1.31, with CSV 2.45, .mat 1.39, Parquet 3.56.
PEAK_SIMULATE = 1.4
PEAK_WRITE = {"csv": 2.6, "mat": 1.5, "parquet": 3.7}
#: Bytes per value of each output format, measured on the same run: CSV at full double
#: precision 17.6, .mat (compressed) 5.1, Parquet 7.9; the files hold about 1.25 columns per
#: logged column (errors, nu_d, theta_err are derived).
BYTES_PER_VALUE = {"csv": 18, "mat": 6, "parquet": 8}
OUTPUT_COLUMNS = 1.25
#: Allowance for metrics.json, scenario.toml and the figures of one run.
FIXED_OUTPUT_BYTES = 4 * 2**20

#: Allocations below this size are not checked against the memory available (unless capped).
SMALL = 64 * 2**20

_UNITS = {"": 1, "B": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40, "P": 2**50}


# ---------------------------------------------------------------------------------------------
# sizes


def parse_size(text: str | int | float, what: str = "size") -> int:
    """Bytes in ``"8G"``, ``"512M"``, ``"1.5GiB"``, ``"2e9"`` (binary units: K = 1024 B)."""
    allowed = "must be a size such as 8G, 512M or 2e9 (bytes)"
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ConfigError(what, text, allowed)
    if isinstance(text, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*([KMGTP]?)(?:i?B)?\s*", text, re.I)
        if not match:
            raise ConfigError(what, text, allowed)
        value, unit = float(match.group(1)), match.group(2).upper()
    else:
        try:
            value, unit = float(text), ""
        except OverflowError:
            value, unit = math.inf, ""
    size = value * _UNITS[unit]
    if not math.isfinite(size) or size < 1 or size >= 2**63:
        raise ConfigError(what, text, "must be a size of at least 1 byte and below 8 EiB")
    return int(size)


def format_size(n: float) -> str:
    """``1536`` -> ``"1.5 KiB"``; up to EiB, then powers of ten."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if abs(n) < 1024 or unit == "EiB":
            break
        n /= 1024
    if abs(n) >= 1024:
        return f"{n:.3g} {unit}"
    return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _stat_value(path: str, key: str) -> int:
    try:
        for line in Path(path).read_text().splitlines():
            name, _, value = line.partition(" ")
            if name == key and value.strip().isdigit():
                return int(value)
    except OSError:
        pass
    return 0


def available_memory() -> int | None:
    """Bytes of memory a new allocation can get: MemAvailable, lowered to what the cgroup
    (container) limit leaves; ``None`` where neither can be read."""
    found = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
                break
    except (OSError, ValueError, IndexError):
        pass
    if not found and hasattr(os, "sysconf"):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError):
            pass
    for limit, usage, stat, inactive in (
            ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current", "/sys/fs/cgroup/memory.stat",
             "inactive_file"),
            ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes",
             "/sys/fs/cgroup/memory/memory.stat", "total_inactive_file")):
        lim, used = _read_int(limit), _read_int(usage)
        if lim is not None and used is not None and lim < 2**60:
            found.append(max(0, lim - used + _stat_value(stat, inactive)))
    return min(found) if found else None


def memory_budget(max_memory: int | str | None = None) -> tuple[int | None, str]:
    """(bytes a run may plan to use, where that limit comes from) — ``None`` if unknown."""
    options = []
    available = available_memory()
    if available is not None:
        options.append((int(available * MEMORY_SHARE), f"{format_size(available)} of memory available"))
    cap = max_memory if max_memory is not None else os.environ.get(CAP_VARIABLE) or None
    if cap is not None:
        where = "the memory cap" if max_memory is not None else f"the cap {CAP_VARIABLE}"
        size = parse_size(cap, "max_memory" if max_memory is not None else CAP_VARIABLE)
        options.append((size, f"{where} is {format_size(size)}"))
    if not options:
        return None, ""
    return min(options)


def _small(need: int, max_memory) -> bool:
    """Whether ``need`` bytes are below :data:`SMALL` with no cap set: not checked, so that a short
    run does not read the memory available (five files, a good part of a short run's fixed cost)."""
    return need < SMALL and max_memory is None and not os.environ.get(CAP_VARIABLE)


# ---------------------------------------------------------------------------------------------
# simulate()


def check_arguments(scenario, progress=None, log=True) -> None:
    """The arguments of :func:`usvtrack.simulate`."""
    from .scenario import Scenario

    if not isinstance(scenario, Scenario):
        hint = " (a dictionary or file: usvtrack.load_scenario(...) first)" if isinstance(
            scenario, (dict, str, os.PathLike)) else ""
        raise UsvtrackTypeError(f"simulate: scenario = {_show(scenario)}: must be a usvtrack.Scenario{hint}")
    if progress is not None and not callable(progress):
        raise UsvtrackTypeError(f"simulate: progress = {_show(progress)}: must be callable as "
                                "progress(done, total) or None")
    if not isinstance(log, bool) and not (type(log).__module__ == "numpy" and type(log).__name__ == "bool_"):
        raise UsvtrackTypeError(f"simulate: log = {_show(log)}: must be True or False")


def check_scenario(scenario: "Scenario", max_memory=None) -> None:
    """Arrays that options size, before :func:`~usvtrack.sim.simulate.prepare` allocates them:
    the command queue of the control delay (``delay // m + 1`` commands)."""
    from .sim.kernel import queue_row

    m, delay = scenario.control_timing()
    slots = delay // m + 1
    need = slots * queue_row(len(scenario.actuators.command_labels)) * 8
    if _small(need, max_memory):
        return
    budget, source = memory_budget(max_memory)
    if budget is not None and need > budget:
        raise ResourceError(
            f"controller.delay = {scenario.controller.delay:g} s queues {slots:.4g} commands "
            f"({format_size(need)}), more than the {format_size(budget)} this run may use ({source}): "
            "shorten the delay or lower the control rate")


def log_rows(p: "Prepared", *, log: bool = True, max_memory=None, formats: Iterable[str] = (),
             no_log_hint: str = "simulate(..., log=False)") -> int:
    """Rows of the log of prepared run ``p`` (``n_steps // log_every + 3``, or 1 without a log),
    after checking that it fits; ``formats``: the caller also writes it in these formats."""
    if not log:
        return 1
    sim = p.scenario.simulation
    rows, cols = p.n_steps // sim.log_every + 3, len(p.labels)
    need = rows * cols * 8
    formats = tuple(formats)
    peak = max([PEAK_SIMULATE, *(PEAK_WRITE[f] for f in formats)])
    writing = bool(formats)
    if _small(need * peak, max_memory):
        return rows
    budget, source = memory_budget(max_memory)
    if budget is None or need * peak <= budget:
        return rows
    # the smallest log_every that fits, if any does
    fit_rows = int(budget / (peak * cols * 8)) - 3
    advice = ""
    if fit_rows >= 1:
        advice = (f"set simulation.log_every >= {-(-p.n_steps // fit_rows)} or simulation.t_end <= "
                  f"{fit_rows * sim.log_every * sim.dt:.4g} s, or ")
    raise ResourceError(
        f"simulation.t_end = {sim.t_end:g} s at dt = {sim.dt:g} s is {p.n_steps:.4g} steps; its log "
        f"({rows:.4g} rows x {cols} columns x 8 B = {format_size(need)}, about {format_size(need * peak)} "
        f"with {'writing' if writing else 'its derived columns'}) exceeds the {format_size(budget)} this "
        f"run may use ({source}): {advice}run without a log ({no_log_hint}: metrics only)")


# ---------------------------------------------------------------------------------------------
# outputs


def output_bytes(p: "Prepared", formats: Iterable[str], *, log: bool = True) -> int:
    """Estimated size of the files of prepared run ``p``: its time series in ``formats`` plus
    the fixed files."""
    if not log:
        return FIXED_OUTPUT_BYTES
    rows = p.n_steps // p.scenario.simulation.log_every + 3
    values = rows * math.ceil(len(p.labels) * OUTPUT_COLUMNS)
    return FIXED_OUTPUT_BYTES + sum(values * BYTES_PER_VALUE[f] for f in formats)


def check_disk(directory: Path, need: int, what: str) -> None:
    """Refuse if the file system of ``directory`` (an existing directory) has less than ``need``
    bytes free."""
    try:
        free = shutil.disk_usage(directory).free
    except OSError:
        return
    if need > free:
        raise ResourceError(f"{what} would need about {format_size(need)} on disk; {directory} has "
                            f"{format_size(free)} free: free some space, choose another --out, write "
                            "fewer formats (--format), or raise simulation.log_every")
