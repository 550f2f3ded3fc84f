"""``gear orbit``: a Period-k orbit by Newton shooting (:mod:`gearsim.studies.orbit`)."""

from __future__ import annotations

import argparse
import pathlib
import sys

from .common import SetAction, add_fmu_arguments, fmu_spec


def add_orbit_arguments(p: argparse.ArgumentParser) -> None:
    """The options ``orbit`` and ``continue`` share."""
    add_fmu_arguments(p, observe=False)
    p.add_argument("--period", type=int, default=1, metavar="K",
                   help="k of the Period-k orbit (fixed point of the k-th power of the map)")
    p.add_argument("--transient", type=int, default=1000, metavar="P",
                   help="mesh periods integrated before Newton starts (0: from --start)")
    p.add_argument("--start", nargs="+", action=SetAction,
                   default={}, metavar="NAME=VALUE",
                   help="start values of the transient (state variables by FMI name, e.g. "
                        "delta13=0.3 state[1]=0.01); the others at the FMU's start state")
    p.add_argument("--tol", type=float, default=1e-10,
                   help="Newton tolerance: max |P^k(x) − x| (dimensionless state units)")
    p.add_argument("--max-iter", type=int, default=40, help="Newton iterations at most")
    p.add_argument("--jacobian", choices=("auto", "fmu", "central"), default="auto",
                   help="the map's Jacobian: the FMU's monodromy outputs (fmu), central "
                        "difference quotients (central), or the FMU's when it has them")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``orbit`` subcommand to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "orbit",
        help="a Period-k orbit by Newton shooting, its Floquet multipliers and eigenvector",
        description=(
            "Newton shooting on P^k(x) = x, x the oscillatory state on the Poincaré section "
            "phi = 0, through the FMU (reset, start state, k mesh periods). Writes "
            "DIR/orbit.json: period, fixed_point, multipliers ([re, im] by decreasing "
            "modulus), stable, residual, iterations, the leading multiplier's eigenvector, "
            "the smallest distance to the backlash boundaries. Exit status 3 when Newton does "
            "not converge (nothing written)."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_orbit_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (new, empty or an earlier orbit's)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``orbit`` subcommand from parsed arguments."""
    from ..studies.orbit import EXIT_NO_ORBIT, OrbitNotFound, orbit_to_dir

    try:
        orbit_to_dir(fmu_spec(args.fmu), pathlib.Path(args.out), settings=args.settings,
                     start=args.start, period=args.period, transient=args.transient,
                     tol=args.tol, max_iter=args.max_iter, jacobian=args.jacobian,
                     quiet=args.quiet)
    except OrbitNotFound as e:
        print(f"gear orbit: {e}", file=sys.stderr)
        return EXIT_NO_ORBIT
    return 0
