"""Parameter-plane cell maps (the paper's section 3.2, "cell-mapping"), spread with dask.

``run_plane(fmu, x, y, ...) -> xarray.Dataset`` cuts a rectangle of two parameters (or inputs)
of an FMU into ``nx × ny`` cells, simulates the centre of each cell, and classifies it from its
Poincaré samples: Period-k (the smallest k ≤ ``kmax`` whose samples repeat), quasi-periodic or
chaotic (told apart by the sign of the largest Lyapunov exponent λ₁), ``unconverged`` (two
successive windows disagree) or ``failed`` (the FMU refused or diverged; the message is kept and
the plane goes on). ``./scripts/gear plane`` is its command line (:func:`register`, :func:`run`).

Cells
    The axis ``NAME:START:STOP:N`` has N cells of width h = (STOP − START)/N; cell i is
    simulated at its centre u_i = START + (i + ½)·h (paper eqs. 30–31), i = 0 … N − 1.

Per cell
    Ttr = ``transient`` mesh periods are integrated and dropped, then ``record`` Poincaré
    samples (one per mesh period, φ ≡ ψ₁ mod 2π; for CombiningGear the columns Δ13, Δ13′, Δ23,
    Δ23′) are taken with the FMU's recorder (one ``doStep`` of ≤ 128 periods and one
    ``getReal`` per chunk). λ₁ = Δ``lyapunov_sum``/Δ``lyapunov_time`` over the recorded window
    (per unit τ = ωₙt, FMU-internal: 1 = two trajectories, 2 = variational; 0 = none, NaN); the
    FMU's tunable ``lyapunov`` is switched on only where the exponent is used (the transient
    runs without it; with ``lyapunov_cells="aperiodic"`` periodic cells never have it on), which
    changes no sample.
    :func:`gearsim.classify.classify` turns samples and λ₁ into the class.

Initial states (``init``)
    ``fixed`` (the paper's): every cell starts from the FMU's initial state (fmi2Reset, the
    settings and the cell's two values, initialization). ``continuation`` (ChaosTools' ``u0 =
    nothing``): within a block the cells are visited in serpentine order (rows of the block
    alternately left→right and right→left) and each starts from its predecessor's final state,
    the two values changed between steps (so both axes must be tunable parameters or inputs);
    each block starts from the fixed initial state, and a cell after a failed one starts afresh.
    Because blocks are independent, the result does not depend on the number of workers, on the
    order in which blocks finish, or on interruptions: it depends on the block shape, which is
    part of the plane's settings (``block_shape`` in the metadata).

Distribution
    Blocks (tiles of ``rows × cols`` cells, by default one row of at most 32 cells) are tasks on
    a dask.distributed cluster: an embedded ``LocalCluster`` of this machine's cores (one
    process with one thread each) or an existing one (``scheduler="tcp://host:port"``; its
    scheduler and workers must import ``gearsim``, since the scheduler unpickles the tasks'
    arguments too: ``PYTHONPATH=scripts dask scheduler`` and ``PYTHONPATH=scripts dask worker
    ADDR``; otherwise every block fails with "Error during deserialization of the task graph";
    the FMU itself is sent to them). Each worker process loads the FMU once and reuses the
    instance for all its cells (``reset()`` per cell), as in fmpy's
    ``examples/parameter_variation.py``.
    ``workers=0`` computes the blocks one after another in this process (no dask).

Files (in ``out``)
    ``blocks/block_NNNNN.npz``: each finished block, written by the client as it arrives (to a
    temporary name, then renamed), so an interrupted plane (Ctrl-C, a killed worker or client)
    loses no finished block; ``blocks/plane.json`` the plane's settings (``resume`` checks them);
    ``blocks/log.txt`` one line per block written. ``plane.nc``: the assembled grid, an xarray
    Dataset in NetCDF-4 (coordinates ``x``, ``y`` the cell centres; ``class``, ``category``,
    ``period``, ``lle``, ``samples`` the last ``keep_samples`` Poincaré samples, ``message``,
    ``detail``, ``seconds``; every setting as an attribute). ``plane.csv``: ``x,y,class,period,lle``
    one row per cell. ``plane.png``: the categorical map with a legend of cell counts.

References
    Lin, Wang, Dowell, Dong, *Bifurcation Observation of Combining Spiral Gear Transmission
    Based on Parameter Domain Structure Analysis*, sections 3.2 and 3.4 (the cell map, 150 × 150
    cells, 1000 recorded periods, fixed initial state); C. S. Hsu, *Cell-to-Cell Mapping*
    (Springer, 1987); the model specification ``MODEL.md`` §8 (slow transients) and §11;
    ChaosTools.jl (``orbitdiagram``'s ``u0``, ``Ttr``).
"""

from __future__ import annotations

import argparse
import atexit
import csv
import dataclasses
import datetime
import hashlib
import json
import math
import os
import pathlib
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from gearsim import atomic

#: The classes of :func:`gearsim.classify.classify`, in the order of their codes in the store.
CLASSES = ("P", "QP", "chaos", "unconverged", "failed")
CLASS_CODE = {name: code for code, name in enumerate(CLASSES)}

#: Map categories (the paper's legend: periods 2^m, then 3, 9, 11, other periods, then the rest)
#: with their fixed colours, so maps of different planes can be compared.
CATEGORIES: tuple[tuple[str, str], ...] = (
    ("P1", "#1f5fbf"),
    ("P2", "#2ca02c"),
    ("P4", "#ff7f0e"),
    ("P8", "#9467bd"),
    ("P16", "#8c564b"),
    ("P32", "#e377c2"),
    ("P64", "#bcbd22"),
    ("P3", "#17becf"),
    ("P9", "#00666b"),
    ("P11", "#f2c12e"),
    ("P other", "#a6bddb"),
    ("QP", "#b2df8a"),
    ("chaos", "#1a1a1a"),
    ("unconverged", "#d9d9d9"),
    ("failed", "#e31a1c"),
)
CATEGORY_NAMES = tuple(name for name, _ in CATEGORIES)
CATEGORY_CODE = {name: code for code, name in enumerate(CATEGORY_NAMES)}

#: Default block: one row of at most this many cells.
DEFAULT_BLOCK_COLS = 32
#: Poincaré samples kept per cell in the store.
DEFAULT_KEEP_SAMPLES = 16
FORMAT_VERSION = 2

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------------------------
# Axes, blocks, specification
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One axis of the plane: ``n`` cells of the variable ``name`` over [start, stop]."""

    name: str
    start: float
    stop: float
    n: int

    @classmethod
    def parse(cls, text: str) -> "Axis":
        """``"NAME:START:STOP:N"`` -> Axis (START may exceed STOP; N ≥ 1)."""
        parts = text.split(":")
        if len(parts) != 4 or not parts[0]:
            raise ValueError(f"axis {text!r}: expected NAME:START:STOP:N")
        name, start, stop, n = parts
        try:
            axis = cls(name, float(start), float(stop), int(n))
        except ValueError:
            raise ValueError(
                f"axis {text!r}: START and STOP must be numbers, N an integer") from None
        if axis.n < 1 or not (math.isfinite(axis.start) and math.isfinite(axis.stop)):
            raise ValueError(f"axis {text!r}: N must be ≥ 1 and START, STOP finite")
        if axis.start == axis.stop:
            raise ValueError(f"axis {text!r}: START and STOP must differ")
        return axis

    @classmethod
    def of(cls, value: "Axis | str | Sequence[Any]") -> "Axis":
        if isinstance(value, Axis):
            return value
        if isinstance(value, str):
            return cls.parse(value)
        name, start, stop, n = value
        return cls.parse(f"{name}:{start}:{stop}:{n}")

    def centre(self, i: int) -> float:
        """Centre of cell i: START + (i + ½)(STOP − START)/N."""
        return self.start + (i + 0.5) * (self.stop - self.start) / self.n

    @property
    def centres(self) -> np.ndarray:
        return np.array([self.centre(i) for i in range(self.n)], dtype=float)

    @property
    def edges(self) -> np.ndarray:
        return np.array([self.start + i * (self.stop - self.start) / self.n
                         for i in range(self.n + 1)], dtype=float)

    def text(self) -> str:
        return f"{self.name}:{self.start!r}:{self.stop!r}:{self.n}"


@dataclass(frozen=True)
class Block:
    """A tile of cells: rows iy0 … iy1−1, columns ix0 … ix1−1 of the plane."""

    id: int
    iy0: int
    iy1: int
    ix0: int
    ix1: int

    @property
    def size(self) -> int:
        return (self.iy1 - self.iy0) * (self.ix1 - self.ix0)

    def cells(self) -> list[tuple[int, int]]:
        """(iy, ix) in serpentine order: even rows of the tile left→right, odd rows right→left
        (for ``init="fixed"`` the order does not matter)."""
        order = []
        for r, iy in enumerate(range(self.iy0, self.iy1)):
            cols = range(self.ix0, self.ix1)
            order.extend((iy, ix) for ix in (cols if r % 2 == 0 else reversed(cols)))
        return order


def make_blocks(ny: int, nx: int, rows: int, cols: int) -> list[Block]:
    """Tile the ny × nx plane into blocks of rows × cols cells, row-major, ids 0, 1, …"""
    blocks = []
    for iy0 in range(0, ny, rows):
        for ix0 in range(0, nx, cols):
            blocks.append(Block(len(blocks), iy0, min(iy0 + rows, ny), ix0, min(ix0 + cols, nx)))
    return blocks


def parse_block(text: str | None, nx: int) -> tuple[int, int]:
    """``"ROWSxCOLS"`` -> (rows, cols); None -> one row of at most 32 cells."""
    if text is None:
        return 1, min(nx, DEFAULT_BLOCK_COLS)
    try:
        rows, cols = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--block {text!r}: expected ROWSxCOLS, e.g. 1x32 or 4x4") from None
    if rows < 1 or cols < 1:
        raise ValueError(f"--block {text!r}: ROWS and COLS must be ≥ 1")
    return rows, cols


def parse_settings(items: Iterable[str] | None) -> dict[str, str]:
    """``["En=0.28", "xi=0.02"]`` -> ``{"En": "0.28", "xi": "0.02"}`` (later items win); the
    texts are converted to each variable's FMI type by :func:`typed_settings`."""
    settings: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--set {item!r}: expected NAME=VALUE")
        settings[name.strip()] = value.strip()
    return settings


def typed_settings(md, settings: Mapping[str, Any]) -> dict[str, Any]:
    """``settings`` with each value converted to its variable's FMI type (Real -> float, Integer
    -> int, Boolean -> bool); a name the FMU lacks raises ValueError."""
    from gearsim.fmu import parse_value

    variables = {v.name: v for v in md.modelVariables}
    typed = {}
    for name, value in settings.items():
        var = variables.get(name)
        if var is None:
            raise ValueError(f"--set {name}: {md.modelName} has no variable {name!r}")
        try:
            typed[name] = parse_value(value, var.type)
        except ValueError as exc:
            raise ValueError(f"--set {name}={value}: {exc}") from None
    return typed


def resolve_fmu(fmu: str | os.PathLike) -> pathlib.Path:
    """``CombiningGear``/``SpurGearPair`` -> ``target/fmu/<name>.fmu`` (built if missing),
    otherwise a path to an ``.fmu`` file (:func:`gearsim.fmu.resolve_fmu`)."""
    from gearsim.fmu import resolve_fmu as resolve

    return pathlib.Path(resolve(fmu)).resolve()


def _sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class PlaneSpec:
    """Everything that determines a plane's result (checked on ``resume``)."""

    fmu: str                 #: absolute path of the FMU the client read
    fmu_sha256: str
    model: str               #: modelName of the FMU
    x: Axis
    y: Axis
    transient: int
    record: int
    settings: tuple[tuple[str, Any], ...]
    init: str
    block_rows: int
    block_cols: int
    lyapunov: int
    observe: str
    eps1: float
    eps2: float
    kmax: int
    keep_samples: int
    #: "all": λ₁ over the recorded window of every cell; "aperiodic": only for the cells that
    #: need it to be classified (see :func:`compute_block`).
    lyapunov_cells: str = "all"

    def key(self) -> dict[str, Any]:
        """The settings that must match for a resumed plane (the FMU by content, not path)."""
        d = dataclasses.asdict(self)
        d.pop("fmu")
        d["x"] = self.x.text()
        d["y"] = self.y.text()
        d["settings"] = {k: v for k, v in self.settings}
        d["format"] = FORMAT_VERSION
        return d

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.key(), sort_keys=True).encode()).hexdigest()[:16]


# --------------------------------------------------------------------------------------------
# Worker side: one cached FMU per process, one block per task
# --------------------------------------------------------------------------------------------

#: Per-process cache of open FMU instances, keyed by (FMU sha256, lyapunov, observe). It lives
#: in each dask worker process (or in the client for ``workers=0``); the FMU library itself has
#: no global state.
_FMU_CACHE: dict[tuple[str, int, str], Any] = {}


def _close_cached() -> None:
    while _FMU_CACHE:
        _, fmu = _FMU_CACHE.popitem()
        try:
            fmu.close()
        except Exception:  # noqa: BLE001 - best effort at process exit
            pass


atexit.register(_close_cached)


def _local_fmu_path(spec: PlaneSpec, blob: bytes | None) -> str:
    """The FMU on this machine: the client's path when it holds the same file (same SHA-256),
    else ``blob`` (the FMU's bytes, sent to the workers of an external cluster) written once to
    a temporary file named by its hash."""
    path = pathlib.Path(spec.fmu)
    if path.is_file() and _sha256(path) == spec.fmu_sha256:
        return str(path)
    if blob is None:
        why = "changed since the plane started" if path.is_file() else "not found"
        raise FileNotFoundError(f"{path} {why} on worker {os.uname().nodename} (and no FMU "
                                "bytes were sent)")
    local = pathlib.Path(tempfile.gettempdir()) / f"gearsim-{spec.fmu_sha256[:20]}.fmu"
    if not local.is_file():
        atomic.write_bytes(local, blob)
    return str(local)


def _worker_fmu(spec: PlaneSpec, blob: bytes | None = None, lyapunov: int | None = None):
    from gearsim.fmu import GearFMU

    method = spec.lyapunov if lyapunov is None else lyapunov
    key = (spec.fmu_sha256, method, spec.observe)
    fmu = _FMU_CACHE.get(key)
    if fmu is None:
        fmu = GearFMU(_local_fmu_path(spec, blob), instance_name=f"plane{os.getpid()}m{method}",
                      lyapunov=method, observe=spec.observe)
        _FMU_CACHE[key] = fmu
    return fmu


def _message(exc: BaseException) -> str:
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


def _run_cell(fmu, spec: PlaneSpec, values: Mapping[str, Any], fresh: bool,
              settings: Mapping[str, Any], switchable: bool, classify):
    """Simulate one cell; returns (samples, λ₁, window in mesh periods, classification).

    λ₁'s zero band is widened to the finite-time scatter 2/T of its window T
    (:func:`gearsim.classify.classify`'s ``lle_time``), as in sweeps.

    Every cell follows the same schedule of doSteps whatever the exponent's mode, so the
    samples agree to the last bit across modes (a chaotic orbit would amplify even a rounding
    difference of the step sizes): the transient in steps of ≤ 128 periods but its last
    w = LLE_WARMUP periods in one step; the recorded window as its first half, w periods, and
    the rest.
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
    head = fmu.poincare(first)
    if mode == "aperiodic" and classify(head, None, **opts).cls != "P":
        turn(True)
    mid = fmu.poincare(w2)
    m_mid = _marks(fmu)
    tail = fmu.poincare(rest - w2)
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


def compute_block(spec: PlaneSpec, block: Block, blob: bytes | None = None) -> dict[str, Any]:
    """Simulate and classify every cell of ``block`` (in serpentine order); never raises for a
    cell: a cell whose FMU call or classification fails is ``failed`` with the message.

    λ₁ (when ``spec.lyapunov``) on an FMU whose ``lyapunov`` is tunable: the perturbation is
    switched on only where it is used — with ``lyapunov_cells="all"`` for the last
    LLE_WARMUP transient periods and the recorded window (λ₁ over that window); with
    ``"aperiodic"`` only for cells whose first half of the window is not periodic (λ₁ over the
    second half after LLE_WARMUP periods), and for cells whose whole window turns out to need
    it (then over as many further periods). The reference trajectory, hence every sample, is
    the same bit for bit whether the perturbation is on or off. On an FMU whose ``lyapunov``
    is fixed, it is on for the whole run ("aperiodic" then reruns non-periodic cells).

    Returns a dict of arrays in the block's cell order: ``iy``, ``ix``, ``class`` (codes of
    :data:`CLASSES`), ``period`` (0 unless P), ``lle``, ``lle_window`` (mesh periods λ₁ was
    averaged over; 0 if none), ``samples`` (cells × keep × columns, NaN-padded),
    ``message``, ``detail``, ``seconds``; and ``columns``, ``block``, ``worker``.
    """
    from gearsim.classify import classify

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
    fresh = True  # the next cell starts from the fixed initial state
    lazy = dataclasses.replace(spec, lyapunov=0) if two_pass else spec
    for k, (iy, ix) in enumerate(cells):
        t_start = time.perf_counter()
        values = {xname: spec.x.centre(ix), yname: spec.y.centre(iy)}
        try:
            if spec.init == "fixed":
                fresh = True
            samples, exponent, win, result = _run_cell(fmu, lazy, values, fresh, settings,
                                                       switchable, classify)
            if two_pass and result.cls != "P":
                # Not periodic: λ₁ tells QP from chaos; same fixed start, same trajectory.
                samples, exponent, win, result = _run_cell(
                    _worker_fmu(spec, blob), spec, values, True, settings, False, classify)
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
                fresh = True
            else:
                fresh = False
        except Exception as exc:  # noqa: BLE001 - a failed cell never aborts the plane
            codes[k] = CLASS_CODE["failed"]
            period[k] = 0
            lle[k] = math.nan
            window[k] = 0
            messages[k] = _message(exc)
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
    }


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


# --------------------------------------------------------------------------------------------
# Block files
# --------------------------------------------------------------------------------------------


class BlockStore:
    """``DIR/blocks``: one ``.npz`` per finished block, the plane's settings, a log."""

    def __init__(self, out: pathlib.Path) -> None:
        self.dir = out / "blocks"
        self.manifest = self.dir / "plane.json"
        self.log = self.dir / "log.txt"

    def path(self, block_id: int) -> pathlib.Path:
        return self.dir / f"block_{block_id:05d}.npz"

    def start(self, spec: PlaneSpec, resume: bool) -> None:
        """Fresh start (remove earlier block files) or check that ``resume`` continues the
        same plane."""
        key = spec.key()
        if resume and self.manifest.is_file():
            old = json.loads(self.manifest.read_text())
            if old != key:
                diff = sorted(k for k in set(old) | set(key) if old.get(k) != key.get(k))
                raise ValueError(
                    f"--resume: {self.dir} holds a different plane (differs in: "
                    f"{', '.join(diff)}); run without --resume to start afresh, or use "
                    "another --out")
        else:
            if self.dir.is_dir():
                for p in self.dir.glob("block_*.npz"):
                    p.unlink()
                for p in (self.manifest, self.log):
                    p.unlink(missing_ok=True)
            self.dir.mkdir(parents=True, exist_ok=True)
            atomic.write_text(self.manifest, json.dumps(key, indent=1, sort_keys=True) + "\n")
        # Temporary files of a killed client (never under a final name) are garbage now.
        atomic.remove_stale(self.dir)
        atomic.remove_stale(self.dir.parent)

    def finished(self, spec: PlaneSpec, blocks: Sequence[Block]) -> dict[int, dict[str, Any]]:
        """The finished blocks on disk (those of this plane that load)."""
        done = {}
        digest = spec.digest()
        for block in blocks:
            p = self.path(block.id)
            if not p.is_file():
                continue
            try:
                data = self.load(p)
            except Exception:  # noqa: BLE001 - a damaged file is recomputed
                continue
            if data.get("spec") == digest and len(data["iy"]) == block.size:
                done[block.id] = data
        return done

    @staticmethod
    def load(path: pathlib.Path) -> dict[str, Any]:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        for k in ("block", "worker", "spec"):
            data[k] = data[k].item()
        return data

    def write(self, result: dict[str, Any]) -> None:
        """Write a finished block atomically (temporary file, fsync, rename), then log it."""
        final = self.path(int(result["block"]))
        with atomic.atomic_path(final, fsync=True) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **result)  # atomic: f is the temporary file
        with open(self.log, "a") as f:  # atomic: an append-only log, one line per block
            f.write(f"written {final.name} cells={len(result['iy'])} "
                    f"seconds={float(np.sum(result['seconds'])):.3f} worker={result['worker']}\n")


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------


class _Progress:
    """Cells done, rate and time left on stderr (tqdm)."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=done, unit="cell", desc="plane", file=sys.stderr,
                        disable=not enabled, dynamic_ncols=True, smoothing=0.1,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} cells "
                                   "[{elapsed}<{remaining}, {rate_fmt}]")

    def update(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


# --------------------------------------------------------------------------------------------
# The plane
# --------------------------------------------------------------------------------------------


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _check_names(md, spec: PlaneSpec) -> None:
    variables = {v.name: v for v in md.modelVariables}
    for role, name in (("--x", spec.x.name), ("--y", spec.y.name)) + tuple(
            ("--set", k) for k, _ in spec.settings):
        var = variables.get(name)
        if var is None:
            raise ValueError(f"{role} {name}: {md.modelName} has no variable {name!r}")
        settable = var.causality in ("parameter", "input") or var.initial in ("exact", "approx")
        if not settable:
            raise ValueError(f"{role} {name}: {var.causality} variable without a start value; "
                             "only parameters, inputs and start values can be set")
    if spec.x.name == spec.y.name:
        raise ValueError(f"--x and --y both vary {spec.x.name}")
    if spec.init == "continuation":
        for role, name in (("--x", spec.x.name), ("--y", spec.y.name)):
            var = variables[name]
            if not (var.causality == "input" or var.variability == "tunable"):
                raise ValueError(
                    f"--init continuation: {role} {name} is not tunable (it needs a fresh "
                    "initialization per cell); use --init fixed or a tunable parameter/input")
    if spec.observe not in variables:
        raise ValueError(f"--observe {spec.observe}: {md.modelName} has no such variable")


def run_plane(fmu: str | os.PathLike, x: Axis | str | Sequence[Any], y: Axis | str | Sequence[Any],
              *, transient: int = 1000, record: int = 1000,
              settings: Mapping[str, Any] | None = None, init: str = "fixed",
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              out: str | os.PathLike, lyapunov: int = 2, observe: str = "delta13",
              block: str | tuple[int, int] | None = None, eps1: float = 1e-2, eps2: float = 1e-4,
              kmax: int = 64, keep_samples: int = DEFAULT_KEEP_SAMPLES, progress: bool = True,
              figure: bool = True, title: str | None = None,
              attrs: Mapping[str, Any] | None = None, lyapunov_cells: str = "all"):
    """run_plane(fmu, x, y; transient, record, settings, init, ...) -> xarray.Dataset

    Cell map of the parameter plane ``x × y`` (each ``"NAME:START:STOP:N"``, an :class:`Axis`
    or a tuple): every cell centre simulated for ``transient`` (Ttr) + ``record`` mesh periods
    and classified (see the module docstring for the mathematics and the files written).

    Keyword arguments
        transient=1000, record=1000: mesh periods dropped, then recorded (Poincaré samples).
        settings=None: other FMU parameters/inputs ``{name: value}``, the same in every cell.
        init="fixed": ``"fixed"`` (fresh initial state per cell, the paper's) or
            ``"continuation"`` (serpentine within each block from the neighbour's final state).
        workers=None: LocalCluster size (None: this machine's cores; 0: serial, no dask).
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

    Returns the assembled Dataset (also written to ``out/plane.nc``).
    Raises ``KeyboardInterrupt`` on Ctrl-C after the finished blocks are safely on disk.
    """
    from fmpy import read_model_description

    path = resolve_fmu(fmu)
    md = read_model_description(str(path))
    xa, ya = Axis.of(x), Axis.of(y)
    if init not in ("fixed", "continuation"):
        raise ValueError(f"init {init!r}: expected 'fixed' or 'continuation'")
    if lyapunov not in (0, 1, 2):
        raise ValueError(f"lyapunov {lyapunov!r}: expected 0, 1 or 2")
    if transient < 0 or record < 2:
        raise ValueError("transient must be ≥ 0 and record ≥ 2 periods")
    rows, cols = block if isinstance(block, tuple) else parse_block(block, xa.n)
    settings = typed_settings(md, settings or {})
    spec = PlaneSpec(
        fmu=str(path), fmu_sha256=_sha256(path), model=md.modelName, x=xa, y=ya,
        transient=int(transient), record=int(record),
        settings=tuple(sorted(settings.items())),
        init=init, block_rows=rows, block_cols=cols, lyapunov=int(lyapunov), observe=observe,
        eps1=float(eps1), eps2=float(eps2), kmax=int(kmax), keep_samples=int(keep_samples),
        lyapunov_cells=lyapunov_cells)
    if lyapunov_cells not in ("all", "aperiodic"):
        raise ValueError(f"lyapunov_cells {lyapunov_cells!r}: expected 'all' or 'aperiodic'")
    _check_names(md, spec)

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = BlockStore(out)
    store.start(spec, resume)
    blocks = make_blocks(ya.n, xa.n, rows, cols)
    results = store.finished(spec, blocks) if resume else {}
    pending = [b for b in blocks if b.id not in results]
    with open(store.log, "a") as f:  # atomic: an append-only log, one line per run
        f.write(f"run pid={os.getpid()} resume={int(resume)} blocks={len(blocks)} "
                f"finished={len(results)} pending={len(pending)}\n")

    bar = _Progress(xa.n * ya.n, sum(b.size for b in blocks if b.id in results), progress)
    started = time.perf_counter()
    startup = 0.0
    try:
        if pending:
            if workers == 0 and scheduler is None:
                for b in pending:
                    res = compute_block(spec, b)
                    store.write(res)
                    results[b.id] = res
                    bar.update(b.size)
            else:
                startup = _run_distributed(spec, pending, store, results, bar, workers,
                                           scheduler, path)
    except KeyboardInterrupt:
        bar.close()
        print(f"\nplane: interrupted; {len(results)} of {len(blocks)} blocks are in {store.dir} "
              "(rerun with --resume to finish)", file=sys.stderr)
        raise
    bar.close()
    wall = time.perf_counter() - started

    ds = assemble(spec, blocks, results, wall=wall, workers=workers, scheduler=scheduler,
                  extra={"cluster_start_seconds": round(startup, 3),
                         "cells_computed_last_run": sum(b.size for b in pending), **(attrs or {})})
    write_outputs(ds, out, figure=figure, title=title)
    return ds


def _run_distributed(spec: PlaneSpec, pending: list[Block], store: BlockStore,
                     results: dict[int, dict[str, Any]], bar: _Progress, workers: int | None,
                     scheduler: str | None, path: pathlib.Path) -> float:
    """Compute ``pending`` on a dask cluster, writing each block as it arrives; returns the
    seconds spent starting the cluster and connecting."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers or _default_workers(), threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
        blob = None
    else:
        client = Client(scheduler)
        blob = client.scatter(path.read_bytes(), broadcast=True)
    startup = time.perf_counter() - t0
    token = spec.digest()
    by_key = {}
    try:
        futures = []
        for b in pending:
            fut = client.submit(compute_block, spec, b, blob, key=f"plane-{token}-{b.id:05d}",
                                pure=False, retries=1)
            by_key[fut.key] = b
            futures.append(fut)
        for fut in as_completed(futures):
            b = by_key[fut.key]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: record, don't persist
                res = failed_block(spec, b, f"block task failed: {_message(exc)}",
                                   ncols=_ncols_hint(results))
                print(f"plane: block {b.id} failed ({_message(exc)}); its cells are 'failed' "
                      "and --resume recomputes them", file=sys.stderr)
            else:
                store.write(res)
            results[b.id] = res
            bar.update(b.size)
            fut.release()
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return startup


def _ncols_hint(results: Mapping[int, dict[str, Any]]) -> int:
    for res in results.values():
        return res["samples"].shape[2]
    return 4


# --------------------------------------------------------------------------------------------
# Assembly and outputs
# --------------------------------------------------------------------------------------------


def category_of(cls_code: int, period: int) -> int:
    """Map category code (:data:`CATEGORY_NAMES`) of a cell."""
    name = CLASSES[int(cls_code)]
    if name != "P":
        return CATEGORY_CODE[name]
    label = f"P{int(period)}"
    return CATEGORY_CODE.get(label, CATEGORY_CODE["P other"])


def assemble(spec: PlaneSpec, blocks: Sequence[Block], results: Mapping[int, dict[str, Any]],
             *, wall: float | None = None, workers: int | None = None,
             scheduler: str | None = None, extra: Mapping[str, Any] | None = None):
    """The xarray Dataset of the plane from its blocks."""
    import xarray as xr

    ny, nx, keep = spec.y.n, spec.x.n, spec.keep_samples
    columns = None
    for res in results.values():
        if res["worker"]:
            columns = [str(c) for c in res["columns"]]
            break
    ncols = len(columns) if columns else _ncols_hint(results)
    columns = columns or [f"c{i}" for i in range(ncols)]
    codes = np.full((ny, nx), CLASS_CODE["failed"], dtype=np.int8)
    period = np.zeros((ny, nx), dtype=np.int16)
    lle = np.full((ny, nx), np.nan)
    lle_window = np.zeros((ny, nx), dtype=np.int32)
    seconds = np.zeros((ny, nx))
    samples = np.full((ny, nx, keep, ncols), np.nan)
    message = np.full((ny, nx), "", dtype=object)
    detail = np.full((ny, nx), "", dtype=object)
    for b in blocks:
        res = results[b.id]
        iy, ix = res["iy"], res["ix"]
        codes[iy, ix] = res["class"]
        period[iy, ix] = res["period"]
        lle[iy, ix] = res["lle"]
        lle_window[iy, ix] = res["lle_window"]
        seconds[iy, ix] = res["seconds"]
        samples[iy, ix, :, :] = res["samples"][:, :, :ncols]
        message[iy, ix] = [str(m) for m in res["message"]]
        detail[iy, ix] = [str(d) for d in res["detail"]]
    category = np.vectorize(category_of, otypes=[np.int16])(codes, period)

    settings = dict(spec.settings)
    attrs: dict[str, Any] = {
        "title": f"{spec.model} parameter plane {spec.x.name} x {spec.y.name}",
        "conventions_note": "class/category are categorical codes (flag_values/flag_meanings)",
        "model": spec.model,
        "fmu": spec.fmu,
        "fmu_sha256": spec.fmu_sha256,
        "x_axis": spec.x.text(),
        "y_axis": spec.y.text(),
        "x_name": spec.x.name,
        "y_name": spec.y.name,
        "cell_centres": "START + (i + 0.5) (STOP - START) / N",
        "transient_periods": spec.transient,
        "record_periods": spec.record,
        "init": spec.init,
        "block_shape": f"{spec.block_rows}x{spec.block_cols}",
        "block_order": "serpentine within each block; each block from the fixed initial state"
                       if spec.init == "continuation" else "each cell from the fixed initial state",
        "lyapunov": spec.lyapunov,
        "lyapunov_method": {0: "none", 1: "two trajectories", 2: "variational"}[spec.lyapunov],
        "lyapunov_cells": spec.lyapunov_cells,
        "lyapunov_warmup_periods": LLE_WARMUP,
        "observe": spec.observe,
        "eps1": spec.eps1,
        "eps2": spec.eps2,
        "kmax": spec.kmax,
        "settings": json.dumps(settings, sort_keys=True),
        "class_legend": " ".join(f"{i}={c}" for i, c in enumerate(CLASSES)),
        "category_legend": " ".join(f"{i}={c.replace(' ', '_')}"
                                    for i, c in enumerate(CATEGORY_NAMES)),
        "plane_digest": spec.digest(),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "software": "gearsim.plane (CombiningGear harness)",
    }
    for k, v in settings.items():
        attrs[f"set_{k}"] = int(v) if isinstance(v, bool) else v
    if wall is not None:
        attrs["wall_seconds_last_run"] = round(wall, 3)
    attrs["cluster"] = scheduler or ("serial" if workers == 0 else
                                      f"LocalCluster({workers or _default_workers()} workers)")
    for k, v in (extra or {}).items():
        attrs[str(k)] = v if isinstance(v, (str, int, float)) else json.dumps(v)

    dims = ("y", "x")
    ds = xr.Dataset(
        data_vars={
            "class": (dims, codes, {
                "long_name": "dynamical class of the cell",
                "flag_values": np.arange(len(CLASSES), dtype=np.int8),
                "flag_meanings": " ".join(CLASSES),
                "legend": attrs["class_legend"]}),
            "category": (dims, category, {
                "long_name": "map category (class and period)",
                "flag_values": np.arange(len(CATEGORY_NAMES), dtype=np.int16),
                "flag_meanings": " ".join(c.replace(" ", "_") for c in CATEGORY_NAMES),
                "legend": attrs["category_legend"]}),
            "period": (dims, period, {
                "long_name": "period k of a periodic cell [mesh periods]; 0 when not periodic"}),
            "lle": (dims, lle, {
                "long_name": "largest Lyapunov exponent over lle_window mesh periods",
                "units": "1 per unit tau (tau = omega_n t)",
                "comment": "NaN when lyapunov = 0, when lyapunov_cells = aperiodic and the cell "
                           "did not need it, or when the cell failed"}),
            "lle_window": (dims, lle_window, {
                "long_name": "mesh periods the lle is averaged over (0: not computed)",
                "comment": "lyapunov_cells = all: the recorded window; aperiodic: its second "
                           "half less the warm-up, or as many periods after it"}),
            "samples": (("y", "x", "sample", "column"), samples, {
                "long_name": "last Poincare samples of the cell (oldest first, NaN-padded)"}),
            "message": (dims, message, {"long_name": "failure message ('' when the cell ran)"}),
            "detail": (dims, detail, {"long_name": "classification detail"}),
            "seconds": (dims, seconds, {"long_name": "compute time of the cell", "units": "s"}),
        },
        coords={
            "x": ("x", spec.x.centres, {"long_name": spec.x.name, "axis": spec.x.text(),
                                         "comment": "cell centres"}),
            "y": ("y", spec.y.centres, {"long_name": spec.y.name, "axis": spec.y.text(),
                                         "comment": "cell centres"}),
            "sample": ("sample", np.arange(-keep, 0, dtype=np.int32),
                       {"long_name": "sample index relative to the end of the record"}),
            "column": ("column", np.array(columns, dtype=object)),
        },
        attrs=attrs,
    )
    return ds


def write_outputs(ds, out: str | os.PathLike, *, figure: bool = True,
                  title: str | None = None) -> None:
    """``plane.nc``, ``plane.csv`` and (``figure``) ``plane.png`` in ``out``."""
    out = pathlib.Path(out)
    with atomic.atomic_path(out / "plane.nc") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    write_csv(ds, out / "plane.csv")
    if figure:
        plot_plane(ds, out / "plane.png", title=title)


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else "nan"


def write_csv(ds, path: str | os.PathLike) -> None:
    """``x,y,class,period,lle``: one row per cell, y outer, x inner; period empty unless P,
    lle ``nan`` when not computed (as ``sweep``'s summary.csv)."""
    path = pathlib.Path(path)
    codes = ds["class"].values
    period = ds["period"].values
    lle = ds["lle"].values
    xs, ys = ds["x"].values, ds["y"].values
    with atomic.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y", "class", "period", "lle"])
        for iy, yv in enumerate(ys):
            for ix, xv in enumerate(xs):
                name = CLASSES[int(codes[iy, ix])]
                w.writerow([repr(float(xv)), repr(float(yv)), name,
                            int(period[iy, ix]) if name == "P" else "",
                            _num(float(lle[iy, ix]))])


_LABELS = {
    "En": r"$E_n$", "b": r"$b$", "mk": r"$m_k$", "omega": r"$\omega$", "xi": r"$\xi$",
    "xi_b": r"$\xi_b$", "psi1": r"$\psi_1$", "psi2": r"$\psi_2$", "T1": r"$T_1$ [N·m]",
    "T2": r"$T_2$ [N·m]", "TL": r"$T_L$ [N·m]", "zeta": r"$\zeta$", "Fm": r"$F_m$",
    "Fa": r"$F_a$", "alpha": r"$\alpha$",
}


def axis_label(name: str) -> str:
    return _LABELS.get(name, name)


def draw_plane(ax, ds, *, title: str | None = None, legend: bool = True,
               subtitle: bool = True, fontsize: float = 9) -> None:
    """Draw the categorical cell map of ``ds`` (a plane Dataset, or the folder of one) into the
    matplotlib axes ``ax``: one coloured rectangle per cell (fixed colours per category,
    :data:`CATEGORIES`), a legend of the categories present with their cell counts, and small
    white dots on periodic cells with λ₁ above the classifier's zero band
    (:data:`gearsim.classify.LLE_TOL`: periodic on the symmetric subspace, unstable across it;
    MODEL.md §11) while cells are large enough to carry them. For multi-panel
    figures (``paper``) call it per panel with ``legend``/``subtitle`` as wanted."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if isinstance(ds, (str, os.PathLike)):
        ds = load_plane(ds)
    xa, ya = Axis.parse(ds.attrs["x_axis"]), Axis.parse(ds.attrs["y_axis"])
    cat = ds["category"].values.astype(int)
    colours = [c for _, c in CATEGORIES]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(len(colours) + 1) - 0.5, len(colours))

    ax.pcolormesh(xa.edges, ya.edges, cat, cmap=cmap, norm=norm, shading="flat",
                  rasterized=True)
    # Thin cell borders only while cells are large enough to see them.
    if xa.n * ya.n <= 60 * 60:
        ax.pcolormesh(xa.edges, ya.edges, np.ma.masked_all(cat.shape), edgecolors="white",
                      linewidth=0.3, facecolor="none", shading="flat")
    codes = ds["class"].values
    lle = ds["lle"].values
    from gearsim.classify import LLE_TOL

    # λ₁ > 0 within the finite-time scatter of a zero exponent is not instability: mark only
    # what the classifier itself calls unstable (its detail says so for λ₁ > LLE_TOL).
    unstable = (codes == CLASS_CODE["P"]) & (lle > LLE_TOL)
    mark = bool(unstable.any()) and max(xa.n, ya.n) <= 80
    if mark:
        yy, xx = np.nonzero(unstable)
        ms = max(1.0, min(2.5, 90.0 / max(xa.n, ya.n)))
        ax.plot(ds["x"].values[xx], ds["y"].values[yy], "o", color="white", ms=ms, mew=0,
                ls="none", alpha=0.9)
    ax.set_xlim(min(xa.start, xa.stop), max(xa.start, xa.stop))
    ax.set_ylim(min(ya.start, ya.stop), max(ya.start, ya.stop))
    if xa.start > xa.stop:
        ax.invert_xaxis()
    if ya.start > ya.stop:
        ax.invert_yaxis()
    ax.set_xlabel(axis_label(xa.name), fontsize=fontsize + 3)
    ax.set_ylabel(axis_label(ya.name), fontsize=fontsize + 3)
    ax.tick_params(direction="in", top=True, right=True)

    if legend:
        counts = np.bincount(cat.ravel(), minlength=len(CATEGORIES))
        labels = list(CATEGORY_NAMES)
        other = CATEGORY_CODE["P other"]
        if counts[other]:
            ks = sorted(set(ds["period"].values[cat == other].ravel().tolist()))
            shown = ", ".join(f"P{k}" for k in ks[:4]) + (", …" if len(ks) > 4 else "")
            labels[other] = f"other ({shown})"
        handles = [Patch(facecolor=colours[i], edgecolor="0.4", linewidth=0.5,
                         label=f"{labels[i]}  ({counts[i]})")
                   for i in range(len(CATEGORIES)) if counts[i]]
        if mark:
            handles.append(Line2D([], [], ls="none", marker="o", color="white", mec="0.3",
                                  mew=0.5, ms=3.5,
                                  label=f"P with λ₁ > {LLE_TOL:g}  ({int(unstable.sum())})"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                  fontsize=fontsize, title=f"{xa.n} × {ya.n} cells", title_fontsize=fontsize,
                  handlelength=1.2, handleheight=1.2)
    text = title or ""
    if subtitle:
        settings = json.loads(ds.attrs.get("settings", "{}"))
        fixed = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in settings.items())
        sub = (f"{ds.attrs['model']}: {ds.attrs['transient_periods']} transient + "
               f"{ds.attrs['record_periods']} recorded periods, init {ds.attrs['init']}"
               + (f" (blocks {ds.attrs['block_shape']})" if ds.attrs["init"] == "continuation"
                  else "")
               + (f"\n{fixed}" if fixed else ""))
        text = f"{text}\n{sub}" if text else sub
    if text:
        ax.set_title(text, fontsize=fontsize)


def plot_plane(ds, path: str | os.PathLike, *, title: str | None = None) -> None:
    """Write ``path`` (PNG): the cell map of ``ds`` (a plane Dataset or its folder)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    fig, ax = plt.subplots(figsize=(7.8, 5.6), dpi=130)
    draw_plane(ax, ds, title=title)
    fig.tight_layout()
    atomic.save_figure(fig, path)
    plt.close(fig)


def load_plane(out: str | os.PathLike):
    """The Dataset written by :func:`run_plane` (``out/plane.nc``), loaded into memory."""
    import xarray as xr

    with xr.open_dataset(pathlib.Path(out) / "plane.nc", engine="netcdf4") as ds:
        return ds.load()


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

HELP = "2-D parameter-plane cell map (classified Period-k / QP / chaos per cell), on dask"
DESCRIPTION = (
    "Cell map of a 2-D parameter plane (the paper's cell-mapping, MODEL.md section 11): each "
    "cell centre START + (i + 0.5)(STOP - START)/N is simulated for --transient + --record mesh "
    "periods and classified from its Poincaré samples (Period-k, QP, chaos, unconverged, "
    "failed) with the largest Lyapunov exponent. Runs on dask.distributed (a LocalCluster of "
    "this machine's cores, or --scheduler); finished blocks go to DIR/blocks as they complete, "
    "so an interrupted plane continues with --resume. Writes DIR/plane.nc (xarray, NetCDF-4), "
    "DIR/plane.csv (x,y,class,period,lle) and DIR/plane.png.")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``plane`` subcommand to ``subparsers`` (an argparse ``_SubParsersAction``)."""
    p = subparsers.add_parser(
        "plane", help=HELP, description=DESCRIPTION)
    from gearsim.cli import add_fmu_arguments

    add_fmu_arguments(p)  # FMU, --set NAME=VALUE ... (into args.settings), --observe VAR
    p.add_argument("--x", required=True, metavar="NAME:START:STOP:N", help="horizontal axis")
    p.add_argument("--y", required=True, metavar="NAME:START:STOP:N", help="vertical axis")
    p.add_argument("--transient", type=int, default=1000, metavar="P",
                   help="mesh periods dropped per cell (Ttr; default %(default)s)")
    p.add_argument("--record", type=int, default=1000, metavar="P",
                   help="Poincaré samples (mesh periods) recorded per cell (default %(default)s)")
    p.add_argument("--init", choices=("fixed", "continuation"), default="fixed",
                   help="fixed initial state per cell (default), or continuation: "
                        "serpentine within each block from the neighbour's final state")
    p.add_argument("--block", default=None, metavar="ROWSxCOLS",
                   help="cells per task (default 1 x min(nx, 32)); part of the result for "
                        "--init continuation")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="existing dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster workers (default: this machine's cores; 0: serial)")
    p.add_argument("--resume", action="store_true",
                   help="keep the finished blocks of an interrupted run of the same plane")
    p.add_argument("--lyapunov", type=int, choices=(0, 1, 2), default=2,
                   help="largest Lyapunov exponent: 0 none, 1 two trajectories, 2 variational "
                        "(default %(default)s)")
    p.add_argument("--lyapunov-cells", choices=("all", "aperiodic"), default="all",
                   help="all: λ₁ over the recorded window of every cell; aperiodic: λ₁ only "
                        "for cells whose first half of the window is not periodic, over the "
                        "second half (faster; periodic cells then have no λ₁, so a periodic "
                        "orbit unstable across the symmetric subspace is not flagged)")
    p.add_argument("--eps1", type=float, default=1e-2,
                   help="periodicity tolerance (paper ε₁; default %(default)s)")
    p.add_argument("--eps2", type=float, default=1e-4,
                   help="period tolerance (paper ε₂; default %(default)s)")
    p.add_argument("--kmax", type=int, default=64,
                   help="largest period k tried (default %(default)s)")
    p.add_argument("--keep-samples", type=int, default=DEFAULT_KEEP_SAMPLES, metavar="K",
                   help="Poincaré samples per cell kept in the store (default %(default)s)")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ``plane`` subcommand; returns the exit status (130 after Ctrl-C)."""
    try:
        settings = args.settings
        if not isinstance(settings, Mapping):  # a list of NAME=VALUE texts
            settings = parse_settings(settings)
        ds = run_plane(
            args.fmu, args.x, args.y, transient=args.transient, record=args.record,
            settings=settings, init=args.init, workers=args.workers, scheduler=args.scheduler,
            resume=args.resume, out=args.out, lyapunov=args.lyapunov, observe=args.observe,
            block=args.block, eps1=args.eps1, eps2=args.eps2, kmax=args.kmax,
            keep_samples=args.keep_samples, progress=not args.no_progress, title=args.title,
            lyapunov_cells=args.lyapunov_cells)
    except KeyboardInterrupt:
        return 130
    except (ValueError, FileNotFoundError) as exc:
        print(f"gear plane: {exc}", file=sys.stderr)
        return 2
    print(summary(ds, pathlib.Path(args.out)))
    return 0


def summary(ds, out: str | os.PathLike) -> str:
    """One paragraph: cell counts per category and the files written."""
    out = pathlib.Path(out)
    cat = ds["category"].values
    counts = np.bincount(cat.ravel(), minlength=len(CATEGORY_NAMES))
    parts = ", ".join(f"{CATEGORY_NAMES[i]} {counts[i]}" for i in range(len(counts)) if counts[i])
    return (f"plane {ds.attrs['x_axis']} x {ds.attrs['y_axis']}: {parts}\n"
            f"wrote {out / 'plane.nc'}, {out / 'plane.csv'}, {out / 'plane.png'}")
