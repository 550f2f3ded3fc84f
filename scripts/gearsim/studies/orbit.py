"""A periodic orbit and a branch of them written to a folder (the engines of ``./scripts/gear
orbit`` and ``./scripts/gear continue``): :func:`orbit_to_dir`, :func:`continue_to_dir`."""

from __future__ import annotations

import json
import math
import os
import pathlib
import sys
import time
from typing import Any, Mapping

import numpy as np

from .. import atomic
from ..fmu import GearFMU, resolve_fmu
from ..orbits import bifurcations as bif
from ..orbits.continuation import Continuation
from ..orbits.shooting import NewtonFailure, PoincareMap, newton, orbit_path
from ..store.orbit_files import BranchWriter, orbit_record

__all__ = ["OrbitNotFound", "EXIT_NO_ORBIT", "find_orbit", "orbit_to_dir", "continue_to_dir"]

#: Exit status of ``gear orbit`` / ``gear continue`` when Newton does not converge.
EXIT_NO_ORBIT = 3


class OrbitNotFound(RuntimeError):
    """Newton found no Period-k orbit from the start given (the message says where and the
    residual reached)."""


def _guess(pmap: PoincareMap, settings: Mapping[str, Any], start: Mapping[str, Any],
           transient: int) -> np.ndarray:
    """The first Newton iterate: the state after ``transient`` mesh periods from the start
    values ``start`` (the FMU's own start state where not given)."""
    g = pmap.g
    g.reset({**settings, **start})
    g.advance(transient)
    return pmap.read()


def find_orbit(g: GearFMU, settings: Mapping[str, Any], *, period: int = 1,
               start: Mapping[str, Any] | None = None, transient: int = 1000,
               params: Mapping[str, Any] | None = None, tol: float = 1e-10,
               max_iter: int = 40, jacobian: str = "auto", progress=None):
    """(orbit, map, seconds of the transient, seconds of Newton): a Period-``period`` orbit by
    Newton from the end of a ``transient`` from ``start``. Raises :class:`OrbitNotFound`."""
    pmap = PoincareMap(g, settings, period, jacobian=jacobian)
    t0 = time.perf_counter()
    x0 = _guess(pmap, {**settings, **dict(params or {})}, dict(start or {}), transient)
    t1 = time.perf_counter()
    try:
        orbit = newton(pmap, x0, params, tol=tol, max_iter=max_iter, on_iteration=progress)
    except NewtonFailure as e:
        where = ", ".join(f"{k} = {v:g}" for k, v in {**settings, **dict(params or {})}.items()
                          if isinstance(v, float)) or "the settings given"
        raise OrbitNotFound(f"no Period-{period} orbit found at {where} from the state after "
                            f"{transient} transient periods: {e}") from None
    return orbit, pmap, t1 - t0, time.perf_counter() - t1


def _common_meta(g: GearFMU, command: str, settings, start, period, transient) -> dict:
    return {"command": command, "argv": sys.argv, "fmu": str(g.path),
            "model": g.model_description.modelName, "guid": g.model_description.guid,
            "settings": dict(settings), "start": dict(start), "period": period,
            "transient_periods": transient,
            "poincare_section": "phi = 0 (mod 2 pi): every reset starts there, t = 0",
            "units": "the FMU's dimensionless analysis units (CombiningGear: Delta, X in b_c; "
                     "SpurGearPair: x in half backlashes); rates per unit tau"}


def orbit_to_dir(fmu_spec, out: pathlib.Path, *, settings: Mapping[str, Any] | None = None,
                 start: Mapping[str, Any] | None = None, period: int = 1,
                 transient: int = 1000, tol: float = 1e-10, max_iter: int = 40,
                 jacobian: str = "auto", quiet: bool = False) -> dict[str, Any]:
    """Find a Period-k orbit and write ``out/orbit.json`` (:mod:`gearsim.store.orbit_files`);
    returns its content. Raises :class:`OrbitNotFound` (nothing written) when Newton fails."""
    settings, start = dict(settings or {}), dict(start or {})
    out = pathlib.Path(out)
    with GearFMU(resolve_fmu(fmu_spec), instance_name="orbit", lyapunov=0) as g:
        def progress(i, res, lam):
            if not quiet:
                print(f"gear orbit: Newton iteration {i}: residual {res:.3e}"
                      + (f" (step × {lam:g})" if lam < 1 else ""), flush=True)

        orbit, pmap, t_tr, t_newton = find_orbit(
            g, settings, period=period, start=start, transient=transient, tol=tol,
            max_iter=max_iter, jacobian=jacobian, progress=progress)
        t2 = time.perf_counter()
        path = orbit_path(pmap, orbit.x)
        t_path = time.perf_counter() - t2
        record = {**_common_meta(g, "orbit", settings, start, period, transient),
                  **orbit_record(orbit, path, pmap.layout),
                  **_exponent(g, orbit),
                  "jacobian": "the FMU's monodromy outputs" if pmap.jacobian == "fmu"
                  else f"central difference quotients (h = {pmap.fd_step:g}·(1 + |x|))",
                  "tolerance": tol, "evaluations": pmap.evaluations,
                  "seconds": {"transient": round(t_tr, 4), "newton": round(t_newton, 4),
                              "orbit_path": round(t_path, 4)},
                  "status": "complete"}
    out.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(out)
    atomic.write_text(out / "orbit.json", json.dumps(record, indent=2))
    if not quiet:
        mu = record["max_multiplier"]
        print(f"gear orbit: Period-{period} orbit, residual {orbit.residual:.2e} after "
              f"{orbit.iterations} iterations ({t_newton:.2f} s, {pmap.evaluations} maps); "
              f"max |μ| = {mu:.6g} ({'stable' if orbit.stable else 'unstable'}); "
              f"min |Δ| − b = {path.min_distance:+.4e}; wrote {out / 'orbit.json'}")
    return record


def continue_to_dir(fmu_spec, out: pathlib.Path, *, param: str, lo: float, hi: float,
                    settings: Mapping[str, Any] | None = None,
                    start: Mapping[str, Any] | None = None, period: int = 1,
                    transient: int = 1000, tol: float = 1e-10, max_iter: int = 40,
                    step: float | None = None, min_step: float | None = None,
                    max_step: float | None = None, max_steps: int = 400,
                    max_period: int = 8, max_time: float | None = None, switch: bool = True,
                    jacobian: str = "auto", p_tol: float = 1e-7,
                    sweep: str | os.PathLike | None = None, title: str | None = None,
                    quiet: bool = False) -> Continuation:
    """Continue the Period-k branch through the orbit found at ``param`` = ``lo`` towards
    ``hi`` and write ``out/branch.csv``, ``bifurcations.csv``, ``branch.png``, ``meta.json``
    (rows as they come, under ``.part`` names until the run completes)."""
    from ..plot.branch import plot_branch

    settings, start = dict(settings or {}), dict(start or {})
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(out)
    with GearFMU(resolve_fmu(fmu_spec), instance_name="continue", lyapunov=0) as g:
        orbit, pmap, t_tr, t_newton = find_orbit(
            g, settings, period=period, start=start, transient=transient,
            params={param: lo}, tol=tol, max_iter=max_iter, jacobian=jacobian)
        if not quiet:
            print(f"gear continue: Period-{period} orbit at {param} = {lo:g} after "
                  f"{orbit.iterations} Newton iterations ({t_newton:.2f} s), max |μ| = "
                  f"{np.max(np.abs(orbit.multipliers)):.6g}", flush=True)
        writer = BranchWriter(out)
        t0 = time.perf_counter()
        counts = {"points": 0}

        def on_point(branch, pt, h, dt):
            writer.point(branch.index, len(branch.points) - 1, pt)
            counts["points"] += 1
            if not quiet:
                print(f"[{counts['points']:>4}] branch {branch.index} P{pt.period} {param} = "
                      f"{pt.p:<12.8g} {'stable  ' if pt.stable else 'unstable'} max |μ| = "
                      f"{bif.leading(pt.multipliers):8.5f}  min |Δ|−b = "
                      f"{pt.path.min_distance:+.3e}  it {pt.iterations}  h {h:.2e}  "
                      f"{dt:5.2f} s", flush=True)

        def on_event(ev):
            if not quiet:
                mu = ev.multiplier
                print(f"gear continue: {ev.kind} at {param} = {ev.point.p:.9g} (Period-"
                      f"{ev.point.period}, μ = {mu.real:+.6f}{mu.imag:+.6f}i) {ev.detail}",
                      flush=True)

        deadline = time.monotonic() + max_time if max_time is not None else None
        cont = Continuation(g, settings, param, lo, hi, h0=step, h_min=min_step,
                            h_max=max_step, tol=tol, p_tol=p_tol, max_steps=max_steps,
                            max_period=max_period, switch=switch, jacobian=jacobian,
                            on_point=on_point, on_event=on_event, deadline=deadline,
                            on_branch=lambda b: [writer.event(e) for e in b.events])
        completed = False
        try:
            first = cont.point(orbit.x, lo, period)
            if first is None:
                raise OrbitNotFound(f"the orbit found at {param} = {lo:g} does not start a "
                                    "branch (the corrector fails at its own point)")
            writer.point(0, 0, first)
            cont.run(first, 1.0 if hi >= lo else -1.0)
            completed = True
        finally:
            if not completed:
                writer.close()
        elapsed = time.perf_counter() - t0
        steps = cont.step_seconds
        meta = {**_common_meta(g, "continue", settings, start, period, transient),
                "param": param, "range": [lo, hi], "tolerance": tol, "p_tol": p_tol,
                "jacobian": "the FMU's monodromy outputs" if pmap.jacobian == "fmu"
                else "central difference quotients",
                "max_period": max_period, "switch": switch,
                "branches": [{"index": b.index, "period": b.period, "parent": b.parent,
                              "points": len(b.points), "stop_reason": b.stop_reason,
                              "range": [min(p.p for p in b.points), max(p.p for p in b.points)]}
                             for b in cont.branches],
                "bifurcations": [{"type": e.kind, "value": e.point.p, "period": e.point.period,
                                  "multiplier": [e.multiplier.real, e.multiplier.imag],
                                  "branch": e.branch, "detail": e.detail,
                                  "state": [float(v) for v in e.point.x]}
                                 for b in cont.branches for e in b.events],
                "steps": cont.steps, "evaluations": cont.evaluations,
                "elapsed_s": round(elapsed, 3),
                "seconds_per_step": round(float(np.mean(steps)), 5) if steps else None,
                "files": {"branch.csv": "one row per branch point and section point",
                          "bifurcations.csv": "one row per located event"},
                "status": "complete"}
        figure = out / "branch.png.part"
        try:
            plot_branch(*writer.parts, figure, param=param,
                        observe=pmap.layout.observe_label, sweep=sweep, title=title or _title(g, param, settings, period))
            atomic.write_text(out / "meta.json.part", json.dumps(meta, indent=2))
        except BaseException:
            writer.close()
            figure.unlink(missing_ok=True)
            raise
        writer.commit()
        os.replace(figure, out / "branch.png")
        os.replace(out / "meta.json.part", out / "meta.json")
    if not quiet:
        for b in meta["branches"]:
            print(f"gear continue: branch {b['index']} (Period-{b['period']}, {b['points']} "
                  f"points, {param} in [{b['range'][0]:.6g}, {b['range'][1]:.6g}]) stopped: "
                  f"{b['stop_reason']}")
        found = ", ".join(f"{e['type']} {e['value']:.6g} (P{e['period']})"
                          for e in meta["bifurcations"]) or "none"
        print(f"gear continue: {cont.steps} steps on {len(cont.branches)} branches in "
              f"{elapsed:.1f} s ({meta['seconds_per_step'] or math.nan:.3f} s per step); "
              f"bifurcations: {found}; wrote {out}/")
    return cont


def _exponent(g: GearFMU, orbit) -> dict[str, Any]:
    """ln|μ₁| over the orbit's time k·2π/ω in τ (per unit τ, comparable with λ₁), when the FMU
    has the dimensionless ``omega`` of our models (after :func:`orbit_path`, at the orbit's
    parameters)."""
    if "omega" not in g.variables:
        return {}
    tau = orbit.period * 2 * math.pi / float(g.get("omega"))
    mu = float(np.max(np.abs(orbit.multipliers)))
    return {"leading_exponent": math.log(mu) / tau if mu > 0 else -math.inf,
            "leading_exponent_units": "per unit tau: ln|mu_1| / (k 2 pi / omega)"}


def _title(g: GearFMU, param: str, settings: Mapping[str, Any], period: int) -> str:
    extra = ", ".join(f"{k} = {v:g}" for k, v in settings.items() if isinstance(v, float))
    return f"{g.model_description.modelName}: Period-{period} branch in {param}" + \
        (f" ({extra})" if extra else "")
