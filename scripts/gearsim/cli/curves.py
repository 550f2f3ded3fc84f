"""``gear curves``: PD and fold points of a continuation continued in a second parameter
(:mod:`gearsim.studies.curves`)."""

from __future__ import annotations

import argparse
import pathlib


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``curves`` subcommand to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "curves",
        help="curves of period doublings and folds in two parameters, from a continuation",
        description=(
            "Each PD and fold point located by `gear continue` (its folder, --from) is "
            "continued in a second parameter (--param2 NAME:END, from its value in that run) "
            "on the minimally augmented system P^k(x) = x, mu(DP^k) = -1 or +1. Writes "
            "DIR/curves.csv (type,x,y,...: x the continued parameter, y the second), "
            "DIR/curves.png (over a plane's cell map with --plane) and DIR/meta.json."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--from", dest="source", required=True, metavar="DIR",
                   help="the folder of a completed `gear continue`")
    p.add_argument("--param2", required=True, metavar="NAME:END",
                   help="the second parameter and where to continue it to, e.g. Fa:0.3; "
                        "NAME:LOW:HIGH continues each point both ways")
    p.add_argument("--steps", type=int, default=20, help="steps in the second parameter")
    p.add_argument("--types", default="PD,fold", help="which points: PD, fold or PD,fold")
    p.add_argument("--plane", default=None, metavar="DIR",
                   help="a plane over the same two parameters to draw the curves over")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="stop after S seconds (the curves so far are written)")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (new, empty or an earlier curves result)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``curves`` subcommand from parsed arguments."""
    from ..studies.curves import curves_to_dir

    name, *ends = args.param2.split(":")
    curves_to_dir(pathlib.Path(args.source), pathlib.Path(args.out), param2=name.strip(),
                  ends=[float(e) for e in ends], steps=args.steps,
                  types=tuple(t.strip() for t in args.types.split(",")), plane=args.plane,
                  max_time=args.max_time, title=args.title, quiet=args.quiet)
    return 0
