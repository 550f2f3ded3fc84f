"""Two-parameter curves of the PD and fold points of a continuation, written to a folder (the
engine of ``./scripts/gear curves``): :func:`curves_to_dir`."""

from __future__ import annotations

import csv
import json
import os
import pathlib
import sys
import time
from typing import Any, Mapping

import numpy as np

from .. import atomic
from ..fmu import GearFMU, resolve_fmu
from ..orbits.curves import curve_rows, trace_curve
from ..orbits.shooting import PoincareMap

__all__ = ["CURVE_COLUMNS", "curves_to_dir"]

CURVE_COLUMNS = ("type", "x", "y", "curve", "period", "multiplier_re", "multiplier_im")


def curves_to_dir(source: pathlib.Path, out: pathlib.Path, *, param2: str,
                  ends: list[float],
                  steps: int = 20, types: tuple[str, ...] = ("PD", "fold"),
                  fmu_spec: Any = None, plane: str | os.PathLike | None = None,
                  max_time: float | None = None, title: str | None = None,
                  quiet: bool = False) -> list:
    """Continue every PD and fold point (``types``) of the continuation in ``source`` (its
    meta.json) in ``param2`` from its value there to each of ``ends`` (one or two); write ``out/curves.csv``
    (``type,x,y,curve,period,multiplier_re,multiplier_im``: x the continuation's parameter, y
    ``param2``), ``out/curves.png`` (over the plane in ``plane`` if given) and
    ``out/meta.json``."""
    from ..plot.curves import plot_curves

    meta_in = json.loads((pathlib.Path(source) / "meta.json").read_text(encoding="utf-8"))
    settings: Mapping[str, Any] = meta_in["settings"]
    param = meta_in["param"]
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(out)
    deadline = (time.monotonic() + max_time) if max_time is not None else None
    curves = []
    t0 = time.perf_counter()
    with GearFMU(resolve_fmu(fmu_spec or meta_in["fmu"]), instance_name="curves") as g:
        b0 = float(settings.get(param2, g.variables[param2].start))
        maps: dict[int, PoincareMap] = {}
        events = [e for e in meta_in["bifurcations"] if e["type"] in types and "state" in e]
        jobs = [(e, end) for e in events for end in ends]
        for i, (e, end) in enumerate(jobs):
            if deadline is not None and time.monotonic() > deadline:
                break
            k = int(e["period"])
            pm = maps.setdefault(k, PoincareMap(g, settings, k))

            def on_point(curve, pt, _i=i):
                if not quiet:
                    print(f"[curve {_i + 1}/{len(jobs)}] {curve.kind} P{curve.period} "
                          f"{param} = {pt.a:.8g}  {param2} = {pt.b:.6g}  μ = "
                          f"{pt.multiplier.real:+.6f}  ({pt.iterations} it)", flush=True)

            c = trace_curve(pm, e["type"], param, param2, np.array(e["state"]),
                            float(e["value"]), b0, end, steps=steps, on_point=on_point,
                            deadline=(lambda: time.monotonic() > deadline)
                            if deadline is not None else None)
            curves.append(c)
            if not quiet:
                print(f"gear curves: {e['type']} curve from {param} = {e['value']:.6g} "
                      f"towards {param2} = {end:g}: {len(c.points)} points, "
                      f"{c.stop_reason}", flush=True)
        rows = [r for j, c in enumerate(curves) for r in curve_rows(c, j)]
        part = out / "curves.csv.part"
        f = atomic.PartFile(out / "curves.csv", newline="")
        try:
            w = csv.DictWriter(f.file, fieldnames=CURVE_COLUMNS)
            w.writeheader()
            w.writerows(rows)
        finally:
            f.close()
        elapsed = time.perf_counter() - t0
        meta = {"command": "curves", "argv": sys.argv, "from": str(source), "fmu": str(g.path),
                "settings": dict(settings), "x": param, "y": param2, "y_from": b0, "y_to": list(ends),
                "steps": steps, "types": list(types),
                "curves": [{"type": c.kind, "period": c.period, "points": len(c.points),
                            "stop_reason": c.stop_reason} for c in curves],
                "evaluations": sum(m.evaluations for m in maps.values()),
                "elapsed_s": round(elapsed, 3), "status": "complete"}
    figure = out / "curves.png.part"
    try:
        plot_curves(part, figure, x_name=param, y_name=param2, plane=plane,
                    title=title or f"{meta_in['model']}: curves in {param} × {param2}")
        atomic.write_text(out / "meta.json.part", json.dumps(meta, indent=2))
    except BaseException:
        figure.unlink(missing_ok=True)
        raise
    os.replace(part, out / "curves.csv")
    os.replace(figure, out / "curves.png")
    os.replace(out / "meta.json.part", out / "meta.json")
    if not quiet:
        print(f"gear curves: {len(curves)} curves, {len(rows)} points in {elapsed:.1f} s; "
              f"wrote {out}/")
    return curves
