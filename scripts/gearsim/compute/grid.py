"""The parameter plane's grid: axes and their cells, blocks of cells, the plane's
specification (everything that determines its result) and the class and map-category codes.

Cells
    The axis ``NAME:START:STOP:N`` has N cells of width h = (STOP − START)/N; cell i is
    simulated at its centre u_i = START + (i + ½)·h (paper eqs. 30–31), i = 0 … N − 1.

Blocks
    Tiles of ``rows × cols`` cells (by default one row of at most 32 cells), the unit of work
    of :func:`gearsim.compute.cells.compute_block` and of the block store. With
    ``init="continuation"`` the cells of a block are visited in serpentine order, so the block
    shape is part of the plane's settings (``block_shape`` in the metadata).

Pure Python (numpy is imported for the arrays of cell centres and edges only), so that the
command line can build its parser from these definitions without loading anything heavy.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

#: The classes of :func:`gearsim.compute.classify.classify`, in the order of their codes in the store.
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
    def centres(self):
        """The cell centres (numpy array)."""
        import numpy as np

        return np.array([self.centre(i) for i in range(self.n)], dtype=float)

    @property
    def edges(self):
        """The N + 1 cell edges (numpy array)."""
        import numpy as np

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
    #: Start values tied to an axis, ((name, axis name), ...): ``name`` takes the value of
    #: that axis in every cell (e.g. Δ23 = Δ13 for a basin map on the symmetric subspace).
    ties: tuple[tuple[str, str], ...] = ()
    #: "plane", or "basins" for a basin map (in the settings hash, so neither command takes
    #: the other's blocks for its own).
    kind: str = "plane"

    def cell_values(self, ix: int, iy: int) -> dict[str, Any]:
        """The values of cell (iy, ix): the two axes' centres and the variables tied to them."""
        values = {self.x.name: self.x.centre(ix), self.y.name: self.y.centre(iy)}
        values.update({name: values[axis] for name, axis in self.ties})
        return values
    #: Largest ensemble of cells per FMU instance (0: chosen for this CPU, 1: cell by cell);
    #: not part of the result (members give the bits of single cells), so not of the key.
    ensemble: int = 0
    #: Newton shooting and Floquet multipliers for the periodic cells
    #: (:mod:`gearsim.compute.stability`), and the tolerance beyond the unit circle.
    stability: bool = False
    stability_tol: float = 1e-3

    def key(self) -> dict[str, Any]:
        """The settings that must match for a resumed plane (the FMU by content, not path,
        and not how many cells share an instance)."""
        d = dataclasses.asdict(self)
        d.pop("fmu")
        # A plane (no ties, kind "plane") keeps the settings hash it always had.
        if self.ties:
            d["ties"] = [list(t) for t in self.ties]
        else:
            d.pop("ties")
        if self.kind == "plane":
            d.pop("kind")
        d.pop("ensemble")
        if not self.stability:  # a plane without it keeps the settings hash it always had
            d.pop("stability")
            d.pop("stability_tol")
        d["x"] = self.x.text()
        d["y"] = self.y.text()
        d["settings"] = {k: v for k, v in self.settings}
        d["format"] = FORMAT_VERSION
        return d

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.key(), sort_keys=True).encode()).hexdigest()[:16]




def category_of(cls_code: int, period: int) -> int:
    """Map category code (:data:`CATEGORY_NAMES`) of a cell."""
    name = CLASSES[int(cls_code)]
    if name != "P":
        return CATEGORY_CODE[name]
    label = f"P{int(period)}"
    return CATEGORY_CODE.get(label, CATEGORY_CODE["P other"])


def check_names(md, spec: PlaneSpec) -> None:
    """Check the plane's variable names against the model description ``md`` (ValueError
    naming the option and the variable otherwise)."""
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
