"""The files of an assembled parameter plane: ``plane.nc`` (the xarray Dataset in NetCDF-4:
coordinates ``x``, ``y`` the cell centres; ``class``, ``category``, ``period``, ``lle``,
``samples`` the last ``keep_samples`` Poincaré samples, ``message``, ``detail``, ``seconds``;
every setting as an attribute; with ``--stability`` also ``stability``, ``max_multiplier`` …)
and ``plane.csv`` (``x,y,class,period,lle``, one row per cell; with ``--stability`` also
``stability,max_multiplier``).
A plane given as a :class:`gearsim.compute.dataset.PlaneData` is written through netCDF4
alone, without xarray; xarray is imported when a Dataset is written or read, not before.
"""

from __future__ import annotations

import csv
import math
import os
import pathlib

from .. import atomic
from ..compute.grid import CLASSES

__all__ = ["write_netcdf", "write_csv", "load_plane"]


def write_netcdf(ds, path: str | os.PathLike) -> None:
    """``ds`` (an xarray Dataset or a :class:`~gearsim.compute.dataset.PlaneData`) to
    ``path`` (NetCDF-4), atomically.

    A Dataset goes through xarray's netCDF4 store with an explicit lock rather than
    ``Dataset.to_netcdf``: the same file, but ``to_netcdf`` looks for a dask.distributed
    scheduler to choose its lock, which imports dask.distributed (half a second) even for a
    plane computed serially. A PlaneData is written by :func:`_write_plane_data`, the same file
    without importing xarray."""
    from ..compute.dataset import PlaneData

    with atomic.atomic_path(pathlib.Path(path)) as tmp:
        if isinstance(ds, PlaneData):
            _write_plane_data(ds, tmp)
            return
        import threading

        from xarray.backends import NetCDF4DataStore

        store = NetCDF4DataStore.open(tmp, mode="w", format="NETCDF4", lock=threading.Lock())
        try:
            ds.dump_to_store(store)
        finally:
            store.close()


def _write_plane_data(plane, path: str | os.PathLike) -> None:
    """``plane`` (a PlaneData) as the NetCDF-4 file xarray writes for its Dataset
    (``plane.to_xarray()``), through netCDF4 directly, step by step as xarray's netCDF4 store
    does it: the global attributes in order; the dimensions in order of first use; then per
    variable (data variables, then coordinates) ``createVariable`` with xarray's default
    arguments (no compression, native byte order), floating-point variables with
    ``_FillValue`` NaN (xarray's default fill value), text (object arrays of ``str``) as
    variable-length strings, the attributes in order, then the values, unscaled and unmasked.
    ``tests/python/test_plane.py`` compares the two files variable by variable and attribute
    by attribute."""
    import netCDF4
    import numpy as np

    nc = netCDF4.Dataset(os.fspath(path), mode="w", format="NETCDF4", clobber=True,
                         diskless=False, persist=False)
    try:
        for key, value in plane.attrs.items():
            if isinstance(value, (list, tuple)) and value and \
                    all(isinstance(x, str) for x in value):
                nc.setncattr_string(key, value)  # a list of texts: NC_STRING, as xarray
            else:
                nc.setncattr(key, value)
        for dim, size in plane.sizes.items():
            nc.createDimension(dim, size=size)
        for name, var in plane.variables.items():
            values = np.asarray(var.values)
            if values.dtype.kind in "OU":
                datatype, fill = str, None
                values = np.asarray(values, dtype=object)
            elif values.dtype.kind in "iufcS":
                datatype = values.dtype
                fill = values.dtype.type(np.nan) if values.dtype.kind == "f" else None
            else:
                raise TypeError(f"{name}: no NetCDF-4 type for dtype {values.dtype}")
            attrs = dict(var.attrs)
            if "_FillValue" in attrs:
                fill = attrs.pop("_FillValue")
            v = nc.createVariable(name, datatype, var.dims, zlib=False, complevel=4,
                                  shuffle=True, fletcher32=False, contiguous=False,
                                  chunksizes=None, endian="native",
                                  least_significant_digit=None, fill_value=fill)
            v.setncatts(attrs)
            v.set_auto_maskandscale(False)
            v.set_auto_chartostring(False)
            v[...] = values
    finally:
        nc.close()


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else "nan"


def write_csv(ds, path: str | os.PathLike) -> None:
    """``x,y,class,period,lle``: one row per cell, y outer, x inner; period empty unless P,
    lle ``nan`` when not computed (as ``sweep``'s summary.csv)."""
    path = pathlib.Path(path)
    codes = ds["class"].values
    period = ds["period"].values
    lle = ds["lle"].values
    xs, ys = ds["x"].values, ds["y"].values
    # With --stability: the orbit's stability and its largest |multiplier| (empty: none).
    stab = ds["stability"].values if "stability" in ds else None
    if stab is not None:
        from ..compute.stability import STABILITY_NAMES

        top = ds["max_multiplier"].values
    with atomic.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y", "class", "period", "lle"]
                   + (["stability", "max_multiplier"] if stab is not None else []))
        for iy, yv in enumerate(ys):
            for ix, xv in enumerate(xs):
                name = CLASSES[int(codes[iy, ix])]
                row = [repr(float(xv)), repr(float(yv)), name,
                       int(period[iy, ix]) if name == "P" else "", _num(float(lle[iy, ix]))]
                if stab is not None:
                    code = int(stab[iy, ix])
                    row += [STABILITY_NAMES[code] if code else "",
                            _num(float(top[iy, ix])) if code else ""]
                w.writerow(row)


def load_plane(out: str | os.PathLike):
    """The Dataset written by :func:`gearsim.studies.plane.run_plane` (``out/plane.nc``), loaded into memory."""
    import xarray as xr

    with xr.open_dataset(pathlib.Path(out) / "plane.nc", engine="netcdf4") as ds:
        return ds.load()
