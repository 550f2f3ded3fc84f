#!/usr/bin/env python3
"""Throughput of the parameter-plane harness (``gearsim.studies.plane``) on this machine.

Times an NX × NY plane (default 40 × 40 cells over Eₙ × b = [0.3, 1.6] × [0, 0.12], 300 transient
+ 200 recorded mesh periods per cell, ``steps_per_period`` = 128, fixed initial state) through
``run_plane`` as the command line runs it (default: in this process on a thread per core;
``--workers N``: a LocalCluster of N processes), once per ``--lyapunov`` method (default 0
and 2), and prints

- cells per second and mesh periods per second, end to end (cluster start-up, the plane, the
  store and CSV) and without the cluster start-up;
- mesh periods per second per worker (the sum of the cells' own compute times: comparable with a
  single-threaded native loop at the same settings), and per CPU second of all its processes
  (per core, start-up included; on a loaded machine the figure to compare);
- the estimated time of a full 150 × 150 paper plane at the measured rate, for 1000 recorded
  periods and 300 or 1000 transient periods;

each with the cells as ensemble members (``--ensemble 0``, the harness's default) and cell by
cell (``--ensemble 1``, the single-instance path), in the same run.

Measures only; asserts nothing. Run it as ``.venv/bin/python scripts/bench_plane.py`` after
``./scripts/package`` (``--help`` for the options; ``--json FILE`` also writes the figures).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

PAPER_CELLS = 150 * 150


def bench(fmu: str, n: tuple[int, int], transient: int, record: int, spp: int, lyapunov: int,
          workers: int, ensemble: int = 0, extra: dict | None = None) -> dict:
    import numpy as np

    from gearsim.studies.plane import run_plane

    with tempfile.TemporaryDirectory(prefix="bench_plane_") as out:
        c0 = _cpu()
        t0 = time.perf_counter()
        ds = run_plane(fmu, f"En:0.3:1.6:{n[0]}", f"b:0:0.12:{n[1]}", transient=transient,
                       record=record, settings={"steps_per_period": spp, **(extra or {})},
                       lyapunov=lyapunov,
                       workers=workers, out=out, progress=False, figure=False,
                       ensemble=ensemble)
        wall = time.perf_counter() - t0
        cpu = _cpu() - c0
    cells = n[0] * n[1]
    periods = cells * (transient + record)
    startup = float(ds.attrs["cluster_start_seconds"])
    compute = max(wall - startup, 1e-9)
    cell_seconds = float(np.sum(ds["seconds"].values))
    failed = int((ds["class"].values == 4).sum())
    return {
        "lyapunov": lyapunov, "workers": workers, "cells": cells, "ensemble": ensemble,
        "periods_per_cell": transient + record, "steps_per_period": spp,
        "wall_s": wall, "cluster_start_s": startup, "compute_s": compute,
        "cells_per_s": cells / wall, "periods_per_s": periods / wall,
        "cells_per_s_no_startup": cells / compute, "periods_per_s_no_startup": periods / compute,
        "periods_per_s_per_worker": periods / cell_seconds if cell_seconds else float("nan"),
        "cpu_s": cpu, "periods_per_cpu_s": periods / cpu,
        "failed_cells": failed,
    }


def _cpu() -> float:
    """CPU seconds of this process and of its finished child processes (the workers)."""
    import resource

    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def _cores(workers: int | None) -> int:
    from gearsim.distribute import default_workers

    return workers or default_workers()


def _how(workers: int | None) -> str:
    return (f"{_cores(workers)} threads in one process (the default)" if workers is None else
            f"LocalCluster of {workers} workers, 1 thread each")


def paper_strip(fmu: str, workers: int | None, rows: int,
                ensembles: tuple[int, ...] = (0, 1)) -> int:
    """The paper-resolution estimate: Fig. 5's Eₙ × ω plane at 150 cells along Eₙ and ``rows``
    cells along ω over the same ranges (every 150/rows-th row of the 150 × 150 plane, so its
    share of periodic and chaotic cells is the full plane's), 300 transient + 1000 recorded
    periods, fixed initial state, steps_per_period 128, once without λ₁ and once per λ₁ mode;
    scaled to the full plane with what does not grow with the rows (measured on a plane of one
    row) counted once (the whole strip's time scaled by 150/rows is printed too); with
    ensembles (``--ensemble 0``, the default) and, for λ₁ on the aperiodic cells, cell by cell
    (``--ensemble 1``) in the same run."""
    import numpy as np

    from gearsim.compute.grid import CLASS_CODE
    from gearsim.studies.plane import run_plane

    print(f"paper plane estimate: Fig. 5 En:1.2:2.5:150 x omega:0.74:0.825:{rows}, 300 + 1000 "
          f"periods, {_how(workers)}, scaled by {150 / rows:g} to 150 x 150")
    cases = [("no λ₁", dict(lyapunov=0)),
             ("λ₁ aperiodic cells", dict(lyapunov=2, lyapunov_cells="aperiodic")),
             ("λ₁ every cell", dict(lyapunov=2, lyapunov_cells="all"))]
    runs = [(f"{label}, ensembles" if e != 1 else f"{label}, cell by cell", dict(kw, ensemble=e))
            for e in ensembles for label, kw in cases
            if e != 1 or kw.get("lyapunov_cells") == "aperiodic"]
    def strip(nrows: int, kw: dict):
        with tempfile.TemporaryDirectory(prefix="bench_strip_") as out:
            c0 = _cpu()
            t0 = time.perf_counter()
            ds = run_plane(fmu, "En:1.2:2.5:150", f"omega:0.74:0.825:{nrows}", transient=300,
                           record=1000, settings={"steps_per_period": 128}, workers=workers,
                           out=out, progress=False, figure=False, **kw)
            return ds, time.perf_counter() - t0, _cpu() - c0

    for label, kw in runs:
        ds, wall, cpu = strip(rows, kw)
        # What does not grow with the rows (the FMU's description and extraction, the threads'
        # start, the files) counts once in the full plane, not 150/rows times: a plane of one
        # row (the middle one) measures it, as --paper-full does for its derived rows.
        _, wall_one, _ = strip(1, kw)
        per_row = max(wall - wall_one, 0.0) / max(rows - 1, 1)
        fixed = max(wall_one - per_row, 0.0)
        codes = ds["class"].values
        share = {c: float(np.mean(codes == CLASS_CODE[c])) for c in ("P", "QP", "chaos")}
        with_lle = float(np.mean(np.isfinite(ds["lle"].values)))
        print(f"  {label:<34} {wall:7.1f} s for {codes.size} cells -> 150 x 150 in "
              f"{(fixed + 150 * per_row) / 60:5.2f} min ({fixed:.1f} s once + 150 rows x "
              f"{per_row:.2f} s, from the one-row plane's {wall_one:.1f} s; scaled whole: "
              f"{wall * 150 / rows / 60:5.2f} min; from its {cpu:.1f} CPU s on "
              f"{_cores(workers)} busy cores: "
              f"{cpu * 150 / rows / _cores(workers) / 60:5.2f} min); "
              f"P {share['P']:.0%}, QP {share['QP']:.0%}, "
              f"chaos {share['chaos']:.0%}, λ₁ computed on {with_lle:.0%} of the cells")
    return 0


def paper_full(fmu: str, workers: int | None, rows: int, every: int) -> int:
    """The estimate of ``gear paper --full`` (every figure preset at the paper's resolution),
    from a sample of each of its runs, each scaled to the whole run:

    - each plane panel at its full settings (150 cells along x, its transient and recorded
      periods, its λ₁ and initial state, the derived row settings of Fig. 7) on ``rows`` rows
      over its y range, scaled by n_full/rows;
    - each sweep figure's panels at their full transient and recorded periods on every
      ``every``-th value (num_full/every values, both directions as the preset), scaled by
      num_full/num; the panels of a figure run on a thread per core, each on its own
      instance, as ``gear paper`` runs them (:func:`gearsim.presets.run_sweep_panels`).

    The sum is what the full run would take at the measured rates (wall seconds; the planes
    on this process's threads, as ``gear paper`` runs them).
    Each sweep's sample includes its figure, which the full run draws once: a few seconds
    too many per figure. The derived-rows panel is also run on one row, to take out what does
    not grow with its rows."""
    import math

    from gearsim.presets import PRESETS, run_derived_rows, run_sweep_panels
    from gearsim.studies.plane import run_plane

    print(f"gear paper --full estimate: each plane panel on {rows} rows of its 150 x 150 "
          f"cells, each sweep panel on every {every}th value; each scaled to the whole run")
    total = 0.0
    for fig, preset in PRESETS.items():
        if preset.kind == "sweep":
            # The figure's panels together, on threads, each scaled by its own sample:
            # the figure's wall time times the (equal) scale of its panels.
            def sample(panel):
                return max(2, math.ceil(panel.num_full / every))

            with tempfile.TemporaryDirectory(prefix="bench_full_") as out:
                t0 = time.perf_counter()
                run_sweep_panels(fmu, fig, pathlib.Path(out), full=True, quiet=True,
                                 num=sample)
                wall = time.perf_counter() - t0
            scale = max(p.num_full / sample(p) for p in preset.panels)
            total += wall * scale
            names = ", ".join(p.name for p in preset.panels)
            print(f"  Fig. {fig} {len(preset.panels)} sweep panels ({names}), every {every}th "
                  f"value: {wall:6.1f} s -> {wall * scale / 60:5.1f} min")
            continue
        for panel in preset.panels:
            with tempfile.TemporaryDirectory(prefix="bench_full_") as out:
                t0 = time.perf_counter()
                if preset.kind == "plane":
                    n = panel.n_full
                    x = (panel.x[0], panel.x[1], panel.x[2], n)
                    y = (panel.y[0], panel.y[1], panel.y[2], rows)
                    kw = dict(transient=panel.transient_full, record=panel.record_full,
                              init=panel.init, lyapunov=panel.lyapunov)
                    if panel.derived:
                        # A plane of rows, each its own run (on threads), and the
                        # figure: what does not grow with the rows (the threads' start, the
                        # figure) is the time of one row less the time per row.
                        run_derived_rows(fmu, x, y, settings=panel.settings,
                                         derived=panel.derived, out=pathlib.Path(out) / "a",
                                         progress=False, **kw)
                        t_rows = time.perf_counter() - t0
                        t1 = time.perf_counter()
                        run_derived_rows(fmu, x, (panel.y[0], panel.y[1], panel.y[2], 1),
                                         settings=panel.settings, derived=panel.derived,
                                         out=pathlib.Path(out) / "b", progress=False, **kw)
                        t_one = time.perf_counter() - t1
                        per_row = max(t_rows - t_one, 0.0) / max(rows - 1, 1)
                        fixed = max(t_one - per_row, 0.0)
                        total += fixed + per_row * n
                        print(f"  Fig. {fig} {panel.name:<16} {n} x {rows} cells, then {n} x 1 "
                              f"{t_rows:6.1f} s, {t_one:.1f} s -> "
                              f"{(fixed + per_row * n) / 60:5.1f} min ({fixed:.1f} s of it "
                              "not per row)")
                        continue
                    run_plane(fmu, x, y, settings=panel.settings, out=out, progress=False,
                              figure=False, workers=workers, **kw)
                    scale, what = n / rows, f"{n} x {rows} cells"
                wall = time.perf_counter() - t0
            total += wall * scale
            print(f"  Fig. {fig} {panel.name:<16} {what:<22} {wall:6.1f} s -> "
                  f"{wall * scale / 60:5.1f} min")
    print(f"  gear paper --full: about {total / 60:.0f} min in all (target: under 60)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default="CombiningGear", help="FMU name or path (default %(default)s)")
    ap.add_argument("--n", type=int, nargs=2, default=(40, 40), metavar=("NX", "NY"))
    ap.add_argument("--transient", type=int, default=300)
    ap.add_argument("--record", type=int, default=200)
    ap.add_argument("--steps-per-period", type=int, default=128)
    ap.add_argument("--lyapunov", type=int, nargs="+", default=(0, 2), choices=(0, 1, 2))
    ap.add_argument("--workers", type=int, default=None,
                    help="LocalCluster workers (default: none, a thread per core in this "
                         "process, as gear plane chooses)")
    ap.add_argument("--ensemble", type=int, nargs="+", default=(0, 1),
                    help="ensemble sizes to time (0: the harness's choice for this CPU, 1: cell "
                         "by cell; default %(default)s)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="another FMU setting of every cell (e.g. locate_contacts=false)")
    ap.add_argument("--json", type=pathlib.Path, default=None, help="also write the figures here")
    ap.add_argument("--paper-strip", type=int, default=None, metavar="ROWS",
                    help="instead: the paper-resolution estimate on ROWS rows of Fig. 5's plane "
                         "(e.g. 10; see paper_strip)")
    ap.add_argument("--paper-full", type=int, nargs=2, default=None, metavar=("ROWS", "EVERY"),
                    help="instead: the estimate of gear paper --full from ROWS rows of each "
                         "plane panel and every EVERY-th value of each sweep (see paper_full)")
    args = ap.parse_args(argv)
    if args.paper_full:
        return paper_full(args.fmu, args.workers, *args.paper_full)
    if args.paper_strip:
        return paper_strip(args.fmu, args.workers, args.paper_strip, tuple(args.ensemble))

    nx, ny = args.n
    from gearsim.settings import parse_settings

    extra = parse_settings(args.set)
    print(f"plane {nx} x {ny} cells (En x b), {args.transient} transient + {args.record} "
          f"recorded mesh periods per cell, steps_per_period {args.steps_per_period}, "
          f"fixed init, {_how(args.workers)}"
          + (f", {extra}" if extra else ""))
    rows = []
    for lyap, ens in [(lyap, ens) for lyap in args.lyapunov for ens in args.ensemble]:
        r = bench(args.fmu, (nx, ny), args.transient, args.record, args.steps_per_period, lyap,
                  args.workers, ens, extra)
        rows.append(r)
        how = "cell by cell" if ens == 1 else f"ensembles ({ens or 'auto'})"
        print(f"  lyapunov {lyap}, {how}: {r['cells']} cells in {r['wall_s']:.1f} s "
              f"(cluster start {r['cluster_start_s']:.1f} s): "
              f"{r['cells_per_s']:.1f} cells/s, {r['periods_per_s']:,.0f} mesh periods/s "
              "end to end; "
              f"{r['cells_per_s_no_startup']:.1f} cells/s, "
              f"{r['periods_per_s_no_startup']:,.0f} periods/s without start-up; "
              f"{r['periods_per_s_per_worker']:,.0f} periods/s per worker; "
              f"{r['periods_per_cpu_s']:,.0f} periods per CPU second (all processes, "
              "start-up included: per core, less sensitive to other load)"
              + (f"; {r['failed_cells']} failed cells" if r["failed_cells"] else ""))
    print("estimated full paper plane (150 x 150 cells, 1000 recorded periods), at the rates "
          "without start-up:")
    for r in rows:
        for transient in (300, 1000):
            seconds = PAPER_CELLS * (transient + 1000) / r["periods_per_s_no_startup"]
            how = "cell by cell" if r["ensemble"] == 1 else "ensembles"
            print(f"  lyapunov {r['lyapunov']}, {how}, {transient} transient: "
                  f"{seconds / 60:.1f} min "
                  f"on {_cores(r['workers'])} cores")
    if args.json:
        from gearsim import atomic

        atomic.write_text(args.json, json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
