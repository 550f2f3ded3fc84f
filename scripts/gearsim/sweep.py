"""Bifurcation sweeps (orbit diagrams) and largest Lyapunov exponents of a gear FMU.

Function API in the vocabulary of ChaosTools.jl (``orbitdiagram``, ``lyapunov``, transient
``Ttr``, initial state ``u0``): :func:`orbit_diagram` and :func:`lyapunov`; and the ``sweep``
subcommand of ``./scripts/gear`` (:func:`register`, :func:`run`), whose output contract is

- ``DIR/sweep.csv``   ``direction,value,sample,y,y_rate`` — the observed variable and its rate at
  each Poincaré sample (dimensionless Δ, Δ′ for our FMUs);
- ``DIR/summary.csv`` ``direction,value,class,period,lle`` — class ``P``, ``QP``, ``chaos``,
  ``unconverged`` or ``failed``; period the k of ``P`` (empty otherwise); λ₁ per unit τ;
- ``DIR/detail.csv``  the same rows with the classifier's reason or the FMU's error message,
  the window's λ₁ time and the seconds the point took;
- ``DIR/sweep.png``   the figure in the paper's style (samples above, λ₁ below, the two sweep
  directions in two colours);
- ``DIR/meta.json``   every setting (and, when finished, counts and timings).

Rows are appended and flushed point by point, so a long sweep can be watched as it runs: while it
runs they are in ``sweep.csv.part``, ``summary.csv.part`` and ``detail.csv.part``, renamed to the
final names when the sweep completes (``meta.json`` then says ``"status": "complete"``). An
interrupted sweep leaves its rows so far in the ``.part`` files and ``"status": "running"``;
no file under a final name is ever half-written (:mod:`gearsim.atomic`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import pathlib
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from . import atomic
from .classify import Classification, classify
from .fmu import GearFMU

__all__ = [
    "SweepPoint",
    "orbit_diagram",
    "lyapunov",
    "write_sweep",
    "plot_sweep",
    "read_sweep",
    "register",
    "run",
    "SYMBOLS",
]

SUMMARY_COLUMNS = ("direction", "value", "class", "period", "lle")
SWEEP_COLUMNS = ("direction", "value", "sample", "y", "y_rate")
DETAIL_COLUMNS = ("direction", "value", "class", "period", "lle", "lle_ends", "lle_time",
                  "detail", "seconds")

#: Axis labels for the FMI names of our models (dimensionless quantities of MODEL.md §7).
SYMBOLS = {
    "omega": "ω", "En": "$E_n$", "b": "b", "xi": "ξ", "mk": "$m_k$", "xi_b": "$ξ_b$",
    "psi1": "$ψ_1$", "psi2": "$ψ_2$", "T1": "$T_1$ [N·m]", "T2": "$T_2$ [N·m]",
    "TL": "$T_L$ [N·m]", "delta13": "$Δ_{13}$", "delta23": "$Δ_{23}$",
    "delta13_rate": "$Δ'_{13}$", "delta23_rate": "$Δ'_{23}$", "zeta": "ζ", "Fm": "$F_m$",
    "Fa": "$F_a$", "alpha": "α", "x": "x", "x_rate": "x'",
}

#: Colours of the sweep directions.
COLOURS = {"up": "tab:blue", "down": "tab:red", "fresh": "tab:green"}


@dataclass
class SweepPoint:
    """One parameter value of an orbit diagram.

    ``samples``: Poincaré samples, shape (n, columns) (observed variable and rate first; empty
    for a failed point); ``lle``: λ₁ over the recorded window (NaN if not computed or failed);
    ``lle_time``: the window's length in τ; ``classification``; ``message``: the FMU's error for
    a failed point; ``seconds``: wall time of the point; ``fresh``: started from a reset;
    ``lle_ends``: λ₁ from the window's end points alone (``lle`` is the least-squares slope).
    """

    direction: str
    index: int
    value: float
    samples: np.ndarray
    lle: float
    lle_time: float
    classification: Classification
    message: str = ""
    seconds: float = 0.0
    fresh: bool = False
    lle_ends: float = float("nan")

    @property
    def failed(self) -> bool:
        return self.classification.cls == "failed"


def _open(fmu, lyapunov_method: int | None, observe: str, name: str) -> tuple[GearFMU, bool]:
    if isinstance(fmu, GearFMU):
        if lyapunov_method is not None:
            fmu.lyapunov = int(lyapunov_method)
        return fmu, False
    return GearFMU(fmu, instance_name=name, lyapunov=2 if lyapunov_method is None
                   else int(lyapunov_method), observe=observe), True


#: Periods between two readings of the Lyapunov sum inside a recorded window.
LLE_STRIDE = 8


def _window(g: GearFMU, n: int, estimate: str = "fit") -> tuple[np.ndarray, float, float, float]:
    """Record ``n`` periods: (samples, λ₁, window length in τ, λ₁ from the end points).

    λ₁ from the end points is Δ``lyapunov_sum``/Δ``lyapunov_time`` over the window. With
    ``estimate = "fit"`` (default) the sum is also read every :data:`LLE_STRIDE` periods and λ₁
    is the least-squares slope of the sum against the time: the same limit, but the bounded
    oscillation of ln‖δX‖ (complex Floquet multipliers, a torus) that makes the end-point
    estimate scatter by O(1/T) averages out over its cycles."""
    s0, t0 = g.lyapunov_marks()
    if g.lyapunov == 0 or not math.isfinite(s0):
        samples = g.poincare(n)
        return samples, float("nan"), float("nan"), float("nan")
    if estimate == "ends":
        samples = g.poincare(n)
        s1, t1 = g.lyapunov_marks()
        lle = (s1 - s0) / (t1 - t0) if t1 > t0 else float("nan")
        return samples, lle, t1 - t0, lle
    parts, ts, ss = [], [t0], [s0]
    left = n
    while left > 0:
        c = min(LLE_STRIDE, left)
        parts.append(g.poincare(c))
        s, t = g.lyapunov_marks()
        ts.append(t)
        ss.append(s)
        left -= c
    samples = np.concatenate(parts) if parts else np.empty((0, len(g.columns)))
    t, s = np.asarray(ts), np.asarray(ss)
    dt = t[-1] - t[0]
    ends = (s[-1] - s[0]) / dt if dt > 0 else float("nan")
    if len(t) >= 3 and dt > 0:
        tc = t - t.mean()
        lle = float(np.dot(tc, s - s.mean()) / np.dot(tc, tc))
    else:
        lle = ends
    return samples, lle, dt, ends


def orbit_diagram(
    fmu: GearFMU | str | os.PathLike,
    param: str,
    values: Sequence[float] | np.ndarray,
    *,
    n: int = 200,
    Ttr: int = 500,
    u0: str | None | Mapping[str, Any] | bytes = "continue",
    settings: Mapping[str, Any] | None = None,
    direction: str = "up",
    lyapunov: int | None = None,
    observe: str | None = "delta13",
    start_state: bytes | None = None,
    eps1: float = 1e-2,
    eps2: float = 1e-4,
    kmax: int = 64,
    lle_estimate: str = "fit",
    on_point: Callable[[SweepPoint], None] | None = None,
) -> list[SweepPoint]:
    r"""``orbit_diagram(fmu, param, values; n, Ttr, u0, ...) -> list[SweepPoint]``

    The orbit (bifurcation) diagram of the FMU against the parameter ``param`` (an FMI name):
    for each value, ``Ttr`` transient mesh periods, then ``n`` Poincaré samples (one per mesh
    period, on the section φ ≡ 0 mod 2π) of the observed variable and the other recorded
    coordinates, λ₁ over those ``n`` periods and the class of the sequence
    (:func:`gearsim.classify.classify` with ``eps1``, ``eps2``, ``kmax``).

    Keyword arguments (defaults): ``n = 200`` samples per value; ``Ttr = 500`` transient
    periods per value; ``u0 = "continue"``; ``settings = None`` (FMI name → value applied at
    every reset, before initialization); ``direction = "up"`` (``"up"``: ``values`` ascending,
    ``"down"``: descending, ``"both"``: up, then down continuing from the up sweep's final state);
    ``lyapunov = None`` (the FMU's method 0/1/2; None keeps an instance's own, 2 when opening a
    path); ``observe = "delta13"`` (when ``fmu`` is a path; an open GearFMU keeps its own);
    ``start_state = None`` (a :meth:`GearFMU.save_state` to start a
    continuation from); ``lle_estimate = "fit"`` (λ₁ as the least-squares slope of the FMU's
    Lyapunov sum read every 8 periods, or ``"ends"``: Δsum/Δtime over the window);
    ``on_point`` (called with each :class:`SweepPoint` as it is done).

    Initial states (``u0``): ``"continue"`` — continuation: the state is carried from one value
    to the next (the tunable parameter is just set between doSteps, as a slowly swept parameter;
    this is where jumps and coexisting attractors show); this is ChaosTools' ``u0 = nothing``.
    ``None`` — a fresh start from the FMU's initial state (``settings``) at every value. A dict
    of start values (e.g. ``{"delta13": 0.2}``) or a saved state (``bytes``): a fresh start from
    that state at every value. A parameter that is neither tunable nor an input cannot be
    changed during a run: continuation then falls back to a reset per value (with a warning).
    A value whose FMU call fails (an out-of-range value, a diverging trajectory) gives a point
    of class ``failed`` with the FMU's message; the instance is reset and the sweep goes on
    (continuation restarts from a fresh state at the next value).

    Mathematics: with P the Poincaré map of the mesh period, X_{i+1} = P(X_i; p), the diagram
    shows {X_i, i = Ttr+1 … Ttr+n} against p; in continuation X_0(p_{j+1}) = X_{Ttr+n}(p_j).
    λ₁ is the growth rate of ln‖δX‖ over the recorded window, S(τ) = Σ ln(L_i/L₀) being the
    FMU's Lyapunov sum (two-trajectory or variational, MODEL.md §11, per unit τ): the
    least-squares slope of S(τ) (default) or (S(τ₁) − S(τ₀))/(τ₁ − τ₀).

    Reference: Datseris & Parlitz, *Nonlinear Dynamics* (Springer 2022), §4.2 (orbit diagrams);
    ChaosTools.jl ``orbitdiagram``; the paper, section 3.3 (forward and backward sweeps).
    """
    if direction not in ("up", "down", "both"):
        raise ValueError(f"direction must be up, down or both, not {direction!r}")
    g, owned = _open(fmu, lyapunov, observe, "sweep")
    try:
        if param not in g.variables:
            raise KeyError(f"{g.path.name} has no variable {param!r}")
        grid = np.sort(np.asarray(values, dtype=float))
        legs = {"up": [("up", grid)], "down": [("down", grid[::-1])],
                "both": [("up", grid), ("down", grid[::-1])]}[direction]
        base = dict(settings or {})
        continuation = isinstance(u0, str) and u0 == "continue"
        if continuation and not g.is_tunable(param):
            warnings.warn(f"{param} is neither a tunable parameter nor an input: it cannot "
                          f"change during a run, so every value starts afresh (reset)")
            continuation, u0 = False, None
        elif isinstance(u0, str) and u0 != "continue":
            raise ValueError(f"u0 must be 'continue', None, a dict or bytes, not {u0!r}")
        points: list[SweepPoint] = []
        state: bytes | None = start_state
        running = False  # continuation: is the instance on a trajectory we may carry on?
        if start_state is not None and continuation:
            g.restore_state(start_state)
            running = True
        for leg, vals in legs:
            for i, v in enumerate(vals):
                t_start = time.perf_counter()
                fresh = not (continuation and running)
                try:
                    if fresh:
                        if isinstance(u0, (bytes, bytearray)):
                            g.reset(base)
                            g.restore_state(u0)
                            g.set(param, v)
                        else:
                            start = {**base, **(u0 if isinstance(u0, Mapping) else {}), param: v}
                            g.reset(start)
                    else:
                        g.set(param, v)
                    g.advance(Ttr)
                    samples, lle, lle_t, lle_ends = _window(g, n, lle_estimate)
                    c = classify(samples, None if g.lyapunov == 0 else lle,
                                 eps1=eps1, eps2=eps2, kmax=kmax, lle_time=lle_t)
                    msg = ""
                    running = continuation
                except FMICallException as e:
                    samples = np.empty((0, len(g.columns)))
                    lle, lle_t, lle_ends, msg = float("nan"), float("nan"), float("nan"), str(e)
                    c = Classification("failed", None, msg)
                    running = False
                    try:
                        g.reset(base)  # leave the Error state now; the next value resets again
                    except FMICallException:
                        pass
                pt = SweepPoint(leg, i, float(v), samples, lle, lle_t, c, msg,
                                time.perf_counter() - t_start, fresh, lle_ends)
                points.append(pt)
                if on_point is not None:
                    on_point(pt)
        return points
    finally:
        if owned:
            g.close()


def lyapunov(
    fmu: GearFMU | str | os.PathLike,
    T: int,
    *,
    Ttr: int = 500,
    settings: Mapping[str, Any] | None = None,
    method: int = 2,
    d0: float | None = None,
    u0: Mapping[str, Any] | bytes | None = None,
) -> float:
    r"""``lyapunov(fmu, T; Ttr = 500, settings = None, method = 2, d0 = None, u0 = None) -> λ₁``

    The largest Lyapunov exponent λ₁ [per unit τ] of the FMU at ``settings``, from a fresh start
    (``u0``: None for the FMU's initial state, a dict of start values or a saved state), over
    ``T`` mesh periods after ``Ttr`` transient mesh periods.

    ``method``: 1 — two trajectories separated by d0 (the FMU's ``lyapunov_d0``, default 10⁻⁴),
    renormalised back to d0 along their separation after every substep (Benettin et al.);
    2 — the variational (tangent-linear) equations, renormalised likewise; exact for our
    continuous piecewise-linear vector fields (no saltation term is needed).

    Mathematics: λ₁ = lim (1/t) ln(‖δX(t)‖/‖δX(0)‖), estimated as
    λ₁ ≈ Σᵢ ln(Lᵢ/L₀) / (N Δτ) over the window (paper eqs. 23–28): the ratio of the FMU's
    ``lyapunov_sum`` and ``lyapunov_time`` increments across the ``T`` periods.

    References: G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9–30;
    ChaosTools.jl ``lyapunov(ds, Τ; Ttr, d0)``; the paper, section 3.1.
    """
    if method not in (1, 2):
        raise ValueError("method must be 1 (two trajectories) or 2 (variational)")
    g, owned = _open(fmu, method, None, "lyapunov")
    old = g.lyapunov
    g.lyapunov = method
    try:
        start = dict(settings or {})
        if d0 is not None:
            start["lyapunov_d0"] = d0
        if isinstance(u0, Mapping):
            start.update(u0)
        g.reset(start)
        if isinstance(u0, (bytes, bytearray)):
            g.restore_state(u0)
        g.advance(Ttr)
        s0, t0 = g.lyapunov_marks()
        g.advance(T)
        s1, t1 = g.lyapunov_marks()
        return (s1 - s0) / (t1 - t0)
    finally:
        g.lyapunov = old
        if owned:
            g.close()


# ------------------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else repr(float(x))


#: The files a sweep writes row by row.
SWEEP_FILES = ("sweep.csv", "summary.csv", "detail.csv")


class SweepWriter:
    """Appends points to ``DIR/sweep.csv``, ``summary.csv`` and ``detail.csv``, flushing each:
    to ``NAME.part`` while the sweep runs, renamed to ``NAME`` by :meth:`close` with
    ``commit=True`` (a sweep that did not complete leaves only the ``.part`` files)."""

    def __init__(self, out: pathlib.Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self._files: list[atomic.PartFile] = []
        self.sweep = self._csv(out / "sweep.csv", SWEEP_COLUMNS)
        self.summary = self._csv(out / "summary.csv", SUMMARY_COLUMNS)
        self.detail = self._csv(out / "detail.csv", DETAIL_COLUMNS)

    def _csv(self, path: pathlib.Path, header: Sequence[str]):
        part = atomic.PartFile(path, newline="", encoding="utf-8")
        w = csv.writer(part.file, lineterminator="\n")
        w.writerow(header)
        part.file.flush()
        self._files.append(part)
        return w

    def write(self, p: SweepPoint) -> None:
        c = p.classification
        v = repr(p.value)
        rate = p.samples.shape[1] > 1
        for k, row in enumerate(p.samples):
            self.sweep.writerow((p.direction, v, k, repr(float(row[0])),
                                 repr(float(row[1])) if rate else "nan"))
        period = "" if c.period is None or c.cls != "P" else c.period
        self.summary.writerow((p.direction, v, c.cls, period, _fmt(p.lle)))
        detail = p.message or c.detail
        if c.cls == "unconverged" and c.period:
            detail = f"[candidate Period-{c.period}] {detail}"
        self.detail.writerow((p.direction, v, c.cls, period, _fmt(p.lle), _fmt(p.lle_ends),
                              _fmt(p.lle_time), detail, f"{p.seconds:.3f}"))
        for f in self._files:
            f.file.flush()

    def close(self, commit: bool = False) -> None:
        """Close the files; ``commit``: rename them to their final names."""
        for f in self._files:
            if commit:
                f.commit()
            else:
                f.close()


def write_sweep(points: Iterable[SweepPoint], out: str | os.PathLike) -> None:
    """Write ``points`` (from :func:`orbit_diagram`) as ``sweep.csv``, ``summary.csv`` and
    ``detail.csv`` under ``out`` (whole or not at all)."""
    w = SweepWriter(pathlib.Path(out))
    done = False
    try:
        for p in points:
            w.write(p)
        done = True
    finally:
        w.close(commit=done)


def read_sweep(out: str | os.PathLike) -> dict:
    """Read a sweep folder back: ``{"samples": {direction: (values, y)}, "summary": [rows],
    "meta": {...}}`` (``rows``: dicts with direction, value, class, period, lle)."""
    out = pathlib.Path(out)
    samples: dict[str, tuple[list[float], list[float]]] = {}
    with open(out / "sweep.csv", newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            vs, ys = samples.setdefault(r["direction"], ([], []))
            vs.append(float(r["value"]))
            ys.append(float(r["y"]))
    with open(out / "summary.csv", newline="", encoding="utf-8") as f:
        summary = [dict(r, value=float(r["value"]), lle=float(r["lle"])) for r in csv.DictReader(f)]
    meta = {}
    if (out / "meta.json").is_file():
        meta = json.loads((out / "meta.json").read_text(encoding="utf-8"))
    return {"samples": {k: (np.array(v), np.array(y)) for k, (v, y) in samples.items()},
            "summary": summary, "meta": meta}


# ------------------------------------------------------------------------------------------------
# Figure
# ------------------------------------------------------------------------------------------------

CLASS_COLOURS = {"P": "#4c72b0", "QP": "#55a868", "chaos": "#c44e52",
                 "unconverged": "#bbbbbb", "failed": "#000000"}


def plot_sweep(out: str | os.PathLike, png: str | os.PathLike | None = None, *,
               param: str | None = None, observe: str | None = None, title: str | None = None,
               axes=None) -> None:
    """The paper-style figure of the sweep in folder ``out``: Poincaré samples of the observed
    variable against the parameter above, λ₁ below (zero line dashed), forward (up) and backward
    (down) sweeps in two colours; failed values marked ×. Written to ``png`` (default
    ``out/sweep.png``), or drawn into ``axes = (ax_samples, ax_lle)`` if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_sweep(out)
    meta = data["meta"]
    param = param or meta.get("param", "parameter")
    observe = observe or meta.get("observe", "delta13")
    have_lle = any(math.isfinite(r["lle"]) for r in data["summary"])
    own = axes is None
    if own:
        fig, axes = plt.subplots(2 if have_lle else 1, 1, sharex=True,
                                 figsize=(8.0, 6.4 if have_lle else 4.2),
                                 gridspec_kw={"height_ratios": [2.2, 1]} if have_lle else None,
                                 squeeze=False)
        axes = axes[:, 0]
    ax = axes[0]
    labels = {"up": "forward (up)", "down": "backward (down)", "fresh": "fresh start"}
    dirs = [d for d in ("up", "down", "fresh") if d in data["samples"]]
    n_samples = sum(len(v) for v, _ in data["samples"].values())
    ms = 2.6 if n_samples < 30000 else 1.4
    for j, d in enumerate(dirs):
        # Later directions are drawn smaller on top, so where the sweeps agree both show.
        v, y = data["samples"][d]
        ax.plot(v, y, ls="none", marker="o", ms=ms * (1.0 if j == 0 else 0.55), mew=0,
                color=COLOURS[d], label=labels[d], rasterized=True)
    failed = [r["value"] for r in data["summary"] if r["class"] == "failed"]
    if failed:
        ylo = ax.get_ylim()[0]
        ax.plot(failed, [ylo] * len(failed), "x", color="k", ms=5, label="failed", clip_on=False)
    ax.set_ylabel(SYMBOLS.get(observe, observe))
    if len(dirs) > 1 or failed:
        ax.legend(loc="best", fontsize=8, markerscale=5.0 / ms, frameon=False)
    ax.grid(alpha=0.25)
    if title:
        ax.set_title(title, fontsize=10)
    if have_lle and len(axes) > 1:
        ax2 = axes[1]
        for d in dirs:
            rows = [r for r in data["summary"] if r["direction"] == d and math.isfinite(r["lle"])]
            rows.sort(key=lambda r: r["value"])
            ax2.plot([r["value"] for r in rows], [r["lle"] for r in rows], "-", lw=0.9,
                     marker=".", ms=3, color=COLOURS[d], label=labels[d])
        ax2.axhline(0.0, color="0.3", lw=0.7, ls="--")
        ax2.set_ylabel("$λ_1$")
        ax2.grid(alpha=0.25)
        ax2.set_xlabel(SYMBOLS.get(param, param))
    else:
        ax.set_xlabel(SYMBOLS.get(param, param))
    if own:
        fig.tight_layout()
        atomic.save_figure(fig, png or pathlib.Path(out) / "sweep.png", dpi=150)
        plt.close(fig)


# ------------------------------------------------------------------------------------------------
# The subcommand
# ------------------------------------------------------------------------------------------------


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse ``subparsers``."""
    from .cli import add_fmu_arguments

    p = subparsers.add_parser(
        "sweep",
        help="bifurcation diagram (orbit diagram) with λ₁ against one parameter",
        description=(
            "Bifurcation sweep: Poincaré samples of the observed variable once per mesh "
            "period after a transient, λ₁ and the class of each parameter value. Continuation "
            "(the state carried from one value to the next) unless --fresh. Writes "
            "DIR/sweep.csv (direction,value,sample,y,y_rate), DIR/summary.csv "
            "(direction,value,class,period,lle), DIR/detail.csv, DIR/sweep.png, DIR/meta.json."),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_fmu_arguments(p)
    p.add_argument("--param", required=True, help="FMI name of the swept parameter (or input)")
    p.add_argument("--start", type=float, required=True, help="first value")
    p.add_argument("--stop", type=float, required=True, help="last value")
    p.add_argument("--num", type=int, required=True, help="number of values (linspace)")
    p.add_argument("--direction", choices=("up", "down", "both"), default="up",
                   help="up: start → stop; down: stop → start; both: up, then down continuing")
    p.add_argument("--fresh", action="store_true",
                   help="start every value afresh from the initial state (no continuation)")
    p.add_argument("--transient", type=int, default=500, metavar="P",
                   help="transient mesh periods per value (Ttr)")
    p.add_argument("--record", type=int, default=200, metavar="P",
                   help="recorded mesh periods (Poincaré samples) per value (n)")
    p.add_argument("--lyapunov", type=int, choices=(0, 1, 2), default=2,
                   help="λ₁ method of the FMU: 0 off, 1 two trajectories, 2 variational")
    p.add_argument("--eps1", type=float, default=1e-2, help="ε₁: periodicity tolerance")
    p.add_argument("--eps2", type=float, default=1e-4, help="ε₂: period-resolution tolerance")
    p.add_argument("--kmax", type=int, default=64, help="largest period classified")
    p.add_argument("--lle-estimate", choices=("fit", "ends"), default="fit",
                   help="λ₁ over the recorded window: least-squares slope of the FMU's "
                        "Lyapunov sum (read every 8 periods) or Δsum/Δtime of its end points")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--out", required=True, type=pathlib.Path, metavar="DIR", help="output folder")
    p.set_defaults(func=run)
    return p


def sweep_to_dir(fmu_spec, out: pathlib.Path, *, param: str, start: float, stop: float,
                 num: int, direction: str = "up", fresh: bool = False, transient: int = 500,
                 record: int = 200, settings: Mapping[str, Any] | None = None,
                 observe: str | None = "delta13", lyapunov_method: int = 2, eps1: float = 1e-2,
                 eps2: float = 1e-4, kmax: int = 64, lle_estimate: str = "fit",
                 title: str | None = None,
                 extra_meta: Mapping[str, Any] | None = None, quiet: bool = False,
                 fmu: GearFMU | None = None) -> list[SweepPoint]:
    """Run one sweep and write the whole folder (CSV files as it goes, then the figure and
    meta.json). The engine of the ``sweep`` subcommand and of the ``paper`` presets."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if num < 1:
        raise ValueError("--num must be ≥ 1")
    if transient < 0 or record < 1:
        raise ValueError("--transient must be ≥ 0 and --record ≥ 1")
    values = np.linspace(start, stop, num)
    settings = dict(settings or {})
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
        # A previous sweep's results in this folder must not sit beside this one's partial
        # rows: they go now; this sweep's appear when it completes.
        for name in (*SWEEP_FILES, "sweep.png"):
            (out / name).unlink(missing_ok=True)
        atomic.remove_stale(out)
        atomic.write_text(out / "meta.json", json.dumps(meta, indent=2))
        writer = SweepWriter(out)
        legs = 2 if direction == "both" else 1
        total = legs * num
        done = [0]
        t0 = time.perf_counter()

        def on_point(p: SweepPoint) -> None:
            writer.write(p)
            done[0] += 1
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
                                   lle_estimate=lle_estimate, on_point=on_point)
            completed = True
        finally:
            writer.close(commit=completed)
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
        # The figure first, then the metadata that says everything is there.
        plot_sweep(out, param=param, observe=g.observe, title=title)
        atomic.write_text(out / "meta.json", json.dumps(meta, indent=2))
        if not quiet:
            print(f"gear sweep: {total} values in {elapsed:.1f} s "
                  f"({meta['periods_per_s']:.0f} mesh periods/s); {counts}; wrote {out}/")
        return points
    finally:
        if fmu is None:
            g.close()


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand from parsed arguments."""
    from .cli import fmu_spec

    sweep_to_dir(
        fmu_spec(args.fmu), args.out, param=args.param, start=args.start, stop=args.stop,
        num=args.num, direction=args.direction, fresh=args.fresh, transient=args.transient,
        record=args.record, settings=args.settings, observe=args.observe,
        lyapunov_method=args.lyapunov, eps1=args.eps1, eps2=args.eps2, kmax=args.kmax,
        lle_estimate=args.lle_estimate, title=args.title,
    )
    return 0
