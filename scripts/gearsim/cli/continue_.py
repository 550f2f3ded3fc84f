"""``gear continue``: pseudo-arclength continuation of a periodic-orbit branch
(:mod:`gearsim.studies.orbit`)."""

from __future__ import annotations

import argparse
import pathlib
import sys

from .common import fmu_spec
from .orbit import add_orbit_arguments


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``continue`` subcommand to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "continue",
        help="continuation of a periodic-orbit branch in one parameter with PD, fold, NS and "
             "grazing points",
        description=(
            "Pseudo-arclength continuation of the Period-k orbit found at START (Newton "
            "shooting after a transient) towards END, through folds and its unstable parts; "
            "period doublings (PD), folds, branch points (BP), Neimark-Sacker points (NS) and "
            "grazing of the backlash boundaries are located by bisection, and at each PD the "
            "doubled branch is followed too (P1 -> P2 -> P4 -> ... up to --max-period). "
            "Writes DIR/branch.csv (value,period,stable,y,y_rate,max_multiplier,...), "
            "DIR/bifurcations.csv (type,value,period,multiplier_re,multiplier_im,...), "
            "DIR/branch.png and DIR/meta.json. Exit status 3 when no orbit is found at START."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_orbit_arguments(p)
    p.add_argument("--param", dest="param_range", required=True, metavar="NAME:START:END",
                   help="the continued parameter and its range, e.g. omega:0.8:1.2")
    p.add_argument("--step", type=float, default=None,
                   help="first arclength step (default (END − START)/50)")
    p.add_argument("--min-step", type=float, default=None,
                   help="smallest step before a branch stops (default 1e-6·|END − START|)")
    p.add_argument("--max-step", type=float, default=None,
                   help="largest step (default |END − START|/25)")
    p.add_argument("--max-steps", type=int, default=400, help="steps per branch at most")
    p.add_argument("--max-period", type=int, default=8,
                   help="follow doubled branches up to this period")
    p.add_argument("--no-switch", action="store_true",
                   help="do not switch onto the doubled branch at period doublings")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="stop every branch after S seconds in all (the results so far are "
                        "written)")
    p.add_argument("--p-tol", type=float, default=1e-7,
                   help="bisection tolerance of the located events in the parameter")
    p.add_argument("--sweep", default=None, metavar="DIR",
                   help="a sweep's folder whose Poincaré samples go under the branches in "
                        "branch.png")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (new, empty or an earlier continuation's, replaced "
                        "only when this one completes)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``continue`` subcommand from parsed arguments."""
    from ..settings import UsageError
    from ..studies.orbit import EXIT_NO_ORBIT, OrbitNotFound, continue_to_dir
    from ..validate import check_param_range, check_real, read_description

    path = fmu_spec(args.fmu)
    name, lo, hi = check_param_range(read_description(path), args.param_range)
    p_tol = check_real("--p-tol", args.p_tol)
    if p_tol <= 0:
        raise UsageError("--p-tol", args.p_tol, "a finite number > 0")
    try:
        continue_to_dir(path, pathlib.Path(args.out), param=name, lo=lo, hi=hi,
                        settings=args.settings, start=args.start, period=args.period,
                        transient=args.transient, tol=args.tol, max_iter=args.max_iter,
                        step=args.step, min_step=args.min_step, max_step=args.max_step,
                        max_steps=args.max_steps, max_period=args.max_period,
                        max_time=args.max_time, switch=not args.no_switch,
                        jacobian=args.jacobian, p_tol=p_tol, sweep=args.sweep,
                        title=args.title, quiet=args.quiet)
    except OrbitNotFound as e:
        print(f"gear continue: {e}", file=sys.stderr)
        return EXIT_NO_ORBIT
    return 0
