"""Parameter-plane cell maps (the paper's section 3.2, "cell-mapping"): :func:`run_plane`.

``run_plane(fmu, x, y, ...) -> xarray.Dataset`` cuts a rectangle of two parameters (or inputs)
of an FMU into ``nx × ny`` cells (:mod:`gearsim.compute.grid`), simulates the centre of each
cell and classifies it from its Poincaré samples (:mod:`gearsim.compute.cells`): Period-k (the
smallest k ≤ ``kmax`` whose samples repeat), quasi-periodic or chaotic (told apart by the sign
of the largest Lyapunov exponent λ₁), ``unconverged`` (two successive windows disagree) or
``failed`` (the FMU refused or diverged; the message is kept and the plane goes on).
``./scripts/gear plane`` is its command line (:mod:`gearsim.cli.plane`).

Distribution
    Blocks of cells are computed in this process, on a thread per core (the default: the FMU
    runs without the GIL) or one after another (``workers=0``), or are tasks on a
    dask.distributed cluster (:mod:`gearsim.distribute`): a LocalCluster of ``workers``
    processes or an existing one (``scheduler``).

Files (in ``out``)
    ``blocks/``: each finished block as it arrives, so an interrupted plane loses no finished
    block and continues with ``resume`` (:mod:`gearsim.store.blocks`); ``plane.nc`` and
    ``plane.csv``: the assembled grid (:mod:`gearsim.store.plane_files`); ``plane.png``: the
    categorical map with a legend of cell counts (:mod:`gearsim.plot.plane`). A fresh plane in
    a folder that holds an earlier one leaves every file of the earlier one as it is until it
    completes: its blocks go to ``.blocks.PID.tmp`` (which ``resume`` continues after an
    interruption), renamed to ``blocks/`` after the new ``plane.*`` files are written.

References
    Lin, Wang, Dowell, Dong, *Bifurcation Observation of Combining Spiral Gear Transmission
    Based on Parameter Domain Structure Analysis*, sections 3.2 and 3.4 (the cell map, 150 × 150
    cells, 1000 recorded periods, fixed initial state); C. S. Hsu, *Cell-to-Cell Mapping*
    (Springer, 1987); the model document ``modelDescription/documentation/model.md`` (slow
    transients, the largest Lyapunov exponent); ChaosTools.jl (``orbitdiagram``'s ``u0``,
    ``Ttr``).
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import sys
import time
from typing import Any, Mapping, Sequence

from ..compute.cells import LLE_WARMUP, compute_block, ensemble_size
from ..compute.dataset import assemble_data
from ..compute.grid import (DEFAULT_KEEP_SAMPLES, Axis, PlaneSpec, check_names, make_blocks,
                            parse_block)
from ..distribute import (CLOSE_S, connect, default_workers, run_blocks, run_blocks_threads,
                          serial_is_faster)
from ..fmu import file_sha256, resolve_fmu
from ..store.blocks import BlockStore
from ..store.plane_files import write_csv, write_netcdf

__all__ = ["run_plane", "write_outputs"]


class _Progress:
    """Cells done, rate and time left on stderr (:class:`gearsim.progress.Progress`)."""

    def __init__(self, total: int, done: int, enabled: bool, desc: str = "plane",
                 results: Mapping[int, Any] | None = None) -> None:
        self.bar = None
        #: The finished blocks (``--stability``: their unstable and failed cells are counted
        #: in the bar).
        self.results = results
        if not enabled:
            return
        from ..progress import Progress

        self.bar = Progress(total, initial=done, desc=desc, unit="cell")

    def update(self, n: int) -> None:
        if self.bar is None:
            return
        if self.results is not None:
            from ..compute.stability import STABILITY_CODE

            counts = {"unstable": 0, "newton_failed": 0}
            for res in self.results.values():
                stab = res.get("stability")
                if stab is not None:
                    for name in counts:
                        counts[name] += int((stab == STABILITY_CODE[name]).sum())
            self.bar.set_note(f"P unstable {counts['unstable']}, Newton failed "
                              f"{counts['newton_failed']}")
        self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --------------------------------------------------------------------------------------------
# The plane


def _start_value(md, name: str, default: Any) -> Any:
    """The start value of ``name`` in the model description (``default`` if none)."""
    for v in md.modelVariables:
        if v.name == name and v.start is not None:
            return v.start
    return default


def run_plane(fmu: str | os.PathLike, x: Axis | str | Sequence[Any], y: Axis | str | Sequence[Any],
              *, transient: int = 1000, record: int = 1000,
              settings: Mapping[str, Any] | None = None, init: str = "fixed",
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              out: str | os.PathLike, lyapunov: int = 2, observe: str = "delta13",
              block: str | tuple[int, int] | None = None, eps1: float = 1e-2, eps2: float = 1e-4,
              kmax: int = 64, keep_samples: int = DEFAULT_KEEP_SAMPLES, progress: bool = True,
              figure: bool = True, title: str | None = None,
              attrs: Mapping[str, Any] | None = None, lyapunov_cells: str = "all",
              allow_large: bool = False, xarray: bool = True, ensemble: int = 0,
              stability: bool = False, stability_tol: float = 1e-3,
              overlay: str | os.PathLike | None = None, figures=None):
    """run_plane(fmu, x, y; transient, record, settings, init, ...) -> xarray.Dataset

    Cell map of the parameter plane ``x × y`` (each ``"NAME:START:STOP:N"``, an :class:`Axis`
    or a tuple): every cell centre simulated for ``transient`` (Ttr) + ``record`` mesh periods
    and classified (see :mod:`gearsim.compute.cells` for the mathematics and the module docstring for
    the files written).

    Keyword arguments
        transient=1000, record=1000: mesh periods dropped, then recorded (Poincaré samples).
        settings=None: other FMU parameters/inputs ``{name: value}``, the same in every cell.
        init="fixed": ``"fixed"`` (fresh initial state per cell, the paper's) or
            ``"continuation"`` (serpentine within each block from the neighbour's final state).
        workers=None: LocalCluster size (None: no cluster, this process on a thread per core,
            at most one per block, :func:`gearsim.distribute.run_blocks_threads`; 0: serial, no
            dask).
        scheduler=None: address of an existing dask scheduler (``tcp://host:port``).
        resume=False: keep the finished blocks of an interrupted run of the same plane in ``out``.
        out: output directory.  lyapunov=2: 0 none, 1 two trajectories, 2 variational.
        observe="delta13": the observed variable (its rate is ``<observe>_rate``).
        block=None: ``"ROWSxCOLS"`` or (rows, cols); default one row of ≤ 32 cells.
        eps1=1e-2, eps2=1e-4, kmax=64: classification tolerances and the largest period.
        keep_samples=16: Poincaré samples per cell kept in the store.
        progress=True: progress bar on stderr.  figure=True: write ``plane.png``.
        title=None: figure title.  attrs=None: extra metadata (e.g. a preset's choices).
        lyapunov_cells="all": λ₁ over the recorded window of every cell; or "aperiodic": λ₁
            only for cells whose first half of the window is not periodic (over the second
            half) or whose whole window needs it; periodic cells then have λ₁ = NaN. The
            samples are the same bit for bit either way (see :func:`compute_block`).

        allow_large=False: run even beyond the default size limits
            (:func:`gearsim.validate.check_size`).
        xarray=True: return the xarray Dataset; False: the same plane as a
            :class:`gearsim.compute.dataset.PlaneData` (numpy arrays), and xarray is never
            imported (the command line's way: it only needs the files and a summary).
        ensemble=0: at most this many cells per FMU instance as ensemble members (same
            results; 1: cell by cell; 0: chosen for this CPU, see :mod:`gearsim.compute.cells`).
        stability=False: Newton shooting from every periodic cell's end state onto its
            Period-k orbit and its Floquet multipliers; cells with some |μ| > 1 +
            ``stability_tol`` are ``unstable``, those where Newton fails ``newton_failed``
            (:mod:`gearsim.compute.stability`; variables ``stability``, ``max_multiplier`` …).
        overlay=None: a ``curves.csv`` of ``gear curves`` drawn over ``plane.png``.
        figures=None: a :class:`gearsim.plot.process.FigureProcess` that draws
            ``plane.png`` (the command line starts it before it checks its inputs); None: one
            is started here when ``figure``, and closed on return.

    Every input is checked before anything is written (:func:`gearsim.validate.check_plane`;
    a refusal is a :class:`gearsim.settings.UsageError`).
    Returns the assembled Dataset (also written to ``out/plane.nc``), or its PlaneData.
    Raises ``KeyboardInterrupt`` on Ctrl-C after the finished blocks are safely on disk.
    """
    own = None
    if figure and figures is None:
        from ..plot.process import FigureProcess

        figures = own = FigureProcess()  # it imports matplotlib while the inputs are checked
    try:
        from .. import validate

        path = pathlib.Path(resolve_fmu(fmu)).resolve()
        if init not in ("fixed", "continuation"):
            raise ValueError(f"init {init!r}: expected 'fixed' or 'continuation'")
        checked = validate.check_plane(
            path, x, y, out=out, transient=transient, record=record, settings=settings, init=init,
            workers=workers, scheduler=scheduler, lyapunov=lyapunov, observe=observe, block=block,
            eps1=eps1, eps2=eps2, kmax=kmax, keep_samples=keep_samples, allow_large=allow_large)
        md = checked["md"]
        xa, ya = Axis.of(x), Axis.of(y)
        if not 0 <= int(ensemble) <= 64:
            raise ValueError(f"ensemble {ensemble!r}: expected 0 (chosen for this CPU) … 64")
        if lyapunov not in (0, 1, 2):
            raise ValueError(f"lyapunov {lyapunov!r}: expected 0, 1 or 2")
        if transient < 0 or record < 2:
            raise ValueError("transient must be ≥ 0 and record ≥ 2 periods")
        rows, cols = block if isinstance(block, tuple) else parse_block(block, xa.n)
        settings = checked["settings"]
        spec = PlaneSpec(
            fmu=str(path), fmu_sha256=file_sha256(path), model=md.modelName, x=xa, y=ya,
            transient=int(transient), record=int(record),
            settings=tuple(sorted(settings.items())),
            init=init, block_rows=rows, block_cols=cols, lyapunov=int(lyapunov), observe=observe,
            eps1=float(eps1), eps2=float(eps2), kmax=int(kmax), keep_samples=int(keep_samples),
            lyapunov_cells=lyapunov_cells, ensemble=int(ensemble), stability=bool(stability),
            stability_tol=float(stability_tol))
        if lyapunov_cells not in ("all", "aperiodic"):
            raise ValueError(f"lyapunov_cells {lyapunov_cells!r}: expected 'all' or 'aperiodic'")
        check_names(md, spec)
        if overlay is not None:
            from ..plot.curves import check_overlay

            check_overlay(overlay, xa.name, ya.name)
        if stability:
            from ..orbits.floquet import check_stability

            check_stability(path, md, settings, spec.cell_values(0, 0), tol=stability_tol)

        # An existing cluster is checked (reachable, workers that import the harness) before
        # anything is written.
        session = connect(scheduler, path) if scheduler is not None else None
        try:
            plane = _run(spec, md, settings, xa, ya, rows, cols, pathlib.Path(out), path, resume,
                         workers, scheduler, session, progress, figure, title, attrs,
                         overlay=overlay, figures=figures)
        finally:
            if session is not None:
                with contextlib.suppress(Exception):
                    session[0].close(timeout=CLOSE_S)
        return plane.to_xarray() if xarray else plane
    finally:
        if own is not None:
            own.close()


def _run(spec, md, settings, xa, ya, rows, cols, out, path, resume, workers, scheduler, session,
         progress, figure, title, attrs, finish=None, label="plane", overlay=None,
         figures=None):
    """The plane once its inputs are checked (:func:`run_plane`). ``finish(ds) -> ds``, if
    given, writes the results instead of :func:`write_outputs` (before the block store is
    committed; a basin map's files, :mod:`gearsim.studies.basins`); ``label`` names the run in
    the progress lines; ``figures`` (a :class:`gearsim.plot.process.FigureProcess` or None)
    draws the figure."""
    out.mkdir(parents=True, exist_ok=True)
    store = BlockStore(out)
    store.start(spec, resume)
    blocks = make_blocks(ya.n, xa.n, rows, cols)
    results = store.finished(spec, blocks) if resume else {}
    pending = [b for b in blocks if b.id not in results]
    with open(store.log, "a") as f:  # atomic: an append-only log, one line per run
        f.write(f"run pid={os.getpid()} resume={int(resume)} blocks={len(blocks)} "
                f"finished={len(results)} pending={len(pending)}\n")

    auto = ""
    threads = 0
    if workers is None and scheduler is None and pending:
        # No cluster: on this machine one process computes the blocks on a thread per core
        # (nothing to start), or on one thread when there is one block or one core.
        threads = min(default_workers(), len(pending))
        ncells = sum(b.size for b in pending)
        workers = 0
        if threads > 1:
            auto = (f"one process, {threads} threads (chosen: no cluster to start on this "
                    "machine; --workers N forces one)")
        else:
            threads = 0
            spp = int(settings.get("steps_per_period",
                                   _start_value(md, "steps_per_period", 128)))
            # λ₁ is on for the last LLE_WARMUP transient periods and the recorded window (at
            # most: with lyapunov_cells="aperiodic" for fewer).
            seconds = serial_is_faster(ncells, spec.transient + spec.record,
                                       lyapunov=bool(spec.lyapunov), steps_per_period=spp,
                                       lyapunov_periods=min(spec.transient, LLE_WARMUP)
                                       + spec.record,
                                       ensemble=min(ensemble_size(spec), ncells) >= 8)[1]
            auto = (f"serial (chosen: about {seconds:.2g} s in one process, "
                    f"{'one block' if len(pending) == 1 else 'one core'}; --workers N forces "
                    "one)")
        if progress:
            print(f"{label}: {ncells} cells, {auto}", file=sys.stderr)
    bar = _Progress(xa.n * ya.n, sum(b.size for b in blocks if b.id in results), progress,
                    desc=label, results=results if spec.stability else None)
    serial_here = workers == 0 and scheduler is None
    started = time.perf_counter()
    startup = 0.0
    try:
        if pending:
            if serial_here and threads > 1:
                run_blocks_threads(spec, pending, store, results, bar, threads)
            elif serial_here:
                task = compute_block
                if spec.stability:  # the block and its periodic cells' orbits
                    from ..orbits.floquet import compute_block_stability as task
                for b in pending:
                    res = task(spec, b)
                    store.write(res)
                    results[b.id] = res
                    bar.update(b.size)
            else:
                startup = run_blocks(spec, pending, store, results, bar, workers, scheduler,
                                     path, session)
    except KeyboardInterrupt:
        bar.close()
        print(f"\n{label}: interrupted; {len(results)} of {len(blocks)} blocks are in {store.dir} "
              "(rerun with --resume to finish)", file=sys.stderr)
        raise
    bar.close()
    wall = time.perf_counter() - started

    cluster = scheduler or auto or ("serial" if workers == 0 else
                                    f"LocalCluster({workers or default_workers()} workers)")
    plane = assemble_data(spec, blocks, results, wall=wall, cluster=cluster,
                          extra={"cluster_start_seconds": round(startup, 3),
                                 "cells_computed_last_run": sum(b.size for b in pending),
                                 **(attrs or {})})
    if finish is None:
        write_outputs(plane, out, figure=figure, title=title, overlay=overlay,
                      figures=figures)
    else:
        plane = finish(plane.to_xarray())
    store.commit()
    return plane


def write_outputs(ds, out: str | os.PathLike, *, figure: bool = True,
                  title: str | None = None, overlay: str | os.PathLike | None = None,
                  figures=None) -> None:
    """``plane.nc``, ``plane.csv`` and (``figure``) ``plane.png`` in ``out`` (``ds``: an
    xarray Dataset or a :class:`gearsim.compute.dataset.PlaneData`). With ``figures`` (a
    :class:`gearsim.plot.process.FigureProcess`) the figure is drawn there while the two files
    are written here."""
    out = pathlib.Path(out)
    job = None
    if figure:
        from ..plot.plane import plot_plane

        args = (ds, out / "plane.png")
        kwargs = dict(title=title, overlay=overlay)
        if figures is not None:
            job = figures.submit(plot_plane, *args, **kwargs)
    write_netcdf(ds, out / "plane.nc")
    write_csv(ds, out / "plane.csv")
    if job is not None:
        job.wait()
    elif figure:
        plot_plane(*args, **kwargs)
