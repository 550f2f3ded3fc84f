"""``./scripts/gear`` (the ``gear`` entry point): the command line of the harness.

Subcommands: ``sweep`` (bifurcation diagram with λ₁), ``plane`` (parameter-plane cell map),
``orbit`` (a Period-k orbit by Newton shooting), ``continue`` (a branch of them with its
bifurcations), ``curves`` (its PD and fold points in a second parameter),
``basins`` (basins of attraction over a grid of start values),
``paper`` (figure presets), ``couple`` (a drivetrain run-up co-simulated with motor and load
FMUs), ``ssp`` (write that drivetrain as an SSP file) and ``report`` (the index page of a
results folder). Run ``./scripts/gear SUBCOMMAND --help``.

This layer parses arguments and calls the package; nothing else in the package imports it.
Building the parser loads no numerical library: each subcommand imports what it needs when it
runs (``gear plane`` loads dask only when it uses a cluster, matplotlib only for the figure).
Importing this module loads nothing of the harness either (the subcommands' modules load when
the parser is built): :func:`console` starts ``gear plane``'s figure process first of all.
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    import argparse

__all__ = ["main", "console", "build_parser"]

#: The commands that write an ``--out`` folder: each run holds the folder's lock
#: (:mod:`gearsim.outlock`), so a second run into it refuses at once.
LOCKED = ("sweep", "plane", "basins", "orbit", "continue", "curves", "paper", "couple")


#: The subcommands (:func:`build_parser`).
COMMANDS = ("sweep", "plane", "basins", "paper", "couple", "ssp", "report", "orbit",
            "continue", "curves")
#: The commands whose figure is drawn by a helper process (:mod:`gearsim.plot.process`) that
#: :func:`console` starts before anything else is imported, with the command's ``prepare``.
EARLY_FIGURES = ("plane",)


def build_parser() -> argparse.ArgumentParser:
    import argparse

    from ..validate import add_size_option
    from . import basins, continue_, couple, curves, orbit, paper, plane, report, sweep

    ap = argparse.ArgumentParser(
        prog="gear",
        description="Analysis harness of the CombiningGear FMU (and any gear FMU with the same "
                    "conventions): bifurcation sweeps with λ₁, parameter planes, paper figures, "
                    "periodic orbits with their multipliers, continuation of their branches "
                    "and bifurcation curves, and drivetrain co-simulation.",
        epilog="Every input is checked before anything runs or is written: a refusal is one "
               "line (the option or variable, the value, what is allowed) with exit status 2. "
               "Runs estimated to need more than 4 GiB of memory or disk are refused unless "
               "--allow-large (sweep, plane, couple). An earlier result in --out is replaced "
               "only when the new run completes. Exit status 1: a run-time failure (full or "
               "read-only disk; internal errors leave a log with the traceback); 130/143: "
               "stopped by Ctrl-C/SIGTERM.",
    )
    sub = ap.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True
    add_size_option(sweep.register(sub))
    add_size_option(plane.register(sub))
    add_size_option(basins.register(sub))
    paper.register(sub)
    add_size_option(couple.register(sub))
    report.register(sub)
    orbit.register(sub)
    continue_.register(sub)
    curves.register(sub)
    return ap


def console() -> None:
    """The ``gear`` program (``scripts/pyproject.toml``): :func:`main` on the command line,
    then the end of the process.

    Before any numerical library loads, OpenBLAS is asked for one thread
    (``OPENBLAS_NUM_THREADS=1`` unless the environment sets it): the harness's linear algebra is
    on matrices of at most 25 × 25 and its parallelism is its own (a thread per core, dask
    workers), and an OpenBLAS thread per core otherwise spins after each small product, in this
    process, the figure's helper and every worker. When :func:`main` has returned and no other
    non-daemon thread runs, the process ends with :func:`os._exit` after the ``atexit``
    handlers and a flush of the standard streams: every file is written and closed by then,
    and tearing down an interpreter with numpy, fmpy and netCDF4 loaded (a last garbage
    collection of everything, HDF5's own exit) took 0.13–0.25 s of a 2-second plane.

    From its first line Ctrl-C and SIGTERM stop it as they stop a command
    (:func:`gearsim.cli.stops.stop_signals`, which the command sets up again once its arguments
    are parsed): while it starts (the figure's helper, the imports, the parser) a signal ends
    it with the same one line ``gear COMMAND: stopped by SIGINT`` and status 130 or 143,
    nothing written yet, instead of a traceback (SIGINT) or an end by the signal (SIGTERM).
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from .stops import stop_signals

    argv = sys.argv[1:]
    with stop_signals() as stopped:
        try:
            early = early_figures(argv)
            code = main() if early is None else main(early=early)
        except KeyboardInterrupt:  # stopped before the command's own handling began
            command = f" {argv[0]}" if argv and argv[0] in COMMANDS else ""
            print(f"gear{command}: {stopped.reason or 'interrupted'}", file=sys.stderr)
            code = stopped.status
        others = [t for t in threading.enumerate()
                  if t is not threading.main_thread() and not t.daemon and t.is_alive()]
        if others:
            sys.exit(code)  # they are waited for as at any exit
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)


def early_figures(argv: Sequence[str]):
    """For a command of :data:`EARLY_FIGURES` (not asked for its help), the helper process
    that draws its figure, started now (:class:`gearsim.plot.process.FigureProcess`): it
    imports matplotlib while this process imports the harness and parses the arguments, which
    moves a 2 × 1 plane's end forward by the time those take (0.1–0.2 s). None otherwise."""
    if not argv or argv[0] not in EARLY_FIGURES or any(a in ("-h", "--help") for a in argv):
        return None
    from ..plot.process import FigureProcess

    return FigureProcess()


def main(argv: Sequence[str] | None = None, *, early=None) -> int:
    """Parse, validate (a refusal: one line, exit status 2, nothing written), then run. User
    errors at run time (a full or read-only disk, an unreachable cluster) are one line with
    status 1; an internal error is a one-line summary and the path of a log with the traceback;
    Ctrl-C and SIGTERM stop once, with status 130 and 143. ``early``: what :func:`console`
    started for the command before parsing it (:func:`early_figures`), used in place of the
    command's ``prepare`` and stopped when the command returns."""
    try:
        return _run(build_parser().parse_args(argv), argv, early)
    except BaseException:
        if early is not None:
            early.close()  # refused, asked for --help, or stopped before the command ran
        raise


def _run(args: argparse.Namespace, argv: Sequence[str] | None, early) -> int:
    from ..settings import UsageError
    from ..validate import EXIT_USAGE, check_command
    from .common import checked_settings, describe_os_error, fmu_spec, internal_error
    from .stops import stop_signals

    prog = f"gear {args.command}"
    checked: dict = {}
    # What a command starts before its inputs are checked (``gear plane``: the process that
    # draws its figure imports matplotlib meanwhile); stopped when the command returns.
    prepare = getattr(args, "prepare", None)
    if early is not None and prepare is None:
        early.close()  # parsed as another command than the one it was started for
        early = None
    args.early = early
    with stop_signals() as stopped:
        try:
            if prepare is not None and args.early is None:
                args.early = prepare(args)
            path = None
            if getattr(args, "fmu", None) is not None and hasattr(args, "settings"):
                try:
                    path = fmu_spec(args.fmu)
                except FileNotFoundError as e:
                    raise UsageError("FMU", args.fmu, f"CombiningGear, SpurGearPair or an "
                                                      f"existing .fmu ({e})") from None
            # The one validation step: every input of the command, before anything runs.
            checked = check_command(args, path) or {}
            if path is not None:
                observe = getattr(args, "observe", None)
                # The default delta13 falls back to the FMU's first recorded variable.
                extra = [getattr(args, "param", None), None if observe == "delta13" else observe]
                args.settings = checked_settings(path, args.settings or {}, extra)
            if args.command in LOCKED and getattr(args, "out", None):
                from ..outlock import FolderBusy, out_lock

                try:
                    lock = out_lock(args.out)
                    lock.__enter__()
                except FolderBusy as e:
                    print(f"{prog}: --out {e}", file=sys.stderr)
                    return EXIT_USAGE
                try:
                    return int(args.func(args) or 0)
                finally:
                    lock.__exit__(None, None, None)
            return int(args.func(args) or 0)
        except KeyboardInterrupt:
            print(f"{prog}: {stopped.reason or 'interrupted'}", file=sys.stderr)
            return stopped.status
        except Exception as e:  # noqa: BLE001 - sorted below
            if stopped.reason is not None:
                # The stop signal's KeyboardInterrupt came back as another exception: numpy's
                # import, interrupted, raises ImportError. The run was stopped all the same.
                print(f"{prog}: {stopped.reason}", file=sys.stderr)
                return stopped.status
            if isinstance(e, UsageError):
                print(f"{prog}: {e}", file=sys.stderr)
                return EXIT_USAGE
            if isinstance(e, OSError):
                print(f"{prog}: {describe_os_error(e, checked)}", file=sys.stderr)
                return 1
            # An internal error: summary + log.
            print(f"{prog}: {internal_error(e, argv)}", file=sys.stderr)
            return 1
        finally:
            if args.early is not None:
                args.early.close()


if __name__ == "__main__":
    sys.exit(main())
