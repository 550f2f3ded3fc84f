"""Bifurcation sweeps (orbit diagrams) and largest Lyapunov exponents of a gear FMU.

Function API in the vocabulary of ChaosTools.jl (``orbitdiagram``, ``lyapunov``, transient
``Ttr``, initial state ``u0``): :func:`orbit_diagram` returns one :class:`SweepPoint` per
value, :func:`lyapunov` one exponent. :func:`gearsim.sweep` wraps the first into an xarray
Dataset; the files of a sweep are :mod:`gearsim.store.sweep_files`, its figure
:mod:`gearsim.plot.sweep`, the ``sweep`` command :mod:`gearsim.studies.sweep`.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from ..fmu import GearFMU
from .classify import Classification, classify
from .ensemble import MAX_MEMBERS, MEMBER_CAPACITY

__all__ = ["SweepPoint", "orbit_diagram", "lyapunov"]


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


def _poincare(g: GearFMU, n: int, chunk: int | None) -> np.ndarray:
    """``g.poincare(n)``, in doSteps of at most ``chunk`` periods if given."""
    if chunk is None or n <= chunk:
        return g.poincare(n)
    parts = []
    while n > 0:
        c = min(n, chunk)
        parts.append(g.poincare(c))
        n -= c
    return np.concatenate(parts)


def _window(g: GearFMU, n: int, estimate: str = "fit",
            chunk: int | None = None) -> tuple[np.ndarray, float, float, float]:
    """Record ``n`` periods: (samples, λ₁, window length in τ, λ₁ from the end points).

    λ₁ from the end points is Δ``lyapunov_sum``/Δ``lyapunov_time`` over the window. With
    ``estimate = "fit"`` (default) the sum is also read every :data:`LLE_STRIDE` periods and λ₁
    is the least-squares slope of the sum against the time: the same limit, but the bounded
    oscillation of ln‖δX‖ (complex Floquet multipliers, a torus) that makes the end-point
    estimate scatter by O(1/T) averages out over its cycles. ``chunk``: at most that many
    periods per doStep (fresh-start sweeps: those of an ensemble member)."""
    s0, t0 = g.lyapunov_marks()
    if g.lyapunov == 0 or not math.isfinite(s0):
        samples = _poincare(g, n, chunk)
        return samples, float("nan"), float("nan"), float("nan")
    if estimate == "ends":
        samples = _poincare(g, n, chunk)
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
    ensemble: int = 0,
) -> list[SweepPoint]:
    r"""``orbit_diagram(fmu, param, values; n, Ttr, u0, ...) -> list[SweepPoint]``

    The orbit (bifurcation) diagram of the FMU against the parameter ``param`` (an FMI name):
    for each value, ``Ttr`` transient mesh periods, then ``n`` Poincaré samples (one per mesh
    period, on the section φ ≡ 0 mod 2π) of the observed variable and the other recorded
    coordinates, λ₁ over those ``n`` periods and the class of the sequence
    (:func:`gearsim.compute.classify.classify` with ``eps1``, ``eps2``, ``kmax``).

    Keyword arguments (defaults): ``n = 200`` samples per value; ``Ttr = 500`` transient
    periods per value; ``u0 = "continue"``; ``settings = None`` (FMI name → value applied at
    every reset, before initialization); ``direction = "up"`` (``"up"``: ``values`` ascending,
    ``"down"``: descending, ``"both"``: up, then down continuing from the up sweep's final state);
    ``lyapunov = None`` (the FMU's method 0/1/2; None keeps an instance's own, 2 when opening a
    path); ``observe = "delta13"`` (when ``fmu`` is a path; an open GearFMU keeps its own);
    ``start_state = None`` (a :meth:`GearFMU.save_state` to start a
    continuation from); ``lle_estimate = "fit"`` (λ₁ as the least-squares slope of the FMU's
    Lyapunov sum read every 8 periods, or ``"ends"``: Δsum/Δtime over the window);
    ``on_point`` (called with each :class:`SweepPoint` as it is done); ``ensemble = 0``
    (fresh starts from the initial state or start values: the values run as the members of
    FMU ensembles of at most this many, 0 chosen for this CPU, 1 one by one; the same results
    bit for bit, :mod:`gearsim.compute.ensemble`; not when ``param`` changes the mesh period,
    e.g. ω, nor for continuation, where each value starts from the previous one's state).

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
    FMU's Lyapunov sum (two-trajectory or variational, see modelDescription/documentation/model.md; per unit τ): the
    least-squares slope of S(τ) (default) or (S(τ₁) − S(τ₀))/(τ₁ − τ₀).

    Reference: Datseris & Parlitz, *Nonlinear Dynamics* (Springer 2022), §4.2 (orbit diagrams);
    ChaosTools.jl ``orbitdiagram``; the paper, section 3.3 (forward and backward sweeps).
    """
    if direction not in ("up", "down", "both"):
        raise ValueError(f"direction must be up, down or both, not {direction!r}")
    g, owned = _open(fmu, lyapunov, observe, "sweep")
    members = None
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
        # Fresh starts that ensembles can serve take their windows in doSteps of at most
        # MEMBER_CAPACITY periods, with or without ensembles, so that both give the same
        # bits; the others keep doSteps of up to the recorder's capacity.
        start = {**base, **(u0 if isinstance(u0, Mapping) else {})}
        eligible = not continuation and not isinstance(u0, (bytes, bytearray)) and \
            _members_eligible(g, param, grid, start)
        chunk = MEMBER_CAPACITY if eligible else None
        members = _ensemble_sweep(g, param, grid, start, ensemble, n, Ttr, lle_estimate,
                                  eps1, eps2, kmax) if eligible else None
        for leg, vals in legs:
            if members is not None:
                for i, pt in enumerate(members(leg, vals)):
                    points.append(pt)
                    if on_point is not None:
                        on_point(pt)
                continue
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
                    samples, lle, lle_t, lle_ends = _window(g, n, lle_estimate, chunk)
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
        if members is not None:
            members.close()
        if owned:
            g.close()


def _members_eligible(g: GearFMU, param: str, grid: np.ndarray,
                      start: Mapping[str, Any]) -> bool:
    """Whether the values of a fresh-start sweep can be ensemble members: an FMU with
    ensembles, options an ensemble has, values in range, and a ``param`` that leaves the
    mesh period as it is (probed on ``g``, which is reset)."""
    from .ensemble import in_range, period_axes, reason_not

    if len(grid) < 2:
        return False
    # (λ₁ is never switched here: on from the start for every member, as for one value.)
    if reason_not(g, (param,), start, g.lyapunov, True) is not None:
        return False
    if not all(in_range(g, param, float(v)) for v in grid):
        return False
    try:
        return param not in period_axes(g, start, {param: (float(grid[0]),
                                                           float(grid[-1]))})
    except FMICallException:
        return False


def _ensemble_sweep(g: GearFMU, param: str, grid: np.ndarray, start: Mapping[str, Any],
                    size: int, n: int, Ttr: int, estimate: str, eps1: float, eps2: float,
                    kmax: int) -> Callable[[str, np.ndarray], list[SweepPoint]] | None:
    """For a fresh-start sweep whose values can be ensemble members
    (:func:`_members_eligible`): a function giving the points of one leg (the schedule of the
    single-value path: ``Ttr`` periods, then the window of :func:`_window` with doSteps of at
    most MEMBER_CAPACITY periods); None for ensembles of one member (``size`` 1)."""
    from .ensemble import Ensemble, default_size

    size = min(MAX_MEMBERS, size if size > 0 else default_size())
    if size < 2:
        return None
    efmu = GearFMU(g.path, instance_name=f"{g.instance_name}-ensemble", lyapunov=g.lyapunov,
                   observe=g.observe)
    opts = dict(eps1=eps1, eps2=eps2, kmax=kmax)
    method = g.lyapunov

    def leg(direction: str, vals: np.ndarray) -> list[SweepPoint]:
        points = []
        parts_n = -(-len(vals) // size)
        step = -(-len(vals) // parts_n)
        for i0 in range(0, len(vals), step):
            part = [float(v) for v in vals[i0:i0 + step]]
            t_start = time.perf_counter()
            ens = Ensemble(efmu, start, (param,), [[v] for v in part])
            ens.advance(Ttr)
            k = len(part)
            nan = float("nan")
            lle, lle_t, ends = [nan] * k, [nan] * k, [nan] * k
            if method == 0:
                samples = ens.record(n)
            elif estimate == "ends":
                m0 = ens.marks()
                samples = ens.record(n)
                m1 = ens.marks()
                for j in range(k):
                    dt = m1[j][1] - m0[j][1]
                    lle[j] = ends[j] = (m1[j][0] - m0[j][0]) / dt if dt > 0 else nan
                    lle_t[j] = dt
            else:
                marks = [ens.marks()]
                chunks, left = [], n
                while left > 0:
                    c = min(LLE_STRIDE, left)
                    chunks.append(ens.record(c))
                    marks.append(ens.marks())
                    left -= c
                samples = np.concatenate(chunks, axis=1) if chunks else \
                    np.empty((k, 0, len(g.columns)))
                for j in range(k):
                    t = np.array([m[j][1] for m in marks])
                    sj = np.array([m[j][0] for m in marks])
                    dt = t[-1] - t[0]
                    ends[j] = (sj[-1] - sj[0]) / dt if dt > 0 else nan
                    if len(t) >= 3 and dt > 0:
                        tc = t - t.mean()
                        lle[j] = float(np.dot(tc, sj - sj.mean()) / np.dot(tc, tc))
                    else:
                        lle[j] = ends[j]
                    lle_t[j] = dt
            share = (time.perf_counter() - t_start) / k
            for j, v in enumerate(part):
                if ens.failed[j] is not None:
                    msg = ens.failed[j]
                    pt = SweepPoint(direction, i0 + j, v, np.empty((0, len(g.columns))), nan,
                                    nan, Classification("failed", None, msg), msg, share, True,
                                    nan)
                else:
                    c = classify(samples[j], None if method == 0 else lle[j],
                                 lle_time=lle_t[j], **opts)
                    pt = SweepPoint(direction, i0 + j, v, samples[j], lle[j], lle_t[j], c, "",
                                    share, True, ends[j])
                points.append(pt)
        return points

    leg.close = efmu.close  # type: ignore[attr-defined]
    return leg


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
    2 — the variational (tangent-linear) equations (the tangent renormalised when its length
    leaves 10^±50, the same number as renormalised every substep); exact for our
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
