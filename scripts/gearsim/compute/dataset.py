"""The assembled results: a parameter plane from its blocks (:func:`assemble_data`, a
:class:`PlaneData` of plain numpy arrays; :func:`assemble`, the same as an xarray Dataset) and a
sweep's Dataset from its points (:func:`sweep_dataset`).

xarray is imported when a Dataset is made, not when this module is: the command line writes a
plane's files from its :class:`PlaneData` and never loads xarray (nor pandas and the parts of
dask xarray loads with it).
"""

from __future__ import annotations

import datetime
import json
from typing import Any, Mapping, Sequence

import numpy as np

from .cells import LLE_WARMUP, ncols_hint
from .grid import CATEGORY_NAMES, CLASS_CODE, CLASSES, Block, PlaneSpec, category_of

__all__ = ["PlaneVariable", "PlaneData", "assemble", "assemble_data", "sweep_dataset"]


class PlaneVariable:
    """One variable of a :class:`PlaneData`: its dimension names ``dims``, its numpy array
    ``values`` and its attributes ``attrs`` (what ``Dataset[name]`` offers of these)."""

    __slots__ = ("dims", "values", "attrs")

    def __init__(self, dims: tuple[str, ...], values: np.ndarray,
                 attrs: Mapping[str, Any] | None = None) -> None:
        self.dims = tuple(dims)
        self.values = values
        self.attrs = dict(attrs or {})


class PlaneData:
    """A parameter plane as plain numpy arrays, for writing its files without xarray: data
    variables and coordinates by name (``plane["class"].values``, ``plane["x"].attrs``), in the
    order of the Dataset, and the Dataset's attributes (``plane.attrs``). :meth:`to_xarray` is
    that Dataset (the one :func:`assemble` returns and ``plane.nc`` holds)."""

    def __init__(self, data_vars: Mapping[str, PlaneVariable],
                 coords: Mapping[str, PlaneVariable], attrs: Mapping[str, Any]) -> None:
        self.data_vars = dict(data_vars)
        self.coords = dict(coords)
        self.attrs = dict(attrs)

    @property
    def variables(self) -> dict[str, PlaneVariable]:
        """Data variables, then coordinates (the order xarray stores a Dataset's)."""
        return {**self.data_vars, **self.coords}

    def __getitem__(self, name: str) -> PlaneVariable:
        if name in self.data_vars:
            return self.data_vars[name]
        return self.coords[name]

    def __contains__(self, name: object) -> bool:
        return name in self.data_vars or name in self.coords

    @property
    def sizes(self) -> dict[str, int]:
        """Dimension name → length, in order of first use."""
        out: dict[str, int] = {}
        for v in self.variables.values():
            for d, n in zip(v.dims, v.values.shape):
                out.setdefault(d, int(n))
        return out

    def to_xarray(self):
        """The xarray Dataset of the plane."""
        import xarray as xr

        return xr.Dataset(
            data_vars={k: (v.dims, v.values, v.attrs) for k, v in self.data_vars.items()},
            coords={k: (v.dims, v.values, v.attrs) for k, v in self.coords.items()},
            attrs=dict(self.attrs))


def assemble(spec: PlaneSpec, blocks: Sequence[Block], results: Mapping[int, dict[str, Any]],
             *, wall: float | None = None, cluster: str | None = None,
             extra: Mapping[str, Any] | None = None):
    """The xarray Dataset of the plane from its blocks (``results``: block id → the dict of
    :func:`gearsim.compute.cells.compute_block`); ``cluster`` says where it ran (an
    attribute), ``extra`` adds attributes. :func:`assemble_data` without xarray."""
    return assemble_data(spec, blocks, results, wall=wall, cluster=cluster,
                         extra=extra).to_xarray()


def assemble_data(spec: PlaneSpec, blocks: Sequence[Block],
                  results: Mapping[int, dict[str, Any]], *, wall: float | None = None,
                  cluster: str | None = None,
                  extra: Mapping[str, Any] | None = None) -> PlaneData:
    """The plane of :func:`assemble` as a :class:`PlaneData` (numpy only)."""
    ny, nx, keep = spec.y.n, spec.x.n, spec.keep_samples
    columns = None
    for res in results.values():
        if res["worker"]:
            columns = [str(c) for c in res["columns"]]
            break
    ncols = len(columns) if columns else ncols_hint(results)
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
    stab_vars = _stability_vars(spec, blocks, results, (ny, nx)) if spec.stability else {}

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
        "software": "gearsim.studies.plane (CombiningGear harness)",
    }
    for k, v in settings.items():
        attrs[f"set_{k}"] = int(v) if isinstance(v, bool) else v
    if spec.stability:
        from .stability import STABILITY_NAMES, stability_counts

        attrs["stability_tol"] = spec.stability_tol
        attrs["stability_legend"] = " ".join(f"{i}={c}" for i, c in enumerate(STABILITY_NAMES))
        attrs["stability_counts"] = json.dumps(stability_counts(stab_vars["stability"].values))
    if wall is not None:
        attrs["wall_seconds_last_run"] = round(wall, 3)
    if cluster is not None:
        attrs["cluster"] = cluster
    for k, v in (extra or {}).items():
        attrs[str(k)] = v if isinstance(v, (str, int, float)) else json.dumps(v)

    dims = ("y", "x")
    V = PlaneVariable
    return PlaneData(
        data_vars={
            "class": V(dims, codes, {
                "long_name": "dynamical class of the cell",
                "flag_values": np.arange(len(CLASSES), dtype=np.int8),
                "flag_meanings": " ".join(CLASSES),
                "legend": attrs["class_legend"]}),
            "category": V(dims, category, {
                "long_name": "map category (class and period)",
                "flag_values": np.arange(len(CATEGORY_NAMES), dtype=np.int16),
                "flag_meanings": " ".join(c.replace(" ", "_") for c in CATEGORY_NAMES),
                "legend": attrs["category_legend"]}),
            "period": V(dims, period, {
                "long_name": "period k of a periodic cell [mesh periods]; 0 when not periodic"}),
            "lle": V(dims, lle, {
                "long_name": "largest Lyapunov exponent over lle_window mesh periods",
                "units": "1 per unit tau (tau = omega_n t)",
                "comment": "NaN when lyapunov = 0, when lyapunov_cells = aperiodic and the cell "
                           "did not need it, or when the cell failed"}),
            "lle_window": V(dims, lle_window, {
                "long_name": "mesh periods the lle is averaged over (0: not computed)",
                "comment": "lyapunov_cells = all: the recorded window; aperiodic: its second "
                           "half less the warm-up, or as many periods after it"}),
            "samples": V(("y", "x", "sample", "column"), samples, {
                "long_name": "last Poincare samples of the cell (oldest first, NaN-padded)"}),
            "message": V(dims, message, {"long_name": "failure message ('' when the cell ran)"}),
            "detail": V(dims, detail, {"long_name": "classification detail"}),
            "seconds": V(dims, seconds, {"long_name": "compute time of the cell", "units": "s"}),
            **stab_vars,
        },
        coords={
            "x": V(("x",), spec.x.centres, {"long_name": spec.x.name, "axis": spec.x.text(),
                                             "comment": "cell centres"}),
            "y": V(("y",), spec.y.centres, {"long_name": spec.y.name, "axis": spec.y.text(),
                                             "comment": "cell centres"}),
            "sample": V(("sample",), np.arange(-keep, 0, dtype=np.int32),
                        {"long_name": "sample index relative to the end of the record"}),
            "column": V(("column",), np.array(columns, dtype=object)),
        },
        attrs=attrs,
    )


def _stability_vars(spec: PlaneSpec, blocks: Sequence[Block],
                    results: Mapping[int, dict[str, Any]], shape: tuple[int, int]
                    ) -> dict[str, PlaneVariable]:
    """The variables of ``--stability`` (:mod:`gearsim.compute.stability`); a block without
    them (its task died: every cell failed) leaves its cells at ``none``."""
    from .stability import STABILITY_NAMES

    stab = np.zeros(shape, dtype=np.int8)
    top = np.full(shape, np.nan)
    mre = np.full(shape, np.nan)
    mim = np.full(shape, np.nan)
    iters = np.zeros(shape, dtype=np.int16)
    secs = np.zeros(shape)
    detail = np.full(shape, "", dtype=object)
    for b in blocks:
        res = results[b.id]
        if "stability" not in res:
            continue
        iy, ix = res["iy"], res["ix"]
        stab[iy, ix] = res["stability"]
        top[iy, ix] = res["max_multiplier"]
        mre[iy, ix] = res["multiplier_re"]
        mim[iy, ix] = res["multiplier_im"]
        iters[iy, ix] = res["newton_iterations"]
        secs[iy, ix] = res["stability_seconds"]
        detail[iy, ix] = [str(d) for d in res["stability_detail"]]
    dims = ("y", "x")
    V = PlaneVariable
    return {
        "stability": V(dims, stab, {
            "long_name": "Floquet stability of a periodic cell's orbit (Newton shooting from "
                         "its end state)",
            "flag_values": np.arange(len(STABILITY_NAMES), dtype=np.int8),
            "flag_meanings": " ".join(STABILITY_NAMES),
            "comment": f"unstable: some |multiplier| > 1 + {spec.stability_tol:g}; none: not "
                       "a periodic cell"}),
        "max_multiplier": V(dims, top, {
            "long_name": "largest modulus of the orbit's Floquet multipliers",
            "comment": "NaN where not periodic or where Newton failed"}),
        "multiplier_re": V(dims, mre, {"long_name": "leading Floquet multiplier, real part"}),
        "multiplier_im": V(dims, mim, {"long_name": "leading Floquet multiplier, imaginary "
                                                    "part"}),
        "newton_iterations": V(dims, iters, {"long_name": "Newton iterations from the cell's "
                                                          "end state"}),
        "stability_detail": V(dims, detail, {"long_name": "the shooting's result or why it "
                                                          "failed"}),
        "stability_seconds": V(dims, secs, {"long_name": "time of the cell's shooting "
                                                         "(a rerun of the trajectory for an "
                                                         "ensemble member included)",
                                            "units": "s"}),
    }


def sweep_dataset(points: Sequence[Any], *, param: str, columns: Sequence[str | None],
                  attrs: Mapping[str, Any] | None = None):
    """The points of :func:`gearsim.compute.sweep.orbit_diagram` as an xarray Dataset with
    dimensions ``point`` (the values in the order computed; coordinates ``direction`` and
    ``value``, also named ``param``), ``sample`` and ``column``: ``class`` (text), ``period``
    (0 unless P), ``lle`` [per unit τ], ``lle_time`` [τ], ``samples`` (points × n × columns, NaN
    for a failed point), ``message``, ``seconds``. ``attrs`` become the Dataset's
    attributes."""
    import xarray as xr

    n = max((len(p.samples) for p in points), default=0)
    ncol = len(columns)
    samples = np.full((len(points), n, ncol), np.nan)
    for i, p in enumerate(points):
        s = np.asarray(p.samples, dtype=float)
        if s.size:
            samples[i, :len(s), :] = s[:, :ncol]
    cls = [p.classification.cls for p in points]
    period = [int(p.classification.period) if c == "P" and p.classification.period else 0
              for p, c in zip(points, cls)]
    ds = xr.Dataset(
        data_vars={
            "class": ("point", np.array(cls, dtype=object), {
                "long_name": "dynamical class of the value", "values": " ".join(CLASSES)}),
            "period": ("point", np.array(period, dtype=np.int16), {
                "long_name": "period k of a periodic value [mesh periods]; 0 when not periodic"}),
            "lle": ("point", np.array([p.lle for p in points], dtype=float), {
                "long_name": "largest Lyapunov exponent over the recorded window",
                "units": "1 per unit tau (tau = omega_n t)"}),
            "lle_time": ("point", np.array([p.lle_time for p in points], dtype=float), {
                "long_name": "length of the recorded window", "units": "tau"}),
            "samples": (("point", "sample", "column"), samples, {
                "long_name": "Poincare samples (one per mesh period, oldest first)"}),
            "message": ("point", np.array([p.message for p in points], dtype=object), {
                "long_name": "failure message ('' when the value ran)"}),
            "seconds": ("point", np.array([p.seconds for p in points], dtype=float), {
                "long_name": "compute time of the value", "units": "s"}),
        },
        coords={
            "direction": ("point", np.array([p.direction for p in points], dtype=object)),
            "value": ("point", np.array([p.value for p in points], dtype=float),
                      {"long_name": param}),
            "sample": ("sample", np.arange(n, dtype=np.int32)),
            "column": ("column", np.array([c or "" for c in columns], dtype=object)),
        },
        attrs={"param": param, **{str(k): v if isinstance(v, (str, int, float)) else json.dumps(v)
                                  for k, v in (attrs or {}).items()}},
    )
    return ds
