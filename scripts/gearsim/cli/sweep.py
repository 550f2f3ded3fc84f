"""``gear sweep``: a bifurcation sweep of one parameter (:mod:`gearsim.studies.sweep`)."""

from __future__ import annotations

import argparse
import pathlib

from .common import add_fmu_arguments, fmu_spec


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "sweep",
        help="bifurcation diagram (orbit diagram) with λ₁ against one parameter",
        description=(
            "Bifurcation sweep: Poincaré samples of the observed variable once per mesh "
            "period after a transient, λ₁ and the class of each parameter value. Continuation "
            "(the state carried from one value to the next) unless --fresh. Writes "
            "DIR/sweep.csv (direction,value,sample,y,y_rate), DIR/summary.csv "
            "(direction,value,class,period,lle), DIR/detail.csv, DIR/sweep.png, DIR/meta.json."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_fmu_arguments(p)
    p.add_argument("--param", required=True, help="FMI name of the swept parameter (or input)")
    p.add_argument("--start", type=float, required=True, help="first value")
    p.add_argument("--stop", type=float, required=True, help="last value")
    p.add_argument("--num", type=int, required=True, help="number of values (linspace)")
    p.add_argument("--direction", choices=("up", "down", "both"), default="up",
                   help="up: start → stop; down: stop → start; both: up, then down continuing")
    p.add_argument("--fresh", action="store_true",
                   help="start every value afresh from the initial state (no continuation)")
    p.add_argument("--transient", type=int, default=500, metavar="P",
                   help="transient mesh periods per value (Ttr)")
    p.add_argument("--record", type=int, default=200, metavar="P",
                   help="recorded mesh periods (Poincaré samples) per value (n)")
    p.add_argument("--lyapunov", type=int, choices=(0, 1, 2), default=2,
                   help="λ₁ method of the FMU: 0 off, 1 two trajectories, 2 variational")
    p.add_argument("--eps1", type=float, default=1e-2, help="ε₁: periodicity tolerance")
    p.add_argument("--eps2", type=float, default=1e-4, help="ε₂: period-resolution tolerance")
    p.add_argument("--kmax", type=int, default=64, help="largest period classified")
    p.add_argument("--lle-estimate", choices=("fit", "ends"), default="fit",
                   help="λ₁ over the recorded window: least-squares slope of the FMU's "
                        "Lyapunov sum (read every 8 periods) or Δsum/Δtime of its end points")
    p.add_argument("--ensemble", type=int, default=0, metavar="N",
                   help="with --fresh: the values as members of FMU ensembles of at most N "
                        "(same results; 1: one by one; 0: chosen for this CPU); not when "
                        "--param changes the mesh period (omega) or without --fresh")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (new, empty, or a previous sweep's, whose results are "
                        "replaced only when this sweep completes)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand from parsed arguments."""
    from ..studies.sweep import sweep_to_dir

    sweep_to_dir(
        fmu_spec(args.fmu), pathlib.Path(args.out), param=args.param, start=args.start,
        stop=args.stop,
        num=args.num, direction=args.direction, fresh=args.fresh, transient=args.transient,
        record=args.record, settings=args.settings, observe=args.observe,
        lyapunov_method=args.lyapunov, eps1=args.eps1, eps2=args.eps2, kmax=args.kmax,
        lle_estimate=args.lle_estimate, title=args.title,
        allow_large=getattr(args, "allow_large", False), ensemble=args.ensemble,
    )
    return 0
