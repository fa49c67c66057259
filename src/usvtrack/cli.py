"""The ``usvtrack`` command line: run, reproduce, sweep, bench, tune, report, list.

Exit status (:data:`EXIT_STATUS`, shown by ``usvtrack --help``; docs/decisions.md): 0 ok; 1 a
simulation diverged (its outputs are written); 2 a mistake in the input or the environment (a bad
file or option, an unwritable or full disk, too little memory): one line ``usvtrack: error: ...``
on stderr, no traceback, nothing written; 3 an internal error: one line saying what failed and
where its traceback was saved (``--debug`` prints it instead); 130 interrupted (Ctrl-C; 143
SIGTERM, 141 a closed output pipe), with nothing partial left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import errno
import os
import signal
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

from . import __version__, interrupts
from .errors import UsvtrackError, one_line

EXIT_OK, EXIT_DIVERGED, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

EXIT_STATUS = """\
exit status:
  0    ok
  1    a simulation diverged (its outputs are written)
  2    a mistake in the input or the environment (a bad file or option, an unwritable
       or full disk, too little memory): one line on stderr, nothing written
  3    an internal error: one line saying what failed and where the traceback was
       saved (--debug prints it instead); please report it
  130  interrupted by Ctrl-C (143 SIGTERM, 141 closed output pipe); nothing partial
       is left behind

kill -USR1 <pid> prints where a running command is (each thread's Python stack) to
stderr, and the command carries on.
"""

#: errno values of OSErrors that are the environment's doing (exit 2), not a bug (exit 3).
ENVIRONMENT_ERRNOS = frozenset(getattr(errno, name) for name in (
    "ENOSPC", "EDQUOT", "EFBIG", "EACCES", "EPERM", "EROFS", "EIO", "ENOENT", "ENOTDIR", "EISDIR",
    "ENAMETOOLONG", "ELOOP", "EMFILE", "ENFILE", "ENOMEM", "ETXTBSY", "EBUSY", "EXDEV", "ENXIO",
    "ENODEV", "ESTALE", "ECONNREFUSED", "ETIMEDOUT", "EHOSTUNREACH", "ENETUNREACH") if hasattr(errno, name))


class CLIError(UsvtrackError):
    """A usage error detected by the CLI itself."""


def _formats(text: str) -> tuple[str, ...]:
    from .io import FORMATS

    out = tuple(f.strip() for f in text.split(",") if f.strip())
    if not out:
        raise argparse.ArgumentTypeError(f"{text!r} names no format (allowed: {', '.join(FORMATS)})")
    for f in out:
        if f not in FORMATS:
            raise argparse.ArgumentTypeError(f"unknown format {f!r} (allowed: {', '.join(FORMATS)})")
    return tuple(dict.fromkeys(out))


def _int_from(low: int):
    """An argparse type: an integer in [low, 2**31]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        if value > 2**31:
            raise argparse.ArgumentTypeError(f"must be <= 2**31, got {value}")
        return value
    return parse


_positive_int = _int_from(1)
_count = _int_from(0)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 0 < value < 1e6:
        raise argparse.ArgumentTypeError(f"must be > 0 and < 1e6 s, got {text}")
    return value


def _size(text: str) -> int:
    from .preflight import parse_size

    try:
        return parse_size(text, "--max-memory")
    except UsvtrackError as err:
        raise argparse.ArgumentTypeError(str(err).partition(": ")[2] or str(err)) from None


def _out_dir(path: str) -> Path:
    if not path.strip():
        raise CLIError("--out '': an output directory is required")
    if "\0" in path:
        raise CLIError(f"--out {path!r}: a path cannot contain a NUL character")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise CLIError(f"--out {path}: exists and is not a directory")
    return out


# ---------------------------------------------------------------------------------------------
# Commands


def cmd_run(args) -> int:
    from . import preflight
    from .io import OutputSet, save_timeseries, write_json, write_text
    from .progress import Progress
    from .scenario import load_scenario
    from .sim import simulate
    from .sim.simulate import prepare

    scenario = load_scenario(args.scenario)
    log = not args.no_log
    formats = args.format if log else ()
    with OutputSet(_out_dir(args.out), overwrite=args.overwrite, inputs=[args.scenario],
                   label=f"--out {args.out}") as outputs:
        preflight.check_scenario(scenario, args.max_memory)
        p = prepare(scenario)
        preflight.log_rows(p, log=log, max_memory=args.max_memory, formats=formats,
                           no_log_hint="--no-log")
        preflight.check_disk(outputs.parent, preflight.output_bytes(p, formats, log=log),
                             f"the outputs of {one_line(scenario.label())}")
        with Progress(scenario.simulation.n_steps, one_line(scenario.label()), "step", quiet=args.quiet) as bar:
            result = simulate(scenario, progress=bar.to, log=log, max_memory=args.max_memory)
        text = scenario.dumps()
        if formats:
            save_timeseries(outputs.path, result.columns, formats, metrics=result.metrics, scenario=text)
        write_json(outputs.path / "metrics.json", result.metrics)
        write_text(outputs.path / "scenario.toml", text)
        if log and not args.no_plots:
            from .plots import run_figures

            run_figures(result, outputs.path)
    _report_run(result, Path(args.out), quiet=args.quiet)
    return EXIT_DIVERGED if result.diverged else EXIT_OK


def _report_run(result, out: Path, *, quiet: bool):
    m = result.metrics
    if result.diverged:
        print(f"usvtrack: warning: {one_line(result.message)}", file=sys.stderr)
    if quiet:
        return
    settle = ", ".join(f"{k}: {'never' if v is None else f'{v:.4g} s'}" for k, v in m["settling_time"].items())
    print(f"{one_line(result.scenario.label())}: {result.status}, {m['steps']} steps in {m['wall_time_s']:.3g} s "
          f"({m['steps_per_second']:.3g} steps/s)")
    print(f"  settling time (max |e_i| < eps): {settle}")
    if "observer_settling_time" in m:
        obs = ", ".join(f"{k}: {'never' if v is None else f'{v:.4g} s'}"
                        for k, v in m["observer_settling_time"].items())
        print(f"  observer settling (||Θ - Θ̂||∞ < eps): {obs}")
    print(f"  written to {one_line(out)}/")


def cmd_list(args) -> int:
    from .config import Registry
    from .vessels.cybership2 import PARAMETER_SETS
    from .scenario import SECTIONS
    from .sim.integrators import METHODS

    if args.markdown:
        print(options_markdown(), end="")
        return EXIT_OK
    for section, reg in SECTIONS.items():
        if not isinstance(reg, Registry):
            if args.options:
                print(f"[{section}]")
                _print_options(reg)
            continue
        print(f"{section if section.endswith('s') else section + 's'} ({reg.kind_key} = ...):")
        for kind in reg.kinds():
            cls = reg.get(kind)
            print(f"  {kind:14s} {cls.summary}")
            if args.options:
                _print_options(cls, indent="      ")
            for title, variant in (cls.variants() if hasattr(cls, "variants") else []):
                print(f"      with {title}: {variant.summary}")
                if args.options:
                    _print_options(variant, indent="          ")
    print("parameter sets (vessel.params = ...):")
    for name in PARAMETER_SETS:
        print(f"  {name}")
    print("integration methods (simulation.method = ...):")
    for name, tab in METHODS.items():
        print(f"  {name:14s} {tab.doc} (order {tab.order})")
    return EXIT_OK


def _default(f):
    import dataclasses

    from .config import Component

    value = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    return value.to_table() if isinstance(value, Component) else value


def options_markdown() -> str:
    """The scenario-file reference (docs/scenarios.md), generated from the registered components."""
    from .config import Registry
    from .io import _toml_value
    from .scenario import SECTIONS

    def show(v):
        try:
            return _toml_value(v)
        except TypeError:
            return repr(v)

    out = ["# Scenario file reference", "",
           "Generated by `usvtrack list --markdown` from the components themselves (do not edit by hand).",
           "Every option is optional; the default is SPEC.md's where SPEC gives one. Units are SI.", ""]
    def table(cls, skip=()):
        fields = [f for f in cls.options() if f.name not in skip]
        if not fields:
            return ["No options.", ""]
        rows = ["| option | default | unit | SPEC | meaning |", "|---|---|---|---|---|"]
        for f in fields:
            m = f.metadata
            rows.append(f"| `{f.name}` | `{show(_default(f))}` | {m.get('unit', '')} | {m.get('spec', '')} "
                        f"| {m.get('doc', '').replace('|', chr(92) + '|')} |")
        return [*rows, ""]

    for section, reg in SECTIONS.items():
        classes = [(None, reg)] if not isinstance(reg, Registry) else [(k, reg.get(k)) for k in reg.kinds()]
        out.append(f"## `[{section}]`")
        out.append("")
        if isinstance(reg, Registry):
            default = f" (default `{reg.default}`)" if reg.default else " (required)"
            out.append(f"Select with `{reg.kind_key} = \"...\"`{default}.")
            out.append("")
        for kind, cls in classes:
            if kind is not None:
                out += [f"### `{reg.kind_key} = \"{kind}\"`", "", cls.summary or (cls.__doc__ or "").strip(), ""]
            subtables = _subtables(cls)
            out += table(cls, skip={name for name, sub in subtables if not isinstance(sub, Registry)})
            for title, variant in (cls.variants() if hasattr(cls, "variants") else []):  # per-vessel layouts
                out += [f"#### with `{title}`", "", variant.summary or (variant.__doc__ or "").strip(), ""]
                out += table(variant)
            for name, sub in subtables:   # e.g. [sensors.position], [environment.waves]
                members = [(k, sub.get(k)) for k in sub.kinds()] if isinstance(sub, Registry) else [(None, sub)]
                for kind2, cls2 in members:
                    title = f"[{section}.{name}]" + (f" {sub.kind_key} = \"{kind2}\"" if kind2 else "")
                    out += [f"### `{title}`", "", cls2.summary or (cls2.__doc__ or "").strip(), ""]
                    out += table(cls2)
    return "\n".join(out)


def _sub_table(f):
    """The component class of a field that is a sub-table, else None."""
    import dataclasses

    from .config import Component

    return type(f.default) if isinstance(f.default, Component) and f.default is not dataclasses.MISSING else None


def _subtables(cls) -> list:
    """(name, component class or registry) of a component's sub-tables: declared by the class
    (``subtables()``), or its fields whose default is a component (``[environment.current]``)."""
    if hasattr(cls, "subtables"):
        return cls.subtables()
    return [(f.name, _sub_table(f)) for f in cls.options() if _sub_table(f) is not None]


def _print_options(cls, indent: str = "  "):
    from .config import Registry

    subtables = _subtables(cls)
    skip = {name for name, sub in subtables if not isinstance(sub, Registry)}
    for f in cls.options():
        if f.name in skip:
            continue
        unit = f" [{f.metadata['unit']}]" if f.metadata.get("unit") else ""
        spec = f" ({f.metadata['spec']})" if f.metadata.get("spec") else ""
        print(f"{indent}{f.name} = {_default(f)!r}{unit}: {f.metadata.get('doc', '')}{spec}")
    for name, sub in subtables:
        members = [(k, sub.get(k)) for k in sub.kinds()] if isinstance(sub, Registry) else [(None, sub)]
        for kind, member in members:
            print(f"{indent}[.{name}]" + (f" {sub.kind_key} = {kind!r}" if kind else "") + f": {member.summary}")
            _print_options(member, indent + "    ")


def cmd_reproduce(args) -> int:
    from .io import OutputSet, reproduce_output
    from .paper import reproduce

    only = None
    if args.only is not None:
        only = [s.strip() for s in args.only.split(",") if s.strip()]
        if not only:
            raise CLIError(f"--only {args.only!r}: names no figure (e.g. --only 2,4b,6)")
    with OutputSet(_out_dir(args.out), owned=reproduce_output, marker="summary.json", overwrite=args.overwrite,
                   label=f"--out {args.out}", what="a reproduction") as outputs:
        summary = reproduce(outputs.path, only=only, jobs=args.jobs, quiet=args.quiet,
                            timeseries=args.timeseries or (), shown=Path(args.out))
    if not args.quiet:
        print(one_line_each(summary))
    return EXIT_OK


def one_line_each(text: str) -> str:
    """:func:`one_line` applied to each line of ``text``."""
    return "\n".join(one_line(line) for line in text.split("\n"))


def cmd_sweep(args) -> int:
    from .sweep import run_sweep

    if args.scheduler is not None and not args.scheduler.strip():
        raise CLIError("--scheduler '': names no scheduler; give an address such as tcp://host:8786, "
                       "or leave the option out to run locally")
    summary = run_sweep(args.sweep, _out_dir(args.out), workers=args.workers,
                        scheduler=args.scheduler, quiet=args.quiet, batch=args.batch,
                        scheduler_timeout=args.scheduler_timeout, repair=args.repair)
    if not args.quiet:
        print(one_line_each(summary))
    return EXIT_OK


def _names(text: str | None, flag: str) -> list[str] | None:
    if text is None:
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise CLIError(f"{flag} {text!r}: names nothing (a comma-separated list)")
    return names


def _check_scheduler(args):
    if args.scheduler is not None and not args.scheduler.strip():
        raise CLIError("--scheduler '': names no scheduler; give an address such as tcp://host:8786, "
                       "or leave the option out to run locally")


def cmd_bench(args) -> int:
    from .bench import run_bench

    _check_scheduler(args)
    summary = run_bench(args.suite, _out_dir(args.out), controllers=_names(args.controllers, "--controllers"),
                        tasks=_names(args.tasks, "--tasks"), conditions=_names(args.conditions, "--conditions"),
                        seeds=args.seeds, tune=args.tune, workers=args.workers, scheduler=args.scheduler,
                        scheduler_timeout=args.scheduler_timeout, batch=args.batch, quiet=args.quiet)
    if not args.quiet:
        print(one_line_each(summary))
    return EXIT_OK


def cmd_tune(args) -> int:
    from .bench import run_tune
    from .bench.tune import parse_bounds

    _check_scheduler(args)
    summary = run_tune(args.source, _out_dir(args.out), controller=args.controller,
                       params=_names(args.params, "--params"), bounds=parse_bounds(args.bounds),
                       budget=args.budget, seeds=args.seeds, validation_seeds=args.validation_seeds,
                       tasks=_names(args.tasks, "--tasks"), conditions=_names(args.conditions, "--conditions"),
                       seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                       scheduler_timeout=args.scheduler_timeout, overwrite=args.overwrite, quiet=args.quiet)
    if not args.quiet:
        print(one_line_each(summary))
    return EXIT_OK


def cmd_report(args) -> int:
    from .sweep.report import write_report

    paths = write_report(Path(args.dir))
    if not args.quiet:
        for p in paths:
            print(f"  {one_line(p)}")
    return EXIT_OK


class _HelpFormatter(argparse.HelpFormatter):
    """Wraps descriptions as usual; keeps the exit-status table as it is written."""

    def _fill_text(self, text, width, indent):
        if text.startswith("exit status:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usvtrack",
        description="Trajectory-tracking control of unmanned surface vehicles (Cybership II): "
                    "simulate scenarios, reproduce Zhai et al. (2024), run Monte-Carlo sweeps.",
        epilog=EXIT_STATUS, formatter_class=_HelpFormatter)
    parser.add_argument("--version", action="version", version=f"usvtrack {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an internal error, print the full traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def command(name, func, help, description, *, out: str | None = "output directory"):
        p = sub.add_parser(name, help=help, description=description, epilog=EXIT_STATUS,
                           formatter_class=_HelpFormatter)
        p.set_defaults(func=func)
        p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="on an internal error, print the full traceback")
        if out:
            p.add_argument("--out", required=True, metavar="DIR", help=out)
        return p

    def overwrite(p, what):
        p.add_argument("--overwrite", action="store_true",
                       help=f"replace the outputs of a previous {what} in DIR (as a whole)")

    p = command("run", cmd_run, "simulate one scenario file",
                "Simulate a scenario (TOML) and write timeseries, metrics.json, the resolved "
                "scenario.toml and plots into DIR, all together or not at all. DIR must be new, "
                "empty, or hold a previous run's outputs (with --overwrite).")
    p.add_argument("scenario", help="scenario file (TOML)")
    p.add_argument("--no-plots", action="store_true", help="do not draw figures")
    p.add_argument("--format", type=_formats, default=("csv", "mat"), metavar="FMT[,FMT]",
                   help="time-series formats: csv, mat, parquet (default: csv,mat)")
    p.add_argument("--no-log", action="store_true",
                   help="metrics only: no time series and no figures (any t_end fits in memory)")
    p.add_argument("--max-memory", type=_size, default=None, metavar="SIZE",
                   help="refuse runs whose log would need more memory than SIZE, e.g. 4G "
                        "(default: what is available; also USVTRACK_MAX_MEMORY)")
    overwrite(p, "run")

    p = command("reproduce", cmd_reproduce, "reproduce the paper's Figures 2-9, metrics and claims",
                "Run the scenario x controller matrix of the paper (SPEC §3.4) and write Figures "
                "2-9 (PNG, PDF), metrics.csv and claims.md into DIR, all together or not at all.")
    p.add_argument("--only", metavar="FIG[,FIG]", help="only these figures, e.g. 2,4b,6 (or fig6a)")
    p.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="parallel processes (default: all cores)")
    p.add_argument("--timeseries", type=_formats, default=None, metavar="FMT[,FMT]",
                   help="also write every run's time series (csv, mat, parquet) into DIR/runs/")
    overwrite(p, "reproduction")

    p = command("sweep", cmd_sweep, "run a Monte-Carlo / grid sweep",
                "Run every sample of a sweep file into a crash-safe store in DIR; rerunning the "
                "same command resumes. One process at a time works on a store.",
                out="output directory (the store)")
    p.add_argument("sweep", help="sweep file (TOML)")
    p.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                   help="local threads, or Dask tasks in flight (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--scheduler-timeout", type=_seconds, default=10.0, metavar="SECONDS",
                   help="how long to try to reach the scheduler (default: 10)")
    p.add_argument("--batch", type=_positive_int, default=None, metavar="N",
                   help="runs per batch between checkpoints (default: automatic)")
    p.add_argument("--repair", action="store_true",
                   help="recompute runs whose stored rows are damaged (kept aside in the store)")

    def parallel(p):
        p.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                       help="local threads, or Dask tasks in flight (default: all cores)")
        p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
        p.add_argument("--scheduler-timeout", type=_seconds, default=10.0, metavar="SECONDS",
                       help="how long to try to reach the scheduler (default: 10)")

    def selection(p):
        p.add_argument("--tasks", metavar="T1,T2", help="only these tasks of the suite")
        p.add_argument("--conditions", metavar="C1,C2", help="only these conditions of the suite")

    p = command("bench", cmd_bench, "rank controllers on a benchmark suite",
                "Run every controller of a suite on its tasks, conditions and seeds into a crash-safe "
                "store in DIR (rerunning the same command resumes), then write the leaderboard "
                "(DIR/leaderboard/: leaderboard.md, .html, .csv, figures). docs/benchmark.md.",
                out="output directory (the store and the leaderboard)")
    p.add_argument("suite", help="suite file (TOML), e.g. scenarios/bench/standard.toml")
    p.add_argument("--controllers", metavar="K1,K2",
                   help="only these controllers: names or kinds of the suite's, other kinds, or your own "
                        "classes as module:Class or path/to/file.py:Class")
    selection(p)
    p.add_argument("--seeds", type=_positive_int, default=None, metavar="N", help="only the first N seeds")
    p.add_argument("--tune", type=_positive_int, default=None, metavar="BUDGET",
                   help="tune every controller with BUDGET evaluations before ranking")
    parallel(p)
    p.add_argument("--batch", type=_positive_int, default=None, metavar="N",
                   help="runs per batch between checkpoints (default: automatic)")

    p = command("tune", cmd_tune, "tune a controller's parameters",
                "Optimise a controller's parameters (CMA-ES, log-scaled bounds) over the tasks of a "
                "suite or a scenario; write best.toml, history.csv, convergence.png and a validation on "
                "held-out seeds into DIR, all together or not at all. docs/benchmark.md.")
    p.add_argument("source", metavar="SCENARIO_OR_SUITE", help="scenario or suite file (TOML)")
    p.add_argument("--controller", required=True, metavar="KIND",
                   help="a controller of the suite (name or kind), a kind, or module:Class / file.py:Class")
    p.add_argument("--params", metavar="A,B", help="parameters to tune: options of the controller, name[i] "
                   "for one axis, observer.name (default: the controller's shipped list)")
    p.add_argument("--bounds", metavar="A=LO:HI,...", help="bounds, log-scaled (A=LO:HI:lin for linear); "
                   "default: the shipped ones, else [default/10, default*10]")
    p.add_argument("--budget", type=_positive_int, default=200, metavar="N", help="evaluations (default: 200)")
    p.add_argument("--seeds", type=_positive_int, default=None, metavar="N",
                   help="training seeds per task (default: the suite's tune.seeds, 1)")
    p.add_argument("--validation-seeds", type=_count, default=None, metavar="N",
                   help="held-out seeds per task after the training ones (default: the suite's, 2)")
    selection(p)
    p.add_argument("--seed", type=_count, default=0, metavar="S", help="seed of the optimiser (default: 0)")
    parallel(p)
    overwrite(p, "tuning")

    p = command("report", cmd_report, "figures and tables from a sweep directory",
                "Write report.md, report.html (self-contained) and PNG figures from the results "
                "store of a sweep into DIR/report/ (replaced as a whole).", out=None)
    p.add_argument("dir", help="sweep output directory")

    p = sub.add_parser("list", help="list vessels, parameter sets, references, disturbances, "
                                    "controllers, observers and methods")
    p.add_argument("--options", action="store_true", help="also every option with default and unit")
    p.add_argument("--markdown", action="store_true", help="print the scenario reference as Markdown")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (argparse's own errors exit with 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    with interrupts.handled(), warnings.catch_warnings():
        # NumPy's overflow warnings on extreme inputs are not for the user's terminal: the results
        # say it (non-finite values, divergence)
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return args.func(args)
        except UsvtrackError as err:
            _error(str(err))
            return EXIT_USAGE
        except KeyboardInterrupt as stop:                 # Ctrl-C, or SIGTERM (Terminated)
            return _stopped(isinstance(stop, interrupts.Terminated))
        except BrokenPipeError:   # the reader of our output went away (usvtrack list | head)
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 128 + getattr(signal, "SIGPIPE", 13)
        except OSError as err:
            if err.errno not in ENVIRONMENT_ERRNOS:
                return _internal_error(args, err)
            name = os.fsdecode(err.filename) if err.filename else ""
            where = f" {name[:60]}...{name[-60:]}" if len(name) > 160 else f" {name}" if name else ""
            _error(f"cannot access{where}: {err.strerror or err}")
            return EXIT_USAGE
        except MemoryError:
            _error("out of memory; nothing was written: lower simulation.t_end, raise simulation.log_every, "
                   "or use --no-log (metrics only)")
            return EXIT_USAGE
        except Exception as err:  # noqa: BLE001 - the one place that turns a bug into exit status 3
            if interrupts.requested():    # the stop's exception was replaced on its way (Numba)
                return _stopped(interrupts.requested() == getattr(signal, "SIGTERM", None))
            return _internal_error(args, err)


def _stopped(terminated: bool) -> int:
    """Exit status 143 (SIGTERM) or 130 (Ctrl-C), the outputs already cleaned up."""
    print("usvtrack: terminated" if terminated else "usvtrack: interrupted", file=sys.stderr)
    return 128 + signal.SIGTERM if terminated else EXIT_INTERRUPTED


def _error(message: str):
    print(f"usvtrack: error: {one_line(message)}", file=sys.stderr)


def _internal_error(args, err: BaseException) -> int:
    """Exit status 3: one line naming the error and where it happened, and the traceback either
    printed (``--debug``) or saved to a file."""
    text = traceback.format_exc()
    frames = traceback.extract_tb(err.__traceback__)
    ours = [f for f in frames if f"{os.sep}usvtrack{os.sep}" in f.filename] or frames
    where = ""
    if ours:
        f = ours[-1]
        parts = Path(f.filename).parts
        short = "/".join(parts[parts.index("usvtrack"):]) if "usvtrack" in parts else Path(f.filename).name
        where = f" at {short}:{f.lineno} ({f.name})"
    what = f"usvtrack {args.command}: internal error: {type(err).__name__}: {str(err)[:200]}{where}"
    if getattr(args, "debug", False):
        print(text, end="", file=sys.stderr)
        print(f"usvtrack: {one_line(what)}; please report it", file=sys.stderr)
        return EXIT_INTERNAL
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    try:
        fd, path = tempfile.mkstemp(prefix=f"usvtrack-crash-{stamp}-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8", errors="backslashreplace") as fh:
            fh.write(f"usvtrack {__version__}, Python {sys.version.split()[0]}, {sys.platform}\n"
                     f"argv: {sys.argv!r}\n\n{text}")
        saved = f"traceback saved to {path}"
    except OSError as save_err:
        saved = f"the traceback could not be saved ({save_err.strerror}); rerun with --debug to see it"
    print(f"usvtrack: {one_line(what)}; {saved}; please report it", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
