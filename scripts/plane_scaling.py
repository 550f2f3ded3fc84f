#!/usr/bin/env python3
"""How a parameter plane on dask scales with the number of workers, measured on this machine.

Runs the same NX × NY plane (default 16 × 16 cells over Eₙ × ω = [0.1, 0.6] × [0.7, 0.9], 200
transient + 100 recorded mesh periods, λ₁ variational, the default blocks of one row) through
``gearsim.studies.plane.run_plane`` on LocalClusters of each ``--workers`` count, alternating the
counts ``--repeat`` times (the machine may be shared: alternating spreads a changing load over
every count), and prints per run

- wall seconds, end to end and without the cluster start-up;
- CPU seconds of this process (client, scheduler and nannies: the load the cluster puts on the
  machine that drives it) and of the worker processes (reaped when the cluster closes), and the
  sum of the cells' own compute times;
- hence the CPU a cell costs on a worker, the CPU the client and scheduler spend per block, and
  the parallel efficiency (cells' compute seconds / (workers × wall without start-up); on a
  machine shared with other work it is low for every count alike);

then, once, what a block costs to send: the pickled bytes of a task's arguments (the function
by reference, the plane's spec, the block; the FMU bytes for an external cluster are scattered
once per worker, not per task) and of a block's result, and the time the client takes to write
one block to the store (fsynced). Measures only; asserts nothing. Run it as
``.venv/bin/python scripts/plane_scaling.py`` after ``./scripts/package`` (``--help``).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import pickle
import resource
import statistics
import sys
import tempfile
import time


def _cpu(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def run(fmu: str, n: tuple[int, int], transient: int, record: int, workers: int,
        lyapunov: int, block: str | None = None) -> dict:
    import numpy as np

    from gearsim.studies.plane import run_plane

    with tempfile.TemporaryDirectory(prefix="plane_scaling_") as out:
        self0, children0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        plane = run_plane(fmu, f"En:0.1:0.6:{n[0]}", f"omega:0.7:0.9:{n[1]}",
                          transient=transient, record=record, lyapunov=lyapunov,
                          workers=workers, out=out, progress=False, figure=False, xarray=False,
                          block=block)
        wall = time.perf_counter() - t0
        self1, children1 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
    cells = n[0] * n[1]
    from gearsim.compute.grid import make_blocks, parse_block

    blocks = len(make_blocks(n[1], n[0], *parse_block(block, n[0])))
    startup = float(plane.attrs["cluster_start_seconds"])
    compute = max(wall - startup, 1e-9)
    cell_s = float(np.sum(plane["seconds"].values))
    return {
        "workers": workers, "cells": cells, "blocks": blocks, "block": block or "default",
        "periods_per_cell": transient + record, "wall_s": round(wall, 3),
        "cluster_start_s": round(startup, 3), "compute_wall_s": round(compute, 3),
        "client_cpu_s": round(self1 - self0, 3), "workers_cpu_s": round(children1 - children0, 3),
        "cells_compute_s": round(cell_s, 3),
        "worker_cpu_per_cell_ms": round(1e3 * (children1 - children0) / cells, 2),
        "client_cpu_per_block_ms": round(1e3 * (self1 - self0) / blocks, 2),
        "efficiency": round(cell_s / (workers * compute), 3),
        "failed": int((plane["class"].values == 4).sum()),
    }


def task_sizes(fmu: str, n: tuple[int, int], transient: int, record: int,
               lyapunov: int) -> dict:
    """Pickled bytes of one task's arguments and of its result; seconds to store a block."""
    import cloudpickle

    from gearsim.compute.cells import compute_block
    from gearsim.compute.grid import Axis, PlaneSpec, make_blocks, parse_block
    from gearsim.fmu import file_sha256
    from gearsim.store.blocks import BlockStore

    xa, ya = Axis.parse(f"En:0.1:0.6:{n[0]}"), Axis.parse(f"omega:0.7:0.9:{n[1]}")
    rows, cols = parse_block(None, xa.n)
    spec = PlaneSpec(fmu=fmu, fmu_sha256=file_sha256(fmu), model="CombiningGear", x=xa, y=ya,
                     transient=transient, record=record, settings=(), init="fixed",
                     block_rows=rows, block_cols=cols, lyapunov=lyapunov, observe="delta13",
                     eps1=1e-2, eps2=1e-4, kmax=64, keep_samples=16, lyapunov_cells="all")
    block = make_blocks(ya.n, xa.n, rows, cols)[0]
    t0 = time.process_time()
    result = compute_block(spec, block)
    block_cpu = time.process_time() - t0
    with tempfile.TemporaryDirectory(prefix="plane_scaling_") as out:
        store = BlockStore(pathlib.Path(out))
        store.start(spec, False)
        times = []
        for _ in range(5):
            t = time.perf_counter()
            store.write(result)
            times.append(time.perf_counter() - t)
    return {
        "cells_per_block": block.size,
        "block_cpu_s_in_this_process": round(block_cpu, 3),
        "task_args_bytes": len(cloudpickle.dumps((compute_block, spec, block, None))),
        "result_bytes": len(pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)),
        "fmu_bytes_once_per_worker": pathlib.Path(fmu).stat().st_size,
        "store_write_s_median": round(statistics.median(times), 4),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=None, help="FMU file (default target/fmu/CombiningGear.fmu)")
    ap.add_argument("--n", type=int, nargs=2, default=(16, 16), metavar=("NX", "NY"))
    ap.add_argument("--transient", type=int, default=200)
    ap.add_argument("--record", type=int, default=100)
    ap.add_argument("--lyapunov", type=int, default=2, choices=(0, 1, 2))
    ap.add_argument("--workers", type=int, nargs="+", default=(1, 2))
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--block", nargs="+", default=[None], metavar="ROWSxCOLS",
                    help="block shapes to alternate too (default: the plane's default)")
    ap.add_argument("--json", default=None, help="also write every figure to this file")
    a = ap.parse_args(argv)
    from gearsim.fmu import resolve_fmu

    fmu = str(resolve_fmu(a.fmu or "CombiningGear"))
    n = tuple(a.n)
    runs = []
    load0 = os.getloadavg()[0]
    for i in range(a.repeat):
        for block in a.block:
            for w in a.workers:
                r = run(fmu, n, a.transient, a.record, w, a.lyapunov, block)
                r["repeat"] = i
                runs.append(r)
                print(json.dumps(r), flush=True)
    sizes = task_sizes(fmu, n, a.transient, a.record, a.lyapunov)
    print(json.dumps(sizes), flush=True)
    print(f"load average (1 min): {load0:.2f} at the start, {os.getloadavg()[0]:.2f} at the end",
          flush=True)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps({"runs": runs, "sizes": sizes}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
