"""The files of a basin map: ``basins.nc`` (the Dataset of
:func:`gearsim.compute.attractors.basins_dataset` in NetCDF-4, written as ``plane.nc`` is),
``basins.csv`` (``x,y,attractor,class,period,lle``: one row per cell, y outer, x inner; the
attractor as ``A1``, ``A2``, …, ``unconverged`` or ``failed``) and ``attractors.csv``
(``attractor,class,period,lle,cells,fraction,x,y`` and each column's range
``COLUMN_low,COLUMN_high``). Every file is written atomically.
"""

from __future__ import annotations

import csv
import math
import os
import pathlib

from .. import atomic
from ..compute.attractors import names
from ..compute.grid import CLASSES
from .plane_files import write_netcdf

__all__ = ["write_basins", "write_basins_csv", "write_attractors_csv", "load_basins"]


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else "nan"


def write_basins_csv(ds, path: str | os.PathLike) -> None:
    """``x,y,attractor,class,period,lle``, one row per cell (period empty unless P)."""
    codes, period, lle = ds["class"].values, ds["period"].values, ds["lle"].values
    labels = ds["basin"].values
    xs, ys = ds["x"].values, ds["y"].values
    with atomic.atomic_path(pathlib.Path(path)) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y", "attractor", "class", "period", "lle"])
        for iy, yv in enumerate(ys):
            for ix, xv in enumerate(xs):
                cls = CLASSES[int(codes[iy, ix])]
                w.writerow([repr(float(xv)), repr(float(yv)), names([labels[iy, ix]])[0], cls,
                            int(period[iy, ix]) if cls == "P" else "",
                            _num(float(lle[iy, ix]))])


def write_attractors_csv(ds, path: str | os.PathLike) -> None:
    """One row per attractor: ``attractor,class,period,lle,cells,fraction,x,y`` (x, y: the
    start values of its first cell) and ``COLUMN_low,COLUMN_high`` per sample column."""
    columns = [str(c) for c in ds["column"].values]
    total = int(ds.sizes["x"] * ds.sizes["y"])
    with atomic.atomic_path(pathlib.Path(path)) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["attractor", "class", "period", "lle", "cells", "fraction", "x", "y",
                    *(f"{c}_{end}" for c in columns for end in ("low", "high"))])
        for i in range(ds.sizes["attractor"]):
            cls = str(ds["attractor_class"].values[i])
            cells = int(ds["attractor_cells"].values[i])
            lows, highs = ds["attractor_low"].values[i], ds["attractor_high"].values[i]
            w.writerow([str(ds["attractor_name"].values[i]), cls,
                        int(ds["attractor_period"].values[i]) if cls == "P" else "",
                        _num(float(ds["attractor_lle"].values[i])), cells,
                        f"{cells / total:.4f}",
                        repr(float(ds["attractor_x"].values[i])),
                        repr(float(ds["attractor_y"].values[i])),
                        *(_num(float(v)) for pair in zip(lows, highs) for v in pair)])


def write_basins(ds, out: str | os.PathLike) -> None:
    """``basins.nc``, ``basins.csv`` and ``attractors.csv`` in ``out``."""
    out = pathlib.Path(out)
    write_netcdf(ds, out / "basins.nc")
    write_basins_csv(ds, out / "basins.csv")
    write_attractors_csv(ds, out / "attractors.csv")


def load_basins(out: str | os.PathLike):
    """The Dataset of ``out/basins.nc``, loaded into memory."""
    import xarray as xr

    with xr.open_dataset(pathlib.Path(out) / "basins.nc", engine="netcdf4") as ds:
        return ds.load()
