"""``gear basins``: basins of attraction over a grid of start values
(:mod:`gearsim.studies.basins`)."""

from __future__ import annotations

import argparse
import pathlib
from typing import Mapping

from ..settings import parse_settings
from .common import add_fmu_arguments

HELP = "basins of attraction: a grid of start values, each cell labelled with its attractor"
DESCRIPTION = (
    "Basins of attraction at fixed parameters: a grid of start values (by default delta13 x "
    "delta13_rate, or the observed variable and its rate; the other states at rest or as "
    "--set gives them, or tied to an axis by --tie), each start integrated for --transient "
    "mesh periods, its Poincaré samples recorded for --record and classified as in gear plane; "
    "the attractors are found and matched across cells by their samples (periodic: the k "
    "points of the cycle within --match-tol; aperiodic: overlapping sample clouds within "
    "--cloud-tol), so two distinct Period-1 orbits are two attractors. Runs on dask like gear "
    "plane; --resume continues an interrupted map. Writes DIR/basins.nc (xarray, NetCDF-4), "
    "DIR/basins.csv (x,y,attractor,class,period,lle), DIR/attractors.csv (each attractor's "
    "class, period, λ₁, basin size, range) and DIR/basins.png.")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``basins`` subcommand to ``subparsers``."""
    p = subparsers.add_parser("basins", help=HELP, description=DESCRIPTION)
    add_fmu_arguments(p)
    p.add_argument("--x", required=True, metavar="[NAME:]LO:HI:N",
                   help="horizontal axis: a start value (default name: the observed "
                        "variable, delta13)")
    p.add_argument("--y", required=True, metavar="[NAME:]LO:HI:N",
                   help="vertical axis: a start value (default name: its rate, delta13_rate)")
    p.add_argument("--tie", action="append", default=[], metavar="NAME=AXIS",
                   help="start NAME at the axis AXIS's value in every cell (repeatable; e.g. "
                        "--tie delta23=delta13 --tie delta23_rate=delta13_rate: starts on the "
                        "symmetric subspace)")
    p.add_argument("--transient", type=int, default=1000, metavar="P",
                   help="mesh periods dropped per start (default %(default)s)")
    p.add_argument("--record", type=int, default=200, metavar="P",
                   help="Poincaré samples recorded per start (default %(default)s)")
    p.add_argument("--match-tol", type=float, default=0.02, metavar="TOL",
                   help="periodic cells are on one attractor when their cycles' points are "
                        "within TOL of the map's largest amplitude per coordinate "
                        "(Hausdorff; default %(default)s)")
    p.add_argument("--cloud-tol", type=float, default=0.1, metavar="TOL",
                   help="aperiodic cells are on one attractor when 90 %% of each sample "
                        "cloud lies within TOL of the larger cloud's extent of the other "
                        "(and their boxes overlap; default %(default)s)")
    p.add_argument("--block", default=None, metavar="ROWSxCOLS",
                   help="cells per task (default 1 x min(nx, 32))")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="existing dask scheduler (default: none, this process)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster workers (default: no cluster, this process on a thread "
                        "per core, at most one per block; 0: serial, one thread)")
    p.add_argument("--resume", action="store_true",
                   help="keep the finished blocks of an interrupted run of the same map")
    p.add_argument("--lyapunov", type=int, choices=(0, 1, 2), default=2,
                   help="λ₁ method: 0 none, 1 two trajectories, 2 variational (default "
                        "%(default)s)")
    p.add_argument("--lyapunov-cells", choices=("all", "aperiodic"), default="aperiodic",
                   help="aperiodic (default): λ₁ only where the class needs it, and for each "
                        "periodic attractor on its first cell; all: every cell")
    p.add_argument("--eps1", type=float, default=1e-2, help="periodicity tolerance ε₁")
    p.add_argument("--eps2", type=float, default=1e-4, help="period tolerance ε₂")
    p.add_argument("--kmax", type=int, default=64, help="largest period k tried")
    p.add_argument("--keep-samples", type=int, default=None, metavar="K",
                   help="Poincaré samples per cell kept (the signature of an aperiodic cell; "
                        "default min(--record, 128))")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``gear basins``; returns the exit status."""
    settings = args.settings
    if not isinstance(settings, Mapping):
        settings = parse_settings(settings)
    from ..studies.basins import run_basins

    ds = run_basins(
        args.fmu, args.x, args.y, out=args.out, transient=args.transient, record=args.record,
        settings=settings, ties=list(args.tie), workers=args.workers,
        scheduler=args.scheduler, resume=args.resume, lyapunov=args.lyapunov,
        lyapunov_cells=args.lyapunov_cells, observe=args.observe, block=args.block,
        eps1=args.eps1, eps2=args.eps2, kmax=args.kmax, keep_samples=args.keep_samples,
        match_tol=args.match_tol, cloud_tol=args.cloud_tol, progress=not args.no_progress,
        title=args.title, allow_large=getattr(args, "allow_large", False))
    print(summary(ds, pathlib.Path(args.out)))
    return 0


def summary(ds, out: pathlib.Path) -> str:
    """The attractors with their basins, and the files written."""
    import numpy as np

    from ..compute.attractors import FAILED, UNCONVERGED

    lines = [f"basins {ds.attrs['x_axis']} x {ds.attrs['y_axis']}: "
             f"{ds.sizes['attractor']} attractor(s)"]
    for i in range(ds.sizes["attractor"]):
        cls = str(ds["attractor_class"].values[i])
        label = f"P{int(ds['attractor_period'].values[i])}" if cls == "P" else cls
        lam = float(ds["attractor_lle"].values[i])
        lines.append(f"  A{i + 1}: {label}, λ₁ = {lam:+.4g}, "
                     f"{int(ds['attractor_cells'].values[i])} cells")
    labels = ds["basin"].values
    for code, name in ((UNCONVERGED, "unconverged"), (FAILED, "failed")):
        n = int(np.sum(labels == code))
        if n:
            lines.append(f"  {name}: {n} cells")
    lines.append(f"wrote {out / 'basins.nc'}, {out / 'basins.csv'}, {out / 'attractors.csv'}, "
                 f"{out / 'basins.png'}")
    return "\n".join(lines)
