"""Basins of attraction: :func:`run_basins`, the whole run of ``./scripts/gear basins``.

``run_basins(fmu, x, y, ...) -> xarray.Dataset`` cuts a rectangle of two start values (by
default Δ13 × Δ13′; the other states at rest, or at values given by ``settings``, or tied to an
axis by ``ties``) into ``nx × ny`` cells at fixed parameters, integrates each start for
``transient`` mesh periods, records ``record`` Poincaré samples and classifies them — the cells,
blocks, dask distribution, block store, ``resume`` and failed cells of the parameter plane
(:mod:`gearsim.studies.plane`), with the start values as the two axes and every cell from its
own initial state. Then the cells are grouped into attractors by their samples and each is
labelled with its attractor (:func:`gearsim.compute.attractors.identify`).

λ₁
    By default (``lyapunov_cells="aperiodic"``) only the cells whose first half of the window
    is not periodic get λ₁ (it tells QP from chaos); an aperiodic attractor's λ₁ is the median
    of its cells'. A periodic attractor's λ₁ is measured afterwards on its first cell, rerun
    with the exponent on over the whole window (the trajectory is the same bit for bit,
    :func:`gearsim.compute.cells.compute_block`): one extra cell per periodic attractor.

Files (in ``out``)
    ``basins.nc``, ``basins.csv``, ``attractors.csv`` (:mod:`gearsim.store.basins_files`),
    ``basins.png`` (:mod:`gearsim.plot.basins`) and the block store ``blocks/`` as a plane's.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import pathlib
from typing import Any, Mapping, Sequence

from ..compute.attractors import DEFAULT_CLOUD_TOL, DEFAULT_TOL, basins_dataset, identify
from ..compute.cells import compute_block
from ..compute.grid import Axis, Block, PlaneSpec, check_names, parse_block
from ..distribute import CLOSE_S, connect
from ..fmu import file_sha256, resolve_fmu
from ..store.basins_files import write_basins
from .plane import _run

__all__ = ["run_basins", "DEFAULT_KEEP"]

#: Poincaré samples kept per cell (at most ``record``): the signature of an aperiodic cell.
DEFAULT_KEEP = 128


def run_basins(fmu: str | os.PathLike, x: Axis | str | Sequence[Any],
               y: Axis | str | Sequence[Any], *, out: str | os.PathLike,
               transient: int = 1000, record: int = 200,
               settings: Mapping[str, Any] | None = None,
               ties: Sequence[tuple[str, str] | str] | Mapping[str, str] = (),
               workers: int | None = None, scheduler: str | None = None, resume: bool = False,
               lyapunov: int = 2, lyapunov_cells: str = "aperiodic", observe: str = "delta13",
               block: str | tuple[int, int] | None = None, eps1: float = 1e-2,
               eps2: float = 1e-4, kmax: int = 64, keep_samples: int | None = None,
               match_tol: float = DEFAULT_TOL, cloud_tol: float = DEFAULT_CLOUD_TOL,
               progress: bool = True, figure: bool = True, title: str | None = None,
               allow_large: bool = False):
    """run_basins(fmu, x, y; out, transient, record, settings, ties, ...) -> xarray.Dataset

    The basin map of the start values ``x × y`` (``"NAME:LO:HI:N"``, or ``"LO:HI:N"`` for
    the default names: the observed variable and its rate) at the parameters ``settings``.

    Keyword arguments (as :func:`gearsim.studies.plane.run_plane`'s where they share a name)
        ties=(): ``[(name, axis), ...]``, ``["name=axis", ...]`` or ``{name: axis}``: the
            start value ``name`` equals that axis's value in every cell (``{"delta23":
            "delta13", "delta23_rate": "delta13_rate"}``: starts on the symmetric subspace
            Δ13 = Δ23).
        keep_samples=None: samples kept per cell, min(record, 128) by default (the signature
            of an aperiodic cell; a Period-k needs k).
        match_tol=0.02, cloud_tol=0.1: the matching tolerances
            (:mod:`gearsim.compute.attractors`).
        lyapunov_cells="aperiodic": λ₁ for the cells that need it (see the module docstring);
            "all": every cell over its recorded window.

    Every input is checked first (:func:`gearsim.validate.check_basins`; a refusal is a
    :class:`gearsim.settings.UsageError`, nothing written). Returns the Dataset of
    ``out/basins.nc``."""
    figures = None
    if figure:
        from ..plot.process import FigureProcess

        # It imports matplotlib while the inputs are checked and the cells computed.
        figures = FigureProcess(modules=("matplotlib.backends.backend_agg",
                                         "gearsim.plot.basins"))
    try:
        from .. import validate

        path = pathlib.Path(resolve_fmu(fmu)).resolve()
        keep = keep_samples if keep_samples is not None else (
            min(int(record), DEFAULT_KEEP) if isinstance(record, int) and record > 0 else record)
        checked = validate.check_basins(
            path, x, y, out=out, transient=transient, record=record, settings=settings, ties=ties,
            workers=workers, scheduler=scheduler, lyapunov=lyapunov, observe=observe, block=block,
            eps1=eps1, eps2=eps2, kmax=kmax, keep_samples=keep, match_tol=match_tol,
            cloud_tol=cloud_tol, allow_large=allow_large)
        if lyapunov not in (0, 1, 2):
            raise validate.UsageError("--lyapunov", lyapunov, "0, 1 or 2")
        if lyapunov_cells not in ("all", "aperiodic"):
            raise validate.UsageError("--lyapunov-cells", lyapunov_cells, "all or aperiodic")
        md = checked["md"]
        if observe not in {v.name for v in md.modelVariables}:
            observe = validate.default_basin_axes(md, observe)[0]  # e.g. x for SpurGearPair
        xa, ya = Axis.of(tuple(checked["x"])), Axis.of(tuple(checked["y"]))
        rows, cols = checked["block"] or parse_block(None, xa.n)
        settings = checked["settings"]
        spec = PlaneSpec(
            fmu=str(path), fmu_sha256=file_sha256(path), model=md.modelName, x=xa, y=ya,
            transient=checked["transient"], record=checked["record"],
            settings=tuple(sorted(settings.items())), init="fixed", block_rows=rows,
            block_cols=cols, lyapunov=int(lyapunov), observe=observe, eps1=checked["eps1"],
            eps2=checked["eps2"], kmax=checked["kmax"], keep_samples=checked["keep_samples"],
            lyapunov_cells=lyapunov_cells, ties=checked["ties"], kind="basins")
        check_names(md, spec)
        out = pathlib.Path(out)
        tol, ctol = checked["match_tol"], checked["cloud_tol"]

        def finish(ds):
            basins = identify(ds["class"].values, ds["period"].values, ds["lle"].values,
                              ds["samples"].values, tol=tol, cloud_tol=ctol)
            measured = _periodic_exponents(spec, basins)
            result = basins_dataset(ds, basins, attrs={
                "match_tol": tol, "cloud_tol": ctol, "ties": [list(t) for t in spec.ties],
                "attractor_lle_from": "periodic: its first cell rerun with λ₁ over the recorded "
                                      "window; aperiodic: the median of its cells'",
                "attractor_lle_measured": measured,
                "software": "gearsim.studies.basins (CombiningGear harness)"})
            job = None
            if figure:
                from ..plot.basins import plot_basins

                if figures is not None:
                    job = figures.submit(plot_basins, result, out / "basins.png", title=title)
            write_basins(result, out)
            if job is not None:
                job.wait()
            elif figure:
                plot_basins(result, out / "basins.png", title=title)
            return result

        session = connect(scheduler, path) if scheduler is not None else None
        try:
            return _run(spec, md, settings, xa, ya, rows, cols, out, path, resume, workers,
                        scheduler, session, progress, figure, title, None, finish=finish,
                        label="basins")
        finally:
            if session is not None:
                with contextlib.suppress(Exception):
                    session[0].close(timeout=CLOSE_S)
    finally:
        if figures is not None:
            figures.close()


def _periodic_exponents(spec: PlaneSpec, basins) -> int:
    """λ₁ of each periodic attractor that has none (its cells ran without the exponent):
    its first cell rerun in this process with λ₁ over the whole recorded window. Returns how
    many were measured."""
    if not spec.lyapunov:
        return 0
    full = dataclasses.replace(spec, lyapunov_cells="all")
    measured = 0
    for att in basins.attractors:
        if att.cls != "P" or math.isfinite(att.lle):
            continue
        iy, ix = att.first
        res = compute_block(full, Block(0, iy, iy + 1, ix, ix + 1))
        att.lle = float(res["lle"][0])
        measured += 1
    return measured
