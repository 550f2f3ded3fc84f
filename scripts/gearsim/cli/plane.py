"""``gear plane``: the cell map of a parameter plane (:mod:`gearsim.studies.plane`)."""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
from typing import Mapping

from ..compute.grid import CATEGORY_NAMES, DEFAULT_KEEP_SAMPLES
from ..settings import UsageError, parse_settings
from .common import add_fmu_arguments


HELP = "2-D parameter-plane cell map (classified Period-k / QP / chaos per cell), on dask"
DESCRIPTION = (
    "Cell map of a 2-D parameter plane (the cell-mapping method of Lin, Wang, Dowell and Dong, "
    "the paper the model follows; see modelDescription/documentation/model.md): each "
    "cell centre START + (i + 0.5)(STOP - START)/N is simulated for --transient + --record mesh "
    "periods and classified from its Poincaré samples (Period-k, QP, chaos, unconverged, "
    "failed) with the largest Lyapunov exponent. Runs in this process on a thread per core, or "
    "on dask.distributed (a LocalCluster of --workers processes, or --scheduler); finished "
    "blocks go to DIR/blocks as they complete, so an interrupted plane continues with "
    "--resume. Writes DIR/plane.nc (xarray, NetCDF-4), DIR/plane.csv (x,y,class,period,lle) "
    "and DIR/plane.png.")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``plane`` subcommand to ``subparsers`` (an argparse ``_SubParsersAction``)."""
    p = subparsers.add_parser(
        "plane", help=HELP, description=DESCRIPTION)
    add_fmu_arguments(p)  # FMU, --set NAME=VALUE ... (into args.settings), --observe VAR
    p.add_argument("--x", required=True, metavar="NAME:START:STOP:N", help="horizontal axis")
    p.add_argument("--y", required=True, metavar="NAME:START:STOP:N", help="vertical axis")
    p.add_argument("--transient", type=int, default=1000, metavar="P",
                   help="mesh periods dropped per cell (Ttr; default %(default)s)")
    p.add_argument("--record", type=int, default=1000, metavar="P",
                   help="Poincaré samples (mesh periods) recorded per cell (default %(default)s)")
    p.add_argument("--init", choices=("fixed", "continuation"), default="fixed",
                   help="fixed initial state per cell (default), or continuation: "
                        "serpentine within each block from the neighbour's final state")
    p.add_argument("--block", default=None, metavar="ROWSxCOLS",
                   help="cells per task (default 1 x min(nx, 32)); part of the result for "
                        "--init continuation")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="existing dask scheduler, e.g. tcp://host:8786 (default: none)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster workers (default: no cluster, this process on a thread "
                        "per core, at most one per block; 0: serial, one thread)")
    p.add_argument("--resume", action="store_true",
                   help="keep the finished blocks of an interrupted run of the same plane")
    p.add_argument("--lyapunov", type=int, choices=(0, 1, 2), default=2,
                   help="largest Lyapunov exponent: 0 none, 1 two trajectories, 2 variational "
                        "(default %(default)s)")
    p.add_argument("--lyapunov-cells", choices=("all", "aperiodic"), default="all",
                   help="all: λ₁ over the recorded window of every cell; aperiodic: λ₁ only "
                        "for cells whose first half of the window is not periodic, over the "
                        "second half (faster; periodic cells then have no λ₁, so a periodic "
                        "orbit unstable across the symmetric subspace is not flagged)")
    p.add_argument("--ensemble", type=int, default=0, metavar="N",
                   help="cells per FMU instance, integrated in lockstep in the CPU's vector "
                        "lanes (same results as one by one): at most N members (1: cell by "
                        "cell, the single-instance path); default 0: chosen for this CPU "
                        "(8 per lane: 32 with AVX2). Cells that cannot be "
                        "members (--init continuation, adaptive, energy_balance, axes that "
                        "change the mesh period within a block, ...) run one by one")
    p.add_argument("--stability", action="store_true",
                   help="for each periodic cell, Newton shooting from its end state onto its "
                        "Period-k orbit (the FMU's monodromy) and the orbit's Floquet "
                        "multipliers: cells with a multiplier outside the unit circle are "
                        "flagged unstable (hatched in plane.png), Newton failures too; "
                        "time excitation only")
    p.add_argument("--stability-tol", type=float, default=1e-3, metavar="TOL",
                   help="|μ| > 1 + TOL is unstable (default %(default)s)")
    p.add_argument("--overlay", default=None, metavar="CURVES_CSV",
                   help="draw the bifurcation curves of a curves.csv (./scripts/gear curves) "
                        "over the cell map")
    p.add_argument("--eps1", type=float, default=1e-2,
                   help="periodicity tolerance (paper ε₁; default %(default)s)")
    p.add_argument("--eps2", type=float, default=1e-4,
                   help="period tolerance (paper ε₂; default %(default)s)")
    p.add_argument("--kmax", type=int, default=64,
                   help="largest period k tried (default %(default)s)")
    p.add_argument("--keep-samples", type=int, default=DEFAULT_KEEP_SAMPLES, metavar="K",
                   help="Poincaré samples per cell kept in the store (default %(default)s)")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=run, prepare=prepare)
    return p


def prepare(args: argparse.Namespace):
    """Started before the inputs are checked: the process that draws ``plane.png``, which
    imports matplotlib meanwhile (:class:`gearsim.plot.process.FigureProcess`)."""
    from ..plot.process import FigureProcess

    return FigureProcess()


def run(args: argparse.Namespace) -> int:
    """Run the ``plane`` subcommand; returns the exit status (Ctrl-C and SIGTERM propagate to
    :func:`gearsim.cli.main` as ``KeyboardInterrupt``)."""
    try:
        settings = args.settings
        if not isinstance(settings, Mapping):  # a list of NAME=VALUE texts
            settings = parse_settings(settings)
        from ..studies.plane import run_plane

        ds = run_plane(
            args.fmu, args.x, args.y, transient=args.transient, record=args.record,
            settings=settings, init=args.init, workers=args.workers, scheduler=args.scheduler,
            resume=args.resume, out=args.out, lyapunov=args.lyapunov, observe=args.observe,
            block=args.block, eps1=args.eps1, eps2=args.eps2, kmax=args.kmax,
            keep_samples=args.keep_samples, progress=not args.no_progress, title=args.title,
            lyapunov_cells=args.lyapunov_cells, allow_large=getattr(args, "allow_large", False),
            xarray=False, ensemble=args.ensemble,
            stability=getattr(args, "stability", False),
            stability_tol=getattr(args, "stability_tol", 1e-3),
            overlay=getattr(args, "overlay", None), figures=getattr(args, "early", None))
    except UsageError:
        raise  # one line, exit status 2 (gearsim.cli.main)
    except (ValueError, FileNotFoundError) as exc:
        print(f"gear plane: {exc}", file=sys.stderr)
        return 2
    print(summary(ds, pathlib.Path(args.out)))
    return 0


def summary(ds, out: str | os.PathLike) -> str:
    """One paragraph: cell counts per category and the files written (``ds``: the plane as
    an xarray Dataset or a :class:`gearsim.compute.dataset.PlaneData`)."""
    import numpy as np

    out = pathlib.Path(out)
    cat = ds["category"].values
    counts = np.bincount(cat.ravel(), minlength=len(CATEGORY_NAMES))
    parts = ", ".join(f"{CATEGORY_NAMES[i]} {counts[i]}" for i in range(len(counts)) if counts[i])
    stab = ""
    if "stability" in ds:
        from ..compute.stability import stability_counts

        c = stability_counts(ds["stability"].values)
        stab = (f"\nstability of the periodic cells (|μ| > 1 + {ds.attrs['stability_tol']:g} "
                f"unstable): stable {c['stable']}, unstable {c['unstable']}, Newton failed "
                f"{c['newton_failed']}" + (f", no end state {c['no_state']}"
                                            if c["no_state"] else ""))
    return (f"plane {ds.attrs['x_axis']} x {ds.attrs['y_axis']}: {parts}{stab}\n"
            f"wrote {out / 'plane.nc'}, {out / 'plane.csv'}, {out / 'plane.png'}")
