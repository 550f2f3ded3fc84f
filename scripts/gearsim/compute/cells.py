"""Cells and blocks of a parameter plane, as a dask worker (or the client, serially) computes
them: the only harness code the workers run, so it imports the compute modules alone.

Per cell
    Ttr = ``transient`` mesh periods are integrated and dropped, then ``record`` Poincaré
    samples (one per mesh period, φ ≡ ψ₁ mod 2π; for CombiningGear the columns Δ13, Δ13′, Δ23,
    Δ23′) are taken with the FMU's recorder (one ``doStep`` of ≤ 16 periods and one
    ``getReal`` per chunk). λ₁ = Δ``lyapunov_sum``/Δ``lyapunov_time`` over the recorded window
    (per unit τ = ωₙt, FMU-internal: 1 = two trajectories, 2 = variational; 0 = none, NaN); the
    FMU's tunable ``lyapunov`` is switched on only where the exponent is used (the transient
    runs without it; with ``lyapunov_cells="aperiodic"`` periodic cells never have it on), which
    changes no sample. :func:`gearsim.compute.classify.classify` turns samples and λ₁ into the
    class.

Initial states (``init``)
    ``fixed`` (the paper's): every cell starts from the FMU's initial state (fmi2Reset, the
    settings and the cell's two values, initialization). ``continuation`` (ChaosTools' ``u0 =
    nothing``): within a block the cells are visited in serpentine order and each starts from its
    predecessor's final state, the two values changed between steps (so both axes must be
    tunable parameters or inputs); each block starts from the fixed initial state, and a cell
    after a failed one starts afresh. Because blocks are independent, the result does not depend
    on the number of workers, on the order in which blocks finish, or on interruptions.

Ensembles
    With ``init="fixed"`` on an FMU with ensembles (CombiningGear), the cells of a block that
    share the mesh period (all of a row of an Eₙ × ω plane, all of a block when neither axis
    changes it) run as the members of ensembles of up to ``spec.ensemble`` members (0: as many
    as :func:`gearsim.compute.ensemble.default_size` chooses for this CPU; 1: cell by cell),
    following the same schedule of doSteps as a single cell, so that every cell's samples, λ₁
    and class are those it has alone, bit for bit (:mod:`gearsim.compute.ensemble`). The other
    cells — ``init="continuation"`` (each cell starts from its neighbour's state), options an
    ensemble lacks (:func:`gearsim.compute.ensemble.reason_not`), cells whose mesh period no
    other cell of the block shares — run one by one.

Each worker process loads the FMU once and reuses the instance for all its cells (``reset()``
per cell), as in fmpy's ``examples/parameter_variation.py``.
"""

from __future__ import annotations

import atexit
import dataclasses
import math
import os
import threading
import time
from typing import Any, Mapping

import numpy as np

from .ensemble import MEMBER_CAPACITY
from .grid import CLASS_CODE, Block, PlaneSpec

#: Per-process cache of open FMU instances, keyed by (FMU sha256, lyapunov, observe, thread):
#: it lives in each dask worker process, or in the client, where blocks computed in threads
#: (:func:`gearsim.distribute.run_blocks_threads`) get an instance per thread (the FMU library
#: itself has no global state, so instances in different threads run in parallel).
_FMU_CACHE: dict[tuple[str, int, str, int], Any] = {}


def _close_cached() -> None:
    while _FMU_CACHE:
        _, fmu = _FMU_CACHE.popitem()
        try:
            fmu.close()
        except Exception:  # noqa: BLE001 - best effort at process exit
            pass


atexit.register(_close_cached)


def _instance_name(kind: str) -> str:
    """An FMU instance's name: the process, the thread (when not the main one) and its kind."""
    thread = threading.current_thread()
    here = "" if thread is threading.main_thread() else f"t{thread.name.rsplit('_', 1)[-1]}"
    return f"plane{os.getpid()}{here}{kind}"


def _worker_fmu(spec: PlaneSpec, blob: bytes | None = None, lyapunov: int | None = None):
    from ..fmu import GearFMU, local_fmu

    method = spec.lyapunov if lyapunov is None else lyapunov
    key = (spec.fmu_sha256, method, spec.observe, threading.get_ident())
    fmu = _FMU_CACHE.get(key)
    if fmu is None:
        fmu = GearFMU(local_fmu(spec.fmu, spec.fmu_sha256, blob),
                      instance_name=_instance_name(f"m{method}"), lyapunov=method,
                      observe=spec.observe)
        _FMU_CACHE[key] = fmu
    return fmu


def failure_message(exc: BaseException) -> str:
    """The text of a cell's failure: an FMI call's own message (which ends with what the FMU
    logged), else the exception's type and text."""
    from fmpy.fmi1 import FMICallException

    text = str(exc).strip()
    if isinstance(exc, FMICallException) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


#: Mesh periods with the perturbation on before λ₁'s window opens, so that it has turned into
#: the most unstable direction (it starts along a fixed vector): the O(1) change of ln|v| in
#: that alignment then stays out of the estimate.
LLE_WARMUP = 20


def _switchable(fmu) -> bool:
    """True if the FMU's ``lyapunov`` is a tunable parameter (ours: a change during the run
    restarts the estimate from the current state, the reference trajectory untouched)."""
    return "lyapunov" in fmu.variables and fmu.is_tunable("lyapunov")


def _marks(fmu) -> tuple[float, float]:
    return fmu.lyapunov_marks()


def _rate(m0: tuple[float, float], m1: tuple[float, float]) -> tuple[float, float | None]:
    """λ₁ = Δsum/Δtime between two marks and the window Δtime (NaN, None if empty)."""
    dt = m1[1] - m0[1]
    return ((m1[0] - m0[0]) / dt, dt) if dt > 0 else (math.nan, None)


def _record(fmu, periods: int) -> np.ndarray:
    """``fmu.poincare(periods)`` in doSteps of at most MEMBER_CAPACITY periods: the steps of
    an ensemble member (whose recorder holds the last 16 samples of a step), so that a cell
    computed alone and as a member gets the same bits (the end of a doStep rounds the last
    piece of its last period)."""
    parts = []
    while periods > 0:
        c = min(periods, MEMBER_CAPACITY)
        parts.append(fmu.poincare(c))
        periods -= c
    return np.concatenate(parts) if parts else fmu.poincare(0)


def _run_cell(fmu, spec: PlaneSpec, values: Mapping[str, Any], fresh: bool,
              settings: Mapping[str, Any], switchable: bool, classify):
    """Simulate one cell; returns (samples, λ₁, window in mesh periods, classification).

    λ₁'s zero band is widened to the finite-time scatter 2/T of its window T
    (:func:`gearsim.compute.classify.classify`'s ``lle_time``), as in sweeps.

    Every cell follows the same schedule of doSteps whatever the exponent's mode, so the
    samples agree to the last bit across modes (a chaotic orbit would amplify even a rounding
    difference of the step sizes): the transient in steps of ≤ 128 periods but its last
    w = LLE_WARMUP periods in one step; the recorded window as its first half, w periods, and
    the rest, each in doSteps of at most MEMBER_CAPACITY periods (:func:`_record`).
    """
    opts = dict(eps1=spec.eps1, eps2=spec.eps2, kmax=spec.kmax)
    if fresh or spec.init == "fixed":
        fmu.reset({**settings, **values})
    else:
        for name, value in values.items():
            fmu.set(name, value)
    switch = spec.lyapunov and switchable
    mode = spec.lyapunov_cells if switch else "fixed"
    on = False

    def turn(value: bool) -> None:
        nonlocal on
        if switch and value != on:
            fmu.set("lyapunov", spec.lyapunov if value else 0)
            on = value

    warm = min(LLE_WARMUP, spec.transient)
    fmu.advance(spec.transient - warm)
    turn(mode == "all")
    fmu.advance(warm)
    first = spec.record // 2
    rest = spec.record - first
    w2 = min(LLE_WARMUP, rest - 1)
    m_start = _marks(fmu)
    head = _record(fmu, first)
    if mode == "aperiodic" and classify(head, None, **opts).cls != "P":
        turn(True)
    mid = _record(fmu, w2)
    m_mid = _marks(fmu)
    tail = _record(fmu, rest - w2)
    m_end = _marks(fmu)
    samples = np.concatenate([head, mid, tail])
    if mode in ("all", "fixed"):
        lam, t = _rate(m_start, m_end) if spec.lyapunov else (math.nan, None)
        window = spec.record
    else:
        lam, t = _rate(m_mid, m_end) if on else (math.nan, None)
        window = rest - w2
        if not on and classify(samples, None, **opts).cls == "QP":
            # Periodic in the first half, but the whole window needs λ₁ (only it tells QP
            # from chaos): measure it over as many further periods.
            turn(True)
            fmu.advance(w2)
            m_mid = _marks(fmu)
            fmu.advance(rest - w2)
            lam, t = _rate(m_mid, _marks(fmu))
    turn(False)
    known = math.isfinite(lam)
    return samples, lam, window if known else 0, classify(
        samples, lam if known else None, lle_time=t if known else None, **opts)


def compute_block(spec: PlaneSpec, block: Block, blob: bytes | None = None,
                  on_periodic=None) -> dict[str, Any]:
    """Simulate and classify every cell of ``block`` (in serpentine order); never raises for a
    cell: a cell whose FMU call or classification fails is ``failed`` with the message.

    ``on_periodic(k, fmu)``, if given, is called right after each periodic cell k of the cell
    path with the instance that holds the cell's end state (``--stability``,
    :mod:`gearsim.orbits.floquet`; ensemble members are not reported).

    λ₁ (when ``spec.lyapunov``) on an FMU whose ``lyapunov`` is tunable: the perturbation is
    switched on only where it is used — with ``lyapunov_cells="all"`` for the last
    LLE_WARMUP transient periods and the recorded window (λ₁ over that window); with
    ``"aperiodic"`` only for cells whose first half of the window is not periodic (λ₁ over the
    second half after LLE_WARMUP periods), and for cells whose whole window turns out to need
    it (then over as many further periods). The reference trajectory, hence every sample, is
    the same bit for bit whether the perturbation is on or off. On an FMU whose ``lyapunov``
    is fixed, it is on for the whole run ("aperiodic" then reruns non-periodic cells).

    Cells that can run as ensemble members do (module docstring, "Ensembles"), with the
    same results.

    Returns a dict of arrays in the block's cell order: ``iy``, ``ix``, ``class`` (codes of
    :data:`CLASSES`), ``period`` (0 unless P), ``lle``, ``lle_window`` (mesh periods λ₁ was
    averaged over; 0 if none), ``samples`` (cells × keep × columns, NaN-padded),
    ``message``, ``detail``, ``seconds`` (for ensemble members their ensemble's time shared
    equally); and ``columns``, ``block``, ``worker``, ``members`` (cells computed as ensemble
    members).
    """
    from .classify import classify

    probe = _worker_fmu(spec, blob, lyapunov=0)
    switchable = _switchable(probe)
    two_pass = (not switchable and spec.lyapunov_cells == "aperiodic" and spec.lyapunov
                and spec.init == "fixed")
    fmu = probe if switchable or two_pass else _worker_fmu(spec, blob)
    cells = block.cells()
    n, keep = len(cells), spec.keep_samples
    codes = np.full(n, CLASS_CODE["failed"], dtype=np.int8)
    period = np.zeros(n, dtype=np.int16)
    lle = np.full(n, np.nan)
    window = np.zeros(n, dtype=np.int32)
    seconds = np.zeros(n)
    messages = [""] * n
    details = [""] * n
    kept: list[np.ndarray | None] = [None] * n
    ncols = None
    settings = dict(spec.settings)
    xname, yname = spec.x.name, spec.y.name

    def cell_values(k: int) -> dict[str, float]:
        iy, ix = cells[k]
        return spec.cell_values(ix, iy)

    def store(k: int, samples, exponent: float, win: int, result) -> bool:
        """Fills cell k's entries; False if the classification failed it."""
        nonlocal ncols
        samples = np.asarray(samples, dtype=float)
        ncols = samples.shape[1]
        kept[k] = samples[-keep:]
        lle[k] = exponent
        window[k] = win if math.isfinite(exponent) else 0
        codes[k] = CLASS_CODE[result.cls]
        period[k] = int(result.period) if result.cls == "P" and result.period else 0
        details[k] = str(result.detail or "")
        if result.cls == "failed":
            messages[k] = details[k]
            return False
        return True

    def store_failure(k: int, message: str) -> None:
        codes[k] = CLASS_CODE["failed"]
        period[k] = 0
        lle[k] = math.nan
        window[k] = 0
        messages[k] = message

    done = [False] * n
    members = 0
    for group in _ensemble_groups(spec, blob, cells, cell_values, settings, switchable):
        from .ensemble import run_members

        t_start = time.perf_counter()
        try:
            out = run_members(_ensemble_fmu(spec, blob), spec, (xname, yname),
                              [[cell_values(k)[xname], cell_values(k)[yname]] for k in group],
                              settings, classify, LLE_WARMUP)
        except Exception:  # noqa: BLE001 - the ensemble could not be set up: cell by cell
            continue
        share = (time.perf_counter() - t_start) / len(group)
        for k, res in zip(group, out):
            if isinstance(res, str):
                store_failure(k, res)
            else:
                store(k, *res)
            seconds[k] = share
            done[k] = True
        members += len(group)

    fresh = True  # the next cell starts from the fixed initial state
    lazy = dataclasses.replace(spec, lyapunov=0) if two_pass else spec
    for k in range(n):
        if done[k]:
            continue
        t_start = time.perf_counter()
        values = cell_values(k)
        try:
            if spec.init == "fixed":
                fresh = True
            inst = fmu
            samples, exponent, win, result = _run_cell(fmu, lazy, values, fresh, settings,
                                                       switchable, classify)
            if two_pass and result.cls != "P":
                # Not periodic: λ₁ tells QP from chaos; same fixed start, same trajectory.
                inst = _worker_fmu(spec, blob)
                samples, exponent, win, result = _run_cell(
                    inst, spec, values, True, settings, False, classify)
            fresh = not store(k, samples, exponent, win, result)
            if on_periodic is not None and codes[k] == CLASS_CODE["P"]:
                on_periodic(k, inst)  # the instance holds the cell's end state
        except Exception as exc:  # noqa: BLE001 - a failed cell never aborts the plane
            store_failure(k, failure_message(exc))
            fresh = True
        seconds[k] = time.perf_counter() - t_start
    if ncols is None:
        ncols = len(_columns(fmu, spec))
    samples_out = np.full((n, keep, ncols), np.nan)
    for k, s in enumerate(kept):
        if s is not None and len(s):
            samples_out[k, keep - len(s):, :] = s[:, :ncols]
    return {
        "block": block.id,
        "iy": np.array([c[0] for c in cells], dtype=np.int32),
        "ix": np.array([c[1] for c in cells], dtype=np.int32),
        "class": codes,
        "period": period,
        "lle": lle,
        "lle_window": window,
        "samples": samples_out,
        "message": np.array(messages, dtype=str),
        "detail": np.array(details, dtype=str),
        "seconds": seconds,
        "columns": np.array(_columns(fmu, spec), dtype=str)[:ncols],
        "worker": f"{os.uname().nodename}:{os.getpid()}",
        "spec": spec.digest(),
        "members": members,
    }


def ensemble_size(spec: PlaneSpec) -> int:
    """The largest ensemble a block of ``spec`` uses (1: cell by cell): ``spec.ensemble``, or
    for 0 :func:`gearsim.compute.ensemble.default_size`; 1 for ``init="continuation"``."""
    from .ensemble import MAX_MEMBERS, default_size

    if spec.init != "fixed":
        return 1
    size = int(getattr(spec, "ensemble", 0) or 0)
    return max(1, min(MAX_MEMBERS, size if size > 0 else default_size()))


#: Per-process cache of the axes that change the mesh period, keyed by the plane's digest.
_PERIOD_AXES: dict[str, tuple[str, ...] | None] = {}


def _ensemble_fmu(spec: PlaneSpec, blob: bytes | None):
    from ..fmu import GearFMU, local_fmu

    key = (spec.fmu_sha256, -1, spec.observe, threading.get_ident())
    fmu = _FMU_CACHE.get(key)
    if fmu is None:
        fmu = GearFMU(local_fmu(spec.fmu, spec.fmu_sha256, blob),
                      instance_name=_instance_name("ens"), lyapunov=0,
                      observe=spec.observe)
        _FMU_CACHE[key] = fmu
    return fmu


def _ensemble_groups(spec: PlaneSpec, blob, cells, cell_values, settings, switchable
                     ) -> list[list[int]]:
    """The cells of a block (indices) that run together as ensembles: cells sharing the mesh
    period, in chunks of at most :func:`ensemble_size` members (as equal as possible); the
    others are left to the cell path."""
    from .ensemble import in_range, period_axes, reason_not

    size = ensemble_size(spec)
    # Tied start values (a basin map) are not Real parameters or inputs: no override slot.
    if size < 2 or len(cells) < 2 or spec.ties:
        return []
    fmu = _ensemble_fmu(spec, blob)
    xname, yname = spec.x.name, spec.y.name
    if reason_not(fmu, (xname, yname), settings, spec.lyapunov, switchable) is not None:
        return []
    digest = spec.digest()
    if digest not in _PERIOD_AXES:
        try:
            _PERIOD_AXES[digest] = period_axes(fmu, settings, {
                xname: (spec.x.centre(0), spec.x.centre(spec.x.n - 1)),
                yname: (spec.y.centre(0), spec.y.centre(spec.y.n - 1))})
        except Exception:  # noqa: BLE001 - e.g. a refused value: no ensembles
            _PERIOD_AXES[digest] = None
    paxes = _PERIOD_AXES[digest]
    if paxes is None:
        return []
    buckets: dict[tuple[float, ...], list[int]] = {}
    for k in range(len(cells)):
        values = cell_values(k)
        if not all(in_range(fmu, name, x) for name, x in values.items()):
            continue
        buckets.setdefault(tuple(values[a] for a in paxes), []).append(k)
    groups = []
    for idx in buckets.values():
        if len(idx) < 2:
            continue
        parts = -(-len(idx) // size)
        step = -(-len(idx) // parts)
        groups.extend(idx[i:i + step] for i in range(0, len(idx), step))
    return groups


def _columns(fmu, spec: PlaneSpec) -> list[str]:
    """Names of the recorder's columns (the FMU wrapper's, else derived from ``observe``)."""
    cols = getattr(fmu, "columns", None)
    if cols:
        return [str(c) for c in cols]
    if spec.observe == "delta13" and spec.model == "CombiningGear":
        return ["delta13", "delta13_rate", "delta23", "delta23_rate"]
    return [spec.observe, f"{spec.observe}_rate"]


def failed_block(spec: PlaneSpec, block: Block, message: str, ncols: int) -> dict[str, Any]:
    """A block whose task itself died (e.g. a worker killed too often): every cell failed."""
    cells = block.cells()
    n = len(cells)
    return {
        "block": block.id,
        "iy": np.array([c[0] for c in cells], dtype=np.int32),
        "ix": np.array([c[1] for c in cells], dtype=np.int32),
        "class": np.full(n, CLASS_CODE["failed"], dtype=np.int8),
        "period": np.zeros(n, dtype=np.int16),
        "lle": np.full(n, np.nan),
        "lle_window": np.zeros(n, dtype=np.int32),
        "samples": np.full((n, spec.keep_samples, ncols), np.nan),
        "message": np.array([message] * n, dtype=str),
        "detail": np.array([""] * n, dtype=str),
        "seconds": np.zeros(n),
        "columns": np.array([f"c{i}" for i in range(ncols)], dtype=str),
        "worker": "",
        "spec": spec.digest(),
    }


def ncols_hint(results: Mapping[int, dict[str, Any]]) -> int:
    """Columns of the samples of the blocks computed so far (4 if none yet)."""
    for res in results.values():
        return res["samples"].shape[2]
    return 4
