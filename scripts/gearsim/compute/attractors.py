"""The attractors of a basin map: found in its cells, matched across cells by their Poincaré
samples, and each cell labelled with its attractor (:func:`identify`).

A basin map is a grid of start values at fixed parameters (``gear basins``); each cell is one
trajectory, integrated and classified like a plane cell (:mod:`gearsim.compute.cells`,
:func:`gearsim.compute.classify.classify`), and its last Poincaré samples say where it went.
Two cells of the same class can still be on different attractors (two coexisting Period-1
orbits, one with and one without contact loss), so the cells are grouped by their samples:

Coordinates
    Every sample column j is divided by G_j, the largest |value| of that column over all the
    map's finite samples (floored at :data:`SCALE_FLOOR`), so one tolerance serves Δ and Δ′
    alike; distances are the ∞-norm of these scaled coordinates.

Periodic cells (class P, period k)
    The signature is the set of the cell's last k samples: the k points of its cycle, in
    whatever phase the cell ended. A cell is on an attractor when the attractor is periodic
    with the same k and the symmetric Hausdorff distance between the two k-point sets is at
    most ``tol`` (default 0.02: 2 % of the map's largest amplitude per coordinate). A cycle
    the classifier accepts has closed to ε₁ = 10⁻² of its own size and stopped drifting, so
    two cells on one orbit are much closer than ``tol``; two distinct orbits of one period are
    apart by the difference of their amplitudes.

Aperiodic cells (QP or chaos)
    The signature is the cloud of the kept samples. A cell is on an aperiodic attractor when
    (a) their bounding boxes overlap in every coordinate by at least :data:`BOX_OVERLAP` of
    the wider box (or both widths are below ``tol``), and (b) the cloud distance — the larger
    of the :data:`CLOUD_QUANTILE` quantiles of the nearest-neighbour distances from one cloud
    to the other and back — is at most ``cloud_tol`` (default 0.1) times the larger cloud's
    extent. (Two windows of 128 samples of one chaotic attractor of CombiningGear, the worked
    example of the README, are 0.024–0.047 of its extent apart by this measure.) A quantile rather than the maximum: two finite samplings of one chaotic set differ
    in their outliers, while a distinct attractor leaves most of its points far from the
    other's. QP and chaos cells may match each other (λ₁ over a finite window can fall on
    either side of the zero band); an attractor's class is the majority of its cells', and
    its λ₁ the median of theirs.

Unassigned cells
    ``unconverged`` and ``failed`` cells belong to no attractor (labels :data:`UNCONVERGED`,
    :data:`FAILED`); a longer transient assigns them.

Order
    Cells are visited row by row (the grid's order, whatever the blocks and workers); each is
    compared with the members found so far of every attractor of its kind (up to
    :data:`MEMBERS_COMPARED` per attractor) and joins the first that matches, else founds a new
    attractor. Aperiodic attractors whose pooled clouds (those members' samples together)
    match, or one of which lies on the other, are then merged, as a cell that sampled only part of a chaotic set may have founded
    one of its own. The attractors are numbered by decreasing cell count (ties: first cell
    first): ``A1`` is the largest basin.

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .grid import CLASS_CODE

__all__ = ["Attractor", "Basins", "identify", "same_cycle", "same_cloud", "within_cloud", "UNCONVERGED",
           "FAILED", "DEFAULT_TOL", "DEFAULT_CLOUD_TOL", "legend_label", "names"]

#: Labels of the cells that belong to no attractor.
UNCONVERGED = -1
FAILED = -2
#: Hausdorff tolerance of periodic signatures (scaled coordinates).
DEFAULT_TOL = 0.02
#: Cloud distance of aperiodic signatures, as a fraction of the larger cloud's extent.
DEFAULT_CLOUD_TOL = 0.1
#: Quantile of the nearest-neighbour distances in the cloud distance.
CLOUD_QUANTILE = 0.9
#: Least overlap of two clouds' bounding boxes per coordinate, as a fraction of the wider.
BOX_OVERLAP = 0.5
#: Members of an attractor a new cell is compared with (its first ones).
MEMBERS_COMPARED = 4
#: Nearest-neighbour distances of a part of a cloud to a pooled cloud count against this
#: fraction of ``cloud_tol`` (:func:`within_cloud`): the pooled cloud of two or more windows is
#: at least twice as dense as one window, so its points are about half as far apart.
WITHIN_FRACTION = 0.5
#: Points of a pooled cloud kept (:func:`_merge_clouds`).
MAX_POOLED = 1024
#: Floor of the column scales G_j.
SCALE_FLOOR = 1e-12

_P = CLASS_CODE["P"]
_APERIODIC = (CLASS_CODE["QP"], CLASS_CODE["chaos"])


@dataclass
class Attractor:
    """One attractor of a basin map: ``cls`` (``P``, ``QP`` or ``chaos``), ``period`` (k of a
    Period-k, 0 otherwise), ``lle`` (median λ₁ of its cells, NaN if none had one), ``cells``
    (how many cells reach it), ``first`` (its first cell, (iy, ix)), ``points`` (the first
    cell's signature: k points, or the cloud; unscaled), ``low``/``high`` (the range of every
    column over its cells' signatures)."""

    cls: str
    period: int
    lle: float
    cells: int
    first: tuple[int, int]
    points: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @property
    def label(self) -> str:
        """``P1``, ``P2``, ``chaos``, … (what a legend shows)."""
        return f"P{self.period}" if self.cls == "P" else self.cls


@dataclass
class Basins:
    """:func:`identify`'s result: ``labels`` (ny × nx: the attractor index 0, 1, … of each
    cell, or :data:`UNCONVERGED` / :data:`FAILED`), ``attractors`` (index order: A1, A2, …),
    ``scale`` (the column scales G_j)."""

    labels: np.ndarray
    attractors: list[Attractor] = field(default_factory=list)
    scale: np.ndarray | None = None


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance (∞-norm) between the point sets ``a`` and ``b``."""
    d = np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def same_cycle(a: np.ndarray, b: np.ndarray, tol: float = DEFAULT_TOL) -> bool:
    """True if the k-point sets ``a`` and ``b`` (scaled coordinates) are one cycle: the same
    number of points and a symmetric Hausdorff distance ≤ ``tol``."""
    return len(a) == len(b) and _hausdorff(a, b) <= tol


def same_cloud(a: np.ndarray, b: np.ndarray, cloud_tol: float = DEFAULT_CLOUD_TOL,
               tol: float = DEFAULT_TOL) -> bool:
    """True if the sample clouds ``a`` and ``b`` (scaled coordinates) cover one attractor:
    bounding boxes overlapping by ≥ :data:`BOX_OVERLAP` of the wider in every coordinate
    (coordinates where both are narrower than ``tol`` need only be within ``tol``), and the
    :data:`CLOUD_QUANTILE` quantiles of the nearest-neighbour distances both ways ≤
    ``cloud_tol`` × the larger extent."""
    lo_a, hi_a, lo_b, hi_b = a.min(0), a.max(0), b.min(0), b.max(0)
    wide = np.maximum(hi_a - lo_a, hi_b - lo_b)
    overlap = np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b)
    narrow = wide < tol
    if np.any(~narrow & (overlap < BOX_OVERLAP * wide)) or np.any(narrow & (overlap < -tol)):
        return False
    d = np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)
    spread = max(float(np.max(wide)), tol)
    q = max(float(np.quantile(d.min(axis=1), CLOUD_QUANTILE)),
            float(np.quantile(d.min(axis=0), CLOUD_QUANTILE)))
    return q <= cloud_tol * spread


def within_cloud(small: np.ndarray, big: np.ndarray, cloud_tol: float = DEFAULT_CLOUD_TOL,
                 tol: float = DEFAULT_TOL) -> bool:
    """True if the cloud ``small`` lies on the cloud ``big`` (scaled coordinates; ``big``
    pooled from several windows): its box inside ``big``'s grown by ``cloud_tol`` × ``big``'s
    extent, and the :data:`CLOUD_QUANTILE` quantile of the nearest-neighbour distances from
    ``small`` to ``big`` ≤ :data:`WITHIN_FRACTION` × ``cloud_tol`` × that extent (a part of an
    attractor, e.g. a window that sampled one lobe of it)."""
    spread = max(float(np.max(np.ptp(big, axis=0))), tol)
    margin = cloud_tol * spread
    if np.any(small.min(0) < big.min(0) - margin) or np.any(small.max(0) > big.max(0) + margin):
        return False
    d = np.max(np.abs(small[:, None, :] - big[None, :, :]), axis=2)
    return float(np.quantile(d.min(axis=1), CLOUD_QUANTILE)) <= WITHIN_FRACTION * margin


def _signature(samples: np.ndarray, code: int, period: int) -> np.ndarray | None:
    """The cell's signature (unscaled): its last k finite samples for a Period-k, its finite
    samples for QP/chaos; None when it has too few."""
    s = samples[np.all(np.isfinite(samples), axis=1)]
    if code == _P:
        return s[-period:] if period >= 1 and len(s) >= period else None
    return s if len(s) >= 2 else None


def identify(codes: np.ndarray, periods: np.ndarray, lle: np.ndarray, samples: np.ndarray, *,
             tol: float = DEFAULT_TOL, cloud_tol: float = DEFAULT_CLOUD_TOL) -> Basins:
    """The attractors of a basin map and each cell's label (see the module docstring).

    ``codes`` (ny × nx class codes of :data:`gearsim.compute.grid.CLASSES`), ``periods``
    (ny × nx), ``lle`` (ny × nx, NaN where not computed) and ``samples`` (ny × nx × keep ×
    columns, the last kept Poincaré samples, NaN-padded) as in a plane Dataset."""
    codes = np.asarray(codes)
    periods = np.asarray(periods)
    lle = np.asarray(lle, dtype=float)
    samples = np.asarray(samples, dtype=float)
    ny, nx = codes.shape
    ncol = samples.shape[-1]
    labels = np.full((ny, nx), UNCONVERGED, dtype=np.int32)
    labels[codes == CLASS_CODE["failed"]] = FAILED
    usable = (codes == _P) | np.isin(codes, _APERIODIC)
    finite = samples[usable] if usable.any() else np.zeros((0, 1, ncol))
    with np.errstate(invalid="ignore"):
        big = np.nanmax(np.abs(finite.reshape(-1, ncol)), axis=0) if finite.size else \
            np.zeros(ncol)
    scale = np.maximum(np.nan_to_num(big, nan=0.0), SCALE_FLOOR)

    found: list[dict] = []  # kind, period, members [(iy, ix)], scaled signatures
    for iy in range(ny):
        for ix in range(nx):
            code = int(codes[iy, ix])
            if not usable[iy, ix]:
                continue
            period = int(periods[iy, ix]) if code == _P else 0
            sig = _signature(samples[iy, ix], code, period)
            if sig is None:
                continue
            u = sig / scale
            kind = "P" if code == _P else "aperiodic"
            home = None
            for n, att in enumerate(found):
                if att["kind"] != kind or att["period"] != period:
                    continue
                test = same_cycle if kind == "P" else same_cloud
                extra = (tol,) if kind == "P" else (cloud_tol, tol)
                if any(test(u, v, *extra) for v in att["signatures"]):
                    home = n
                    break
            if home is None:
                found.append({"kind": kind, "period": period, "members": [], "signatures": [],
                              "raw": []})
                home = len(found) - 1
            att = found[home]
            att["members"].append((iy, ix))
            att["raw"].append(sig)
            if len(att["signatures"]) < MEMBERS_COMPARED:
                att["signatures"].append(u)
            labels[iy, ix] = home

    found = _merge_clouds(found, labels, cloud_tol, tol)
    order = sorted(range(len(found)), key=lambda n: (-len(found[n]["members"]),
                                                    found[n]["members"][0]))
    renumber = {old: new for new, old in enumerate(order)}
    out = labels.copy()
    for old, new in renumber.items():
        out[labels == old] = new
    attractors = []
    for old in order:
        att = found[old]
        members = att["members"]
        cls_codes = [int(codes[c]) for c in members]
        if att["kind"] == "P":
            cls = "P"
        else:  # the majority of its cells; a tie goes to chaos (the positive exponent)
            n_chaos = sum(c == CLASS_CODE["chaos"] for c in cls_codes)
            cls = "chaos" if 2 * n_chaos >= len(cls_codes) else "QP"
        exps = np.array([lle[c] for c in members], dtype=float)
        exps = exps[np.isfinite(exps)]
        every = np.concatenate(att["raw"])
        attractors.append(Attractor(
            cls=cls, period=att["period"], lle=float(np.median(exps)) if exps.size else np.nan,
            cells=len(members), first=members[0], points=att["raw"][0],
            low=every.min(axis=0), high=every.max(axis=0)))
    return Basins(out, attractors, scale)


def _merge_clouds(found: list[dict], labels: np.ndarray, cloud_tol: float, tol: float
                  ) -> list[dict]:
    """Merge aperiodic attractors whose pooled clouds (the signatures of their first
    :data:`MEMBERS_COMPARED` members together, and of the attractors merged into them) match
    or one of which lies on the other (:func:`within_cloud`), until no pair does: a cell whose
    own window sampled only part of a chaotic set may have founded an attractor of its own,
    which the pooled sampling shows to be one. Relabels ``labels`` in place; returns the
    attractors left."""
    pooled = {n: np.concatenate(att["signatures"]) for n, att in enumerate(found)
              if att["kind"] == "aperiodic"}
    into = {n: n for n in range(len(found))}
    merged = True
    while merged:
        merged = False
        keys = sorted(pooled)
        for i, a in enumerate(keys):
            for b in keys[i + 1:]:
                pa, pb = pooled[a], pooled[b]
                if (same_cloud(pa, pb, cloud_tol, tol) or within_cloud(pa, pb, cloud_tol, tol)
                        or within_cloud(pb, pa, cloud_tol, tol)):
                    for n, home in into.items():
                        if home == b:
                            into[n] = a
                    found[a]["members"].extend(found[b]["members"])
                    found[a]["raw"].extend(found[b]["raw"])
                    pooled[a] = np.concatenate([pa, pb])[:MAX_POOLED]
                    del pooled[b]
                    merged = True
                    break
            if merged:
                break
    if all(into[n] == n for n in into):
        return found
    kept = [n for n in range(len(found)) if into[n] == n]
    index = {old: new for new, old in enumerate(kept)}
    old_labels = labels.copy()
    for n in range(len(found)):
        labels[old_labels == n] = index[into[n]]
    for n in kept:  # row-major order of the members again
        pairs = sorted(zip(found[n]["members"], range(len(found[n]["raw"]))))
        found[n]["raw"] = [found[n]["raw"][k] for _, k in pairs]
        found[n]["members"] = [m for m, _ in pairs]
    return [found[n] for n in kept]


def legend_label(index: int, att: Attractor) -> str:
    """``A1: P1, λ₁ = -0.0012`` (the name, the class and period, λ₁ when known)."""
    lam = "" if not np.isfinite(att.lle) else f", λ₁ = {att.lle:+.3g}"
    return f"A{index + 1}: {att.label}{lam}"


def names(labels: Sequence[int] | np.ndarray) -> list[str]:
    """The text of each label: ``A1``, ``A2``, …, ``unconverged``, ``failed``."""
    return ["failed" if v == FAILED else "unconverged" if v == UNCONVERGED else f"A{int(v) + 1}"
            for v in np.asarray(labels).ravel()]



def basins_dataset(ds, basins: Basins, *, attrs: dict | None = None):
    """The basin map's Dataset: the cells' Dataset ``ds`` (a plane's, from
    :func:`gearsim.compute.dataset.assemble`) with ``basin`` (y × x: the index of each
    cell's attractor, −1 unconverged, −2 failed) and, along the dimension ``attractor``, each
    attractor's ``attractor_name`` (A1, …), ``attractor_class``, ``attractor_period``,
    ``attractor_lle``, ``attractor_cells``, ``attractor_x``/``attractor_y`` (its first cell's
    start values), ``attractor_low``/``attractor_high`` (the range of every column over its
    cells' samples) and ``attractor_points`` (its first cell's signature: the k points of a
    Period-k, the sample cloud otherwise; NaN-padded); ``attrs`` are added."""
    import json

    import xarray as xr

    atts = basins.attractors
    ncol = ds.sizes["column"]
    npts = max([len(a.points) for a in atts] + [1])
    points = np.full((len(atts), npts, ncol), np.nan)
    for i, a in enumerate(atts):
        points[i, :len(a.points), :] = a.points[:, :ncol]
    xs, ys = ds["x"].values, ds["y"].values
    out = ds.assign_coords(attractor=("attractor", np.arange(len(atts), dtype=np.int32)))
    legend = " ".join(f"{i}=A{i + 1}:{a.label}" for i, a in enumerate(atts))
    out["basin"] = (("y", "x"), basins.labels.astype(np.int32), {
        "long_name": "attractor of the cell (index along the attractor dimension)",
        "flag_values": np.array([FAILED, UNCONVERGED, *range(len(atts))], dtype=np.int32),
        "flag_meanings": " ".join(["failed", "unconverged", *(f"A{i + 1}" for i in
                                                            range(len(atts)))]),
        "comment": "-1: unconverged (no attractor reached within the transient), -2: failed"})
    dim = ("attractor",)
    out["attractor_name"] = (dim, np.array([f"A{i + 1}" for i in range(len(atts))], dtype=object))
    out["attractor_class"] = (dim, np.array([a.cls for a in atts], dtype=object),
                              {"long_name": "class of the attractor (P, QP, chaos)"})
    out["attractor_period"] = (dim, np.array([a.period for a in atts], dtype=np.int16),
                               {"long_name": "period k of a periodic attractor; 0 otherwise"})
    out["attractor_lle"] = (dim, np.array([a.lle for a in atts], dtype=float), {
        "long_name": "largest Lyapunov exponent of the attractor",
        "units": "1 per unit tau (tau = omega_n t)"})
    out["attractor_cells"] = (dim, np.array([a.cells for a in atts], dtype=np.int32),
                              {"long_name": "cells in the attractor's basin"})
    out["attractor_x"] = (dim, np.array([xs[a.first[1]] for a in atts], dtype=float),
                          {"long_name": f"{ds.attrs.get('x_name', 'x')} of its first cell"})
    out["attractor_y"] = (dim, np.array([ys[a.first[0]] for a in atts], dtype=float),
                          {"long_name": f"{ds.attrs.get('y_name', 'y')} of its first cell"})
    low = np.array([a.low[:ncol] for a in atts]).reshape(len(atts), ncol)
    high = np.array([a.high[:ncol] for a in atts]).reshape(len(atts), ncol)
    out["attractor_low"] = (("attractor", "column"), low,
                            {"long_name": "smallest sample of each column over its cells"})
    out["attractor_high"] = (("attractor", "column"), high,
                             {"long_name": "largest sample of each column over its cells"})
    out["attractor_points"] = (("attractor", "point", "column"), points, {
        "long_name": "its first cell's signature: the k points of a Period-k, the kept "
                     "samples otherwise (NaN-padded)"})
    out.attrs.update({
        "title": f"{ds.attrs.get('model', '')} basins of attraction "
                 f"{ds.attrs.get('x_name', 'x')} x {ds.attrs.get('y_name', 'y')}",
        "attractor_legend": legend,
        "column_scales": json.dumps([float(v) for v in (basins.scale if basins.scale is not None
                                                       else [])]),
        **{str(k): v if isinstance(v, (str, int, float)) else json.dumps(v)
           for k, v in (attrs or {}).items()}})
    return out
