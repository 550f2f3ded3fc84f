"""A bifurcation sweep written to a folder as it runs (the engine of ``./scripts/gear sweep``
and of the paper's sweep figures): :func:`sweep_to_dir`."""

from __future__ import annotations

import json
import math
import os
import pathlib
import sys
import threading
import time
from typing import Any, Mapping

import numpy as np

from .. import atomic
from ..compute.sweep import SweepPoint, orbit_diagram
from ..fmu import GearFMU, resolve_fmu
from ..plot.sweep import plot_sweep
from ..store.sweep_files import (DETAIL_COLUMNS, SUMMARY_COLUMNS, SWEEP_COLUMNS, SweepWriter)

__all__ = ["SweepCancelled", "sweep_to_dir"]


#: Sweeps on threads (the paper's sweep panels) draw their figures one at a time: matplotlib
#: keeps its fonts per thread, but it does not promise that drawing is thread-safe.
_DRAWING = threading.Lock()


class SweepCancelled(Exception):
    """A sweep stopped by its ``cancel`` event (:func:`sweep_to_dir`)."""


def _complete(out: pathlib.Path) -> bool:
    """True if ``out`` holds a complete earlier sweep (its meta.json says so)."""
    try:
        return json.loads((out / "meta.json").read_text()).get("status") == "complete"
    except (OSError, ValueError, AttributeError):
        return False


def sweep_to_dir(fmu_spec, out: pathlib.Path, *, param: str, start: float, stop: float,
                 num: int, direction: str = "up", fresh: bool = False, transient: int = 500,
                 record: int = 200, settings: Mapping[str, Any] | None = None,
                 observe: str | None = "delta13", lyapunov_method: int = 2, eps1: float = 1e-2,
                 eps2: float = 1e-4, kmax: int = 64, lle_estimate: str = "fit",
                 title: str | None = None,
                 extra_meta: Mapping[str, Any] | None = None, quiet: bool = False,
                 fmu: GearFMU | None = None, allow_large: bool = False,
                 ensemble: int = 0, cancel=None) -> list[SweepPoint]:
    """Run one sweep and write the whole folder (CSV files as it goes, then the figure and
    meta.json). The engine of the ``sweep`` subcommand and of the ``paper`` presets.

    Every input is checked first (:func:`gearsim.validate.check_sweep`; a
    :class:`gearsim.settings.UsageError` before anything is written). An earlier complete
    sweep in ``out`` stays as it is until this one completes: the rows go to ``.part`` files
    (and, beside an earlier result, the running metadata to ``meta.json.part``), renamed over
    the earlier files at the end. ``cancel`` (a :class:`threading.Event`, when the sweep runs
    on a thread beside others): once set, the sweep stops after the value it is computing,
    raising :class:`SweepCancelled`, its rows so far left in the ``.part`` files as an
    interrupted sweep's."""
    from .. import validate

    out = pathlib.Path(out)
    path = fmu.path if fmu is not None else resolve_fmu(fmu_spec)
    checked = validate.check_sweep(
        path, out, param=param, start=start, stop=stop, num=num, direction=direction,
        transient=transient, record=record, settings=settings, observe=observe,
        lyapunov=lyapunov_method, eps1=eps1, eps2=eps2, kmax=kmax, allow_large=allow_large)
    values = np.linspace(start, stop, num)
    settings = checked["settings"]
    earlier = _complete(out)
    out.mkdir(parents=True, exist_ok=True)
    g = fmu if fmu is not None else GearFMU(fmu_spec, instance_name="sweep",
                                             lyapunov=lyapunov_method, observe=observe)
    g.lyapunov = lyapunov_method
    try:
        unknown = [k for k in list(settings) + [param] if k not in g.variables]
        if unknown:
            raise SystemExit(f"gear sweep: {g.path.name} has no variable {', '.join(unknown)}")
        continuation = not fresh and g.is_tunable(param)
        if not fresh and not continuation:
            print(f"gear sweep: warning: {param} is not tunable (nor an input): it cannot change "
                  "during a run, so every value is started afresh (as with --fresh)",
                  file=sys.stderr)
        meta = {
            "command": "sweep",
            "argv": sys.argv,
            "fmu": str(g.path),
            "model": g.model_description.modelName,
            "guid": g.model_description.guid,
            "param": param,
            "start": start, "stop": stop, "num": num,
            "values": values.tolist(),
            "direction": direction,
            "initial_state": "continuation" if continuation else "fresh",
            "transient_periods": transient,
            "record_periods": record,
            "settings": settings,
            "observe": g.observe,
            "columns": g.columns,
            "recorder": g.has_recorder,
            "lyapunov": lyapunov_method,
            "lyapunov_units": "per unit dimensionless time tau",
            "lle_estimate": lle_estimate,
            "eps1": eps1, "eps2": eps2, "kmax": kmax,
            "files": {"sweep.csv": list(SWEEP_COLUMNS), "summary.csv": list(SUMMARY_COLUMNS),
                      "detail.csv": list(DETAIL_COLUMNS)},
            "status": "running",
            "while_running": "rows so far in sweep.csv.part, summary.csv.part, detail.csv.part; "
                             "renamed to the final names when the sweep completes",
            **dict(extra_meta or {}),
        }
        # An earlier complete sweep keeps its files (and its meta.json) until this one
        # completes; an interrupted one's partial rows are replaced now.
        atomic.remove_stale(out)
        running = out / ("meta.json.part" if earlier else "meta.json")
        atomic.write_text(running, json.dumps(meta, indent=2))
        writer = SweepWriter(out)
        legs = 2 if direction == "both" else 1
        total = legs * num
        done = [0]
        t0 = time.perf_counter()

        def on_point(p: SweepPoint) -> None:
            writer.write(p)
            done[0] += 1
            if cancel is not None and cancel.is_set():
                raise SweepCancelled(f"sweep of {param} into {out} cancelled after "
                                     f"{done[0]} of {total} values")
            if not quiet:
                c = p.classification
                lle = "     n/a  " if math.isnan(p.lle) else f"{p.lle:+.3e}"
                extra = f"  {p.message}" if p.message else ""
                rate = done[0] / max(time.perf_counter() - t0, 1e-9)
                left = (total - done[0]) / rate
                print(f"[{done[0]:>4}/{total}] {p.direction:>4} {param} = {p.value:<10.6g} "
                      f"{c.label:<11} λ₁ = {lle}  {p.seconds:6.2f} s  (≈{left:5.0f} s left){extra}",
                      flush=True)

        completed = False
        try:
            points = orbit_diagram(g, param, values, n=record, Ttr=transient,
                                   u0="continue" if continuation else None, settings=settings,
                                   direction=direction, lyapunov=lyapunov_method,
                                   observe=observe, eps1=eps1, eps2=eps2, kmax=kmax,
                                   lle_estimate=lle_estimate, on_point=on_point,
                                   ensemble=ensemble)
            completed = True
        finally:
            writer.close()
        elapsed = time.perf_counter() - t0
        counts: dict[str, int] = {}
        for p in points:
            counts[p.classification.label] = counts.get(p.classification.label, 0) + 1
        meta.update(
            status="complete",
            elapsed_s=round(elapsed, 3),
            periods_per_s=round(total * (transient + record) / elapsed, 1),
            counts=counts,
            failures=[{"direction": p.direction, "value": p.value, "message": p.message}
                      for p in points if p.failed],
        )
        meta.pop("while_running", None)
        # Everything written under temporary names first (the figure from the .part rows),
        # then renamed over an earlier result, the metadata that says it is complete last.
        figure = out / "sweep.png.part"
        try:
            with _DRAWING:
                plot_sweep(out, figure, param=param, observe=g.observe, title=title,
                           suffix=".part")
            atomic.write_text(out / "meta.json.part", json.dumps(meta, indent=2))
        except BaseException:
            figure.unlink(missing_ok=True)
            raise
        writer.rename()
        os.replace(figure, out / "sweep.png")
        os.replace(out / "meta.json.part", out / "meta.json")
        if not quiet:
            print(f"gear sweep: {total} values in {elapsed:.1f} s "
                  f"({meta['periods_per_s']:.0f} mesh periods/s); {counts}; wrote {out}/")
        return points
    finally:
        if fmu is None:
            g.close()
